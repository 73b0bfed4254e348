//! Limit-cycle analysis (Sects. 4.2–4.3): amplitudes of a response, the stable LCO branch
//! over ū, and the paper's unstable branch — the smallest initial disturbance whose
//! response ends on the large stable LCO — for the full-order model or any ROM.
//!
//! The amplitude of a signal is half its peak-to-peak value over the settled end of a
//! response; a response that decays has amplitude 0 and one that diverges is reported as
//! such. Sweeps over ū run in parallel (rayon).

use crate::error::{positive, Error, Failure, Result};
use crate::integrate::ode::{Options, Trajectory};
use crate::integrate::simulation::{simulate_watched, Record, Simulation};
use crate::model::{Output, Residual};
use crate::rom::Rom;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a response did by its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The oscillation died out: amplitude 0.
    Decayed,
    /// Successive cycles agree: a limit cycle.
    Settled,
    /// Still growing or decaying at the end of the record: a transient amplitude.
    Unsettled,
    /// The response diverged (integration failed beyond the divergence guard).
    Diverged,
}

impl Status {
    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Decayed => "decayed",
            Status::Settled => "settled",
            Status::Unsettled => "unsettled",
            Status::Diverged => "diverged",
        }
    }
}

/// Amplitudes of some signals over the end of a response.
#[derive(Debug, Clone, PartialEq)]
pub struct Amplitude {
    /// Half peak-to-peak per signal (0 when decayed, +∞ when diverged).
    pub values: Vec<f64>,
    /// Mean spacing of successive maxima of the first signal over the window (0 when
    /// there are fewer than two maxima).
    pub period: f64,
    /// Settled, decayed, unsettled or diverged.
    pub status: Status,
}

/// Settings of the amplitude extraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmplitudeOptions {
    /// The fraction of the record, at its end, that is analysed (0.25: the last quarter).
    /// (This replaces a `window` field that gave the fraction skipped: `window: w` is now
    /// `tail: 1 − w`.)
    pub tail: f64,
    /// Relative change of successive peak-to-peak values below which the cycle is settled
    /// (beyond the sampling error of the peak estimates, see [`amplitude`]).
    pub settle_tol: f64,
    /// Amplitude, relative to the largest excursion of the record, below which the
    /// response counts as decayed.
    pub decay_tol: f64,
}

impl Default for AmplitudeOptions {
    fn default() -> Self {
        AmplitudeOptions {
            tail: 0.25,
            settle_tol: 1e-3,
            decay_tol: 1e-3,
        }
    }
}

/// The extremum of the parabola through the samples i − 1, i, i + 1 (any spacing): its
/// time and value, or the sample itself at either end of the record or where the three
/// samples are collinear.
fn vertex(t: &[f64], y: &[f64], i: usize) -> (f64, f64) {
    if i == 0 || i + 1 >= y.len() {
        return (t[i], y[i]);
    }
    // y = y_i + b s + a s² with s = τ − t_i through (s₀, y_{i−1}) and (s₂, y_{i+1}).
    let (s0, s2) = (t[i - 1] - t[i], t[i + 1] - t[i]);
    let (d0, d2) = ((y[i - 1] - y[i]) / s0, (y[i + 1] - y[i]) / s2);
    let a = (d2 - d0) / (s2 - s0);
    let b = d0 - a * s0;
    let s = -b / (2.0 * a);
    if !(a != 0.0 && s.is_finite()) {
        return (t[i], y[i]);
    }
    let s = s.clamp(s0, s2);
    (t[i] + s, y[i] + s * (b + a * s))
}

/// One cycle: from one maximum to the next, with the lowest point between them.
struct Cycle {
    /// Time of the closing maximum.
    t_max: f64,
    /// Peak-to-peak height: the larger of the two maxima minus the minimum between them.
    height: f64,
}

