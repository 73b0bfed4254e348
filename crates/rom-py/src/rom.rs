//! The reduced-order model class.

use crate::convert::{matrix, vector};
use crate::gust::PyGust;
use crate::models::{initial_state, PyModel, SimArgs};
use crate::solution::PySolution;
use crate::{py_err, signal_check};
use num_complex::Complex64 as C64;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rom_core::eigen::ModeSelector;
use rom_core::rom::{Method, Rom};
use rom_core::tensor::FdOptions;
use std::sync::Arc;

/// Parses `modes`: "critical", or a sequence of "critical" and eigenvalue targets.
fn selectors(modes: &Bound<'_, PyAny>) -> PyResult<Vec<ModeSelector>> {
    let one = |x: &Bound<'_, PyAny>| -> PyResult<ModeSelector> {
        if let Ok(s) = x.cast::<PyString>() {
            let s = s.to_str()?;
            return if s == "critical" {
                Ok(ModeSelector::Critical)
            } else {
                Err(PyValueError::new_err(format!(
                    "modes: unknown selector {s:?}; use \"critical\" or an eigenvalue"
                )))
            };
        }
        let c: C64 = x.extract().map_err(|_| {
            PyValueError::new_err("modes: each entry must be \"critical\" or a number")
        })?;
        Ok(ModeSelector::Near(c))
    };
    if modes.is_instance_of::<PyString>() {
        return Ok(vec![one(modes)?]);
    }
    let items = modes.try_iter().map_err(|_| {
        PyValueError::new_err("modes: must be \"critical\" or a sequence of selectors")
    })?;
    items.map(|x| one(&x?)).collect()
}

/// A nonlinear reduced-order model (Eq. 11) built once at ū₀ on a few eigenmodes.
///
/// Build it with `Rom.build`; simulate it at any ū and gust without the full-order model.
#[pyclass(name = "Rom", module = "lcorom._core", frozen)]
pub struct PyRom {
    pub inner: Arc<Rom>,
}

#[pymethods]
impl PyRom {
    /// Builds the reduced model of `model` at reduced velocity `u0`.
    ///
    /// `modes` is "critical" (the default: the least-damped complex pair) or a list of "critical" and
    /// eigenvalue targets, each selecting the eigenvalue nearest to it (a complex pair by its
    /// member with positive imaginary part; a target matches when the eigenvalue lies within
    /// 0.25·|target| + 1e-6 of it, else `ValueError`). `order` K ∈ 1..5 is the highest state
    /// derivative kept, `param_order` p ∈ 0..3 the highest ū-derivative. `method` is
    /// "analytic" (the model's own derivative forms) or "fd" (matrix-free finite
    /// differences of the residual only, with state step `fd_step` on unit max-norm
    /// directions and relative ū step `fd_param_step`; `fd_error=True` adds an error
    /// estimate from a second pass at doubled steps).
    #[staticmethod]
    #[pyo3(signature = (model, u0, modes=None, order=5, param_order=3, method="analytic", fd_step=None, fd_param_step=None, fd_error=false))]
    #[allow(clippy::too_many_arguments)]
    fn build(
        py: Python<'_>,
        model: PyRef<'_, PyModel>,
        u0: f64,
        modes: Option<Bound<'_, PyAny>>,
        order: i64,
        param_order: i64,
        method: &str,
        fd_step: Option<f64>,
        fd_param_step: Option<f64>,
        fd_error: bool,
    ) -> PyResult<Self> {
        // Negative values wrap to huge ones, which rom-core's range checks report as given.
        let (order, param_order) = (order as usize, param_order as usize);
        let sel = match &modes {
            Some(m) => selectors(m)?,
            None => vec![ModeSelector::Critical],
        };
        let d = FdOptions::default();
        let method = match method {
            "analytic" => Method::Analytic,
            "fd" => Method::FiniteDifference(FdOptions {
                state: fd_step.unwrap_or(d.state),
                param: fd_param_step.unwrap_or(d.param),
                estimate_error: fd_error,
            }),
            other => {
                return Err(PyValueError::new_err(format!(
                    "method: must be \"analytic\" or \"fd\", got {other:?}"
                )))
            }
        };
        let m = model.inner.clone();
        let rom = py
            .detach(|| Rom::build(&*m, u0, &sel, order, param_order, method))
            .map_err(py_err)?;
        Ok(PyRom {
            inner: Arc::new(rom),
        })
    }

