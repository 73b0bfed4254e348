//! Grids of independent responses (cases), run in parallel: one integration per case,
//! each from its own ū, initial state and gust, with a per-case outcome instead of one
//! failure ending the batch.
//!
//! A case's summary is gathered while it integrates: the running maximum of |y| for every
//! probed output y over the initial state and every accepted step, and the samples of the
//! analysed window (the last quarter by default) from which [`lco::amplitude`] reads the
//! limit-cycle amplitude. Only the summaries are kept unless histories are asked for, so
//! the memory of a batch is O(cases) beyond one window per worker.

use crate::analysis::lco::{self, Amplitude, AmplitudeOptions, Control, Simulator};
use crate::error::{finite, finite_vector, positive, Error, Failure, Result};
use crate::integrate::ode::{Options, Trajectory};
use crate::integrate::simulation::{Record, Simulation};
use crate::model::Output;
use crate::models::gust::Gust;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One response to compute: from the full-order state `w0` at ū = `u`, driven by `gust`,
/// over [0, `t_end`].
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The parameter ū.
    pub u: f64,
    /// The initial full-order state.
    pub w0: Vec<f64>,
    /// An optional gust input.
    pub gust: Option<Gust>,
    /// Length of the response.
    pub t_end: f64,
}

/// Settings shared by every case of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseOptions {
    /// Output times (cut at each case's `t_end`). In a summary run they are the samples
    /// the amplitude is read from; `None` samples the analysed window every `dt`, or, when
    /// histories are kept, outputs every step.
    pub t_eval: Option<Vec<f64>>,
    /// Keep each case's full trajectory.
    pub histories: bool,
    /// Sample spacing of the analysed window when `t_eval` is `None` (summary runs).
    pub dt: f64,
    /// Integration tolerances.
    pub ode: Options,
    /// Amplitude extraction.
    pub amplitude: AmplitudeOptions,
}

impl Default for CaseOptions {
    fn default() -> Self {
        CaseOptions {
            t_eval: None,
            histories: false,
            dt: 0.1,
            ode: Options::default(),
            amplitude: AmplitudeOptions::default(),
        }
    }
}

/// What one case gave.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// `None` when the integration reached `t_end`; otherwise why it stopped (divergence,
    /// step limit, step-size underflow, a failing residual).
    pub failure: Option<Error>,
    /// max |y| per probe over the state at t = 0 and every accepted step (NaN on failure).
    pub peak: Vec<f64>,
    /// The amplitudes of the probes over the analysed window ([`lco::amplitude`]); `None`
    /// on failure or when the window holds fewer than two samples.
    pub amplitude: Option<Amplitude>,
    /// The trajectory, when histories were asked for and the case succeeded.
    pub history: Option<Trajectory>,
}

fn check(sim: &dyn Simulator, i: usize, c: &Case) -> Result<()> {
    let name = |k: &str| format!("cases[{i}].{k}");
    finite(&name("u"), c.u).map_err(|e| rename(e, &name("u")))?;
    finite_vector(&name("w0"), &c.w0, sim.n()).map_err(|e| rename(e, &name("w0")))?;
    positive(&name("t_end"), c.t_end).map_err(|e| rename(e, &name("t_end")))?;
    Ok(())
}

fn rename(e: Error, name: &str) -> Error {
    match e {
        Error::InvalidArgument { reason, .. } => Error::invalid(name, reason),
        e => e,
    }
}