/// The refined extremes of `y` over indices `from..`: times of the maxima, the cycles
/// between successive maxima, and the highest and lowest values.
fn cycles(t: &[f64], y: &[f64], from: usize) -> (Vec<f64>, Vec<Cycle>, f64, f64) {
    let mut peaks: Vec<(usize, f64, f64)> = Vec::new();
    let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
    for &x in &y[from..] {
        hi = hi.max(x);
        lo = lo.min(x);
    }
    for i in from.max(1)..y.len().saturating_sub(1) {
        if y[i] > y[i - 1] && y[i] >= y[i + 1] {
            let (tp, yp) = vertex(t, y, i);
            hi = hi.max(yp);
            peaks.push((i, tp, yp));
        } else if y[i] < y[i - 1] && y[i] <= y[i + 1] {
            lo = lo.min(vertex(t, y, i).1);
        }
    }
    let cycles = peaks
        .windows(2)
        .map(|p| {
            let (a, b) = (p[0].0, p[1].0);
            let k = (a..=b).min_by(|&i, &j| y[i].total_cmp(&y[j])).unwrap_or(a);
            let low = vertex(t, y, k).1.min(y[k]);
            Cycle {
                t_max: p[1].1,
                height: p[0].2.max(p[1].2) - low,
            }
        })
        .collect();
    (peaks.iter().map(|p| p.1).collect(), cycles, hi, lo)
}

/// Fewest samples in the analysed window of [`amplitude`].
pub const MIN_WINDOW_SAMPLES: usize = 8;

/// Fewest samples per period of the oscillation [`amplitude`] reads (ωh ≤ π/2): the
/// parabolic estimate of an extremum then errs by at most 0.0235·A(π/2)⁴ = 0.14 A.
pub const MIN_SAMPLES_PER_PERIOD: f64 = 4.0;