    /// Integrates the reduced model from z₀ = Ψᴴw₀ (same arguments as `Model.simulate`);
    /// the solution holds the reconstructed full-order states `y` and the modal
    /// amplitudes `z`.
    #[pyo3(signature = (u, t_end, alpha0=0.0, xi0=0.0, w0=None, gust=None, t_eval=None,
                        rtol=1e-8, atol=1e-10, max_step=None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        &self,
        py: Python<'_>,
        u: f64,
        t_end: f64,
        alpha0: f64,
        xi0: f64,
        w0: Option<&Bound<'_, PyAny>>,
        gust: Option<PyRef<'_, PyGust>>,
        t_eval: Option<&Bound<'_, PyAny>>,
        rtol: f64,
        atol: f64,
        max_step: Option<f64>,
    ) -> PyResult<PySolution> {
        let rom = &*self.inner;
        let w0 = initial_state(&rom.state_names, alpha0, xi0, w0)?;
        let args = SimArgs::new(t_end, t_eval, rtol, atol, max_step)?;
        let g = gust.as_ref().map(|g| g.inner.clone());
        let (tr, z) = py
            .detach(|| {
                rom.simulate(
                    u,
                    args.t_end,
                    &w0,
                    g.as_ref(),
                    args.t_eval.as_deref(),
                    &args.opts,
                    &mut signal_check(),
                )
            })
            .map_err(py_err)?;
        PySolution::new(py, tr, rom.state_names.clone(), Some((z, rom.m())), &[])
    }

    /// Modal amplitudes z = Ψᴴw of a full-order state, shape (m,).
    fn project<'py>(
        &self,
        py: Python<'py>,
        w: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<C64>>> {
        let w = vector("w", w, Some(self.inner.n()))?;
        Ok(PyArray1::from_vec(
            py,
            self.inner.project(&w).map_err(py_err)?,
        ))
    }

    /// The full-order state w = Φz + Φ̄z̄ of modal amplitudes `z`, shape (n,).
    fn reconstruct<'py>(
        &self,
        py: Python<'py>,
        z: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let z: Vec<C64> = z
            .extract::<numpy::PyArrayLike1<C64, numpy::AllowTypeChange>>()
            .map_err(|_| PyValueError::new_err("z: must be a 1-D array of complex numbers"))?
            .as_array()
            .to_vec();
        Ok(PyArray1::from_vec(
            py,
            self.inner.reconstruct(&z).map_err(py_err)?,
        ))
    }

    /// The modes' eigenvalues at ū₀, shape (m,).
    #[getter]
    fn eigenvalues<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<C64>> {
        PyArray1::from_slice(py, &self.inner.eigenvalues)
    }

    /// Right eigenvectors Φ of the modes as columns, shape (n, m).
    #[getter]
    fn phi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<C64>> {
        let r = &self.inner;
        matrix(py, r.n(), r.m(), |i, j| r.phi[j][i])
    }

    /// Left eigenvectors Ψ of the modes as columns, shape (n, m).
    #[getter]
    fn psi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<C64>> {
        let r = &self.inner;
        matrix(py, r.n(), r.m(), |i, j| r.psi[j][i])
    }

    /// Terms per state order k = 0..K: {k: {"direct", "symmetric", "stored"}} with direct
    /// (2m)ᵏ and symmetric C(2m+k−1, k) as in Table 1, stored the non-zero monomials kept.
    #[getter]
    fn term_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for c in &self.inner.term_counts {
            let e = PyDict::new(py);
            e.set_item("direct", c.direct)?;
            e.set_item("symmetric", c.symmetric)?;
            e.set_item("stored", c.stored)?;
            d.set_item(c.order, e)?;
        }
        Ok(d)
    }

    /// Residual evaluations spent by the build (0 for an analytic build).
    #[getter]
    fn residual_evals(&self) -> usize {
        self.inner.residual_evals
    }

    /// Estimated error of the finite-difference Taylor coefficients, shape (p+1, K+1)
    /// (ū-derivative j, state order k), or None.
    #[getter]
    fn fd_error<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.inner.fd_error.as_ref().map(|e| {
            let (r, c) = (e.len(), e.first().map_or(0, |x| x.len()));
            matrix(py, r, c, |i, j| e[i][j])
        })
    }

    /// Reduced velocity of the expansion.
    #[getter]
    fn u0(&self) -> f64 {
        self.inner.u0
    }
    /// Highest state order K.
    #[getter]
    fn order(&self) -> usize {
        self.inner.order
    }
    /// Highest ū-derivative p.
    #[getter]
    fn param_order(&self) -> usize {
        self.inner.param_order
    }
    /// Number of modes m.
    #[getter]
    fn m(&self) -> usize {
        self.inner.m()
    }
    /// Number of full-order states n.
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }
    /// "analytic" or "fd".
    #[getter]
    fn method(&self) -> &'static str {
        match self.inner.method {
            Method::Analytic => "analytic",
            Method::FiniteDifference(_) => "fd",
        }
    }
    /// Names of the full-order states.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.inner.state_names.clone()
    }
    /// Number of stored monomials of the reduced dynamics.
    #[getter]
    fn n_terms(&self) -> usize {
        self.inner.poly.len()
    }

    fn __repr__(&self) -> String {
        let r = &self.inner;
        format!(
            "Rom(m={}, u0={}, order={}, param_order={}, method={:?}, eigenvalues={:?})",
            r.m(),
            r.u0,
            r.order,
            r.param_order,
            self.method(),
            r.eigenvalues
                .iter()
                .map(|l| format!("{:.5}{:+.5}j", l.re, l.im))
                .collect::<Vec<_>>()
        )
    }
}
