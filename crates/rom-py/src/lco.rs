//! Limit-cycle analysis: amplitudes, stable and unstable branches, sweeps.

use crate::convert::vector;
use crate::models::{PyModel, SimArgs};
use crate::progress::Progress;
use crate::py_err;
use crate::rom::PyRom;
use crate::run::interruptible;
use crate::solution::PySolution;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::analysis::lco::Control;
use rom_core::analysis::lco::{self, AmplitudeOptions, FullOrderSim, Simulator, SweepOptions};
use rom_core::model::Residual;
use rom_core::rom::Rom;
use std::sync::Arc;

/// A full-order model or a ROM, as passed from Python.
pub(crate) enum Target {
    Model(Arc<dyn Residual + Send + Sync>),
    Rom(Arc<Rom>),
}

impl Target {
    pub(crate) fn from(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(m) = obj.cast::<PyModel>() {
            return Ok(Target::Model(m.get().inner.clone()));
        }
        if let Ok(r) = obj.cast::<PyRom>() {
            return Ok(Target::Rom(r.get().inner.clone()));
        }
        Err(PyValueError::new_err(
            "model_or_rom: must be an lcorom model (e.g. Aerofoil) or a Rom",
        ))
    }

    pub(crate) fn with<T>(&self, f: impl FnOnce(&dyn Simulator) -> T) -> T {
        match self {
            Target::Model(m) => f(&FullOrderSim(&**m)),
            Target::Rom(r) => f(&**r),
        }
    }
}

fn sweep_options(
    t_end: f64,
    dt: f64,
    rtol: f64,
    atol: f64,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<SweepOptions> {
    let args = SimArgs::new(t_end, None, rtol, atol, None, max_steps)?;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "dt: must be positive, got {dt}"
        )));
    }
    Ok(SweepOptions {
        t_end: args.t_end,
        dt,
        ode: args.opts,
        amplitude: AmplitudeOptions::default(),
    })
}

/// Amplitudes of a response: half peak-to-peak over the settled end of the record, the
/// period of the first analysed signal and the status ("settled", "unsettled", "decayed"
/// with amplitudes 0, or "diverged" with infinite amplitudes).
///
/// `plunge` and `pitch` (rad) are those of an aerofoil solution (None otherwise); `value`
/// is the amplitude of the one signal analysed (a 1-D `y`, or `state=` of a Solution; None
/// otherwise); `values` holds one amplitude per analysed signal.
#[pyclass(name = "Amplitude", module = "lcorom._core", frozen, get_all)]
pub struct PyAmplitude {
    plunge: Option<f64>,
    pitch: Option<f64>,
    value: Option<f64>,
    values: Vec<f64>,
    period: f64,
    status: &'static str,
}

#[pymethods]
impl PyAmplitude {
    /// Whether the response settled on a limit cycle.
    #[getter]
    fn settled(&self) -> bool {
        self.status == "settled"
    }
    fn __repr__(&self) -> String {
        let mut parts = Vec::new();
        if let Some(x) = self.plunge {
            parts.push(format!("plunge={x:.6}"));
        }
        if let Some(a) = self.pitch {
            parts.push(format!("pitch={a:.6} rad ({:.4}°)", a.to_degrees()));
        }
        if let Some(v) = self.value {
            parts.push(format!("value={v:.6}"));
        } else if self.plunge.is_none() {
            parts.push(format!("values={:?}", self.values));
        }
        format!(
            "Amplitude({}, period={:.4}, status={:?})",
            parts.join(", "),
            self.period,
            self.status
        )
    }
}

/// The signals to analyse, with the names of the aerofoil's plunge and pitch among them.
struct Signals {
    t: Vec<f64>,
    rows: Vec<Vec<f64>>,
    /// Row indices of plunge and pitch, for an aerofoil solution analysed as a whole.
    aerofoil: Option<(usize, usize)>,
    /// Whether exactly one signal was asked for (a 1-D `y` or `state=`).
    single: bool,
}

