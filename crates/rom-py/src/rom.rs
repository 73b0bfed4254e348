//! The reduced-order model class.

use crate::convert::{matrix, vector};
use crate::gust::PyGust;
use crate::models::{initial_state, PyModel, SimArgs};
use crate::py_err;
use crate::run::interruptible;
use crate::solution::PySolution;
use num_complex::Complex64 as C64;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rom_core::linalg::eigen::ModeSelector;
use rom_core::rom::tensor::{EvalPoint, Evaluations, FdOptions, Projection};
use rom_core::rom::{FdBuild, Method, Modes, Rom, RomOptions};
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

/// `method` with its finite-difference settings: "analytic", "fd", or "auto" (analytic
/// where `model` has forms at `u0`, else fd).
fn parse_method(
    model: &(dyn rom_core::Residual + Send + Sync),
    u0: f64,
    method: &str,
    fd: &PyFdOptions,
) -> PyResult<Method> {
    let d = FdOptions::default();
    let given = fd.step.is_some()
        || fd.param_step.is_some()
        || fd.error
        || fd.drop_tolerance.is_some()
        || fd.step_tolerance.is_some();
    match method {
        "analytic" if given => Err(PyValueError::new_err(
            "method: fd_step, fd_param_step, fd_error, fd_drop_tolerance and step_tolerance \
             need method=\"fd\"",
        )),
        "analytic" => Ok(Method::Analytic),
        "fd" | "auto" => {
            let check = |name: &str, v: Option<f64>, dflt: f64, zero_ok: bool| -> PyResult<f64> {
                let x = v.unwrap_or(dflt);
                if x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0)) {
                    Ok(x)
                } else {
                    Err(PyValueError::new_err(format!(
                        "{name}: must be {} and finite, got {x}",
                        if zero_ok { "non-negative" } else { "positive" }
                    )))
                }
            };
            let fd = FdOptions {
                state: check("fd_step", fd.step, d.state, false)?,
                param: check("fd_param_step", fd.param_step, d.param, false)?,
                estimate_error: fd.error,
                drop_tolerance: check(
                    "fd_drop_tolerance",
                    fd.drop_tolerance,
                    d.drop_tolerance,
                    true,
                )?,
                // Validated by `FdOptions(...)`: positive, infinite for no check.
                step_tolerance: fd.step_tolerance.unwrap_or(d.step_tolerance),
            };
            match method {
                "auto" => match Method::auto(model, u0, fd).map_err(py_err)? {
                    // Settings that would be ignored are refused, not dropped.
                    Method::Analytic if given => Err(PyValueError::new_err(
                        "method: \"auto\" builds this model's analytic forms, so the \
                         finite-difference settings would be ignored; give method=\"fd\" to \
                         build by finite differences",
                    )),
                    m => Ok(m),
                },
                _ => Ok(Method::FiniteDifference(fd)),
            }
        }
        other => Err(PyValueError::new_err(format!(
            "method: must be \"auto\", \"analytic\" or \"fd\", got {other:?}"
        ))),
    }
}

/// How many batches an executor build is split into (at most) when `batch_size` is not
/// given and the batch-size cap allows.
const EXECUTOR_BATCHES: usize = 64;

