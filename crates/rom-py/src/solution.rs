//! The result of a time integration, shaped like `scipy.integrate.solve_ivp`'s.

use num_complex::Complex64 as C64;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyAttributeError, PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rom_core::Trajectory;

/// A time history: `t` (nt,), `y` (n, nt) full-order states, `stats` counters, and for
/// reduced-order models `z` (m, nt) the complex modal amplitudes.
#[pyclass(name = "Solution", module = "lcorom._core", frozen)]
pub struct PySolution {
    t: Py<PyArray1<f64>>,
    y: Py<PyArray2<f64>>,
    z: Option<Py<PyArray2<C64>>>,
    stats: Py<PyDict>,
    names: Vec<String>,
    /// The located zeros of the run's events (scipy's layout), if it had any.
    events: Option<crate::events::Found>,
}

/// A time-major buffer (`nt` rows of `n` values) as a state-major (n, nt) array without a
/// copy: numpy takes ownership of the vector, shaped (nt, n), and the result is its
/// transpose, a Fortran-ordered view.
fn state_major<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    n: usize,
    nt: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_vec(py, data).reshape([nt, n])?.transpose()
}

impl PySolution {
    /// Wraps a full-order trajectory (`y` time-major) and optional modal amplitudes
    /// (`z` time-major, `m` per time). The buffers become the numpy arrays as they are:
    /// `t` and the time-major states are not copied, `y` is their (n, nt) transpose.
    pub fn new(
        py: Python<'_>,
        tr: Trajectory,
        names: Vec<String>,
        z: Option<(Vec<C64>, usize)>,
        extra: &[(&str, usize)],
    ) -> PyResult<Self> {
        let (n, nt) = (tr.n, tr.t.len());
        let stats = PyDict::new(py);
        stats.set_item("nfev", tr.stats.nfev)?;
        stats.set_item("accepted", tr.stats.accepted)?;
        stats.set_item("rejected", tr.stats.rejected)?;
        for (k, v) in extra {
            stats.set_item(*k, *v)?;
        }
        let y = state_major(py, tr.y, n, nt)?;
        let z = z
            .map(|(zs, m)| state_major(py, zs, m, nt).map(Bound::unbind))
            .transpose()?;
        Ok(PySolution {
            t: PyArray1::from_vec(py, tr.t).unbind(),
            y: y.unbind(),
            z,
            stats: stats.unbind(),
            names,
            events: None,
        })
    }

    /// The same solution with the located zeros of its events, `t_events` and `y_events`.
    pub fn with_events(self, events: crate::events::Found) -> Self {
        PySolution {
            events: Some(events),
            ..self
        }
    }

    /// The output times as a vector.
    pub fn times(&self, py: Python<'_>) -> Vec<f64> {
        self.t.bind(py).readonly().as_array().to_vec()
    }

    /// The history of a named state as a vector.
    pub fn state_history(&self, py: Python<'_>, name: &str) -> PyResult<Vec<f64>> {
        Ok(self.row(py, name)?.readonly().as_array().to_vec())
    }

    fn row<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let i = self.names.iter().position(|s| s == name).ok_or_else(|| {
            PyAttributeError::new_err(format!("this model has no state `{name}`"))
        })?;
        Ok(self.row_at(py, i))
    }

    fn row_at<'py>(&self, py: Python<'py>, i: usize) -> Bound<'py, PyArray1<f64>> {
        let y = self.y.bind(py).readonly();
        PyArray1::from_vec(py, y.as_array().row(i).to_vec())
    }

    /// The row of `name` in `y`, or `missing(message)` naming the recorded ones.
    fn named<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        missing: fn(String) -> PyErr,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        match self.names.iter().position(|s| s == name) {
            Some(i) => Ok(self.row_at(py, i)),
            None => {
                let shown: Vec<&str> = self.names.iter().take(8).map(String::as_str).collect();
                Err(missing(format!(
                    "no state or output `{name}` in this solution (it has: {}{})",
                    shown.join(", "),
                    if self.names.len() > 8 { ", …" } else { "" }
                )))
            }
        }
    }
}

