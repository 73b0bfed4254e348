//! Periodic orbits: branches of limit cycles by continuation from the Hopf point.

use crate::convert::matrix;
use crate::models::PyModel;
use crate::py_err;
use crate::rom::PyRom;
use crate::run::interruptible;
use num_complex::Complex64 as C64;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rom_core::analysis::continuation::{self, ContinuationOptions, OrbitBranch, StopReason};
use rom_core::analysis::orbit::{
    amplitudes, Family, ModelFamily, OrbitOptions, RomFamily, Section,
};
use rom_core::Options;

/// A branch of periodic orbits (limit cycles) from a Hopf point, in arclength order.
///
/// `u`, `period`, `stable` (every non-trivial Floquet multiplier inside the unit circle),
/// `multipliers` (points, dim) complex with the trivial multiplier (≈ 1) first and the
/// others by decreasing modulus, `trivial_error` |μ_trivial − 1| per point (an accuracy
/// measure), `amplitude(state)` the half peak-to-peak of a state or output along the branch.
/// `folds` lists (u, amplitude) of the located folds of cycles, the amplitude being that of
/// `state` (chosen in `continue_orbits`); `bifurcations` has every detected bifurcation.
#[pyclass(name = "OrbitBranch", module = "lcorom._core", frozen)]
pub struct PyOrbitBranch {
    inner: OrbitBranch,
    /// The state whose amplitude `folds` reports.
    #[pyo3(get)]
    state: String,
}

fn array<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

#[pymethods]
impl PyOrbitBranch {
    /// Parameter value of every orbit.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.points.iter().map(|p| p.u).collect())
    }
    /// Period of every orbit.
    #[getter]
    fn period<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.points.iter().map(|p| p.period).collect())
    }
    /// Whether each orbit is stable.
    #[getter]
    fn stable<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.inner.points.iter().map(|p| p.stable).collect())
    }
    /// Floquet multipliers, (points, dim) complex: trivial first, then by decreasing modulus.
    #[getter]
    fn multipliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<C64>> {
        let p = &self.inner.points;
        let dim = p.first().map_or(0, |q| q.multipliers.len());
        matrix(py, p.len(), dim, |i, j| p[i].multipliers[j])
    }
    /// |μ_trivial − 1| of every orbit.
    #[getter]
    fn trivial_error<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(
            py,
            self.inner.points.iter().map(|p| p.trivial_error).collect(),
        )
    }
    /// dū/ds along the branch (scaled arclength); changes sign at folds.
    #[getter]
    fn du_ds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.points.iter().map(|p| p.du_ds).collect())
    }
    /// Initial states of the orbits, (points, dim), in the model's (or the ROM's real
    /// modal) coordinates.
    #[getter]
    fn y0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = &self.inner.points;
        let dim = p.first().map_or(0, |q| q.y0.len());
        matrix(py, p.len(), dim, |i, j| p[i].y0[j])
    }
    /// Names of the states and outputs whose amplitudes are stored.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }
    /// The Hopf point the branch starts from: (u, omega).
    #[getter]
    fn hopf(&self) -> (f64, f64) {
        (self.inner.hopf.u, self.inner.hopf.omega)
    }
    /// Why the continuation ended.
    #[getter]
    fn stop_reason(&self) -> String {
        self.inner.stop.describe()
    }
    /// Shots (integrations of the orbit with its variational equations) spent in all.
    #[getter]
    fn shots(&self) -> usize {
        self.inner.shots
    }
    /// Half peak-to-peak of `state` (a state or output name) along the branch.
    fn amplitude<'py>(&self, py: Python<'py>, state: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array(py, self.inner.amplitude(state).map_err(py_err)?))
    }
    /// The located folds of cycles as (u, amplitude of `state`).
    #[getter]
    fn folds(&self) -> PyResult<Vec<(f64, f64)>> {
        let i = self.inner.index(&self.state).map_err(py_err)?;
        Ok(self
            .inner
            .folds()
            .map(|b| (b.point.u, b.point.amplitude[i]))
            .collect())
    }
    /// Every detected bifurcation as a dict: kind ("fold", "branch_point",
    /// "period_doubling", "neimark_sacker"), u, period, amplitude ({name: value}),
    /// multipliers, located (whether its test function was driven to zero), after (index of
    /// the branch orbit after it).
    #[getter]
    fn bifurcations<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .bifurcations
            .iter()
            .map(|b| {
                let d = PyDict::new(py);
                d.set_item("kind", b.kind.name())?;
                d.set_item("u", b.point.u)?;
                d.set_item("period", b.point.period)?;
                let amp = PyDict::new(py);
                for (n, a) in self.inner.names.iter().zip(&b.point.amplitude) {
                    amp.set_item(n, a)?;
                }
                d.set_item("amplitude", amp)?;
                d.set_item(
                    "multipliers",
                    PyArray1::from_vec(py, b.point.multipliers.clone()),
                )?;
                d.set_item("located", b.located)?;
                d.set_item("after", b.after)?;
                d.set_item("y0", PyArray1::from_slice(py, &b.point.y0))?;
                Ok(d)
            })
            .collect()
    }
    fn __len__(&self) -> usize {
        self.inner.points.len()
    }
    fn __repr__(&self) -> String {
        let ends = match self.inner.stop {
            StopReason::ParameterBound(u) => format!("u = {u:.6}"),
            s => s.describe(),
        };
        format!(
            "OrbitBranch(points={}, hopf_u={:.6}, folds={}, end: {ends})",
            self.inner.points.len(),
            self.inner.hopf.u,
            self.inner.folds().count()
        )
    }
}