fn signals(py: Python<'_>, sol: &Bound<'_, PyAny>, state: Option<&str>) -> PyResult<Signals> {
    if let Ok(s) = sol.cast::<PySolution>() {
        let s = s.get();
        let t = s.times(py);
        return match state {
            Some(name) => Ok(Signals {
                t,
                rows: vec![s.state_history(py, name).map_err(|_| {
                    PyValueError::new_err(format!("state: the solution has no state `{name}`"))
                })?],
                aerofoil: None,
                single: true,
            }),
            None => {
                let (xi, alpha) = (s.state_history(py, "xi"), s.state_history(py, "alpha"));
                match (xi, alpha) {
                    (Ok(xi), Ok(alpha)) => Ok(Signals {
                        t,
                        rows: vec![alpha, xi],
                        aerofoil: Some((1, 0)),
                        single: false,
                    }),
                    _ => Err(PyValueError::new_err(
                        "state: this solution has no `xi` and `alpha`; name the state to analyse",
                    )),
                }
            }
        };
    }
    if state.is_some() {
        return Err(PyValueError::new_err(
            "state: only a Solution has named states; pass (t, y) with y 1-D instead",
        ));
    }
    let (t, y): (Bound<'_, PyAny>, Bound<'_, PyAny>) = sol
        .extract()
        .map_err(|_| PyValueError::new_err("sol: must be a Solution or a pair (t, y) of arrays"))?;
    let t = vector("sol", &t, None)?;
    crate::convert::real("sol", &y)?;
    if let Ok(row) = vector("sol", &y, Some(t.len())) {
        return Ok(Signals {
            t,
            rows: vec![row],
            aerofoil: None,
            single: true,
        });
    }
    let arr: numpy::PyArrayLike2<f64, numpy::AllowTypeChange> = y.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "sol: y must be a finite 1-D array of length len(t) = {} or a 2-D array (signals, len(t))",
            t.len()
        ))
    })?;
    let a = arr.as_array();
    if a.ncols() != t.len() || a.nrows() == 0 {
        return Err(PyValueError::new_err(format!(
            "sol: y must have shape (signals, {}), got {:?}",
            t.len(),
            a.shape()
        )));
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err("sol: y must be finite"));
    }
    let single = a.nrows() == 1;
    Ok(Signals {
        t,
        rows: a.rows().into_iter().map(|r| r.to_vec()).collect(),
        aerofoil: None,
        single,
    })
}