/// Builds on chosen modes: analytic, or FD evaluated in threads or on an executor.
#[allow(clippy::too_many_arguments)]
fn build_on(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    u0: f64,
    modes: Modes,
    order: i64,
    param_order: i64,
    method: Method,
    executor: Option<Bound<'_, PyAny>>,
    batch_size: Option<i64>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<PyRom> {
    // Negative values wrap to huge ones, which rom-core's range checks report as given.
    let (order, param_order) = (order as usize, param_order as usize);
    let inner = model.get().inner.clone();
    let batch = match batch_size {
        None => rom_core::rom::tensor::default_batch_size(inner.dim()),
        Some(b) if b >= 1 => b as usize,
        Some(b) => {
            return Err(PyValueError::new_err(format!(
                "batch_size: must be a positive integer, got {b}"
            )))
        }
    };
    let fd = match method {
        Method::Analytic => {
            if executor.is_some() {
                return Err(PyValueError::new_err(
                    "executor: only a method=\"fd\" build spends residual evaluations",
                ));
            }
            let rom = crate::run::released(py, || {
                Rom::from_modes(
                    &*inner,
                    u0,
                    modes,
                    RomOptions {
                        order,
                        param_order,
                        method,
                    },
                )
            })?;
            return Ok(PyRom {
                inner: Arc::new(rom),
            });
        }
        // `parse_method` resolves "auto": `Auto` does not arrive here.
        Method::FiniteDifference(fd) | Method::Auto(fd) => fd,
    };
    let mut build = crate::run::released(py, || {
        FdBuild::new(&*inner, u0, modes, order, param_order, fd).map_err(rename_fd)
    })?;
    // Repeated at a smaller state step while the step check asks (`FdBuild::refined`).
    let rom = loop {
        let evals = match &executor {
            None => {
                let show = crate::progress::Progress::new(py, progress.as_ref(), "FD build")?;
                interruptible(py, Some(&show), |cancel| {
                    let ctl = rom_core::model::Control {
                        progress: &|d, t| show.update(d, t),
                        cancel,
                    };
                    build.evaluate(&*inner, batch, &ctl)
                })?
            }
            Some(ex) => on_executor(py, model, &build, ex, batch, batch_size, progress.clone())?,
        };
        let next = crate::run::released(py, || build.refined(&*inner, &evals).map_err(rename_fd))?;
        match next {
            Some(next) => build = next,
            None => break crate::run::released(py, || build.finish(&*inner, &evals))?,
        }
    };
    Ok(PyRom {
        inner: Arc::new(rom),
    })
}

/// The FD build's evaluations by `lcorom._distribute.evaluate` on a user's executor: the
/// points' coordinates, speeds and gusts, the basis and the projection rows as arrays.
fn on_executor(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    build: &FdBuild,
    ex: &Bound<'_, PyAny>,
    batch: usize,
    batch_size: Option<i64>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<Evaluations> {
    let n = model.get().inner.dim();
    let total = build.len();
    // By default ⌈N/EXECUTOR_BATCHES⌉ points (N evaluations) under the size cap, so
    // that the work spreads evenly over the workers even when the cap gives few.
    let batch = match batch_size {
        None => batch.min(total.div_ceil(EXECUTOR_BATCHES)).max(1),
        Some(_) => batch,
    };
    let q = build.basis.len();
    let points = (0..total)
        .map(|i| build.point(i))
        .collect::<rom_core::Result<Vec<_>>>()
        .map_err(py_err)?;
    let coords = matrix(py, total, q, |i, r| points[i].coords[r]);
    let us = PyArray1::from_iter(py, points.iter().map(|p| p.u));
    let wgs = PyArray1::from_iter(py, points.iter().map(|p| p.wg));
    let basis = matrix(py, q, n, |r, i| build.basis[r][i]);
    let Projection::Rows(rows) = &build.projection else {
        unreachable!("a ROM build projects onto its left eigenvectors")
    };
    let rows = matrix(py, rows.len(), n, |r, i| rows[r][i]);
    let out = py
        .import("lcorom._distribute")?
        .getattr("evaluate")?
        .call1((ex, model, basis, rows, coords, us, wgs, batch, progress))?;
    let (values, scales): (numpy::PyReadonlyArray2<f64>, numpy::PyReadonlyArray2<f64>) =
        out.extract()?;
    Ok(Evaluations {
        len: values.as_array().ncols(),
        values: values.as_array().iter().copied().collect(),
        scales: scales.as_array().iter().copied().collect(),
    })
}

/// Whether `modes` is the string "auto".
fn is_auto(modes: Option<&Bound<'_, PyAny>>) -> PyResult<bool> {
    Ok(modes
        .and_then(|m| {
            m.cast::<PyString>()
                .ok()
                .map(|s| s.to_str().map(|s| s == "auto"))
        })
        .transpose()?
        .unwrap_or(false))
}

/// The selectors of `modes="auto"`: the critical pair and the `n_modes` − 1 modes whose
/// ROMs' checks at the speeds `u` estimate the smallest error (`choose_modes`).
fn auto_selectors(
    py: Python<'_>,
    model: &(dyn rom_core::model::Residual + Send + Sync),
    u0: f64,
    n_modes: Option<i64>,
    u: Option<Bound<'_, PyAny>>,
    opts: &rom_core::analysis::rom_check::RankOptions,
) -> PyResult<Vec<ModeSelector>> {
    let k = match n_modes.unwrap_or(2) {
        k if k >= 1 => k as usize,
        k => {
            return Err(PyValueError::new_err(format!(
                "n_modes: must be at least 1, got {k}"
            )))
        }
    };
    let us = crate::check::check_speeds(model, u0, u)?;
    let (chosen, _) = interruptible(py, None, |cancel| {
        let ctl = rom_core::model::Control::cancelled_by(cancel);
        rom_core::analysis::rom_check::choose_modes(model, u0, k, &us, opts, &ctl)
    })?;
    Ok(std::iter::once(ModeSelector::Critical)
        .chain(chosen[1..].iter().map(|&l| ModeSelector::Near(l)))
        .collect())
}

/// rom-core's names of the FD settings and their Python spelling.
const FD_NAMES: [(&str, &str); 4] = [
    ("FdOptions::state", "fd_step"),
    ("FdOptions::param", "fd_param_step"),
    ("FdOptions::drop_tolerance", "fd_drop_tolerance"),
    ("FdOptions::step_tolerance", "step_tolerance"),
];

/// An error naming an FD setting, with the setting's Python name.
pub(crate) fn rename_fd(e: rom_core::Error) -> rom_core::Error {
    match e {
        rom_core::Error::InvalidArgument { name, reason } => {
            let py = FD_NAMES
                .iter()
                .find(|(rust, _)| *rust == name)
                .map_or(name.as_str(), |(_, py)| py);
            rom_core::Error::invalid(py, reason)
        }
        e => e,
    }
}

/// A message (an error's text) with the FD settings' Python names.
pub(crate) fn python_names(text: &str) -> String {
    FD_NAMES
        .iter()
        .fold(text.to_string(), |t, (rust, py)| t.replace(rust, py))
}

/// The evaluation kernel of a finite-difference build for a worker: the residuals of
/// `model` at the states W = Σ_r coords[i, r] basis[r] and parameters (u[i], wg[i]),
/// projected by `rows`: returns (values (k, L), scales (k, L)) with scales |rows| |R|, the
/// size of each value's round-off; errors name the evaluation as `offset` + its index in the batch. Used by
/// `Rom.build(..., executor=...)`. (Its arguments are the positional ones of the task a
/// worker runs, hence their number.)
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn _fd_evaluate<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyModel>,
    basis: numpy::PyReadonlyArray2<'py, f64>,
    rows: numpy::PyReadonlyArray2<'py, f64>,
    coords: numpy::PyReadonlyArray2<'py, f64>,
    u: numpy::PyReadonlyArray1<'py, f64>,
    wg: numpy::PyReadonlyArray1<'py, f64>,
    offset: usize,
) -> PyResult<Evaluated<'py>> {
    let to_rows = |a: &numpy::PyReadonlyArray2<'py, f64>| -> Vec<Vec<f64>> {
        a.as_array()
            .rows()
            .into_iter()
            .map(|r| r.to_vec())
            .collect()
    };
    let (basis, rows, coords) = (to_rows(&basis), to_rows(&rows), to_rows(&coords));
    let (u, wg) = (u.as_array().to_vec(), wg.as_array().to_vec());
    if coords.len() != u.len() || u.len() != wg.len() {
        return Err(PyValueError::new_err(
            "coords: u, wg and coords must describe the same points",
        ));
    }
    let points: Vec<EvalPoint> = coords
        .into_iter()
        .zip(u.iter().zip(&wg))
        .map(|(c, (&u, &wg))| EvalPoint { coords: c, u, wg })
        .collect();
    let k = points.len();
    let len = rows.len();
    let projection = Projection::Rows(rows);
    let inner = model.inner.clone();
    let (mut values, mut scales) = (vec![0.0; k * len], vec![0.0; k * len]);
    crate::run::released(py, || {
        rom_core::rom::tensor::evaluate_batch(
            &*inner,
            &basis,
            &projection,
            &points,
            &mut values,
            &mut scales,
        )
        .map_err(|e| e.at_evaluation(offset))
    })?;
    Ok((
        matrix(py, k, len, |i, j| values[i * len + j]),
        matrix(py, k, len, |i, j| scales[i * len + j]),
    ))
}