/// Continues the periodic orbits (limit cycles) born at the first Hopf point of
/// `model_or_rom` in (`u_min`, `u_max`], by single shooting and pseudo-arclength
/// continuation through folds, with Floquet stability; folds of cycles, period doublings
/// and Neimark–Sacker points are detected and located. A system of more than 500 states
/// is refused with a ValueError (shooting carries its n × n monodromy): take its orbits on
/// a ROM.
///
/// `state` names the state or output whose amplitude `OrbitBranch.folds` reports (default
/// "alpha" when the model has it, else its first state). The first orbit has size
/// `epsilon` (y ≈ 2ε Re(φ e^{iωt}), ‖φ‖ = 1); steps `ds` within [`ds_min`, `ds_max`] are in
/// scaled arclength (state, period/T_H, u/max(|u_H|, 1)). The branch ends at `u_min` or
/// `u_max` (its last orbit on the bound), after `max_points` orbits, or past an orbit whose
/// largest amplitude exceeds `max_amplitude` (None: no limit). `samples` per period give the amplitudes;
/// `rtol`, `atol` control the integration and `tol` the Newton iteration (relative closure
/// and step) with at most `max_iter` shots per orbit. `progress`: None (shown on a
/// terminal), False, True, or a callable(orbits, max_points). Releases the GIL; Ctrl-C
/// interrupts.
#[pyfunction]
#[pyo3(signature = (model_or_rom, u_min, u_max, *, state=None, epsilon=1e-3, ds=0.01,
    ds_min=1e-6, ds_max=0.05, max_points=200, max_amplitude=None, samples=256,
    locate=true, rtol=1e-9, atol=1e-12, tol=1e-7, max_iter=10, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn continue_orbits(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    u_min: f64,
    u_max: f64,
    state: Option<String>,
    epsilon: f64,
    ds: f64,
    ds_min: f64,
    ds_max: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] max_points: i64,
    max_amplitude: Option<f64>,
    #[pyo3(from_py_with = crate::convert::int_arg)] samples: i64,
    locate: bool,
    rtol: f64,
    atol: f64,
    tol: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] max_iter: i64,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<PyOrbitBranch> {
    let show = crate::progress::Progress::new(py, progress.as_ref(), "orbits")?;
    let opts = ContinuationOptions {
        epsilon,
        ds,
        ds_min,
        ds_max,
        max_points: crate::convert::size(max_points),
        max_amplitude: max_amplitude.unwrap_or(f64::INFINITY),
        samples: crate::convert::size(samples),
        locate,
        orbit: OrbitOptions {
            ode: Options {
                rtol,
                atol,
                ..OrbitOptions::default().ode
            },
            tol,
            max_iter: crate::convert::size(max_iter),
        },
    };
    opts.validate().map_err(py_err)?;
    let run = |fam: &dyn Family| -> PyResult<PyOrbitBranch> {
        let names = fam.observables();
        let state = match state {
            Some(s) if names.contains(&s) => s,
            Some(s) => {
                return Err(PyValueError::new_err(format!(
                    "state: no state or output `{s}`; available: {}",
                    names.join(", ")
                )))
            }
            None if names.iter().any(|n| n == "alpha") => "alpha".into(),
            None => names.first().cloned().unwrap_or_default(),
        };
        let inner = interruptible(py, Some(&show), |cancel| {
            let ctl = rom_core::model::Control {
                progress: &|d, t| show.update(d, t),
                cancel,
            };
            continuation::continue_orbits(fam, u_min, u_max, &opts, &ctl)
        })?;
        Ok(PyOrbitBranch { inner, state })
    };
    with_family(model_or_rom, run)
}

