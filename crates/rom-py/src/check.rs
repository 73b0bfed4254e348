//! A reduced model's a-posteriori check against its full-order model (`Rom.check`).

use crate::models::PyModel;
use crate::run::interruptible;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::analysis::orbit::Family;
use rom_core::analysis::rom_check::{self, CheckOptions, RomCheck};
use rom_core::model::Control;
use rom_core::model::Residual;
use rom_core::rom::Rom;
use rom_core::Theta;
use std::sync::Arc;

/// How good a reduced model is at one ū: the estimated relative error of its
/// limit-cycle amplitude and the defect of its orbit in the full-order model.
///
/// `amplitude_error` = (A − A*)/A* with A the reduced model's half peak-to-peak of
/// `state` and A* = `corrected_amplitude` that of its orbit corrected towards the full
/// model's (each correction: the defect's slaved response in the modes left out and its
/// feedback on the reduced orbit), `corrections` times until the amplitude settles;
/// `period_error` the same of the period. `defect`, `defect_inside` and `defect_outside`
/// are RMS norms over one period of R(W_r) − Ẇ_r, of its part in the modes' span and of
/// the rest, relative to the RMS of Ẇ_r; `corrected_defect` the same of the corrected
/// orbit's; `evaluations` counts the full-order residual evaluations spent.
#[pyclass(name = "RomCheck", module = "lcorom._core", frozen)]
pub struct PyRomCheck {
    inner: RomCheck,
}

#[pymethods]
impl PyRomCheck {
    #[getter]
    fn u(&self) -> f64 {
        self.inner.u
    }
    #[getter]
    fn state(&self) -> &str {
        &self.inner.state
    }
    #[getter]
    fn amplitude(&self) -> f64 {
        self.inner.amplitude
    }
    #[getter]
    fn corrected_amplitude(&self) -> f64 {
        self.inner.corrected_amplitude
    }
    #[getter]
    fn amplitude_error(&self) -> f64 {
        self.inner.amplitude_error
    }
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period
    }
    #[getter]
    fn period_error(&self) -> f64 {
        self.inner.period_error
    }
    #[getter]
    fn defect(&self) -> f64 {
        self.inner.defect
    }
    #[getter]
    fn defect_inside(&self) -> f64 {
        self.inner.defect_inside
    }
    #[getter]
    fn defect_outside(&self) -> f64 {
        self.inner.defect_outside
    }
    #[getter]
    fn corrected_defect(&self) -> f64 {
        self.inner.corrected_defect
    }
    #[getter]
    fn corrections(&self) -> usize {
        self.inner.corrections
    }
    #[getter]
    fn evaluations(&self) -> usize {
        self.inner.evaluations
    }
    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "RomCheck(u={:.6}, state={:?}, amplitude={:.6e}, amplitude_error={:+.3e}, \
             defect={:.3e}, corrections={}, evaluations={})",
            c.u, c.state, c.amplitude, c.amplitude_error, c.defect, c.corrections, c.evaluations
        )
    }
}

/// `rom.check(model, u, ...)`: the full-order evaluations in one batched call per
/// batch, or spread over `executor` (a few tasks per batch).
pub(crate) fn check(
    py: Python<'_>,
    rom: &Arc<Rom>,
    model: &Bound<'_, PyModel>,
    u: f64,
    state: Option<String>,
    executor: Option<Bound<'_, PyAny>>,
    opts: CheckOptions,
) -> PyResult<PyRomCheck> {
    crate::convert::scalar("u", u)?;
    crate::convert::scalar("rtol", opts.rtol)?;
    let inner = model.get().inner.clone();
    opts.validate().map_err(crate::py_err)?;
    let distribute = executor.map(|ex| (ex.unbind(), model.clone().unbind()));
    let result = interruptible(py, None, |cancel| {
        let mut eval = evaluator(&inner, &distribute);
        rom_check::check(
            rom,
            &*inner,
            u,
            state.as_deref(),
            &opts,
            &mut eval,
            &Control::cancelled_by(cancel),
        )
    })?;
    Ok(PyRomCheck { inner: result })
}