/// Amplitudes of `signals` sampled at times `t` (strictly increasing, any spacing), with at
/// least [`MIN_WINDOW_SAMPLES`] in the analysed window and, where an oscillation is found,
/// [`MIN_SAMPLES_PER_PERIOD`] per period; an error naming `t` otherwise (a false amplitude,
/// 0 or aliased, is what coarser samples give).
///
/// Over the last `opts.tail` of the record, each signal's amplitude is half its
/// peak-to-peak value, every local extremum refined by the parabola through its three
/// samples. The first signal decides the status: decayed when every amplitude is below
/// `decay_tol` of its signal's largest excursion (the amplitudes are then 0); settled when
/// the heights of the last and the last but two cycles differ by less than `settle_tol` of
/// the last height plus the sampling error of the four extremes involved; otherwise
/// unsettled. The sampling error: for a sinusoid of amplitude A and angular frequency ω
/// (2π/period) sampled at spacing h, the parabolic estimate of an extremum errs by at most
/// 0.0235·A(ωh)⁴ (over every sampling offset; A(ωh)⁴/40 is allowed), so a settled cycle is
/// recognised from coarse output (a few samples per cycle) as from fine output.
pub fn amplitude(t: &[f64], signals: &[&[f64]], opts: &AmplitudeOptions) -> Result<Amplitude> {
    if t.len() < 3 {
        return Err(Error::invalid(
            "t",
            format!("needs at least three output times, got {}", t.len()),
        ));
    }
    if signals.is_empty() {
        return Err(Error::invalid("signals", "needs at least one signal"));
    }
    if let Some(i) = signals.iter().position(|s| s.len() != t.len()) {
        return Err(Error::invalid(
            "signals",
            format!(
                "signal {i} has {} samples, t has {}",
                signals[i].len(),
                t.len()
            ),
        ));
    }
    if !(opts.tail > 0.0 && opts.tail <= 1.0) {
        return Err(Error::invalid(
            "opts.tail",
            format!("must be in (0, 1], got {}", opts.tail),
        ));
    }
    positive("opts.settle_tol", opts.settle_tol)?;
    positive("opts.decay_tol", opts.decay_tol)?;
    if !t.iter().all(|x| x.is_finite()) || t.windows(2).any(|p| p[1] <= p[0]) {
        return Err(Error::invalid(
            "t",
            "must be finite and strictly increasing",
        ));
    }
    let t_end = t[t.len() - 1];
    let t_from = t_end - opts.tail * (t_end - t[0]);
    let from = t.partition_point(|&x| x < t_from).min(t.len() - 1);
    if t.len() - from < MIN_WINDOW_SAMPLES {
        return Err(Error::invalid(
            "t",
            format!(
                "the analysed window (the last {} of the record) holds {} samples; at \
                 least {MIN_WINDOW_SAMPLES} are needed to read an amplitude",
                opts.tail,
                t.len() - from
            ),
        ));
    }
    let analysed: Vec<_> = signals.iter().map(|s| cycles(t, s, from)).collect();
    let mut values: Vec<f64> = analysed
        .iter()
        .map(|(_, _, hi, lo)| 0.5 * (hi - lo))
        .collect();
    let excursion = |s: &[f64]| s.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let decayed = signals
        .iter()
        .zip(&values)
        .all(|(s, &a)| a <= opts.decay_tol * excursion(s) || a == 0.0);
    let (peaks, cycles, _, _) = &analysed[0];
    let period = if peaks.len() >= 2 {
        (peaks[peaks.len() - 1] - peaks[0]) / (peaks.len() - 1) as f64
    } else {
        0.0
    };
    let widest = t[from..]
        .windows(2)
        .map(|p| p[1] - p[0])
        .fold(0.0f64, f64::max);
    if !decayed && period > 0.0 && widest * MIN_SAMPLES_PER_PERIOD > period {
        return Err(Error::invalid(
            "t",
            format!(
                "the output samples the oscillation {:.1} times per period ({period:.4e}, \
                 spacing up to {widest:.4e}); at least {MIN_SAMPLES_PER_PERIOD} are needed \
                 to read its amplitude (an oscillation sampled more coarsely may also \
                 appear at a false, longer period)",
                period / widest
            ),
        ));
    }
    let status = if decayed {
        values.iter_mut().for_each(|v| *v = 0.0);
        Status::Decayed
    } else if cycles.len() >= 3 {
        let n = cycles.len();
        let (last, earlier) = (&cycles[n - 1], &cycles[n - 3]);
        // The widest sample spacing since the earlier cycle began.
        let start = t.partition_point(|&x| x < earlier.t_max - period).max(1);
        let h = t[start - 1..]
            .windows(2)
            .map(|p| p[1] - p[0])
            .fold(0.0f64, f64::max);
        let wh = 2.0 * std::f64::consts::PI / period * h;
        let sampling = 4.0 * (0.5 * last.height) * wh.powi(4) / 40.0;
        let change = (last.height - earlier.height).abs();
        if change < opts.settle_tol * last.height + sampling {
            Status::Settled
        } else {
            Status::Unsettled
        }
    } else {
        Status::Unsettled
    };
    Ok(Amplitude {
        values,
        period,
        status,
    })
}

/// Anything that produces full-order time histories: a full-order model or a ROM.
pub trait Simulator: Sync {
    /// Full-order state length.
    fn n(&self) -> usize;
    /// Names of the full-order states.
    fn state_names(&self) -> Vec<String>;
    /// The model's named linear outputs besides the states.
    fn outputs(&self) -> Vec<Output>;
    /// Integrates as `sim` asks; `watch(t, recorded)` sees what `sim.record` names after
    /// every step and ends the run there, keeping the trajectory, by returning `true`.
    fn run(
        &self,
        sim: &Simulation<'_>,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory>;

    /// The largest real part of the spectrum of the linearisation about the equilibrium
    /// at `u`: positive when every disturbance grows.
    fn growth_rate(&self, u: f64) -> Result<f64>;
}

/// The largest real part of the spectrum of a model's linear part at `u`.
fn growth_rate<M: Residual + ?Sized>(model: &M, u: f64) -> Result<f64> {
    let u = model.check_u(u)?;
    let a = crate::linalg::jacobian::jacobian(model, u)?;
    Ok(crate::linalg::eigen::decompose(a.as_ref())?
        .values
        .iter()
        .fold(f64::NEG_INFINITY, |m, l| m.max(l.re)))
}

/// A full-order model as a [`Simulator`].
pub struct FullOrderSim<'a, M: ?Sized>(pub &'a M);