/// The amplitudes of a response (see `Amplitude`).
///
/// `sol` is a Solution or a pair `(t, y)` of arrays with `y` 1-D (one signal) or 2-D (one
/// signal per row). A Solution is analysed in plunge and pitch (an aerofoil), or in the
/// state named by `state`. The last `tail` of the record is analysed (0.25: the last
/// quarter); each extremum is refined by the parabola through its three samples. The
/// response is settled when successive cycle heights change by less than `settle_tol`
/// (beyond the sampling error of the peak estimates, so coarse output works), decayed when
/// below `decay_tol` of the largest excursion. `window`, the fraction of the record to
/// skip, is the older spelling of `1 - tail`.
#[pyfunction]
#[pyo3(signature = (sol, state=None, tail=None, settle_tol=1e-3, decay_tol=1e-3, window=None))]
pub fn lco_amplitude(
    py: Python<'_>,
    sol: &Bound<'_, PyAny>,
    state: Option<&str>,
    tail: Option<f64>,
    settle_tol: f64,
    decay_tol: f64,
    window: Option<f64>,
) -> PyResult<PyAmplitude> {
    let tail = match (tail, window) {
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "window: give tail or window (= 1 - tail), not both",
            ))
        }
        (Some(t), None) => t,
        (None, Some(w)) => {
            if !(0.0..1.0).contains(&w) {
                return Err(PyValueError::new_err(format!(
                    "window: must be in [0, 1), got {w}"
                )));
            }
            1.0 - w
        }
        (None, None) => AmplitudeOptions::default().tail,
    };
    if !(tail > 0.0 && tail <= 1.0) {
        return Err(PyValueError::new_err(format!(
            "tail: must be in (0, 1], got {tail}"
        )));
    }
    for (name, v) in [("settle_tol", settle_tol), ("decay_tol", decay_tol)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{name}: must be positive and finite, got {v}"
            )));
        }
    }
    let sig = signals(py, sol, state)?;
    if sig.t.len() < 3 {
        return Err(PyValueError::new_err(format!(
            "sol: needs at least three output times, got {}",
            sig.t.len()
        )));
    }
    if sig.t.windows(2).any(|p| p[1] <= p[0]) {
        return Err(PyValueError::new_err("sol: t must be strictly increasing"));
    }
    let opts = AmplitudeOptions {
        tail,
        settle_tol,
        decay_tol,
    };
    let refs: Vec<&[f64]> = sig.rows.iter().map(|r| r.as_slice()).collect();
    let a = lco::amplitude(&sig.t, &refs, &opts).map_err(py_err)?;
    Ok(PyAmplitude {
        plunge: sig.aerofoil.map(|(x, _)| a.values[x]),
        pitch: sig.aerofoil.map(|(_, p)| a.values[p]),
        value: sig.single.then(|| a.values[0]),
        values: a.values,
        period: a.period,
        status: a.status.name(),
    })
}

/// Amplitudes over the parameter: `u`, per point a `status`, and per measured state or
/// output an array, read with `amplitude(name)`; `pitch` and `plunge` are those of the
/// states "alpha" and "xi" (the aerofoil's). For an unstable branch the arrays are the
/// critical initial disturbances, NaN where no large LCO exists to be reached.
#[pyclass(name = "Branch", module = "lcorom._core", frozen)]
pub struct PyBranch {
    #[pyo3(get)]
    u: Py<PyArray1<f64>>,
    #[pyo3(get)]
    status: Vec<&'static str>,
    /// The measured states and outputs, in order.
    #[pyo3(get)]
    names: Vec<String>,
    values: Vec<Py<PyArray1<f64>>>,
}

impl PyBranch {
    fn new(
        py: Python<'_>,
        us: &[f64],
        names: Vec<String>,
        values: Vec<Vec<f64>>,
        status: Vec<&'static str>,
    ) -> Self {
        PyBranch {
            u: PyArray1::from_slice(py, us).unbind(),
            status,
            names,
            values: values
                .into_iter()
                .map(|v| PyArray1::from_vec(py, v).unbind())
                .collect(),
        }
    }
}

#[pymethods]
impl PyBranch {
    /// The values of state or output `name` at every point.
    fn amplitude(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyArray1<f64>>> {
        match self.names.iter().position(|n| n == name) {
            Some(i) => Ok(self.values[i].clone_ref(py)),
            None => Err(PyValueError::new_err(format!(
                "name: the branch measured {:?}, not `{name}`",
                self.names
            ))),
        }
    }
    /// The values of the state "alpha" (the aerofoil's pitch, rad).
    #[getter]
    fn pitch(&self, py: Python<'_>) -> PyResult<Py<PyArray1<f64>>> {
        self.amplitude(py, "alpha")
    }
    /// The values of the state "xi" (the aerofoil's plunge).
    #[getter]
    fn plunge(&self, py: Python<'_>) -> PyResult<Py<PyArray1<f64>>> {
        self.amplitude(py, "xi")
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Branch(points={}, names={:?})",
            self.u.bind(py).len().unwrap_or(0),
            self.names
        )
    }
    fn __len__(&self) -> usize {
        self.status.len()
    }
}