/// Runs every case of `cases` (in parallel) and summarises each in the `probes`. A case
/// whose integration fails numerically, or whose residual fails, has that failure in its
/// outcome; invalid input (naming the case as `cases[i].field`) and cancellation through
/// `ctl` fail the batch.
pub fn run(
    sim: &dyn Simulator,
    cases: &[Case],
    probes: &[Output],
    opts: &CaseOptions,
    ctl: &Control<'_>,
) -> Result<Vec<Outcome>> {
    opts.ode.validate()?;
    positive("dt", opts.dt)?;
    if let Some(p) = probes.iter().find(|p| {
        p.weights
            .iter()
            .any(|&(i, c)| i >= sim.n() || !c.is_finite())
    }) {
        return Err(Error::invalid(
            "probes",
            format!("output `{}` has a weight outside the state", p.name),
        ));
    }
    for (i, c) in cases.iter().enumerate() {
        check(sim, i, c)?;
    }
    if let Some(te) = &opts.t_eval {
        let t_max = cases.iter().fold(0.0f64, |m, c| m.max(c.t_end));
        crate::integrate::ode::check_t_eval(te, 0.0, t_max)?;
    }
    let done = AtomicUsize::new(0);
    cases
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let r = one(sim, c, probes, opts, ctl);
            (ctl.progress)(done.fetch_add(1, Ordering::Relaxed) + 1, cases.len());
            r.map_err(|e| match e {
                Error::InvalidArgument { name, reason } => {
                    Error::invalid(format!("cases[{i}].{name}"), reason)
                }
                e => e,
            })
        })
        .collect()
}

/// The samples the amplitude is read from, for a case of length `t_end`.
fn samples(opts: &CaseOptions, t_end: f64, ctl: &Control<'_>) -> Result<Option<Vec<f64>>> {
    Ok(match &opts.t_eval {
        Some(te) => Some(te.iter().copied().filter(|&t| t <= t_end).collect()),
        None if opts.histories => None,
        None => {
            let from = (1.0 - opts.amplitude.tail) * t_end;
            let k = ((t_end - from) / opts.dt).ceil().max(1.0) as usize;
            let what = "the samples of the amplitude's window (its length over dt)";
            Some(crate::error::try_grid(from, t_end, k, what, ctl)?)
        }
    })
}

fn one(
    sim: &dyn Simulator,
    c: &Case,
    probes: &[Output],
    opts: &CaseOptions,
    ctl: &Control<'_>,
) -> Result<Outcome> {
    // The state at t = 0 as the model sees it (a ROM starts from the reconstruction of
    // its projection of w0) seeds the running maxima: an output at t = 0 is added to the
    // samples when they lack it, and removed again afterwards.
    let mut t_eval = samples(opts, c.t_end, ctl)?;
    let added0 = match &mut t_eval {
        Some(te) if te.first() != Some(&0.0) => {
            te.insert(0, 0.0);
            true
        }
        _ => false,
    };
    // Histories keep the full state; otherwise only the probes are recorded (for a ROM,
    // without reconstructing the state).
    let record = if opts.histories {
        Record::States
    } else {
        Record::Outputs(probes)
    };
    let probe = |i: usize, row: &[f64]| match record {
        Record::States => probes[i].eval(row),
        Record::Outputs(_) => row[i],
    };
    let mut run = Simulation::new(c.u, c.t_end, &c.w0)
        .record(record)
        .options(opts.ode)
        .cancel(ctl.cancel);
    run.gust = c.gust.as_ref().map(|g| g as &dyn crate::model::Input);
    run.t_eval = t_eval.as_deref();
    let mut peak = vec![0.0f64; probes.len()];
    let r = sim.run(&run, &mut |_, w| {
        for (i, m) in peak.iter_mut().enumerate() {
            *m = m.max(probe(i, w).abs());
        }
        false
    });
    if ctl.cancel.is_set() {
        return Err(Error::Integration {
            t: 0.0,
            failure: Failure::Interrupted,
        });
    }
    let mut tr = match r {
        Ok(tr) => tr,
        Err(e @ (Error::Integration { .. } | Error::Residual { .. } | Error::EigenFailed))
            if !e.aborts() =>
        {
            return Ok(Outcome {
                failure: Some(e),
                peak: vec![f64::NAN; probes.len()],
                amplitude: None,
                history: None,
            })
        }
        Err(e) => return Err(e),
    };
    if let Some(w) = (!tr.t.is_empty()).then(|| tr.state(0)).transpose()? {
        for (i, m) in peak.iter_mut().enumerate() {
            *m = m.max(probe(i, w).abs());
        }
    }
    if added0 {
        tr.t.remove(0);
        tr.y.drain(..tr.n);
    }
    let amplitude = window_amplitude(&tr, &probe, &peak, c.t_end, &opts.amplitude);
    Ok(Outcome {
        failure: None,
        peak,
        amplitude,
        history: opts.histories.then_some(tr),
    })
}