impl<M: Residual + ?Sized> Simulator for FullOrderSim<'_, M> {
    fn n(&self) -> usize {
        self.0.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    fn outputs(&self) -> Vec<Output> {
        self.0.outputs()
    }
    fn run(
        &self,
        sim: &Simulation<'_>,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory> {
        simulate_watched(self.0, sim, watch)
    }
    fn growth_rate(&self, u: f64) -> Result<f64> {
        growth_rate(self.0, u)
    }
}

impl Simulator for Rom {
    fn n(&self) -> usize {
        Rom::n(self)
    }
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }
    fn outputs(&self) -> Vec<Output> {
        self.outputs.clone()
    }
    fn run(
        &self,
        sim: &Simulation<'_>,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory> {
        self.simulate_watched(sim, watch).map(|(tr, _)| tr)
    }
    /// From the reduced dynamics' exact Jacobian in the real coordinates
    /// ([`crate::rom::model`]), where a real mode's frozen Im z is no state.
    fn growth_rate(&self, u: f64) -> Result<f64> {
        growth_rate(self, u)
    }
}

/// Settings shared by the branch computations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    /// Length of each response.
    pub t_end: f64,
    /// Output spacing of each response (for the amplitude extraction).
    pub dt: f64,
    /// Integration tolerances.
    pub ode: Options,
    /// Amplitude extraction.
    pub amplitude: AmplitudeOptions,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            t_end: 3000.0,
            dt: 0.1,
            ode: Options::default(),
            amplitude: AmplitudeOptions::default(),
        }
    }
}

/// Index of a named state.
pub fn state_index(sim: &dyn Simulator, name: &str) -> Result<usize> {
    sim.state_names()
        .iter()
        .position(|s| s == name)
        .ok_or_else(|| Error::invalid("name", format!("the model has no state `{name}`")))
}

/// A named state or output of the model as a linear output y = c·w.
pub fn probe(sim: &dyn Simulator, name: &str) -> Result<Output> {
    if let Ok(i) = state_index(sim, name) {
        return Ok(Output::state(name, i));
    }
    let outputs = sim.outputs();
    outputs
        .iter()
        .find(|o| o.name == name)
        .cloned()
        .ok_or_else(|| {
            let mut all = sim.state_names();
            all.extend(outputs.iter().map(|o| o.name.clone()));
            Error::invalid(
                "name",
                format!("the model has no state or output `{name}` (it has {all:?})"),
            )
        })
}

/// Checks that an output only names states 0..n.
fn check_probe(p: &Output, n: usize) -> Result<()> {
    match p.weights.iter().find(|(i, c)| *i >= n || !c.is_finite()) {
        Some((i, c)) => Err(Error::invalid(
            "probe",
            format!("output `{}` has weight {c} on state {i} of {n}", p.name),
        )),
        None => Ok(()),
    }
}

/// One point of a branch: amplitudes of the probed states and the status.
pub type BranchPoint = Amplitude;

pub use crate::model::Control;