/// The states and outputs named by `states`, or by default every state and output.
fn probes(
    sim: &dyn Simulator,
    states: Option<Vec<String>>,
) -> PyResult<Vec<rom_core::model::Output>> {
    let names = match states {
        Some(s) if s.is_empty() => {
            return Err(PyValueError::new_err(
                "states: name at least one state or output",
            ))
        }
        Some(s) => s,
        None => {
            let mut all = sim.state_names();
            all.extend(sim.outputs().into_iter().map(|o| o.name));
            all
        }
    };
    names
        .iter()
        .map(|n| lco::probe(sim, n).map_err(|e| py_err(e.renamed("states"))))
        .collect()
}

/// The stable LCO branch: at each ū of `us`, the response from the initial state — any full
/// state `w0`, named states `initial` (a dict, all others zero), or pitch `alpha0` (rad)
/// and plunge `xi0` for the aerofoil — over `t_end`,
/// sampled every `dt` (the amplitude is read from these samples), and the amplitudes (half
/// peak-to-peak over the settled end) of the `states` (names of states or outputs; default
/// all; extremes are refined by parabolic interpolation; the integrator's steps are chosen
/// by `rtol` and `atol` alone). Points run in parallel with the GIL released; divergence is
/// a per-point status ("diverged", with infinite amplitudes), not an exception.
/// `progress`: None prints progress with an estimate of the time left to `sys.stderr`
/// when it is a terminal or a Jupyter stream, False is silent, True always prints, a
/// callable is called as `progress(done, total)` instead (an exception from it stops the
/// sweep and is raised).
#[pyfunction]
#[pyo3(signature = (model_or_rom, us, alpha0=0.0, xi0=0.0, w0=None, t_end=3000.0, dt=0.1,
                    rtol=1e-8, atol=1e-10, progress=None, states=None, *, max_steps=None,
                    initial=None))]
#[allow(clippy::too_many_arguments)]
pub fn stable_branch(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    us: &Bound<'_, PyAny>,
    alpha0: f64,
    xi0: f64,
    w0: Option<&Bound<'_, PyAny>>,
    t_end: f64,
    dt: f64,
    rtol: f64,
    atol: f64,
    progress: Option<&Bound<'_, PyAny>>,
    states: Option<Vec<String>>,
    max_steps: Option<&Bound<'_, PyAny>>,
    initial: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyBranch> {
    let target = Target::from(model_or_rom)?;
    let us = vector("us", us, None)?;
    let opts = sweep_options(t_end, dt, rtol, atol, max_steps)?;
    crate::convert::names_fit(target.with(|s| s.n()))?;
    let names = target.with(|s| s.state_names());
    let w0 = crate::models::initial_state(&names, alpha0, xi0, w0, initial)?;
    if w0.iter().all(|&x| x == 0.0) {
        return Err(PyValueError::new_err(
            "initial: the initial disturbance is zero; give w0, initial or alpha0/xi0",
        ));
    }
    let show = Progress::new(py, progress, "stable branch")?;
    let outs = target.with(|s| probes(s, states))?;
    let pts = interruptible(py, Some(&show), |cancel| {
        let ctl = Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        target.with(|s| lco::stable_branch(s, &us, &w0, &outs, &opts, &ctl))
    })?;
    Ok(PyBranch::new(
        py,
        &us,
        outs.iter().map(|o| o.name.clone()).collect(),
        (0..outs.len())
            .map(|i| pts.iter().map(|p| p.values[i]).collect())
            .collect(),
        pts.iter().map(|p| p.status.name()).collect(),
    ))
}

/// The critical disturbance at ū = `u` (the paper's unstable branch) of the aerofoil's
/// vocabulary: [`critical_disturbance`] of the state `component` ("alpha": initial pitch
/// in rad, all other states zero), or along `direction` measured by `probe`.
#[pyfunction]
#[pyo3(signature = (model_or_rom, u, lo=0.0, hi=None, tol=1e-4, component="alpha",
                    t_end=3000.0, rtol=1e-8, atol=1e-10, direction=None, probe=None, *,
                    max_steps=None))]