/// Batched full-order evaluations for the analyses along an orbit: in this process, or
/// on `distribute`'s executor (with the model sent to its workers), numbering the
/// evaluations in the order they are asked for.
fn evaluator<'a>(
    inner: &'a Arc<dyn Residual + Send + Sync>,
    distribute: &'a Option<(Py<PyAny>, Py<PyModel>)>,
) -> impl FnMut(&[f64], &[Theta], &mut [f64]) -> rom_core::Result<()> + 'a {
    let n = inner.dim();
    let mut offset = 0usize;
    move |w: &[f64], th: &[Theta], out: &mut [f64]| -> rom_core::Result<()> {
        let base = offset;
        offset += th.len();
        match distribute {
            None => inner
                .residual_batch(w, th, out)
                .map_err(|e| e.at_evaluation(base)),
            Some((ex, m)) => Python::attach(|py| {
                let k = th.len();
                let wk = PyArray1::from_slice(py, w)
                    .reshape([k, n])
                    .map_err(crate::function_model::callback)?;
                let us = PyArray1::from_iter(py, th.iter().map(|t| t.u));
                let wgs = PyArray1::from_iter(py, th.iter().map(|t| t.wg));
                let r = py
                    .import("lcorom._distribute")
                    .and_then(|d| d.getattr("residuals"))
                    .and_then(|f| f.call1((ex.bind(py), m.bind(py), wk, us, wgs, base)))
                    .map_err(crate::function_model::callback)?;
                let r: PyReadonlyArray2<f64> =
                    r.extract().map_err(crate::function_model::callback)?;
                out.iter_mut()
                    .zip(r.as_array().iter())
                    .for_each(|(o, v)| *o = *v);
                Ok(())
            }),
        }
    }
}

/// `lcorom.harmonic_balance`: the full model's periodic orbit at `u` by harmonic balance,
/// from a ROM's limit cycle (`start` a `Rom`) or from samples of one period (`start` an
/// (N, n) array with `period`).
#[pyfunction]
#[pyo3(signature = (model, u, start, *, period=None, samples=None, tol=1e-9, max_iter=20, executor=None))]
#[allow(clippy::too_many_arguments)]
pub fn harmonic_balance<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyModel>,
    u: f64,
    start: &Bound<'py, PyAny>,
    period: Option<f64>,
    #[pyo3(from_py_with = crate::convert::opt_int_arg)] samples: Option<i64>,
    tol: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] max_iter: i64,
    executor: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use rom_core::analysis::harmonic_balance::{self, BalanceOptions, MAX_SAMPLES};
    crate::convert::scalar("u", u)?;
    let inner = model.get().inner.clone();
    let n = inner.dim();
    if max_iter < 0 {
        return Err(PyValueError::new_err(format!(
            "max_iter: must be at least 0, got {max_iter}"
        )));
    }
    let bad_samples = |s: i64| {
        PyValueError::new_err(format!(
            "samples: must be even and between 8 and {MAX_SAMPLES}, got {s}"
        ))
    };
    let opts = BalanceOptions {
        tol,
        max_iter: crate::convert::size(max_iter),
        ..Default::default()
    };
    let rom = start
        .cast::<crate::rom::PyRom>()
        .ok()
        .map(|r| r.get().inner.clone());
    // From a ROM: its cycle at `samples` times. From samples: their own N rows.
    let given = match &rom {
        Some(r) => {
            if r.n() != n {
                return Err(PyValueError::new_err(format!(
                    "start: the reduced model was built on {} states, the model has {n}",
                    r.n()
                )));
            }
            if period.is_some() {
                return Err(PyValueError::new_err(
                    "period: is taken from the reduced model's limit cycle; give it only \
                     with samples as start",
                ));
            }
            let s = samples.unwrap_or(64);
            let big_n = usize::try_from(s).map_err(|_| bad_samples(s))?;
            harmonic_balance::check_samples(big_n).map_err(|_| bad_samples(s))?;
            Err(big_n)
        }
        None => {
            // (N, n) → (n, N): the samples as the columns `states` reads one after another.
            let columns = py
                .import("numpy")?
                .call_method1("asarray", (start,))
                .and_then(|a| a.getattr("T"));
            let (w, rows, _) = columns
                .and_then(|c| crate::convert::states("start", &c, n))
                .map_err(|_| {
                    PyValueError::new_err(format!(
                        "start: must be a Rom or an (N, {n}) array of finite states over \
                         one period"
                    ))
                })?;
            if let Some(s) = samples.filter(|&s| s != rows as i64) {
                return Err(PyValueError::new_err(format!(
                    "samples: the start has {rows} rows, got samples={s}"
                )));
            }
            harmonic_balance::check_samples(rows).map_err(|_| {
                PyValueError::new_err(format!(
                    "start: must have an even number of rows between 8 and {MAX_SAMPLES}, \
                     got {rows}"
                ))
            })?;
            let Some(t) = period else {
                return Err(PyValueError::new_err(
                    "period: must be given with samples as start",
                ));
            };
            Ok((w, t))
        }
    };
    let distribute = executor.map(|ex| (ex.unbind(), model.clone().unbind()));
    let family = rom_core::analysis::orbit::ModelFamily::new(&*inner);
    let names = family.observables();
    let (orbit, amplitudes) = interruptible(py, None, |cancel| {
        let ctl = Control::cancelled_by(cancel);
        let (w0, t0) = match (&rom, given) {
            (Some(r), Err(big_n)) => {
                rom_check::lifted_cycle(r, u, big_n, &CheckOptions::default(), &ctl)?
            }
            (_, Ok(g)) => g,
            (None, Err(_)) => unreachable!("samples as start give their states"),
        };
        let mut eval = evaluator(&inner, &distribute);
        let orbit = harmonic_balance::periodic_orbit(&*inner, u, &w0, t0, &opts, &mut eval, &ctl)
            .map_err(|e| match e {
            // The samples given as the start.
            rom_core::Error::InvalidArgument { name, reason } if name == "w0" => {
                rom_core::Error::invalid("start", reason)
            }
            e => e,
        })?;
        // The amplitudes of the model's states, then of its outputs.
        let big_n = orbit.w.len() / n;
        let mut observed = vec![0.0; big_n * names.len()];
        for (j, o) in observed.chunks_exact_mut(names.len()).enumerate() {
            family.observe(&orbit.w[j * n..(j + 1) * n], o);
        }
        let amplitudes =
            harmonic_balance::periodic_amplitudes(&observed, names.len(), orbit.period);
        Ok((orbit, amplitudes))
    })?;
    let d = pyo3::types::PyDict::new(py);
    let big_n = orbit.w.len() / n;
    let amp = pyo3::types::PyDict::new(py);
    for (name, a) in names.iter().zip(amplitudes) {
        amp.set_item(name, a)?;
    }
    d.set_item("u", orbit.u)?;
    d.set_item("period", orbit.period)?;
    let t: Vec<f64> = (0..big_n)
        .map(|j| orbit.period * j as f64 / big_n as f64)
        .collect();
    d.set_item("t", PyArray1::from_vec(py, t))?;
    d.set_item(
        "w",
        crate::convert::matrix(py, big_n, n, |i, j| orbit.w[i * n + j]),
    )?;
    d.set_item("amplitude", amp)?;
    d.set_item("residual", orbit.residual)?;
    d.set_item("newton_steps", orbit.newton_steps)?;
    d.set_item("krylov_iterations", orbit.krylov_iterations)?;
    d.set_item("evaluations", orbit.evaluations)?;
    Ok(d)
}