/// The stable LCO branch: for each ū, the response from `w0` (typically a large initial
/// pitch) and its amplitudes in the `probes` outputs. Points run in parallel; a diverged
/// point has status `Diverged` and infinite amplitudes, without failing the others.
///
/// ```
/// use rom_core::prelude::*;
/// // The supercritical aerofoil (β₃ = 3) beyond its flutter speed 6.2851: an LCO whose
/// // amplitude grows with ū.
/// let af = Aerofoil::new(AerofoilParams { beta3: 3.0, ..Default::default() })?;
/// let cubic = RomOptions { order: 3, param_order: 1, ..Default::default() };
/// let rom = Rom::build(&af, 6.2851, &[ModeSelector::Critical], cubic)?;
/// let mut w0 = vec![0.0; 10];
/// w0[1] = 5f64.to_radians();
/// let pitch = lco::probe(&rom, "alpha")?;
/// let opts = SweepOptions { t_end: 3000.0, ..Default::default() };
/// let pts = lco::stable_branch(&rom, &[6.6, 7.0], &w0, &[pitch], &opts, &Control::default())?;
/// assert!(pts.iter().all(|p| p.status == lco::Status::Settled));
/// assert!(pts[1].values[0] > pts[0].values[0]);
/// # Ok::<(), rom_core::Error>(())
/// ```
pub fn stable_branch(
    sim: &dyn Simulator,
    us: &[f64],
    w0: &[f64],
    probes: &[Output],
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<Vec<BranchPoint>> {
    crate::error::finite_vector("w0", w0, sim.n())?;
    if probes.is_empty() {
        return Err(Error::invalid(
            "probes",
            "needs at least one output to measure",
        ));
    }
    for p in probes {
        check_probe(p, sim.n())?;
    }
    positive("t_end", opts.t_end)?;
    positive("dt", opts.dt)?;
    opts.ode.validate()?;
    if let Some(i) = us.iter().position(|u| !u.is_finite()) {
        return Err(Error::invalid("us", format!("entry {i} is not finite")));
    }
    let steps = (opts.t_end / opts.dt).round().max(2.0) as usize;
    let what = "the output times (t_end/dt)";
    let t_eval = crate::error::try_grid(0.0, opts.t_end, steps, what, ctl)?;
    let done = AtomicUsize::new(0);
    us.par_iter()
        .map(|&u| {
            let run = Simulation::new(u, opts.t_end, w0)
                .t_eval(&t_eval)
                .record(Record::Outputs(probes))
                .options(opts.ode)
                .cancel(ctl.cancel);
            let r = sim.run(&run, &mut |_, _| false);
            (ctl.progress)(done.fetch_add(1, Ordering::Relaxed) + 1, us.len());
            match r {
                Ok(tr) => {
                    let sig: Vec<Vec<f64>> = (0..probes.len())
                        .map(|i| tr.component(i))
                        .collect::<Result<_>>()?;
                    let refs: Vec<&[f64]> = sig.iter().map(|s| s.as_slice()).collect();
                    // The samples are the run's every dt.
                    amplitude(&tr.t, &refs, &opts.amplitude).map_err(|e| e.renamed("dt"))
                }
                Err(Error::Integration {
                    failure: Failure::Diverged { .. } | Failure::NonFinite,
                    ..
                }) => Ok(Amplitude {
                    values: vec![f64::INFINITY; probes.len()],
                    period: 0.0,
                    status: Status::Diverged,
                }),
                Err(e) => Err(e),
            }
        })
        .collect()
}

/// Where a response from a given disturbance ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fate {
    Decays,
    Large,
}

/// A response to classify: from `w0` at `u` over the sweep's time, no stored output.
fn classify_run<'a>(
    u: f64,
    w0: &'a [f64],
    opts: &SweepOptions,
    ctl: &Control<'a>,
) -> Simulation<'a> {
    Simulation::new(u, opts.t_end, w0)
        .t_eval(&[])
        .options(opts.ode)
        .cancel(ctl.cancel)
}