#[allow(clippy::too_many_arguments)]
pub fn critical_alpha0(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    u: f64,
    lo: f64,
    hi: Option<f64>,
    tol: f64,
    component: &str,
    t_end: f64,
    rtol: f64,
    atol: f64,
    direction: Option<&Bound<'_, PyAny>>,
    probe: Option<&str>,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    let along = match direction {
        Some(d) => Along::Direction(d),
        None => Along::State(component, "component"),
    };
    let search = Search {
        u,
        lo,
        hi: hi.unwrap_or(0.5),
        tol,
        t_end,
        rtol,
        atol,
        max_steps,
    };
    disturbance_search(py, model_or_rom, along, probe, &search)
}

/// The critical disturbance at ū = `u`: the smallest a in (`lo`, `hi`] whose response from
/// a·d ends on the large stable LCO rather than decaying (the unstable branch between
/// them), by bisection to `tol`. The disturbance d is the state `state` alone (its initial
/// value a, every other state zero), measured by itself unless `probe` names another state
/// or output; or the full state `direction`, measured by `probe` (required then). The
/// response from `hi` must reach the large LCO and the one from `lo` must decay. Runs of
/// `t_end` with tolerances `rtol`, `atol`; Ctrl-C interrupts.
#[pyfunction]
#[pyo3(signature = (model_or_rom, u, *, state=None, direction=None, probe=None, lo=0.0,
                    hi=0.5, tol=1e-4, t_end=3000.0, rtol=1e-8, atol=1e-10, max_steps=None))]
#[allow(clippy::too_many_arguments)]
pub fn critical_disturbance(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    u: f64,
    state: Option<&str>,
    direction: Option<&Bound<'_, PyAny>>,
    probe: Option<&str>,
    lo: f64,
    hi: f64,
    tol: f64,
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    let along = match (state, direction) {
        (Some(s), None) => Along::State(s, "state"),
        (None, Some(d)) => Along::Direction(d),
        _ => {
            return Err(PyValueError::new_err(
                "state: give the name of the disturbed state, or a direction (not both)",
            ))
        }
    };
    let search = Search {
        u,
        lo,
        hi,
        tol,
        t_end,
        rtol,
        atol,
        max_steps,
    };
    disturbance_search(py, model_or_rom, along, probe, &search)
}

/// What a critical-disturbance search disturbs.
enum Along<'a, 'py> {
    /// One state, by name (and the argument that named it).
    State(&'a str, &'static str),
    /// A full state.
    Direction(&'a Bound<'py, PyAny>),
}

/// The bisection settings of a critical-disturbance search.
struct Search<'a, 'py> {
    u: f64,
    lo: f64,
    hi: f64,
    tol: f64,
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_steps: Option<&'a Bound<'py, PyAny>>,
}

/// The search behind both.
fn disturbance_search(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    along: Along<'_, '_>,
    probe: Option<&str>,
    search: &Search<'_, '_>,
) -> PyResult<f64> {
    let target = Target::from(model_or_rom)?;
    let Search { u, lo, hi, tol, .. } = *search;
    let opts = sweep_options(
        search.t_end,
        0.1,
        search.rtol,
        search.atol,
        search.max_steps,
    )?;
    let n = target.with(|s| s.n());
    let probe_of = |p: &str| {
        target
            .with(|s| lco::probe(s, p))
            .map_err(|e| py_err(e.renamed("probe")))
    };
    let d = match along {
        Along::State(name, arg) => {
            let i = target
                .with(|s| lco::state_index(s, name))
                .map_err(|e| py_err(e.renamed(arg)))?;
            let mut d = lco::Disturbance {
                lo,
                tol,
                ..lco::Disturbance::of_state(name, i, n, hi)
            };
            if let Some(p) = probe {
                d.probe = probe_of(p)?;
            }
            d
        }
        Along::Direction(dir) => {
            let p = probe.ok_or_else(|| {
                PyValueError::new_err(
                    "probe: name the state or output that measures the response to `direction`",
                )
            })?;
            lco::Disturbance {
                direction: vector("direction", dir, Some(n))?,
                probe: probe_of(p)?,
                lo,
                hi,
                tol,
            }
        }
    };
    interruptible(py, None, |cancel| {
        let ctl = Control {
            progress: &|_, _| {},
            cancel,
        };
        target.with(|s| lco::critical_disturbance(s, u, &d, &opts, &ctl))
    })
}