#[pymethods]
impl PySolution {
    /// Output times, shape (nt,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.t.bind(py).clone()
    }
    /// Full-order states, shape (n, nt): row i is the history of state i. (A view of the
    /// integrator's time-major output, so Fortran-ordered; `numpy.ascontiguousarray(sol.y)`
    /// gives a C-ordered copy.)
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.y.bind(py).clone()
    }
    /// Modal amplitudes of a reduced-order model, shape (m, nt); `None` for a full-order run.
    #[getter]
    fn z<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<C64>>> {
        self.z.as_ref().map(|z| z.bind(py).clone())
    }
    /// Plunge ξ, shape (nt,).
    #[getter]
    fn xi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.row(py, "xi")
    }
    /// Pitch α in radians, shape (nt,).
    #[getter]
    fn alpha<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.row(py, "alpha")
    }
    /// Counters: `nfev`, `accepted`, `rejected` (steps).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> Bound<'py, PyDict> {
        self.stats.bind(py).clone()
    }
    /// The times of each event's zeros, one array per event (as scipy's `solve_ivp`);
    /// `None` for a run without `events`.
    #[getter]
    fn t_events<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.events.as_ref().map(|(t, _)| t.bind(py).clone())
    }
    /// The full-order state at each event's zeros, one (k, n) array per event (a reduced
    /// model's reconstruction); `None` for a run without `events`.
    #[getter]
    fn y_events<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.events.as_ref().map(|(_, y)| y.bind(py).clone())
    }
    /// Names of the rows of `y`.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }
    /// `sol["name"]`: the history of a state or recorded output, shape (nt,) (a copy of
    /// that row of `y`); `KeyError` for a name not in `state_names`.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.named(py, name, PyKeyError::new_err)
    }
    /// The history of the state or recorded output `name`, shape (nt,), as `sol[name]`;
    /// `ValueError` naming `name` when it is not in `state_names`.
    fn state<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.named(py, name, |m| PyValueError::new_err(format!("name: {m}")))
    }
    /// Pickling (a solution sent back from a worker process): rebuilt from its arrays.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let rebuild = py.import("lcorom._core")?.getattr("_solution")?;
        let (t_events, y_events) = match &self.events {
            Some((t, y)) => (Some(t.clone_ref(py)), Some(y.clone_ref(py))),
            None => (None, None),
        };
        let args = (
            self.t.clone_ref(py),
            self.y.clone_ref(py),
            self.z.as_ref().map(|z| z.clone_ref(py)),
            self.stats.clone_ref(py),
            self.names.clone(),
            t_events,
            y_events,
        );
        Ok((rebuild, args).into_pyobject(py)?.into_any())
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let t = self.t.bind(py).readonly();
        let t = t.as_slice().unwrap_or(&[]);
        format!(
            "Solution(nt={}, t=[{}, {}], reduced={})",
            t.len(),
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(0.0),
            self.z.is_some()
        )
    }
}

/// A `Solution` from the parts `Solution.__reduce__` gives (unpickling).
#[pyfunction]
#[pyo3(signature = (t, y, z, stats, names, t_events, y_events))]
#[allow(clippy::too_many_arguments)]
pub fn _solution(
    t: Bound<'_, PyArray1<f64>>,
    y: Bound<'_, PyArray2<f64>>,
    z: Option<Bound<'_, PyArray2<C64>>>,
    stats: Bound<'_, PyDict>,
    names: Vec<String>,
    t_events: Option<Py<PyAny>>,
    y_events: Option<Py<PyAny>>,
) -> PyResult<PySolution> {
    let nt = t.len();
    let shape = y.shape();
    if shape[1] != nt || shape[0] != names.len() {
        return Err(PyValueError::new_err(format!(
            "y: must have shape ({}, {nt}), got {shape:?}",
            names.len()
        )));
    }
    if let Some(z) = &z {
        if z.shape()[1] != nt {
            return Err(PyValueError::new_err(format!(
                "z: must have {nt} columns, got {:?}",
                z.shape()
            )));
        }
    }
    Ok(PySolution {
        t: t.unbind(),
        y: y.unbind(),
        z: z.map(Bound::unbind),
        stats: stats.unbind(),
        names,
        events: t_events.zip(y_events),
    })
}