/// The residuals of `model` at the k states `w` (k, n) and parameters (u[i], wg[i]):
/// (k, n). Errors name the evaluation as `offset` + its index. The task a worker runs for
/// `Rom.check(..., executor=...)`.
#[pyfunction]
pub fn _residuals<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyModel>,
    w: PyReadonlyArray2<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    wg: PyReadonlyArray1<'py, f64>,
    offset: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let inner = model.inner.clone();
    let n = inner.dim();
    let (k, cols) = (w.as_array().nrows(), w.as_array().ncols());
    if cols != n || u.len()? != k || wg.len()? != k {
        return Err(PyValueError::new_err(format!(
            "w: must be (k, {n}) with u and wg of length k, got {k} × {cols}"
        )));
    }
    let flat: Vec<f64> = w.as_array().iter().copied().collect();
    let theta: Vec<Theta> = u
        .as_array()
        .iter()
        .zip(wg.as_array().iter())
        .map(|(&u, &wg)| Theta { u, wg })
        .collect();
    let mut out = vec![0.0; k * n];
    crate::run::released(py, || {
        inner
            .residual_batch(&flat, &theta, &mut out)
            .map_err(|e| e.at_evaluation(offset))
    })?;
    Ok(crate::convert::matrix(py, k, n, |i, j| out[i * n + j]))
}

/// One trial mode set of `lcorom.rank_modes`: `modes` (its eigenvalues at ū₀, Im ≥ 0,
/// the critical one first), `amplitude_error` (the largest estimated relative amplitude
/// error over the checked ū, signed; inf when the set could not be built or checked),
/// `checks` (one `RomCheck` per ū) and `failure` (why not, or None).
#[pyclass(name = "RankedModes", module = "lcorom._core", frozen)]
pub struct PyRankedModes {
    inner: rom_core::analysis::rom_check::RankedModes,
}

