//! Limit-cycle analysis (Sects. 4.2–4.3): amplitudes of a response, the stable LCO branch
//! over ū, and the paper's unstable branch — the smallest initial disturbance whose
//! response ends on the large stable LCO — for the full-order model or any ROM.
//!
//! The amplitude of a signal is half its peak-to-peak value over the settled end of a
//! response; a response that decays has amplitude 0 and one that diverges is reported as
//! such. Sweeps over ū run in parallel (rayon).

use crate::error::{positive, Error, Failure, Result};
use crate::gust::Gust;
use crate::model::{simulate, Output, Residual};
use crate::ode::{Options, Trajectory};
use crate::rom::Rom;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// What a response did by its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    /// Start of the analysed window as a fraction of the record (0.75: the last quarter).
    pub window: f64,
    /// Relative change of successive peak-to-peak values below which the cycle is settled.
    pub settle_tol: f64,
    /// Amplitude, relative to the largest excursion of the record, below which the
    /// response counts as decayed.
    pub decay_tol: f64,
}

impl Default for AmplitudeOptions {
    fn default() -> Self {
        AmplitudeOptions {
            window: 0.75,
            settle_tol: 1e-3,
            decay_tol: 1e-3,
        }
    }
}

/// Cycle heights (max − min between successive maxima) of `y` over indices `from..`.
fn cycles(y: &[f64], from: usize) -> (Vec<usize>, Vec<f64>) {
    let mut peaks = Vec::new();
    for i in from.max(1)..y.len().saturating_sub(1) {
        if y[i] > y[i - 1] && y[i] >= y[i + 1] {
            peaks.push(i);
        }
    }
    let heights = peaks
        .windows(2)
        .map(|p| {
            let seg = &y[p[0]..=p[1]];
            let lo = seg.iter().copied().fold(f64::INFINITY, f64::min);
            y[p[1]].max(y[p[0]]) - lo
        })
        .collect();
    (peaks, heights)
}