/// A nonlinear reduced-order model (Eq. 11) built once at ū₀ on a few eigenmodes.
///
/// Build it with `Rom.build`; simulate it at any ū and gust without the full-order model.
/// The settings of a finite-difference build, as one value: `Rom.build(..., fd=FdOptions(...))`.
///
/// `step`: the state step on unit max-norm directions, absolute, in state units (default
/// 0.2, for states of order 0.1; the stencil reaches up to 3·step, which must stay inside
/// the range where the residual's nonlinearity is smooth, or the forms are wrong — check
/// with `error=True`);
/// `param_step`: the relative ū step; `error`: also estimate the coefficients' error from
/// a second pass at doubled steps; `drop_tolerance`: terms within this many times their
/// round-off level are dropped (0 keeps all); `step_tolerance`: the step check's tolerance
/// (default 1e-3; `math.inf` turns it off): along each lattice direction the nonlinear terms
/// are also found with half the step, and where the two differ by more than this
/// fraction of their size the build is repeated at a step halved as often as needed (at
/// most 8 times in all, then a ValueError naming `fd_step`); the step used is
/// `rom.provenance["fd_step"]`.
#[pyclass(name = "FdOptions", module = "lcorom._core", frozen)]
#[derive(Clone)]
pub struct PyFdOptions {
    #[pyo3(get)]
    step: Option<f64>,
    #[pyo3(get)]
    param_step: Option<f64>,
    #[pyo3(get)]
    error: bool,
    #[pyo3(get)]
    drop_tolerance: Option<f64>,
    #[pyo3(get)]
    step_tolerance: Option<f64>,
}

