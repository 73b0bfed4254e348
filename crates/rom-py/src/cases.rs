//! Grids of independent responses run in parallel (`lcorom.simulate_many`).

use crate::gust::PyGust;
use crate::lco::Target;
use crate::progress::Progress;
use crate::py_err;
use crate::run::interruptible;
use crate::solution::PySolution;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rom_core::analysis::cases::{self, Case, CaseOptions, Outcome};
use rom_core::analysis::lco::Control;
use rom_core::model::Output;

const KEYS: [&str; 7] = ["u", "alpha0", "xi0", "w0", "initial", "gust", "t_end"];

fn case(i: usize, obj: &Bound<'_, PyAny>, names: &[String], t_end: f64) -> PyResult<Case> {
    let d = obj
        .cast::<PyDict>()
        .map_err(|_| PyValueError::new_err(format!("cases[{i}]: must be a dict")))?;
    for k in d.keys() {
        let k: String = k.extract().unwrap_or_else(|_| format!("{k}"));
        if !KEYS.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "cases[{i}]: unknown key `{k}` (allowed: {KEYS:?})"
            )));
        }
    }
    let f = |k: &str, default: Option<f64>| -> PyResult<f64> {
        match d.get_item(k)? {
            Some(v) => v
                .extract::<f64>()
                .map_err(|_| PyValueError::new_err(format!("cases[{i}].{k}: must be a number"))),
            None => default
                .ok_or_else(|| PyValueError::new_err(format!("cases[{i}]: missing key `{k}`"))),
        }
    };
    let u = f("u", None)?;
    let (w0, initial) = (d.get_item("w0")?, d.get_item("initial")?);
    let w0 = crate::models::initial_state(
        names,
        f("alpha0", Some(0.0))?,
        f("xi0", Some(0.0))?,
        w0.as_ref(),
        initial.as_ref(),
    )
    .map_err(|e| {
        Python::attach(|py| PyValueError::new_err(format!("cases[{i}].{}", e.value(py))))
    })?;
    let gust = match d.get_item("gust")? {
        None => None,
        Some(g) if g.is_none() => None,
        Some(g) => Some(
            g.cast::<PyGust>()
                .map_err(|_| {
                    PyValueError::new_err(format!("cases[{i}].gust: must be an lcorom gust"))
                })?
                .get()
                .inner
                .clone(),
        ),
    };
    Ok(Case {
        u,
        w0,
        gust,
        t_end: f("t_end", Some(t_end))?,
    })
}

/// The case grid kernel behind `lcorom.simulate_many`: runs `cases` in parallel with the
/// GIL released and returns (names, status, peak (cases, p), amplitude (cases, p),
/// lco_status, solutions or None).
#[pyfunction]
#[pyo3(signature = (model_or_rom, cases, t_end, t_eval=None, keep="summary",
                    rtol=1e-8, atol=1e-10, progress=None, dt=0.1, max_steps=None))]
#[allow(clippy::too_many_arguments)]
pub fn _simulate_many<'py>(
    py: Python<'py>,
    model_or_rom: &Bound<'py, PyAny>,
    cases: &Bound<'py, PyAny>,
    t_end: f64,
    t_eval: Option<&Bound<'py, PyAny>>,
    keep: &str,
    rtol: f64,
    atol: f64,
    progress: Option<&Bound<'py, PyAny>>,
    dt: f64,
    max_steps: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    let target = Target::from(model_or_rom)?;
    let histories = match keep {
        "summary" => false,
        "histories" => true,
        other => {
            return Err(PyValueError::new_err(format!(
                "keep: must be \"summary\" or \"histories\", got {other:?}"
            )))
        }
    };
    let args = crate::models::SimArgs::new(t_end, None, rtol, atol, None, max_steps)?;
    let t_eval = t_eval
        .map(|a| crate::convert::vector("t_eval", a, None))
        .transpose()?;
    crate::convert::names_fit(target.with(|s| s.n()))?;
    let names = target.with(|s| s.state_names());
    let cases: Vec<Case> = cases
        .try_iter()
        .map_err(|_| PyValueError::new_err("cases: must be a list of dicts"))?
        .enumerate()
        .map(|(i, c)| case(i, &c?, &names, args.t_end))
        .collect::<PyResult<_>>()?;
    // Every state, then the model's named outputs.
    let probes: Vec<Output> = target.with(|s| {
        let mut p: Vec<Output> = names
            .iter()
            .enumerate()
            .map(|(i, n)| Output::state(n.clone(), i))
            .collect();
        p.extend(s.outputs());
        p
    });
    let opts = CaseOptions {
        t_eval,
        histories,
        dt,
        ode: args.opts,
        ..Default::default()
    };
    let show = Progress::new(py, progress, "cases")?;
    let outs = interruptible(py, Some(&show), |cancel| {
        let ctl = Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        target.with(|s| cases::run(s, &cases, &probes, &opts, &ctl))
    })?;
    let p = probes.len();
    let status: Vec<String> = outs
        .iter()
        .map(|o| match &o.failure {
            None => "ok".to_string(),
            Some(e) => e.to_string(),
        })
        .collect();
    let peak = crate::convert::matrix(py, outs.len(), p, |k, j| outs[k].peak[j]);
    let amp = crate::convert::matrix(py, outs.len(), p, |k, j| {
        outs[k].amplitude.as_ref().map_or(f64::NAN, |a| a.values[j])
    });
    let lco_status: Vec<Option<&str>> = outs
        .iter()
        .map(|o| o.amplitude.as_ref().map(|a| a.status.name()))
        .collect();
    let sols = if histories {
        Some(solutions(py, &target, &outs, &names)?)
    } else {
        None
    };
    let probe_names: Vec<String> = probes.into_iter().map(|o| o.name).collect();
    (probe_names, status, peak, amp, lco_status, sols).into_pyobject(py)
}

/// The kept histories of `outs` as `Solution`s (with the modal coordinates for a ROM),
/// None where a case failed before its history was kept.
fn solutions<'py>(
    py: Python<'py>,
    target: &Target,
    outs: &[Outcome],
    names: &[String],
) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for o in outs {
        match &o.history {
            None => list.append(py.None())?,
            Some(tr) => {
                let sol = match target {
                    Target::Rom(r) => {
                        let mut z = Vec::with_capacity(tr.t.len() * r.m());
                        for k in 0..tr.t.len() {
                            z.extend(r.project(tr.state(k).map_err(py_err)?).map_err(py_err)?);
                        }
                        PySolution::new(py, tr.clone(), names.to_vec(), Some((z, r.m())), &[])?
                    }
                    Target::Model(_) => PySolution::new(py, tr.clone(), names.to_vec(), None, &[])?,
                };
                list.append(Py::new(py, sol)?)?
            }
        }
    }
    Ok(list)
}