/// Amplitudes of `signals` sampled at times `t`.
pub fn amplitude(t: &[f64], signals: &[&[f64]], opts: &AmplitudeOptions) -> Result<Amplitude> {
    if t.len() < 3 {
        return Err(Error::invalid("sol", "needs at least three output times"));
    }
    if signals.iter().any(|s| s.len() != t.len()) {
        return Err(Error::invalid("sol", "signals and times differ in length"));
    }
    if !(opts.window >= 0.0 && opts.window < 1.0) {
        return Err(Error::invalid(
            "window",
            format!("must be in [0, 1), got {}", opts.window),
        ));
    }
    positive("settle_tol", opts.settle_tol)?;
    positive("decay_tol", opts.decay_tol)?;
    let t_from = t[0] + opts.window * (t[t.len() - 1] - t[0]);
    let from = t.partition_point(|&x| x < t_from);
    let half_ptp = |s: &[f64]| {
        let w = &s[from..];
        let (lo, hi) = w
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        0.5 * (hi - lo)
    };
    let mut values: Vec<f64> = signals.iter().map(|s| half_ptp(s)).collect();
    let excursion = |s: &[f64]| s.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let decayed = signals
        .iter()
        .zip(&values)
        .all(|(s, &a)| a <= opts.decay_tol * excursion(s) || a == 0.0);
    let (peaks, heights) = cycles(signals[0], from);
    let period = if peaks.len() >= 2 {
        (t[peaks[peaks.len() - 1]] - t[peaks[0]]) / (peaks.len() - 1) as f64
    } else {
        0.0
    };
    let status = if decayed {
        values.iter_mut().for_each(|v| *v = 0.0);
        Status::Decayed
    } else if heights.len() >= 3 {
        let n = heights.len();
        let last = heights[n - 1];
        let change = (heights[n - 1] - heights[n - 3]).abs() / last.max(1e-300);
        if change < opts.settle_tol {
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
    /// Integrates from `w0` at `u`; `watch(t, w)` sees the full-order state after every
    /// step and ends the run early by returning `true`.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        u: f64,
        t_end: f64,
        w0: &[f64],
        gust: Option<&Gust>,
        t_eval: Option<&[f64]>,
        opts: &Options,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory>;

    /// The largest real part of the spectrum of the linearisation about the equilibrium
    /// at `u`: positive when every disturbance grows.
    fn growth_rate(&self, u: f64) -> Result<f64>;
}

fn largest_real_part(a: faer::MatRef<'_, f64>) -> Result<f64> {
    Ok(crate::eigen::decompose(a)?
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
        u: f64,
        t_end: f64,
        w0: &[f64],
        gust: Option<&Gust>,
        t_eval: Option<&[f64]>,
        opts: &Options,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory> {
        simulate(self.0, u, t_end, w0, gust, t_eval, opts, watch)
    }
    fn growth_rate(&self, u: f64) -> Result<f64> {
        let u = self.0.check_u(u)?;
        largest_real_part(crate::model::jacobian(self.0, u)?.as_ref())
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
        u: f64,
        t_end: f64,
        w0: &[f64],
        gust: Option<&Gust>,
        t_eval: Option<&[f64]>,
        opts: &Options,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory> {
        self.simulate(u, t_end, w0, gust, t_eval, opts, watch)
            .map(|(tr, _)| tr)
    }
    /// From the reduced dynamics' Jacobian at z = 0 in (Re z, Im z), by central
    /// differences (the nonlinear terms are O(|z|³), so a small step gives the linear part).
    fn growth_rate(&self, u: f64) -> Result<f64> {
        use crate::ode::OdeSystem;
        let sys = self.system(u, &vec![0.0; Rom::n(self)], None)?;
        let d = sys.dim();
        let h = 1e-7;
        let (mut yp, mut ym) = (vec![0.0; d], vec![0.0; d]);
        let (mut fp, mut fm) = (vec![0.0; d], vec![0.0; d]);
        let mut a = faer::Mat::zeros(d, d);
        for j in 0..d {
            yp[j] = h;
            ym[j] = -h;
            sys.rhs(0.0, &yp, &mut fp)?;
            sys.rhs(0.0, &ym, &mut fm)?;
            yp[j] = 0.0;
            ym[j] = 0.0;
            for i in 0..d {
                a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        largest_real_part(a.as_ref())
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

/// Progress reporting and cancellation of a sweep.
pub struct Control<'a> {
    /// Called with (points done, total) as points finish.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
    /// When set, running integrations stop with [`Failure::Interrupted`].
    pub cancel: &'a AtomicBool,
}

fn no_progress(_done: usize, _total: usize) {}

/// A cancel flag that is never set.
static NEVER: AtomicBool = AtomicBool::new(false);

impl Default for Control<'static> {
    /// No progress reporting and no cancellation.
    fn default() -> Self {
        Control {
            progress: &no_progress,
            cancel: &NEVER,
        }
    }
}

impl Control<'_> {
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    fn interrupted(&self) -> Error {
        Error::Integration {
            t: 0.0,
            failure: Failure::Interrupted,
        }
    }
}

/// The stable LCO branch: for each ū, the response from `w0` (typically a large initial
/// pitch) and its amplitudes in the `probes` outputs. Points run in parallel; a diverged
/// point has status `Diverged` and infinite amplitudes, without failing the others.
///
/// ```
/// use rom_core::prelude::*;
/// // The supercritical aerofoil (β₃ = 3) beyond its flutter speed 6.2851: an LCO whose
/// // amplitude grows with ū.
/// let af = Aerofoil::new(AerofoilParams { beta3: 3.0, ..Default::default() })?;
/// let rom = Rom::build(&af, 6.2851, &[ModeSelector::Critical], 3, 1, Method::Analytic)?;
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
    let t_eval: Vec<f64> = (0..=steps)
        .map(|k| opts.t_end * k as f64 / steps as f64)
        .collect();
    let done = AtomicUsize::new(0);
    us.par_iter()
        .map(|&u| {
            let r = sim.run(
                u,
                opts.t_end,
                w0,
                None,
                Some(&t_eval),
                &opts.ode,
                &mut |_, _| ctl.cancelled(),
            );
            (ctl.progress)(done.fetch_add(1, Ordering::Relaxed) + 1, us.len());
            match r {
                Ok(tr) => {
                    let sig: Vec<Vec<f64>> = probes
                        .iter()
                        .map(|p| (0..tr.t.len()).map(|k| p.eval(tr.state(k))).collect())
                        .collect();
                    let refs: Vec<&[f64]> = sig.iter().map(|s| s.as_slice()).collect();
                    amplitude(&tr.t, &refs, &opts.amplitude)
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

/// Runs from `w0` until the response is classified. `Large` once |y| (y the probe)
/// exceeds both `large` and 1.25 times its initial value (the response has grown past its
/// start towards the large cycle), or when the largest |y| over the last fifth of the run
/// exceeds `large`; `Decays` once ‖w‖∞ has fallen below `small` (inside the linearly
/// stable basin) or otherwise at the end. Divergence counts as `Large` (there is no
/// bounded cycle above).
#[allow(clippy::too_many_arguments)]
fn fate(
    sim: &dyn Simulator,
    u: f64,
    w0: &[f64],
    probe: &Output,
    large: f64,
    small: f64,
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<Fate> {
    let mut verdict = Fate::Decays;
    let grown = large.max(1.25 * probe.eval(w0).abs());
    let tail_from = 0.8 * opts.t_end;
    let mut tail_max = 0.0f64;
    let r = sim.run(
        u,
        opts.t_end,
        w0,
        None,
        Some(&[]),
        &opts.ode,
        &mut |t, w| {
            if ctl.cancelled() {
                return true;
            }
            let a = probe.eval(w).abs();
            if a > grown {
                verdict = Fate::Large;
                return true;
            }
            if t >= tail_from {
                tail_max = tail_max.max(a);
            }
            w.iter().fold(0.0f64, |m, x| m.max(x.abs())) < small
        },
    );
    if verdict == Fate::Decays && tail_max > large {
        verdict = Fate::Large;
    }
    if ctl.cancelled() {
        return Err(ctl.interrupted());
    }
    match r {
        Ok(_) => Ok(verdict),
        Err(Error::Integration {
            failure: Failure::Interrupted,
            ..
        }) => Ok(verdict),
        Err(Error::Integration {
            failure: Failure::Diverged { .. } | Failure::NonFinite,
            ..
        }) => Ok(Fate::Large),
        Err(e) => Err(e),
    }
}

/// A search for the critical disturbance: initial states a·`direction`, classified by
/// the output `probe` (for the paper's unstable branch: the pitch, all other states zero,
/// measured by the pitch), with a in (lo, `hi`].
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// The initial state per unit a (length n).
    pub direction: Vec<f64>,
    /// The output that tells the large cycle from decay.
    pub probe: Output,
    /// Top of the bracket: the response from hi·direction must reach the large cycle.
    pub hi: f64,
}

impl Disturbance {
    /// The disturbance of state `index` alone, measured by that state.
    pub fn of_state(name: &str, index: usize, n: usize, hi: f64) -> Self {
        let mut direction = vec![0.0; n];
        if index < n {
            direction[index] = 1.0;
        }
        Disturbance {
            direction,
            probe: Output::state(name, index),
            hi,
        }
    }
}

/// The paper's unstable branch at one ū: the smallest a in (`lo`, `d.hi`] for which the
/// response from a·direction ends on the large stable LCO, by bisection to `tol`; a
/// response counts as having reached the large cycle when its |y| (y the probe) exceeds
/// half the amplitude reached from `hi`. Where the equilibrium is linearly unstable (above
/// the flutter speed) every disturbance grows and the result is `lo`.
#[allow(clippy::too_many_arguments)]
pub fn critical_disturbance(
    sim: &dyn Simulator,
    u: f64,
    d: &Disturbance,
    lo: f64,
    tol: f64,
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<f64> {
    let (probe, hi) = (&d.probe, d.hi);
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
    let top = match sim.run(
        u,
        opts.t_end,
        &start(hi),
        None,
        Some(&[]),
        &opts.ode,
        &mut |t, w| {
            if ctl.cancelled() {
                return true;
            }
            if t >= tail_from {
                tail_max = tail_max.max(probe.eval(w).abs());
            }
            decayed = w.iter().fold(0.0f64, |m, x| m.max(x.abs())) < small;
            decayed
        },
    ) {
        Ok(_) => tail_max,
        Err(Error::Integration {
            failure: Failure::Interrupted,
            ..
        }) if !ctl.cancelled() && decayed => 0.0,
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
    if lo > 0.0 && fate(sim, u, &start(lo), probe, large, 1e-2 * tol, opts, ctl)? == Fate::Large {
        return Err(Error::NotFound(format!(
            "at u = {u} the response from lo = {lo} already reaches the large LCO"
        )));
    }
    while b - a > tol {
        let mid = 0.5 * (a + b);
        match fate(sim, u, &start(mid), probe, large, small(a), opts, ctl)? {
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
    lo: f64,
    tol: f64,
    opts: &SweepOptions,
    ctl: &Control<'_>,
) -> Result<Vec<Vec<Option<f64>>>> {
    let done = AtomicUsize::new(0);
    us.par_iter()
        .map(|&u| {
            let row = searches
                .iter()
                .map(
                    |d| match critical_disturbance(sim, u, d, lo, tol, opts, ctl) {
                        Ok(a) => Ok(Some(a)),
                        Err(Error::NotFound(_)) => Ok(None),
                        Err(e) => Err(e),
                    },
                )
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