#[pymethods]
impl PyFdOptions {
    #[new]
    #[pyo3(signature = (step=None, param_step=None, error=false, drop_tolerance=None,
                        step_tolerance=None))]
    fn new(
        step: Option<f64>,
        param_step: Option<f64>,
        error: bool,
        drop_tolerance: Option<f64>,
        step_tolerance: Option<f64>,
    ) -> PyResult<Self> {
        if let Some(t) = step_tolerance {
            if !(t > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "step_tolerance: must be positive (math.inf for no check), got {t}"
                )));
            }
        }
        for (name, v) in [("step", step), ("param_step", param_step)] {
            if let Some(v) = v {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "{name}: must be positive and finite, got {v}"
                    )));
                }
            }
        }
        if let Some(d) = drop_tolerance {
            if !(d >= 0.0 && d.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "drop_tolerance: must be non-negative and finite, got {d}"
                )));
            }
        }
        Ok(PyFdOptions {
            step,
            param_step,
            error,
            drop_tolerance,
            step_tolerance,
        })
    }

    fn __repr__(&self) -> String {
        let opt = |v: Option<f64>| match v {
            None => "None".to_string(),
            Some(x) if x.is_infinite() => "math.inf".to_string(),
            Some(x) => format!("{x}"),
        };
        format!(
            "FdOptions(step={}, param_step={}, error={}, drop_tolerance={}, step_tolerance={})",
            opt(self.step),
            opt(self.param_step),
            if self.error { "True" } else { "False" },
            opt(self.drop_tolerance),
            opt(self.step_tolerance)
        )
    }
}