/// The unstable branch over `us`: for each of `states` (default "alpha" and "xi"), the
/// critical initial value of that state alone (bisected in (`lo`, hi]; hi is `hi_alpha` for
/// "alpha", `hi_xi` for "xi", or given per state by `hi`). Status "found" for all, "partial"
/// when only some exist, "none" (values NaN) where the response from the top of the bracket
/// decays (no large LCO, e.g. below the fold). Above the flutter speed the equilibrium is
/// unstable and the values are `lo`. Parallel over ū with the GIL released. `progress` as
/// for `stable_branch`.
#[pyfunction]
#[pyo3(signature = (model_or_rom, us, lo=0.0, hi_alpha=0.5, hi_xi=3.0, tol=1e-4, t_end=3000.0,
                    rtol=1e-8, atol=1e-10, progress=None, states=None, hi=None, *,
                    max_steps=None))]
#[allow(clippy::too_many_arguments)]
pub fn unstable_branch(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    us: &Bound<'_, PyAny>,
    lo: f64,
    hi_alpha: f64,
    hi_xi: f64,
    tol: f64,
    t_end: f64,
    rtol: f64,
    atol: f64,
    progress: Option<&Bound<'_, PyAny>>,
    states: Option<Vec<String>>,
    hi: Option<Vec<f64>>,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyBranch> {
    let target = Target::from(model_or_rom)?;
    let us = vector("us", us, None)?;
    let opts = sweep_options(t_end, 0.1, rtol, atol, max_steps)?;
    let states = states.unwrap_or_else(|| vec!["alpha".into(), "xi".into()]);
    let tops = match hi {
        Some(h) if h.len() != states.len() => {
            return Err(PyValueError::new_err(format!(
                "hi: needs one bracket top per state ({}), got {}",
                states.len(),
                h.len()
            )))
        }
        Some(h) => h,
        None => states
            .iter()
            .map(|s| match s.as_str() {
                "alpha" => Ok(hi_alpha),
                "xi" => Ok(hi_xi),
                other => Err(PyValueError::new_err(format!(
                    "hi: give the bracket top for state `{other}`"
                ))),
            })
            .collect::<PyResult<_>>()?,
    };
    let n = target.with(|s| s.n());
    let searches = states
        .iter()
        .zip(&tops)
        .map(|(s, &h)| {
            let i = target
                .with(|t| lco::state_index(t, s))
                .map_err(|e| py_err(e.renamed("states")))?;
            Ok(lco::Disturbance {
                lo,
                tol,
                ..lco::Disturbance::of_state(s, i, n, h)
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let show = Progress::new(py, progress, "unstable branch")?;
    let rows = interruptible(py, Some(&show), |cancel| {
        let ctl = Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        target.with(|s| lco::unstable_branch(s, &us, &searches, &opts, &ctl))
    })?;
    Ok(PyBranch::new(
        py,
        &us,
        states,
        (0..searches.len())
            .map(|i| rows.iter().map(|r| r[i].unwrap_or(f64::NAN)).collect())
            .collect(),
        rows.iter()
            .map(|r| {
                if r.iter().all(|x| x.is_some()) {
                    "found"
                } else if r.iter().any(|x| x.is_some()) {
                    "partial"
                } else {
                    "none"
                }
            })
            .collect(),
    ))
}