/// Runs `run` until the response is classified. `Large` once |y| (y the probe) exceeds
/// both `large` and 1.25 times its initial value (the response has grown past its start
/// towards the large cycle), or when the largest |y| over the last fifth of the run exceeds
/// `large`; `Decays` once ‖w‖∞ has fallen below `small` (inside the linearly stable basin)
/// or otherwise at the end. Divergence counts as `Large` (there is no bounded cycle above).
fn fate(
    sim: &dyn Simulator,
    run: &Simulation<'_>,
    probe: &Output,
    large: f64,
    small: f64,
) -> Result<Fate> {
    let mut verdict = Fate::Decays;
    let grown = large.max(1.25 * probe.eval(run.w0).abs());
    let tail_from = 0.8 * run.t_end;
    let mut tail_max = 0.0f64;
    let r = sim.run(run, &mut |t, w| {
        let a = probe.eval(w).abs();
        if a > grown {
            verdict = Fate::Large;
            return true;
        }
        if t >= tail_from {
            tail_max = tail_max.max(a);
        }
        w.iter().fold(0.0f64, |m, x| m.max(x.abs())) < small
    });
    if verdict == Fate::Decays && tail_max > large {
        verdict = Fate::Large;
    }
    match r {
        Ok(_) => Ok(verdict),
        Err(Error::Integration {
            failure: Failure::Diverged { .. } | Failure::NonFinite,
            ..
        }) => Ok(Fate::Large),
        Err(e) => Err(e),
    }
}

/// A search for the critical disturbance: initial states a·`direction`, classified by
/// the output `probe` (for the paper's unstable branch: the pitch, all other states zero,
/// measured by the pitch), with a in (`lo`, `hi`] bisected to `tol`.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// The initial state per unit a (length n).
    pub direction: Vec<f64>,
    /// The output that tells the large cycle from decay.
    pub probe: Output,
    /// Bottom of the bracket (≥ 0).
    pub lo: f64,
    /// Top of the bracket: the response from hi·direction must reach the large cycle.
    pub hi: f64,
    /// Width to which the bracket is bisected.
    pub tol: f64,
}

impl Disturbance {
    /// The disturbance of state `index` alone, measured by that state, in (0, `hi`] to
    /// 1e-4.
    pub fn of_state(name: &str, index: usize, n: usize, hi: f64) -> Self {
        let mut direction = vec![0.0; n];
        if index < n {
            direction[index] = 1.0;
        }
        Disturbance {
            direction,
            probe: Output::state(name, index),
            lo: 0.0,
            hi,
            tol: 1e-4,
        }
    }
}