#[pymethods]
impl PyRankedModes {
    #[getter]
    fn modes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<num_complex::Complex64>> {
        PyArray1::from_slice(py, &self.inner.eigenvalues)
    }
    #[getter]
    fn amplitude_error(&self) -> f64 {
        self.inner.amplitude_error
    }
    #[getter]
    fn checks(&self) -> Vec<PyRomCheck> {
        self.inner
            .checks
            .iter()
            .map(|c| PyRomCheck { inner: c.clone() })
            .collect()
    }
    #[getter]
    fn failure(&self) -> Option<String> {
        self.inner.failure.as_deref().map(crate::rom::python_names)
    }
    fn __repr__(&self) -> String {
        let modes: Vec<String> = self
            .inner
            .eigenvalues
            .iter()
            .map(|l| format!("{:.4}{:+.4}j", l.re, l.im))
            .collect();
        format!(
            "RankedModes(modes=[{}], amplitude_error={:+.3e}{})",
            modes.join(", "),
            self.inner.amplitude_error,
            self.failure()
                .map(|f| format!(", failure={f:?}"))
                .unwrap_or_default()
        )
    }
}

/// The speeds of the checks that rank modes: `u` (a number or a sequence), by default 5 %
/// above ū₀.
pub fn check_speeds(
    model: &dyn rom_core::Residual,
    u0: f64,
    u: Option<Bound<'_, PyAny>>,
) -> PyResult<Vec<f64>> {
    let us: Vec<f64> = match u {
        None => vec![rom_core::analysis::rom_check::default_check_speed(
            model, u0,
        )],
        Some(u) => match u.extract::<f64>() {
            Ok(x) => vec![x],
            Err(_) => u.extract::<Vec<f64>>().map_err(|_| {
                PyValueError::new_err("u: must be a number or a sequence of numbers")
            })?,
        },
    };
    for &x in &us {
        crate::convert::scalar("u", x)?;
    }
    Ok(us)
}

/// Mode sets for a reduced model of `model` at `u0`, ranked by evidence, best first: the
/// critical pair alone and with each of `candidates` further modes, each built (order 5,
/// param_order 3; analytic where the model has forms, else by finite differences) and
/// checked (`Rom.check`) at `u` (a value or a sequence; default 5 % above `u0`), ranked
/// by the largest estimated amplitude error of `state` (None: as in `Rom.check`, the
/// model's output with the largest estimated error). The candidates are the modes that
/// take the largest part in the slaved response of the critical pair's check (every mode
/// of a small model is considered; those nearest the harmonics 0, iω, …, 7iω of a large
/// one); where the critical pair alone cannot be checked, the least damped of them, and
/// that set is ranked last with its `failure`. `progress`: None (shown on a terminal), False, True, or a
/// callable(sets checked, sets); Ctrl-C interrupts between sets.
#[pyfunction]
#[pyo3(signature = (model, u0, *, candidates=6, u=None, state=None, order=5, param_order=3,
    progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn rank_modes(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    u0: f64,
    #[pyo3(from_py_with = crate::convert::int_arg)] candidates: i64,
    u: Option<Bound<'_, PyAny>>,
    state: Option<String>,
    #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
    #[pyo3(from_py_with = crate::convert::int_arg)] param_order: i64,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<Vec<PyRankedModes>> {
    let inner = model.get().inner.clone();
    crate::convert::scalar("u0", u0)?;
    if candidates < 0 {
        return Err(PyValueError::new_err(format!(
            "candidates: must be a non-negative integer, got {candidates}"
        )));
    }
    let us = check_speeds(&*inner, u0, u)?;
    let opts = rom_core::analysis::rom_check::RankOptions {
        candidates: candidates as usize,
        order: order.max(0) as usize,
        param_order: param_order.max(0) as usize,
        state,
        ..Default::default()
    };
    let show = crate::progress::Progress::new(py, progress.as_ref(), "mode sets")?;
    let ranked = interruptible(py, Some(&show), |cancel| {
        let ctl = Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        rom_core::analysis::rom_check::rank_modes(&*inner, u0, &[], &us, &opts, &ctl)
    })?;
    Ok(ranked
        .into_iter()
        .map(|inner| PyRankedModes { inner })
        .collect())
}
