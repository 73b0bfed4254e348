//! `flutter_boundary`: the Hopf curve of a model family in two parameters
//! (`rom_core::analysis::boundary`). The family is a Python callable p ↦ model, called with the
//! GIL for each member; everything else runs in rom-core.

use crate::function_model::callback;
use crate::models::PyModel;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rom_core::analysis::boundary::{self, BoundaryOptions, BoundaryPoint, SharedModel};
use rom_core::analysis::normal_form;

/// The flutter boundary: arrays along the Hopf curve and its special points.
#[pyclass(name = "FlutterBoundary", module = "lcorom._core", frozen)]
pub struct PyFlutterBoundary {
    inner: boundary::FlutterBoundary,
    parameter: String,
}

fn column<'py>(
    py: Python<'py>,
    points: &[BoundaryPoint],
    f: impl Fn(&BoundaryPoint) -> f64,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_iter(py, points.iter().map(f))
}

#[pymethods]
impl PyFlutterBoundary {
    /// The second parameter p at each point of the curve.
    #[getter]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        column(py, &self.inner.points, |q| q.p)
    }

    /// The flutter parameter ū at each point.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        column(py, &self.inner.points, |q| q.u)
    }

    /// The flutter frequency ω = Im λ at each point.
    #[getter]
    fn frequency<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        column(py, &self.inner.points, |q| q.lambda.im)
    }

    /// The first Lyapunov coefficient l₁ (normal form, model normalisation) at each point.
    #[getter]
    fn l1<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        column(py, &self.inner.points, |q| q.l1)
    }

    /// The second Lyapunov coefficient l₂ at each point.
    #[getter]
    fn l2<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        column(py, &self.inner.points, |q| q.l2)
    }

    /// "supercritical", "subcritical" or "degenerate" at each point.
    #[getter]
    fn criticality(&self) -> Vec<&'static str> {
        self.inner
            .points
            .iter()
            .map(|q| q.criticality.name())
            .collect()
    }

    /// The located Bautin points (l₁ = 0) and folds in p, in order along the curve: dicts
    /// with keys kind ("bautin" | "fold"), p, u, frequency, l1, l2.
    #[getter]
    fn special_points<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .special
            .iter()
            .map(|s| {
                let d = PyDict::new(py);
                d.set_item("kind", s.kind.name())?;
                d.set_item("p", s.point.p)?;
                d.set_item("u", s.point.u)?;
                d.set_item("frequency", s.point.lambda.im)?;
                d.set_item("l1", s.point.l1)?;
                d.set_item("l2", s.point.l2)?;
                Ok(d)
            })
            .collect()
    }

    /// Why the curve ends: "reached p_max", left the p range, or could not be continued.
    #[getter]
    fn end(&self) -> &str {
        &self.inner.end
    }

    /// The name of the second parameter.
    #[getter]
    fn parameter(&self) -> &str {
        &self.parameter
    }

    fn __len__(&self) -> usize {
        self.inner.points.len()
    }

    fn __repr__(&self) -> String {
        let pts = &self.inner.points;
        let (a, b) = (pts.first(), pts.last());
        format!(
            "FlutterBoundary({}: {} points from (p={:.6}, u={:.6}) to (p={:.6}, u={:.6}), {} special points; {})",
            self.parameter,
            pts.len(),
            a.map_or(f64::NAN, |q| q.p),
            a.map_or(f64::NAN, |q| q.u),
            b.map_or(f64::NAN, |q| q.p),
            b.map_or(f64::NAN, |q| q.u),
            self.inner.special.len(),
            self.inner.end
        )
    }
}

/// The kernel of `lcorom.flutter_boundary`: `family(p)` returns the model at p.
#[pyfunction]
#[pyo3(signature = (family, parameter, p_min, p_max, u_min=None, u_max=None, step=0.05,
                    max_step=0.1, max_points=200, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn _flutter_boundary(
    py: Python<'_>,
    family: Py<PyAny>,
    parameter: String,
    p_min: f64,
    p_max: f64,
    u_min: Option<f64>,
    u_max: Option<f64>,
    step: f64,
    max_step: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] max_points: i64,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<PyFlutterBoundary> {
    let show = crate::progress::Progress::new(py, progress.as_ref(), "flutter boundary")?;
    let opts = BoundaryOptions {
        u_range: (u_min, u_max),
        step,
        max_step,
        max_points: crate::convert::size(max_points),
        normal_form: normal_form::NormalFormOptions::default(),
        ..Default::default()
    };
    let member = |p: f64| -> rom_core::Result<SharedModel> {
        Python::attach(|py| {
            let m = family.call1(py, (p,)).map_err(callback)?;
            let m = m.bind(py).cast::<PyModel>().map_err(|_| {
                callback(PyValueError::new_err(format!(
                    "model: the family must return an lcorom model at {parameter} = {p}"
                )))
            })?;
            Ok(m.get().inner.clone())
        })
    };
    let inner = crate::run::interruptible(py, Some(&show), |cancel| {
        let ctl = rom_core::model::Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        boundary::flutter_boundary(&member, (p_min, p_max), &opts, &ctl)
    })?;
    Ok(PyFlutterBoundary { inner, parameter })
}