/// The finite-difference settings from `fd=` or the flat `fd_*` keywords (not both).
fn fd_settings(
    fd: Option<PyRef<'_, PyFdOptions>>,
    step: Option<f64>,
    param_step: Option<f64>,
    error: bool,
    drop_tolerance: Option<f64>,
) -> PyResult<PyFdOptions> {
    match fd {
        None => Ok(PyFdOptions {
            step,
            param_step,
            error,
            drop_tolerance,
            step_tolerance: None,
        }),
        Some(_) if step.is_some() || param_step.is_some() || error || drop_tolerance.is_some() => {
            Err(PyValueError::new_err(
                "fd: give the settings either as fd=FdOptions(...) or as fd_* keywords, not both",
            ))
        }
        Some(f) => Ok((*f).clone()),
    }
}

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
    /// 0.25·|target| + 1e-6 of it, else `ValueError`).
    /// `order` K ∈ 1..5 is the highest state derivative kept, `param_order` p ∈ 0..3 the
    /// highest ū-derivative. `method` is "analytic" (the model's own derivative forms), "fd"
    /// (matrix-free finite differences of the residual only, with state step `fd_step`
    /// on unit max-norm directions and relative ū step `fd_param_step`; `fd_error=True` adds
    /// an error estimate from a second pass at doubled steps; terms within
    /// `fd_drop_tolerance` times their round-off level are dropped, 0 keeps all), or
    /// "auto" (the default: "analytic" where the model has forms, as the built-in ones do,
    /// else "fd" with the fd_* settings; settings "auto" would ignore are a ValueError).
    /// The same settings may be given as one value, `fd=FdOptions(step=…, param_step=…,
    /// error=…, drop_tolerance=…, step_tolerance=…)`; the build checks its step (see
    /// `FdOptions`) and repeats at a smaller one where the forms are not converged.
    ///
    /// The FD build's residual evaluations run in parallel threads, or, with `executor`
    /// (anything with `concurrent.futures.Executor.submit`: a thread or process pool, a Dask
    /// `Client` or `client.get_executor()`, an MPI pool), in batches of `batch_size` points on
    /// it (by default ⌈N/64⌉ of the N points, capped near 2 MB of states); the model (and
    /// for Dask the basis, scattered once) is sent with each batch. The result is
    /// bit-identical however the evaluations were distributed. `progress`: None (shown on a
    /// terminal), False, True, or a callable(done, total). Ctrl-C cancels the
    /// outstanding batches; a failed batch re-raises its exception and cancels the rest.
    ///
    /// `modes="auto"` chooses `n_modes` modes (default 2) by evidence: from the critical
    /// pair, greedily the candidate whose trial model (same order and method) checks best
    /// against the model at `u` (a speed or a sequence; by default 5 % above `u0`), judged
    /// by the amplitude of `state` (a state or output name; by default each check's output
    /// with the largest estimated error), as `lcorom.rank_modes` ranks them.
    #[staticmethod]
    #[pyo3(signature = (model, u0, modes=None, order=5, param_order=3, method="auto",
                        fd_step=None, fd_param_step=None, fd_error=false, fd_drop_tolerance=None,
                        executor=None, batch_size=None, progress=None, *, n_modes=None,
                        fd=None, u=None, state=None))]
    #[allow(clippy::too_many_arguments)]
    fn build(
        py: Python<'_>,
        model: &Bound<'_, PyModel>,
        u0: f64,
        modes: Option<Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
        #[pyo3(from_py_with = crate::convert::int_arg)] param_order: i64,
        method: &str,
        fd_step: Option<f64>,
        fd_param_step: Option<f64>,
        fd_error: bool,
        fd_drop_tolerance: Option<f64>,
        executor: Option<Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::opt_int_arg)] batch_size: Option<i64>,
        progress: Option<Bound<'_, PyAny>>,
        n_modes: Option<i64>,
        fd: Option<PyRef<'_, PyFdOptions>>,
        u: Option<Bound<'_, PyAny>>,
        state: Option<String>,
    ) -> PyResult<Self> {
        let fd = fd_settings(fd, fd_step, fd_param_step, fd_error, fd_drop_tolerance)?;
        let auto = is_auto(modes.as_ref())?;
        for (name, given) in [
            ("n_modes", n_modes.is_some()),
            ("u", u.is_some()),
            ("state", state.is_some()),
        ] {
            if given && !auto {
                return Err(PyValueError::new_err(format!(
                    "{name}: applies to modes=\"auto\" only"
                )));
            }
        }
        let inner = model.get().inner.clone();
        let u0 = inner.check_u(u0).map_err(|e| py_err(e.renamed("u0")))?;
        let method = parse_method(&*inner, u0, method, &fd)?;
        let sel = match &modes {
            _ if auto => {
                let opts = rom_core::analysis::rom_check::RankOptions {
                    order: order.max(1) as usize,
                    param_order: param_order.max(0) as usize,
                    method: Some(method),
                    state,
                    ..Default::default()
                };
                auto_selectors(py, &*inner, u0, n_modes, u, &opts)?
            }
            Some(m) => selectors(m)?,
            None => vec![ModeSelector::Critical],
        };
        if sel.len() > rom_core::rom::poly::MAX_MODES {
            return Err(PyValueError::new_err(format!(
                "modes: at most {} modes are supported, got {}",
                rom_core::rom::poly::MAX_MODES,
                sel.len()
            )));
        }
        let chosen = crate::run::released(py, || Modes::select(&*inner, u0, &sel))?;
        build_on(
            py,
            model,
            u0,
            chosen,
            order,
            param_order,
            method,
            executor,
            batch_size,
            progress,
        )
    }

    /// Builds the reduced model on modes computed elsewhere: `eigenvalues` (m,) with Im λ ≥ 0,
    /// right eigenvectors φ and left eigenvectors ψ as the columns of `right` and `left`
    /// (n, m), scaled so that Ψᴴ Φ = I and Ψᴴ Φ̄ = O (a real eigenvalue's vectors real with
    /// ψᴴφ = ½); this is checked. Other arguments as in `Rom.build`.
    #[staticmethod]
    #[pyo3(signature = (model, u0, eigenvalues, right, left, order=5, param_order=3,
                        method="auto", fd_step=None, fd_param_step=None, fd_error=false,
                        fd_drop_tolerance=None, executor=None, batch_size=None, progress=None,
                        *, fd=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_modes(
        py: Python<'_>,
        model: &Bound<'_, PyModel>,
        u0: f64,
        eigenvalues: &Bound<'_, PyAny>,
        right: &Bound<'_, PyAny>,
        left: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
        #[pyo3(from_py_with = crate::convert::int_arg)] param_order: i64,
        method: &str,
        fd_step: Option<f64>,
        fd_param_step: Option<f64>,
        fd_error: bool,
        fd_drop_tolerance: Option<f64>,
        executor: Option<Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::opt_int_arg)] batch_size: Option<i64>,
        progress: Option<Bound<'_, PyAny>>,
        fd: Option<PyRef<'_, PyFdOptions>>,
    ) -> PyResult<Self> {
        let fd = fd_settings(fd, fd_step, fd_param_step, fd_error, fd_drop_tolerance)?;
        let method = parse_method(&*model.get().inner, u0, method, &fd)?;
        let lam: Vec<C64> = eigenvalues
            .extract::<numpy::PyArrayLike1<C64, numpy::AllowTypeChange>>()
            .map_err(|_| {
                PyValueError::new_err("eigenvalues: must be a 1-D array of complex numbers")
            })?
            .as_array()
            .to_vec();
        let n = model.get().inner.dim();
        let cols = |name: &str, a: &Bound<'_, PyAny>| -> PyResult<Vec<Vec<C64>>> {
            let arr = a
                .extract::<numpy::PyArrayLike2<C64, numpy::AllowTypeChange>>()
                .map_err(|_| {
                    PyValueError::new_err(format!("{name}: must be a 2-D complex array (n, m)"))
                })?;
            let v = arr.as_array();
            if v.shape() != [n, lam.len()] {
                return Err(PyValueError::new_err(format!(
                    "{name}: must have shape ({n}, {}), got {:?}",
                    lam.len(),
                    v.shape()
                )));
            }
            Ok((0..lam.len()).map(|j| v.column(j).to_vec()).collect())
        };
        let modes =
            Modes::new(lam.clone(), cols("right", right)?, cols("left", left)?).map_err(py_err)?;
        build_on(
            py,
            model,
            u0,
            modes,
            order,
            param_order,
            method,
            executor,
            batch_size,
            progress,
        )
    }

    /// Pickling: the model's file contents (see `save`), made in memory (no temporary
    /// file), so that a ROM can be sent to a worker process.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let r = &*self.inner;
        let bytes = crate::run::released(py, || r.to_bytes())?;
        let f = py.import("lcorom._core")?.getattr("_rom_from_bytes")?;
        (f, (pyo3::types::PyBytes::new(py, &bytes),))
            .into_pyobject(py)
            .map(|t| t.into_any())
    }

    /// Saves the reduced model to `path` (an ``.npz`` archive that ``numpy.load`` opens: a
    /// JSON ``metadata`` record and the arrays of the model; see the documentation of
    /// the file format).
    ///
    /// The write is atomic: the archive goes to a new, randomly named ``.NAME.<hex>.tmp``
    /// in the target's directory (created exclusively, never through an existing file or
    /// link), is fsynced and renamed over the target. A failure removes it and leaves the
    /// target as it was; concurrent saves to one path leave one complete file (the last).
    /// The target must be absent or a regular file: a directory, device, FIFO or socket
    /// raises ValueError naming `path`, untouched. A symbolic link is written through: the
    /// regular file it names is replaced (keeping its permissions) and the link stays; a
    /// dangling link is refused. OSError when the directory cannot be written.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let r = &*self.inner;
        crate::run::released(py, || r.save(&path))
    }

    /// Loads a reduced model saved by `Rom.save`; the full-order model is not needed.
    /// A damaged, foreign or newer-version file, one over 4 GiB, one with compressed
    /// members (``numpy.savez_compressed``: re-save with ``numpy.savez``) or repeated
    /// members, or metadata out of range raises ValueError naming the file; a path that is
    /// not a regular file (directory, FIFO, device) raises ValueError naming `path`, before
    /// it is opened; a missing file raises FileNotFoundError.
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        if !path.exists() {
            return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
                "{}: no such file",
                path.display()
            )));
        }
        let rom = crate::run::released(py, || Rom::load(&path))?;
        Ok(PyRom {
            inner: Arc::new(rom),
        })
    }

    /// The reduced polynomial for inspection: a list of (exponents, coefficients), one per
    /// stored monomial, with `exponents` (q,) the powers of the real modal coordinates x
    /// and `coefficients` (p+1, m) complex the θʲ-derivatives of its coefficient in ż.
    #[getter]
    fn terms<'py>(&self, py: Python<'py>) -> PyResult<Vec<Term<'py>>> {
        let r = &*self.inner;
        let q = r.coords.len();
        (0..r.poly.len())
            .map(|t| {
                let mut e = vec![0i64; q];
                r.poly
                    .monomial(t)
                    .map_err(py_err)?
                    .iter()
                    .for_each(|&v| e[v as usize] += 1);
                let rows = (0..=r.poly.param_order)
                    .map(|j| r.poly.coefficient(j, t).map(|c| c.to_vec()))
                    .collect::<rom_core::Result<Vec<_>>>()
                    .map_err(py_err)?;
                let c = matrix(py, rows.len(), r.m(), |j, i| rows[j][i]);
                Ok((PyArray1::from_vec(py, e), c))
            })
            .collect()
    }

    /// Where the model came from: model description, parameter name, method and steps,
    /// residual evaluations, lcorom version.
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &*self.inner;
        let d = PyDict::new(py);
        d.set_item("model", &r.provenance.model)?;
        d.set_item("parameter", &r.provenance.parameter)?;
        d.set_item("method", self.method())?;
        if let Method::FiniteDifference(fd) = r.method {
            d.set_item("fd_step", fd.state)?;
            d.set_item("fd_param_step", fd.param)?;
            d.set_item("fd_drop_tolerance", fd.drop_tolerance)?;
            d.set_item("fd_step_tolerance", fd.step_tolerance)?;
        }
        d.set_item("residual_evals", r.residual_evals)?;
        d.set_item("lcorom_version", &r.provenance.version)?;
        Ok(d)
    }

    /// Integrates the reduced model from z₀ = Ψᴴw₀ (same arguments as `Model.simulate`;
    /// `events` see the reconstructed full-order state); the solution holds the
    /// reconstructed full-order states `y` and the modal amplitudes `z`. With `outputs` (names of states or outputs) `y` holds only those
    /// rows, computed from z without reconstructing the state: O(m) per value instead of
    /// O(n·m) per time, which is what a ROM of a large model wants.
    #[pyo3(signature = (u, t_end, alpha0=0.0, xi0=0.0, w0=None, gust=None, t_eval=None,
                        rtol=1e-8, atol=1e-10, max_step=None, *, outputs=None,
                        max_steps=None, initial=None, events=None, progress=None))]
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
        outputs: Option<Vec<String>>,
        max_steps: Option<&Bound<'_, PyAny>>,
        initial: Option<&Bound<'_, PyAny>>,
        events: Option<&Bound<'_, PyAny>>,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySolution> {
        let show = crate::progress::Progress::span(py, progress, "simulate")?;
        let rom = &*self.inner;
        let w0 = initial_state(&rom.state_names, alpha0, xi0, w0, initial)?;
        let args =
            SimArgs::new(t_end, t_eval, rtol, atol, max_step, max_steps)?.outputs(rom, outputs)?;
        let g = gust.as_ref().map(|g| g.inner.clone());
        let sim = args.simulation(u, &w0, g.as_ref());
        let place = crate::run::Place::of(&sim, 2 * rom.m());
        let ((tr, z), found) = crate::events::PyEvents::run(
            py,
            events,
            rom.n(),
            |evs| {
                crate::run::interruptible_at(py, Some(&show), place, |cancel| {
                    let ctl = rom_core::model::Control {
                        progress: &|d, t| show.update(d, t),
                        cancel,
                    };
                    rom.simulate(&sim.events(evs).control(ctl))
                })
            },
            |(tr, _)| &tr.events,
        )?;
        let sol = PySolution::new(
            py,
            tr,
            args.row_names(rom.state_names.clone()),
            Some((z, rom.m())),
            &[],
        )?;
        Ok(match found {
            Some(f) => sol.with_events(f),
            None => sol,
        })
    }

    /// How good this reduced model is at `u` against its full-order `model`: a `RomCheck`
    /// with the estimated relative error of the limit-cycle amplitude of `state` (a state
    /// or output name; None: the model's output with the largest estimated error, or the
    /// state of largest amplitude for a model without outputs), the defect of the reduced
    /// orbit in the full model and the residual evaluations spent. The reduced model's
    /// stable limit cycle at `u` is found by simulation from a small disturbance and Newton
    /// shooting (`ValueError`/`RuntimeError` where it has none), sampled `samples` times
    /// per period (even, 16 to 4096), and corrected towards the full model's orbit (the
    /// defect's slaved response in the modes left out, then the reduced orbit's response to
    /// its feedback) until the judged amplitude has settled to `rtol` of its error, at
    /// least once and at most `max_corrections` times: (2·corrections + 1)·`samples` + 1
    /// evaluations in batches of `samples`, on `executor` when given, and those of the
    /// linear part where it is differenced. A named `state` that does not oscillate on the
    /// reduced orbit is a `ValueError`; by default outputs that do not are not judged. A
    /// `RuntimeError` where the corrections do not settle (a correction that does not
    /// reduce the defect, or still moving at the last), as on orbits far from the full
    /// model's; more modes then give an estimate, and `harmonic_balance` the full model's
    /// orbit.
    #[pyo3(signature = (model, u, *, state=None, executor=None, samples=64, rtol=0.01, max_corrections=16))]
    #[allow(clippy::too_many_arguments)]
    fn check(
        &self,
        py: Python<'_>,
        model: &Bound<'_, PyModel>,
        u: f64,
        state: Option<String>,
        executor: Option<Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::int_arg)] samples: i64,
        rtol: f64,
        #[pyo3(from_py_with = crate::convert::int_arg)] max_corrections: i64,
    ) -> PyResult<crate::check::PyRomCheck> {
        if max_corrections < 1 {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "max_corrections: must be at least 1, got {max_corrections}"
            )));
        }
        let opts = rom_core::analysis::rom_check::CheckOptions {
            samples: crate::convert::size(samples),
            rtol,
            max_corrections: crate::convert::size(max_corrections),
            ..Default::default()
        };
        crate::check::check(py, &self.inner, model, u, state, executor, opts)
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
            // A built model's method is resolved: never `Auto`.
            Method::FiniteDifference(_) | Method::Auto(_) => "fd",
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

/// Unpickling of a `Rom`: the contents of a ROM file, parsed in memory (no temporary file).
#[pyfunction]
pub fn _rom_from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<PyRom> {
    let rom = crate::run::released(py, || Rom::from_bytes(data, "<pickled Rom>"))?;
    Ok(PyRom {
        inner: Arc::new(rom),
    })
}

/// The projected residuals (k, L) and their round-off scales |P| |R| (k, L) of a batch of
/// evaluations.
type Evaluated<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// One stored monomial of the reduced polynomial: its exponents and coefficients.
type Term<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<C64>>);