/// The paper's unstable branch at one ū: the smallest a in (`d.lo`, `d.hi`] for which the
/// response from a·direction ends on the large stable LCO, by bisection to `d.tol`; a
/// response counts as having reached the large cycle when its |y| (y the probe) exceeds
/// half the amplitude reached from `hi`. Where the equilibrium is linearly unstable (above
/// the flutter speed) every disturbance grows and the result is `lo`.
pub fn critical_disturbance(
    sim: &dyn Simulator,
    u: f64,
    d: &Disturbance,
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<f64> {
    let (probe, lo, hi, tol) = (&d.probe, d.lo, d.hi, d.tol);
    crate::error::finite_vector("direction", &d.direction, sim.n())?;
    if d.direction.iter().all(|&x| x == 0.0) {
        return Err(Error::invalid("direction", "must not be zero"));
    }
    check_probe(probe, sim.n())?;
    positive("tol", tol)?;
    crate::error::finite("lo", lo)?;
    crate::error::finite("hi", hi)?;
    if !(hi > lo) || lo < 0.0 {
        return Err(Error::invalid(
            "hi",
            format!("must exceed lo ≥ 0, got lo = {lo}, hi = {hi}"),
        ));
    }
    let start = |a: f64| -> Vec<f64> { d.direction.iter().map(|x| a * x).collect() };
    // Above the flutter speed the equilibrium itself is unstable: every disturbance grows.
    if sim.growth_rate(u)? > 0.0 {
        return Ok(lo);
    }
    // The large cycle's size from the top of the bracket: the largest |w_probe| over the
    // last fifth of the run (0 when the response has decayed).
    let tail_from = 0.8 * opts.t_end;
    let mut tail_max = 0.0f64;
    let small = 1e-3 * hi;
    let mut decayed = false;
    let w_hi = start(hi);
    let run = Simulation::new(u, opts.t_end, &w_hi)
        .t_eval(&[])
        .options(opts.ode)
        .cancel(ctl.cancel);
    let top = match sim.run(&run, &mut |t, w| {
        if t >= tail_from {
            tail_max = tail_max.max(probe.eval(w).abs());
        }
        decayed = w.iter().fold(0.0f64, |m, x| m.max(x.abs())) < small;
        decayed
    }) {
        Ok(_) if decayed => 0.0,
        Ok(_) => tail_max,
        Err(Error::Integration {
            failure: Failure::Diverged { .. } | Failure::NonFinite,
            ..
        }) => f64::INFINITY,
        Err(e) => return Err(e),
    };
    if top == 0.0 {
        return Err(Error::NotFound(format!(
            "at u = {u} the response from hi = {hi} decays: no large LCO to reach"
        )));
    }
    let large = if top.is_finite() {
        0.5 * top
    } else {
        10.0 * hi
    };
    // A response whose every state has fallen below a quarter of a disturbance known to
    // decay is taken to be inside the basin of the equilibrium.
    let small = |a: f64| if a > 0.0 { 0.25 * a } else { 1e-2 * tol };
    let (mut a, mut b) = (lo, hi);
    if lo > 0.0
        && fate(
            sim,
            &classify_run(u, &start(lo), opts, ctl),
            probe,
            large,
            1e-2 * tol,
        )? == Fate::Large
    {
        return Err(Error::NotFound(format!(
            "at u = {u} the response from lo = {lo} already reaches the large LCO"
        )));
    }
    while b - a > tol {
        let mid = 0.5 * (a + b);
        match fate(
            sim,
            &classify_run(u, &start(mid), opts, ctl),
            probe,
            large,
            small(a),
        )? {
            Fate::Large => b = mid,
            Fate::Decays => a = mid,
        }
    }
    Ok(0.5 * (a + b))
}

/// The unstable branch over ū for several disturbances (each bisected on its own), in
/// parallel over ū. A point where the response from `hi` decays (no large LCO, e.g. below
/// the fold) is reported as `None`.
pub fn unstable_branch(
    sim: &dyn Simulator,
    us: &[f64],
    searches: &[Disturbance],
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<Vec<Vec<Option<f64>>>> {
    let done = AtomicUsize::new(0);
    us.par_iter()
        .map(|&u| {
            let row = searches
                .iter()
                .map(|d| match critical_disturbance(sim, u, d, opts, ctl) {
                    Ok(a) => Ok(Some(a)),
                    Err(Error::NotFound(_)) => Ok(None),
                    Err(e) => Err(e),
                })
                .collect::<Result<Vec<_>>>();
            (ctl.progress)(done.fetch_add(1, Ordering::Relaxed) + 1, us.len());
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(t_end: f64, n: usize) -> Vec<f64> {
        (0..=n).map(|k| t_end * k as f64 / n as f64).collect()
    }

    #[test]
    fn sinusoid_has_its_amplitude_and_period() {
        let t = grid(200.0, 20000);
        let y: Vec<f64> = t.iter().map(|&x| 0.3 * (0.5 * x).sin() + 0.1).collect();
        let a = amplitude(&t, &[&y], &AmplitudeOptions::default()).unwrap();
        assert_eq!(a.status, Status::Settled);
        assert!((a.values[0] - 0.3).abs() < 1e-6);
        assert!((a.period - 4.0 * std::f64::consts::PI).abs() < 1e-2);
    }

    /// A sinusoid A sin(ωt + φ) at the aerofoil's LCO frequency (ω ≈ 0.084, period ≈ 75)
    /// sampled every h = 2, 5, 10: settled, with the amplitude within the parabolic
    /// sampling bound 0.0235·A(ωh)⁴ and the period within the same order. (Sample peaks
    /// alone err by up to A(ωh)²/8, 3.6·10⁻³ A at h = 2: heights jitter by more than
    /// settle_tol and the cycle looked unsettled.)
    #[test]
    fn settled_cycles_are_recognised_from_coarse_output() {
        let (amp, w) = (0.2, 0.084);
        for h in [2.0, 5.0, 10.0] {
            let n = (3000.0 / h) as usize;
            let t = grid(n as f64 * h, n);
            let y: Vec<f64> = t
                .iter()
                .map(|&x| amp * (w * x + 0.3).sin() - 0.05)
                .collect();
            let a = amplitude(&t, &[&y], &AmplitudeOptions::default()).unwrap();
            let wh4 = (w * h).powi(4);
            assert_eq!(a.status, Status::Settled, "h = {h}");
            assert!(
                (a.values[0] - amp).abs() <= 0.0235 * amp * wh4,
                "h = {h}: {} vs {amp}",
                a.values[0]
            );
            let period = 2.0 * std::f64::consts::PI / w;
            assert!(
                (a.period - period).abs() < 1e-2 * period * (1.0 + wh4),
                "h = {h}"
            );
        }
    }

    /// Growth by 1 % per two cycles (rate ln(1.01)/(2T)) is not settled at any of these
    /// spacings: the sampling allowance 4·½H(ωh)⁴/40 stays below 0.5 % of H up to ωh = 0.56.
    #[test]
    fn slow_growth_is_unsettled_at_coarse_output() {
        let w = 0.084;
        let period = 2.0 * std::f64::consts::PI / w;
        let rate = 1.01f64.ln() / (2.0 * period);
        for h in [0.5, 2.0, 5.0] {
            let n = (3000.0 / h) as usize;
            let t = grid(n as f64 * h, n);
            let y: Vec<f64> = t
                .iter()
                .map(|&x| 0.1 * (rate * x).exp() * (w * x).sin())
                .collect();
            let a = amplitude(&t, &[&y], &AmplitudeOptions::default()).unwrap();
            assert_eq!(a.status, Status::Unsettled, "h = {h}");
        }
    }

    #[test]
    fn tail_selects_the_analysed_end_of_the_record() {
        // 0.3 sin(t/2) for t < 1000, 0.1 sin(t/2) after: the last quarter sees 0.1 only,
        // a tail of 0.9 reaches back into the 0.3 part.
        let t = grid(2000.0, 20000);
        let y: Vec<f64> = t
            .iter()
            .map(|&x| if x < 1000.0 { 0.3 } else { 0.1 } * (0.5 * x).sin())
            .collect();
        let opts = |tail| AmplitudeOptions {
            tail,
            ..Default::default()
        };
        let last = amplitude(&t, &[&y], &opts(0.25)).unwrap();
        assert!((last.values[0] - 0.1).abs() < 1e-6);
        let most = amplitude(&t, &[&y], &opts(0.9)).unwrap();
        assert!((most.values[0] - 0.3).abs() < 1e-6);
        for bad in [0.0, -0.1, 1.5, f64::NAN] {
            assert!(amplitude(&t, &[&y], &opts(bad)).is_err());
        }
        let mut unsorted = t.clone();
        unsorted.swap(3, 4);
        assert!(amplitude(&unsorted, &[&y], &opts(0.25)).is_err());
    }

    #[test]
    fn decaying_and_growing_signals_are_recognised() {
        let t = grid(2000.0, 200000);
        let d: Vec<f64> = t.iter().map(|&x| (-0.01 * x).exp() * x.sin()).collect();
        let a = amplitude(&t, &[&d], &AmplitudeOptions::default()).unwrap();
        assert_eq!((a.status, a.values[0]), (Status::Decayed, 0.0));
        let g: Vec<f64> = t.iter().map(|&x| (1e-3 * x).exp() * x.sin()).collect();
        let a = amplitude(&t, &[&g], &AmplitudeOptions::default()).unwrap();
        assert_eq!(a.status, Status::Unsettled);
    }
}