/// The fold of cycles of `model_or_rom` near the orbit guess (`u`, `y0`, `period`): where
/// the branch of periodic orbits turns back in u, found directly by Newton's method on the
/// orbit equations and a bordered fold condition (the Jacobian of the orbit equations in
/// (y0, T) singular), with the phase condition the section through `y0` normal to the
/// flow. `y0` is in the coordinates of `continue_orbits`' branch (`OrbitBranch.y0`, a
/// bifurcation's "y0"): the model's states, or a ROM's coordinates. Returns a dict with
/// "u", "period", "y0", "multipliers" (trivial first; the fold's second one is also near
/// 1), "amplitude" (a dict: half peak-to-peak of every state and output over the orbit)
/// and "shots". `rtol`, `atol` control the integration, `tol` the Newton iteration
/// (relative closure and step), which takes at most `max_iter` steps of 2·(dim + 2) + 1
/// shots each. Raises RuntimeError when it does not converge (no fold near the guess).
#[pyfunction]
#[pyo3(signature = (model_or_rom, u, y0, period, *, rtol=1e-9, atol=1e-12, tol=1e-7,
    max_iter=20))]
#[allow(clippy::too_many_arguments)]
pub fn cycle_fold<'py>(
    py: Python<'py>,
    model_or_rom: &Bound<'py, PyAny>,
    u: f64,
    y0: &Bound<'py, PyAny>,
    period: f64,
    rtol: f64,
    atol: f64,
    tol: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] max_iter: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = OrbitOptions {
        ode: Options {
            rtol,
            atol,
            ..OrbitOptions::default().ode
        },
        tol,
        max_iter: crate::convert::size(max_iter),
    };
    opts.validate().map_err(py_err)?;
    let y0 = crate::convert::vector("y0", y0, None)?;
    crate::convert::scalar("u", u)?;
    crate::convert::scalar("period", period)?;
    let run = |fam: &dyn Family| -> PyResult<Bound<'py, PyDict>> {
        if y0.len() != fam.dim() {
            return Err(PyValueError::new_err(format!(
                "y0: must have length {}, got {}",
                fam.dim(),
                y0.len()
            )));
        }
        let fold = interruptible(py, None, |cancel| {
            rom_core::analysis::orbit::check_size(fam)?;
            let mut normal = vec![0.0; y0.len()];
            fam.system(u)?.rhs(0.0, &y0, &mut normal)?;
            let section = Section {
                point: y0.clone(),
                normal,
            };
            let mut guess = y0.clone();
            guess.extend([period, u]);
            let ctl = rom_core::model::Control::cancelled_by(cancel);
            let fold = rom_core::analysis::fold::cycle_fold(fam, &guess, &section, &opts, &ctl)?;
            let o = &fold.orbit;
            let amplitude = amplitudes(fam, o.u, &o.y0, o.period, 256, &opts.ode, &ctl)?;
            Ok((fold, amplitude))
        })?;
        let (fold, amplitude) = fold;
        let d = PyDict::new(py);
        let amp = PyDict::new(py);
        for (n, a) in fam.observables().iter().zip(&amplitude) {
            amp.set_item(n, a)?;
        }
        d.set_item("amplitude", amp)?;
        d.set_item("u", fold.orbit.u)?;
        d.set_item("period", fold.orbit.period)?;
        d.set_item("y0", PyArray1::from_slice(py, &fold.orbit.y0))?;
        d.set_item(
            "multipliers",
            PyArray1::from_vec(py, fold.orbit.floquet.multipliers.clone()),
        )?;
        d.set_item("shots", fold.shots)?;
        Ok(d)
    };
    with_family(model_or_rom, run)
}

/// `run` on the orbit family of a model (its states) or of a ROM (its coordinates).
fn with_family<T>(
    model_or_rom: &Bound<'_, PyAny>,
    run: impl FnOnce(&dyn Family) -> PyResult<T>,
) -> PyResult<T> {
    if let Ok(m) = model_or_rom.cast::<PyModel>() {
        let model = m.get().inner.clone();
        return run(&ModelFamily::new(&*model));
    }
    if let Ok(r) = model_or_rom.cast::<PyRom>() {
        let rom = r.get().inner.clone();
        return run(&RomFamily::new(&rom));
    }
    Err(PyValueError::new_err(
        "model_or_rom: must be an lcorom model (e.g. Aerofoil) or a Rom",
    ))
}
