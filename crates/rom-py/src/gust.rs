//! Gust profiles: a base class `Gust` and its three kinds.

use crate::convert::{scalar, vector};
use crate::py_err;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::PyClassInitializer;
use rom_core::Gust;

/// A vertical gust velocity profile W_g(τ) (fraction of the free-stream speed).
///
/// Call it with a time or an array of times to evaluate it.
#[pyclass(name = "Gust", module = "lcorom._core", subclass, frozen)]
pub struct PyGust {
    pub inner: Gust,
}

#[pymethods]
impl PyGust {
    /// W_g at time `t`: a float for a number, a 1-D array for a sequence (list, tuple or
    /// array of floats or integers).
    fn __call__<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        if let Ok(x) = t.extract::<f64>() {
            // As for an array of times: a time that is not finite is refused.
            let x = crate::convert::scalar("t", x)?;
            return Ok(self.inner.value(x).into_pyobject(py)?.into_any());
        }
        let v: Vec<f64> = vector("t", t, None)?
            .into_iter()
            .map(|x| self.inner.value(x))
            .collect();
        Ok(PyArray1::from_vec(py, v).into_any())
    }

    /// Times where the profile is not smooth; integration steps end exactly there.
    fn breakpoints(&self) -> Vec<f64> {
        self.inner.breakpoints()
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Gust::OneMinusCosine { w0, length, t0 } => {
                format!("OneMinusCosine(w0={w0}, length={length}, t0={t0})")
            }
            Gust::SharpEdged { w0, t0 } => format!("SharpEdgedGust(w0={w0}, t0={t0})"),
            Gust::Tabulated { t, .. } => format!("TabulatedGust(<{} samples>)", t.len()),
        }
    }
}

/// The 1-cosine gust of Eq. (34): W_g = ½W₀(1 − cos(2π(τ − τ₀)/L_g)) on [τ₀, τ₀ + L_g].
#[pyclass(name = "OneMinusCosine", module = "lcorom._core", extends = PyGust, frozen)]
pub struct PyOneMinusCosine;

#[pymethods]
impl PyOneMinusCosine {
    #[new]
    #[pyo3(signature = (w0 = 0.1, length = 20.0, t0 = 10.0))]
    fn new(w0: f64, length: f64, t0: f64) -> PyResult<PyClassInitializer<Self>> {
        let inner = Gust::one_minus_cosine(w0, length, t0).map_err(py_err)?;
        Ok(PyClassInitializer::from(PyGust { inner }).add_subclass(PyOneMinusCosine))
    }
}

/// A sharp-edged gust: W_g = W₀ for τ ≥ τ₀.
#[pyclass(name = "SharpEdgedGust", module = "lcorom._core", extends = PyGust, frozen)]
pub struct PySharpEdged;

#[pymethods]
impl PySharpEdged {
    #[new]
    #[pyo3(signature = (w0 = 0.1, t0 = 0.0))]
    fn new(w0: f64, t0: f64) -> PyResult<PyClassInitializer<Self>> {
        let inner = Gust::sharp_edged(scalar("w0", w0)?, scalar("t0", t0)?).map_err(py_err)?;
        Ok(PyClassInitializer::from(PyGust { inner }).add_subclass(PySharpEdged))
    }
}

/// A gust given by samples, joined linearly and held constant outside (as `numpy.interp`).
#[pyclass(name = "TabulatedGust", module = "lcorom._core", extends = PyGust, frozen)]
pub struct PyTabulated;

#[pymethods]
impl PyTabulated {
    #[new]
    fn new(t: &Bound<'_, PyAny>, w: &Bound<'_, PyAny>) -> PyResult<PyClassInitializer<Self>> {
        let inner =
            Gust::tabulated(vector("t", t, None)?, vector("w", w, None)?).map_err(py_err)?;
        Ok(PyClassInitializer::from(PyGust { inner }).add_subclass(PyTabulated))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGust>()?;
    m.add_class::<PyOneMinusCosine>()?;
    m.add_class::<PySharpEdged>()?;
    m.add_class::<PyTabulated>()?;
    Ok(())
}