/// [`lco::amplitude`] of the probes over the window of `tr` (the last `opts.tail` of the
/// run), with the decay test against the running maximum of the whole response (`peak`),
/// which also covers the transient that was not stored.
fn window_amplitude(
    tr: &Trajectory,
    probe: &dyn Fn(usize, &[f64]) -> f64,
    peak: &[f64],
    t_end: f64,
    opts: &AmplitudeOptions,
) -> Option<Amplitude> {
    let from = tr.t.partition_point(|&t| t < (1.0 - opts.tail) * t_end);
    if tr.t.len() - from < 3 {
        return None;
    }
    let sig: Vec<Vec<f64>> = (0..peak.len())
        .map(|i| {
            (from..tr.t.len())
                .map(|k| Some(probe(i, tr.state(k).ok()?)))
                .collect::<Option<Vec<f64>>>()
        })
        .collect::<Option<_>>()?;
    let refs: Vec<&[f64]> = sig.iter().map(|s| s.as_slice()).collect();
    let whole = AmplitudeOptions { tail: 1.0, ..*opts };
    let mut a = lco::amplitude(&tr.t[from..], &refs, &whole).ok()?;
    let decayed = a
        .values
        .iter()
        .zip(peak)
        .all(|(&v, &m)| v == 0.0 || v <= opts.decay_tol * m);
    if decayed && a.status != lco::Status::Decayed {
        a.values.iter_mut().for_each(|v| *v = 0.0);
        a.status = lco::Status::Decayed;
    }
    Some(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::lco::FullOrderSim;
    use crate::model::Cancel;
    use crate::model::Residual;
    use crate::models::hopf::HopfNormalForm;

    fn ctl_run(sim: &dyn Simulator, cases: &[Case], opts: &CaseOptions) -> Vec<Outcome> {
        let cancel = Cancel::new();
        let ctl = Control {
            progress: &|_, _| {},
            cancel: &cancel,
        };
        let probes = vec![Output::state("x", 0)];
        run(sim, cases, &probes, opts, &ctl).unwrap()
    }

    #[test]
    fn batch_matches_single_runs_and_reports_divergence() {
        // The Hopf normal form ṙ = (u − u_c) r − 2 r³: a cycle of radius sqrt((u − u_c)/2)
        // above u_c, decay below; at u = 1e9 the cycle lies beyond the divergence guard.
        let hopf = HopfNormalForm::new(1.0, -2.0, 0.0, 1.0).unwrap();
        let sim = FullOrderSim(&hopf);
        let case = |u: f64, x0: f64| Case {
            u,
            w0: {
                let mut w = vec![0.0; hopf.dim()];
                w[0] = x0;
                w
            },
            gust: None,
            t_end: 200.0,
        };
        let cases = vec![case(1.5, 0.1), case(0.5, 0.1), case(1e9, 0.1)];
        let out = ctl_run(&sim, &cases, &CaseOptions::default());
        // Peaks against a single run with output at every step (same steps: t_eval does
        // not change the step sequence).
        for (c, o) in cases.iter().zip(&out).take(2) {
            let tr = crate::integrate::simulation::simulate(
                &hopf,
                &Simulation::new(c.u, c.t_end, &c.w0),
            )
            .unwrap();
            let m = tr
                .component(0)
                .unwrap()
                .iter()
                .fold(0.0f64, |m, x| m.max(x.abs()));
            assert_eq!(o.peak[0], m);
            assert!(o.failure.is_none());
        }
        // At u = 1.5 the cycle of radius 0.5 is reached; at u = 0.5 the response decays.
        let a = out[0].amplitude.as_ref().unwrap();
        assert_eq!(a.status, lco::Status::Settled);
        assert!((a.values[0] - 0.5).abs() < 1e-3, "{a:?}");
        assert_eq!(
            out[1].amplitude.as_ref().unwrap().status,
            lco::Status::Decayed
        );
        // The divergence is a per-case failure.
        assert!(matches!(out[2].failure, Some(Error::Integration { .. })));
        assert!(out[2].peak[0].is_nan());
    }
}
