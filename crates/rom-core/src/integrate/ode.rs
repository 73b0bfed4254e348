//! The Dormand–Prince 5(4) integrator, one implementation for the full-order model and
//! every reduced-order model.
//!
//! Error control follows `scipy.integrate.solve_ivp(method="RK45")`: the local error
//! estimate e = h Σ Eᵢkᵢ is measured in the root-mean-square norm of eᵢ/(atol + rtol·max(|yᵢ|,
//! |ŷᵢ|)), a step is accepted when that norm is below one, and the next step is scaled by
//! 0.9·norm^(−1/5), limited to [0.2, 10]. The last stage is the first of the next step
//! (FSAL). Output at `t_eval` uses the method's fourth-order continuous extension, so it
//! costs no extra steps or evaluations. Steps end exactly on the system's breakpoints
//! (where an input jumps or kinks), and stages that land on a breakpoint see the input's
//! left limit.
//!
//! An integration is a [`Problem`] (system, start, end, output times, options, progress
//! and cancellation),
//! solved at once ([`Problem::solve`], [`Problem::solve_with`] for events located on the
//! continuous extension and early stops that keep the trajectory) or advanced one accepted
//! step at a time by its [`Stepper`]; both are the same code.

use crate::error::{
    finite, non_negative, positive, try_output_capacity, try_zeros, Error, Failure, Result,
};
use crate::model::{Cancel, Control, SpanProgress};
use std::mem::MaybeUninit;

/// A first-order system ẏ = f(t, y) with real state.
pub trait OdeSystem {
    /// Length of the state.
    fn dim(&self) -> usize;
    /// Writes f(t, y) into `dy`; a failure (of a model's residual) ends the integration
    /// with that error.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()>;
    /// Times where f is not smooth in t; steps end exactly there.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// The norm of a local error estimate `e` between states `y` and `y_new` in which
    /// steps are accepted (below one) and sized: by default scipy's root-mean-square of
    /// eᵢ/(atol + rtol·max(|yᵢ|, |y_newᵢ|)). A system whose state is a change of coordinates
    /// of the quantities of interest may measure the error in those instead.
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        rms_scaled(e, y, y_new, opts)
    }
    /// The Jacobian-vector product ∂f/∂y(t, y)·v into `out`. The default is a central
    /// difference (two right-hand sides) with step h = ε^(1/3)·(1 + ‖y‖∞)/‖v‖∞, which balances
    /// its O(h²) truncation against rounding; a system that knows its derivative overrides it.
    fn jvp(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) -> Result<()> {
        let vn = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if vn == 0.0 {
            out.iter_mut().for_each(|o| *o = 0.0);
            return Ok(());
        }
        let yn = y.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let h = 6e-6 * (1.0 + yn) / vn;
        let mut ys: Vec<f64> = y.iter().zip(v).map(|(a, b)| a + h * b).collect();
        self.rhs(t, &ys, out)?;
        ys.iter_mut()
            .zip(y.iter().zip(v))
            .for_each(|(s, (a, b))| *s = a - h * b);
        let mut fm = vec![0.0; out.len()];
        self.rhs(t, &ys, &mut fm)?;
        out.iter_mut()
            .zip(&fm)
            .for_each(|(o, m)| *o = (*o - m) / (2.0 * h));
        Ok(())
    }
}

/// Integration tolerances and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step allowed.
    pub max_step: f64,
    /// First step; chosen automatically (as scipy's `select_initial_step`) when `None`.
    pub first_step: Option<f64>,
    /// Largest number of accepted plus rejected steps.
    pub max_steps: usize,
    /// Integration fails when any |yᵢ| exceeds this value.
    pub divergence_guard: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: 1e-8,
            atol: 1e-10,
            max_step: f64::INFINITY,
            first_step: None,
            max_steps: 2_000_000,
            divergence_guard: 1e4,
        }
    }
}

impl Options {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<()> {
        positive("rtol", self.rtol)?;
        positive("atol", self.atol)?;
        if !(self.max_step > 0.0) {
            return Err(Error::invalid(
                "max_step",
                format!("must be positive, got {}", self.max_step),
            ));
        }
        if let Some(h) = self.first_step {
            positive("first_step", h)?;
        }
        if self.max_steps == 0 {
            return Err(Error::invalid("max_steps", "must be at least 1"));
        }
        positive("divergence_guard", self.divergence_guard)?;
        Ok(())
    }
}

/// Counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Right-hand-side evaluations.
    pub nfev: usize,
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// A trajectory: times `t` and states `y`, stored time-major (`y[k*n..(k+1)*n]` at `t[k]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Output times.
    pub t: Vec<f64>,
    /// States, time-major.
    pub y: Vec<f64>,
    /// State length.
    pub n: usize,
    /// Counters.
    pub stats: Stats,
    /// The located zeros of the events, in time order.
    pub events: Vec<EventHit>,
    /// How the integration ended.
    pub end: End,
}

impl Trajectory {
    /// The state at output index `k` (`k` < `t.len()`).
    pub fn state(&self, k: usize) -> Result<&[f64]> {
        if k >= self.t.len() {
            return Err(Error::invalid(
                "k",
                format!(
                    "must be below the number of output times {}, got {k}",
                    self.t.len()
                ),
            ));
        }
        self.y
            .get(k * self.n..(k + 1) * self.n)
            .ok_or_else(|| Error::invalid("k", "the trajectory holds fewer states than times"))
    }

    /// Component `i` (`i` < `n`) at every output time.
    pub fn component(&self, i: usize) -> Result<Vec<f64>> {
        if i >= self.n {
            return Err(Error::invalid(
                "i",
                format!("must be below the state length {}, got {i}", self.n),
            ));
        }
        Ok(self.y.iter().skip(i).step_by(self.n).copied().collect())
    }
}

// Dormand–Prince coefficients (Dormand & Prince 1980; as in scipy's RK45).
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// Error weights E = b − b̂ (fifth minus fourth order), including the FSAL stage.
const E: [f64; 7] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];
/// Continuous extension: y(t + xh) = y + h Σₛ kₛ Σⱼ P[s][j] x^(j+1).
const P: [[f64; 4]; 7] = [
    [
        1.0,
        -8048581381.0 / 2820520608.0,
        8663915743.0 / 2820520608.0,
        -12715105075.0 / 11282082432.0,
    ],
    [0.0, 0.0, 0.0, 0.0],
    [
        0.0,
        131558114200.0 / 32700410799.0,
        -68118460800.0 / 10900136933.0,
        87487479700.0 / 32700410799.0,
    ],
    [
        0.0,
        -1754552775.0 / 470086768.0,
        14199869525.0 / 1410260304.0,
        -10690763975.0 / 1880347072.0,
    ],
    [
        0.0,
        127303824393.0 / 49829197408.0,
        -318862633887.0 / 49829197408.0,
        701980252875.0 / 199316789632.0,
    ],
    [
        0.0,
        -282668133.0 / 205662961.0,
        2019193451.0 / 616988883.0,
        -1453857185.0 / 822651844.0,
    ],
    [
        0.0,
        40617522.0 / 29380423.0,
        -110615467.0 / 29380423.0,
        69997945.0 / 29380423.0,
    ],
];

/// tmp = y + h Σ_{j<s} A[s][j] k_j, one pass over the state.
#[inline]
fn stage(tmp: &mut [f64], y: &[f64], k: &[Vec<f64>], s: usize, h: f64) {
    let n = y.len();
    let a: [f64; 6] = A[s].map(|x| h * x);
    let [k0, k1, k2, k3, k4, k5, _] = stage_slices(k, n);
    let tmp = &mut tmp[..n];
    match s {
        1 => (0..n).for_each(|i| tmp[i] = y[i] + a[0] * k0[i]),
        2 => (0..n).for_each(|i| tmp[i] = y[i] + a[0] * k0[i] + a[1] * k1[i]),
        3 => (0..n).for_each(|i| tmp[i] = y[i] + a[0] * k0[i] + a[1] * k1[i] + a[2] * k2[i]),
        4 => (0..n).for_each(|i| {
            tmp[i] = y[i] + a[0] * k0[i] + a[1] * k1[i] + a[2] * k2[i] + a[3] * k3[i]
        }),
        5 => (0..n).for_each(|i| {
            tmp[i] = y[i] + a[0] * k0[i] + a[1] * k1[i] + a[2] * k2[i] + a[3] * k3[i] + a[4] * k4[i]
        }),
        // A[6][1] = 0.
        _ => (0..n).for_each(|i| {
            tmp[i] = y[i] + a[0] * k0[i] + a[2] * k2[i] + a[3] * k3[i] + a[4] * k4[i] + a[5] * k5[i]
        }),
    }
}

/// The seven stage derivatives kₛ of a step, each cut to the state's length n. Always
/// inlined, and written out rather than by `array::from_fn`: left a call, it hides the
/// lengths from the stage loops, which then check bounds at every element instead of
/// being vectorised (a third slower on the aerofoil).
#[inline(always)]
fn stage_slices(k: &[Vec<f64>], n: usize) -> [&[f64]; 7] {
    [
        &k[0][..n],
        &k[1][..n],
        &k[2][..n],
        &k[3][..n],
        &k[4][..n],
        &k[5][..n],
        &k[6][..n],
    ]
}

/// err = h Σ_s E_s k_s (E_1 = 0), one pass over the state.
#[inline]
fn error_estimate(err: &mut [f64], k: &[Vec<f64>], h: f64) {
    let n = err.len();
    let e: [f64; 7] = E.map(|x| h * x);
    let [k0, _, k2, k3, k4, k5, k6] = stage_slices(k, n);
    for i in 0..n {
        err[i] =
            e[0] * k0[i] + e[2] * k2[i] + e[3] * k3[i] + e[4] * k4[i] + e[5] * k5[i] + e[6] * k6[i];
    }
}

/// The coefficients cⱼ = h Σₛ P[s][j] kₛ (j = 0..3, each of length n, in `c`) of the
/// fourth-order continuous extension y(t + xh) = y + h Σₛ bₛ(x) kₛ, bₛ(x) = Σⱼ P[s][j]
/// x^(j+1), written as the polynomial y + x(c₀ + x(c₁ + x(c₂ + x c₃))) in x.
#[inline]
fn dense_coefficients(c: &mut [f64], h: f64, k: &[Vec<f64>]) {
    let n = c.len() / 4;
    let [k0, k1, k2, k3, k4, k5, k6] = stage_slices(k, n);
    for (cj, pj) in c.chunks_exact_mut(n).zip(&P_T) {
        let p = pj.map(|x| h * x);
        for i in 0..n {
            cj[i] = p[0] * k0[i]
                + p[1] * k1[i]
                + p[2] * k2[i]
                + p[3] * k3[i]
                + p[4] * k4[i]
                + p[5] * k5[i]
                + p[6] * k6[i];
        }
    }
}

/// One accepted step's continuous extension: its start t, length h, and [y, c₀, c₁, c₂,
/// c₃] ([`dense_coefficients`]) in `kept`, 5n values.
#[derive(Clone, Copy)]
struct DenseStep {
    t: f64,
    h: f64,
}

/// The rows y(tᵢ), time-major, of one step's extension `d` (5n values: y, c₀ … c₃) at
/// `times`, written into `rows` (n per time). The values depend on the step alone, not on
/// which times share it, and are bit-identical on every x86-64 CPU (see [`horner_rows`]).
fn write_rows(rows: &mut [MaybeUninit<f64>], times: &[f64], s: DenseStep, d: &[f64]) {
    let n = d.len() / 5;
    let (y, c) = d.split_at(n);
    let (c0, c) = c.split_at(n);
    let (c1, c) = c.split_at(n);
    let (c2, c3) = c.split_at(n);
    let c = [c0, c1, c2, c3];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked just above).
        return unsafe { horner_rows_avx(rows, times, s.t, s.h, y, c) };
    }
    horner_rows(rows, times, s.t, s.h, y, c)
}

/// Output values above which a run's long output steps are filled after the run, in
/// parallel (below it the threads would cost more than they save).
const PARALLEL_FILL_VALUES: usize = 1 << 18;
/// Output times a step needs to be filled after the run: its kept extension (5n values)
/// is then at most 5/4 of its output, so keeping it costs at most that in memory.
const PARALLEL_FILL_ROWS: usize = 4;

/// Whether a run of `n` states with `rows` output times fills its output in parallel.
pub(crate) fn fills_in_parallel(rows: usize, n: usize) -> bool {
    rows.saturating_mul(n) >= PARALLEL_FILL_VALUES
}

/// Writes the kept steps' rows into `out` (the spare capacity of the output buffer, rows
/// from 0), in parallel: the steps' row ranges are disjoint, and each value is computed as
/// it would have been during the run.
fn fill_kept(
    out: &mut [MaybeUninit<f64>],
    te: &[f64],
    steps: &[(usize, usize, DenseStep)],
    kept: &[f64],
    n: usize,
) {
    use rayon::prelude::*;
    // Without steps rayon is not touched: off a pool's thread even an empty parallel loop
    // starts rayon's global pool, which a run on the caller's thread must not.
    if steps.is_empty() {
        return;
    }
    let mut jobs = Vec::with_capacity(steps.len());
    let (mut rest, mut at) = (out, 0);
    for (i, &(row, rows, s)) in steps.iter().enumerate() {
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(row * n - at);
        let (mine, tail) = tail.split_at_mut(rows * n);
        jobs.push((
            mine,
            &te[row..row + rows],
            s,
            &kept[i * 5 * n..(i + 1) * 5 * n],
        ));
        (rest, at) = (tail, (row + rows) * n);
    }
    jobs.into_par_iter()
        .with_min_len(8)
        .for_each(|(rows, times, s, d)| write_rows(rows, times, s, d));
}

/// Row k of `rows` = y + x(c₀ + x(c₁ + x(c₂ + x c₃))) at x = (times[k] − t)/h: Horner's
/// rule, 4 multiply-adds per value, each value written once.
#[inline(always)]
fn horner_rows(
    rows: &mut [MaybeUninit<f64>],
    times: &[f64],
    t: f64,
    h: f64,
    y: &[f64],
    [c0, c1, c2, c3]: [&[f64]; 4],
) {
    let n = y.len();
    if n == 0 {
        return;
    }
    // Every slice of length n, so that the loops below need no bounds checks; as many rows
    // as times.
    let (c0, c1, c2, c3) = (&c0[..n], &c1[..n], &c2[..n], &c3[..n]);
    let count = (rows.len() / n).min(times.len());
    let (rows, times) = (&mut rows[..count * n], &times[..count]);
    let value = |i: usize, x: f64| y[i] + x * (c0[i] + x * (c1[i] + x * (c2[i] + x * c3[i])));
    // Four rows at a time: four independent chains of multiply-adds per state, which the
    // CPU overlaps, where one row's chains would wait on each other's latency.
    let mut quads = rows.chunks_exact_mut(4 * n);
    let mut at = times.chunks_exact(4);
    for (block, ts) in (&mut quads).zip(&mut at) {
        let x = [0, 1, 2, 3].map(|k| (ts[k] - t) / h);
        let (r0, rest) = block.split_at_mut(n);
        let (r1, rest) = rest.split_at_mut(n);
        let (r2, r3) = rest.split_at_mut(n);
        for i in 0..n {
            r0[i].write(value(i, x[0]));
            r1[i].write(value(i, x[1]));
            r2[i].write(value(i, x[2]));
            r3[i].write(value(i, x[3]));
        }
    }
    for (row, &ti) in quads
        .into_remainder()
        .chunks_exact_mut(n)
        .zip(at.remainder())
    {
        let x = (ti - t) / h;
        for (i, r) in row.iter_mut().enumerate() {
            r.write(value(i, x));
        }
    }
}

/// [`horner_rows`] compiled for AVX: four lanes instead of SSE2's two, and the same
/// separate multiplies and adds (no fused multiply-add), so the values are bit-identical on
/// every x86-64 CPU.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn horner_rows_avx(
    rows: &mut [MaybeUninit<f64>],
    times: &[f64],
    t: f64,
    h: f64,
    y: &[f64],
    c: [&[f64]; 4],
) {
    horner_rows(rows, times, t, h, y, c)
}

/// [`P`] transposed: `P_T[j][s] = P[s][j]`.
const P_T: [[f64; 7]; 4] = {
    let mut t = [[0.0; 7]; 4];
    let mut s = 0;
    while s < 7 {
        let mut j = 0;
        while j < 4 {
            t[j][s] = P[s][j];
            j += 1;
        }
        s += 1;
    }
    t
};

/// scipy's error norm: RMS of eᵢ/(atol + rtol·max(|yᵢ|, |y_newᵢ|)).
pub fn rms_scaled(e: &[f64], y: &[f64], y_new: &[f64], o: &Options) -> f64 {
    let n = e.len().max(1) as f64;
    let s: f64 = e
        .iter()
        .zip(y.iter().zip(y_new))
        .map(|(e, (a, b))| {
            let q = e / (o.atol + o.rtol * a.abs().max(b.abs()));
            q * q
        })
        .sum();
    (s / n).sqrt()
}

/// Checks an output grid: finite, non-decreasing, within [t0, t_end].
pub fn check_t_eval(t_eval: &[f64], t0: f64, t_end: f64) -> Result<()> {
    let mut prev = f64::NEG_INFINITY;
    for (i, &t) in t_eval.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::invalid(
                "t_eval",
                format!("must be finite, entry {i} is {t}"),
            ));
        }
        if t < prev {
            return Err(Error::invalid(
                "t_eval",
                "must be sorted in increasing order",
            ));
        }
        prev = t;
    }
    if let (Some(&a), Some(&b)) = (t_eval.first(), t_eval.last()) {
        if a < t0 || b > t_end {
            return Err(Error::invalid(
                "t_eval",
                format!("must lie within [{t0}, {t_end}], got [{a}, {b}]"),
            ));
        }
    }
    Ok(())
}

/// An initial-value problem ẏ = f(t, y), y(t₀) = y₀ on [t₀, t_end]: the system, its start,
/// its end, where the solution is wanted and how it is integrated.
///
/// ```
/// use rom_core::integrate::ode::{OdeSystem, Problem};
/// struct Decay;
/// impl OdeSystem for Decay {
///     fn dim(&self) -> usize { 1 }
///     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> rom_core::Result<()> {
///         dy[0] = -y[0];
///         Ok(())
///     }
/// }
/// let t = [0.5, 1.0];
/// let tr = Problem::new(&Decay, &[1.0], 1.0).t_eval(&t).solve()?;
/// assert!((tr.state(1)?[0] - (-1f64).exp()).abs() < 1e-8);
/// # Ok::<(), rom_core::Error>(())
/// ```
pub struct Problem<'a, S: ?Sized> {
    /// The system f.
    pub system: &'a S,
    /// Initial time t₀.
    pub t0: f64,
    /// Initial state y₀.
    pub y0: &'a [f64],
    /// Final time.
    pub t_end: f64,
    /// Output times (sorted, within [t₀, t_end]); `None`: t₀ and every accepted step.
    pub t_eval: Option<&'a [f64]>,
    /// Tolerances and limits.
    pub options: Options,
    /// Progress through [t₀, t_end] (see [`Problem::control`]) and cancellation: when the
    /// flag is set, the integration ends with [`Failure::Interrupted`].
    pub control: Control<'a>,
}

impl<S: ?Sized> Clone for Problem<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: ?Sized> Copy for Problem<'_, S> {}

impl<'a, S: OdeSystem + ?Sized> Problem<'a, S> {
    /// ẏ = f(t, y) from y(0) = `y0` to `t_end`, output at every step, default options.
    pub fn new(system: &'a S, y0: &'a [f64], t_end: f64) -> Self {
        Problem {
            system,
            t0: 0.0,
            y0,
            t_end,
            t_eval: None,
            options: Options::default(),
            control: Control::default(),
        }
    }
    /// Starts at `t0` instead of 0.
    pub fn t0(self, t0: f64) -> Self {
        Problem { t0, ..self }
    }
    /// Output at `t_eval` only.
    pub fn t_eval(self, t_eval: &'a [f64]) -> Self {
        Problem {
            t_eval: Some(t_eval),
            ..self
        }
    }
    /// Integrates with `options`.
    pub fn options(self, options: Options) -> Self {
        Problem { options, ..self }
    }
    /// Ends with [`Failure::Interrupted`] once `flag` is set (polled after every step).
    pub fn cancel(self, flag: &'a Cancel<'a>) -> Self {
        self.control(Control {
            cancel: flag,
            ..self.control
        })
    }
    /// Reports progress to `control` as (percent of [t₀, t_end] done, 100), after the
    /// steps that complete another percent, and ends with [`Failure::Interrupted`] once
    /// its flag is set (polled after every step).
    pub fn control(self, control: Control<'a>) -> Self {
        Problem { control, ..self }
    }

    /// A stepper positioned at (t₀, y₀), for stepping one accepted step at a time.
    pub fn stepper(&self) -> Result<Stepper<'a, S>> {
        if let Some(te) = self.t_eval {
            check_t_eval(te, self.t0, self.t_end)?;
        }
        Stepper::new(self.system, self.t0, self.y0, self.t_end, self.options)
    }

    /// Integrates to `t_end` (see [`Problem::solve_with`]).
    pub fn solve(&self) -> Result<Trajectory> {
        self.solve_with(&[], &mut |_, _| false)
    }

    /// Integrates to `t_end`, or until a terminal event or `watch`. After every accepted
    /// step each event's g is evaluated; a sign change in its direction is located on the
    /// continuous extension (Illinois false position to a few ulps of t) and recorded; a
    /// terminal one ends the trajectory there ([`End::Event`]). Then `watch(t, y)` sees the
    /// step's end and ends the trajectory there by returning `true` ([`End::Stopped`]).
    /// Either way the trajectory computed so far is returned.
    pub fn solve_with(
        &self,
        events: &[Event<'_>],
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Trajectory> {
        let mut st = self.stepper()?;
        let n = st.y.len();
        let t_eval = self.t_eval;
        let rows = t_eval.map_or(0, <[f64]>::len);
        let mut out = Trajectory {
            t: try_output_capacity(rows, "the output times")?,
            y: try_output_capacity(rows.saturating_mul(n), "the output states")?,
            n,
            stats: Stats::default(),
            events: Vec::new(),
            end: End::Completed,
        };
        let te_idx = push_initial_rows(&mut out, t_eval, st.t, &st.y);
        let parallel = fills_in_parallel(rows, n);
        let mut eval_rows = t_eval.map(|te| EvalRows::new(te, te_idx, parallel));
        let mut g_prev = Event::initial_values(events, st.t, &st.y)?;
        let mut progress = SpanProgress::new(self.t0, self.t_end);
        while st.step()? {
            // A terminal event cuts the step at its time.
            let StepEvents {
                hits,
                terminal: stop,
            } = step_events(
                events,
                &mut g_prev,
                (st.t_prev, st.t),
                &st.y,
                &mut |c, y| st.interpolate(c, y),
            )?;
            out.events.extend(hits);
            let (t_stop, end) = match stop {
                Some((i, tc)) => (tc, End::Event(i)),
                None => (st.t, End::Completed),
            };
            match &mut eval_rows {
                Some(eval_rows) => eval_rows.write_step(&st, &mut out, t_stop)?,
                None => st.push_step_row(&mut out, t_stop)?,
            }
            if let Some(end) = self.run_end(end, &st, watch)? {
                out.end = end;
                break;
            }
            progress.reach(&self.control, st.t);
        }
        if let Some(eval_rows) = eval_rows {
            eval_rows.finish(&mut out);
        }
        out.stats = st.stats;
        Ok(out)
    }

    /// After a step's output: how the run ends there, if it does — at a terminal event
    /// (`end`), or where `watch(t, y)` asks to stop ([`End::Stopped`]); fails with
    /// [`Failure::Interrupted`] when the cancel flag is set (checked in between).
    fn run_end(
        &self,
        end: End,
        st: &Stepper<'_, S>,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<Option<End>> {
        if end != End::Completed {
            return Ok(Some(end));
        }
        self.control.check_at(st.t)?;
        if watch(st.t, &st.y) {
            return Ok(Some(End::Stopped));
        }
        Ok(None)
    }
}

/// The output at t₀ (the time `t`, state `y`): one row without `t_eval`, else a row for each
/// leading `t_eval` time equal to t₀. Returns the index of the first `t_eval` time left.
fn push_initial_rows(out: &mut Trajectory, t_eval: Option<&[f64]>, t: f64, y: &[f64]) -> usize {
    let mut te_idx = 0;
    match t_eval {
        None => {
            out.t.push(t);
            out.y.extend_from_slice(y);
        }
        Some(te) => {
            while te_idx < te.len() && te[te_idx] == t {
                out.t.push(t);
                out.y.extend_from_slice(y);
                te_idx += 1;
            }
        }
    }
    te_idx
}

/// The output at the times `t_eval`. Rows after the first `base` are written in place into
/// the output buffer reserved for all of `t_eval`; a long output keeps its steps with
/// several rows for a parallel fill after the run (see PARALLEL_FILL_VALUES).
struct EvalRows<'t> {
    te: &'t [f64],
    /// The next time of `te` to write.
    te_idx: usize,
    /// The rows written before the first step (at t₀).
    base: usize,
    /// Whether steps with at least PARALLEL_FILL_ROWS rows are kept for the parallel fill.
    parallel: bool,
    /// The kept steps' extensions, 5n values each.
    kept: Vec<f64>,
    /// The kept steps: first row (counted from `base`), number of rows, step.
    kept_steps: Vec<(usize, usize, DenseStep)>,
    /// One step's extension, for the rows written during the run.
    scratch: Vec<f64>,
}

impl<'t> EvalRows<'t> {
    /// Output at `te` from index `te_idx` on, the rows before it already written.
    fn new(te: &'t [f64], te_idx: usize, parallel: bool) -> Self {
        EvalRows {
            te,
            te_idx,
            base: te_idx,
            parallel,
            kept: Vec::new(),
            kept_steps: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The rows y(tᵢ) of the times tᵢ ≤ `t_stop` in the stepper's last step, on its
    /// continuous extension: written in place now, or the step kept for the parallel fill;
    /// their times are appended to `out.t` either way.
    fn write_step<S: OdeSystem + ?Sized>(
        &mut self,
        st: &Stepper<'_, S>,
        out: &mut Trajectory,
        t_stop: f64,
    ) -> Result<()> {
        let (te, te_idx, base, n) = (self.te, self.te_idx, self.base, out.n);
        // A forward scan, not a bisection: the step's times follow te_idx in
        // memory, and a bisection of a long grid misses the cache every step.
        let stop = te[te_idx..]
            .iter()
            .position(|&s| s > t_stop)
            .map_or(te.len(), |k| te_idx + k);
        if stop > te_idx {
            if self.parallel && stop - te_idx >= PARALLEL_FILL_ROWS {
                let kept = &mut self.kept;
                kept.try_reserve(5 * n).map_err(|_| Error::OutOfMemory {
                    what: "the output steps".into(),
                    bytes: (kept.len() + 5 * n) * 8,
                })?;
                self.kept_steps
                    .push((te_idx - base, stop - te_idx, st.keep_dense(kept)));
            } else {
                self.scratch.clear();
                let s = st.keep_dense(&mut self.scratch);
                let rows = &mut out.y.spare_capacity_mut()[(te_idx - base) * n..];
                write_rows(
                    &mut rows[..(stop - te_idx) * n],
                    &te[te_idx..stop],
                    s,
                    &self.scratch,
                );
            }
            out.t.extend_from_slice(&te[te_idx..stop]);
            self.te_idx = stop;
        }
        Ok(())
    }

    /// Fills the kept steps' rows ([`fill_kept`]) and sets the output's length to the rows
    /// of `t_eval` reached.
    fn finish(self, out: &mut Trajectory) {
        let n = out.n;
        fill_kept(
            out.y.spare_capacity_mut(),
            &self.te[self.base..],
            &self.kept_steps,
            &self.kept,
            n,
        );
        // SAFETY: every row of t_eval[base..te_idx] was written, in place during the run
        // or by fill_kept, and the buffer was reserved for all of t_eval.
        unsafe { out.y.set_len(self.te_idx * n) };
    }
}

/// An event function g(t, y).
pub type EventFn<'a> = &'a (dyn Fn(f64, &[f64]) -> f64 + Sync + 'a);

/// A scalar function g(t, y) whose zeros are located during an integration (as scipy's
/// `solve_ivp` events). A value that is not finite ends the run with an
/// [`Error::InvalidArgument`] naming `events[i]`: on which side of zero it lies is unknown.
#[derive(Clone, Copy)]
pub struct Event<'a> {
    /// g(t, y).
    pub g: EventFn<'a>,
    /// Which sign changes count.
    pub direction: Direction,
    /// Whether the integration ends at the first zero.
    pub terminal: bool,
}

impl<'a> Event<'a> {
    /// g(t, y) of the event with index `i`; an error naming it when the value is not finite.
    fn value(&self, i: usize, t: f64, y: &[f64]) -> Result<f64> {
        let g = (self.g)(t, y);
        if g.is_finite() {
            return Ok(g);
        }
        Err(Error::invalid(
            format!("events[{i}]"),
            format!("returned {g} at t = {t}; it must be finite"),
        ))
    }

    /// The events' values at the start (t, y) of a run.
    pub(crate) fn initial_values(events: &[Event<'_>], t: f64, y: &[f64]) -> Result<Vec<f64>> {
        events
            .iter()
            .enumerate()
            .map(|(i, e)| e.value(i, t, y))
            .collect()
    }

    /// A non-terminal event at the zeros of `g` crossed in `direction`.
    pub fn new(g: EventFn<'a>, direction: Direction) -> Self {
        Event {
            g,
            direction,
            terminal: false,
        }
    }
    /// The same event, ending the integration at its first zero.
    pub fn terminal(self) -> Self {
        Event {
            terminal: true,
            ..self
        }
    }
}

impl std::fmt::Debug for Event<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Event")
            .field("direction", &self.direction)
            .field("terminal", &self.terminal)
            .finish_non_exhaustive()
    }
}

/// The events' zeros found in one step.
pub(crate) struct StepEvents {
    /// In time order, none after the terminal one.
    pub hits: Vec<EventHit>,
    /// The first terminal event's index and time: the run ends there.
    pub terminal: Option<(usize, f64)>,
}

/// The events' zeros in the step (t₀, t₁] that ended at `y`: `g_prev` holds each g at t₀
/// and is moved on to t₁; a sign change in the event's direction is located on the step's
/// continuous extension `interpolate` (Illinois false position to a few ulps of t).
pub(crate) fn step_events(
    events: &[Event<'_>],
    g_prev: &mut [f64],
    (t0, t1): (f64, f64),
    y: &[f64],
    interpolate: &mut dyn FnMut(f64, &mut [f64]) -> Result<()>,
) -> Result<StepEvents> {
    let mut hits = Vec::new();
    let mut stop: Option<(usize, f64)> = None;
    for (i, e) in events.iter().enumerate() {
        let g = e.value(i, t1, y)?;
        if e.direction.crosses(g_prev[i], g) {
            let (tc, yc) = locate_zero(i, e, (t0, g_prev[i]), (t1, g), y.len(), interpolate)?;
            if stop.is_none_or(|(_, ts)| tc <= ts) {
                hits.push(EventHit {
                    event: i,
                    t: tc,
                    y: yc,
                });
                if e.terminal {
                    stop = Some((i, tc));
                }
            }
        }
        g_prev[i] = g;
    }
    hits.sort_by(|a, b| a.t.total_cmp(&b.t));
    if let Some((_, ts)) = stop {
        hits.retain(|h| h.t <= ts);
    }
    Ok(StepEvents {
        hits,
        terminal: stop,
    })
}

/// The zero of event `i` (`e`) in (a, b), where its g changes sign from g_a to g_b, by
/// Illinois false position on the interpolant: the time and the state there.
fn locate_zero(
    i: usize,
    e: &Event<'_>,
    (mut a, mut ga): (f64, f64),
    (mut b, mut gb): (f64, f64),
    n: usize,
    interpolate: &mut dyn FnMut(f64, &mut [f64]) -> Result<()>,
) -> Result<(f64, Vec<f64>)> {
    let mut y = vec![0.0; n];
    let mut side = 0i8;
    for _ in 0..100 {
        if b - a <= 4.0 * f64::EPSILON * b.abs().max(a.abs()).max(f64::MIN_POSITIVE) {
            break;
        }
        let mut c = b - gb * (b - a) / (gb - ga);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        interpolate(c, &mut y)?;
        let gc = e.value(i, c, &y)?;
        if gc == 0.0 {
            return Ok((c, y));
        }
        if (gc < 0.0) == (ga < 0.0) {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    interpolate(b, &mut y)?;
    Ok((b, y))
}

/// The sign changes of an event function that count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From negative to non-negative.
    Rising,
    /// From positive to non-positive.
    Falling,
    /// Either.
    Either,
}

impl Direction {
    fn crosses(self, before: f64, after: f64) -> bool {
        let rising = before < 0.0 && after >= 0.0;
        let falling = before > 0.0 && after <= 0.0;
        match self {
            Direction::Rising => rising,
            Direction::Falling => falling,
            Direction::Either => rising || falling,
        }
    }
}

/// A located zero of an event function.
#[derive(Debug, Clone, PartialEq)]
pub struct EventHit {
    /// Index of the event in the list passed to [`Problem::solve_with`].
    pub event: usize,
    /// Its time.
    pub t: f64,
    /// The state there.
    pub y: Vec<f64>,
}

/// How an integration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum End {
    /// At `t_end`.
    #[default]
    Completed,
    /// At a terminal event (its index).
    Event(usize),
    /// Where the watch asked to stop.
    Stopped,
}

/// The Dormand–Prince method advanced one accepted step at a time; between steps the last
/// step's continuous extension gives the solution anywhere in it.
pub struct Stepper<'a, S: ?Sized> {
    sys: &'a S,
    opts: Options,
    t_end: f64,
    /// Breakpoints after t₀, ending with t_end.
    bps: Vec<f64>,
    next_bp: usize,
    t: f64,
    y: Vec<f64>,
    /// Start of the last accepted step and its state (for the continuous extension).
    t_prev: f64,
    y_prev: Vec<f64>,
    /// Stage derivatives of the last accepted step.
    k: Vec<Vec<f64>>,
    tmp: Vec<f64>,
    err: Vec<f64>,
    h_abs: f64,
    /// Whether the last step ended on a breakpoint (the next starts from the right limit).
    restart: bool,
    started: bool,
    attempts: usize,
    stats: Stats,
}

impl<'a, S: OdeSystem + ?Sized> Stepper<'a, S> {
    /// A stepper for ẏ = f(t, y) positioned at (`t0`, `y0`), ending at `t_end`; it keeps its
    /// own copy of y₀ and borrows only the system.
    pub fn new(sys: &'a S, t0: f64, y0: &[f64], t_end: f64, opts: Options) -> Result<Self> {
        opts.validate()?;
        let n = sys.dim();
        finite("t0", t0)?;
        finite("t_end", t_end)?;
        non_negative("t_end - t0", t_end - t0)?;
        crate::error::finite_vector("y0", y0, n)?;
        // A start beyond the divergence guard fails as its first step would, before the
        // system is evaluated where its terms may overflow.
        let big = y0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if big > opts.divergence_guard {
            return Err(Error::Integration {
                t: t0,
                failure: Failure::Diverged {
                    norm: big,
                    guard: opts.divergence_guard,
                },
            });
        }
        let mut bps: Vec<f64> = sys
            .breakpoints()
            .into_iter()
            .filter(|&b| b > t0 && b < t_end)
            .collect();
        bps.sort_by(f64::total_cmp);
        bps.dedup();
        bps.push(t_end);
        Ok(Stepper {
            sys,
            opts,
            t_end,
            bps,
            next_bp: 0,
            t: t0,
            y: y0.to_vec(),
            t_prev: t0,
            y_prev: y0.to_vec(),
            k: (0..7)
                .map(|_| try_zeros(n, "the integrator's stages"))
                .collect::<Result<_>>()?,
            tmp: try_zeros(n, "the integrator's stage state")?,
            err: try_zeros(n, "the integrator's error estimate")?,
            h_abs: 0.0,
            restart: false,
            started: false,
            attempts: 0,
            stats: Stats::default(),
        })
    }

    /// The current time.
    pub fn t(&self) -> f64 {
        self.t
    }
    /// The current state.
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }
    /// The interval (t_prev, t] of the last accepted step.
    pub fn last_step(&self) -> (f64, f64) {
        (self.t_prev, self.t)
    }

    /// f at the current point, failing on a non-finite value.
    fn restart_derivative(&mut self) -> Result<()> {
        self.sys.rhs(self.t, &self.y, &mut self.k[0])?;
        self.stats.nfev += 1;
        if self.k[0].iter().any(|v| !v.is_finite()) {
            return Err(Error::Integration {
                t: self.t,
                failure: Failure::NonFinite,
            });
        }
        Ok(())
    }

    /// Takes one accepted step; `Ok(false)` once t_end has been reached.
    pub fn step(&mut self) -> Result<bool> {
        if !self.begin_step()? {
            return Ok(false);
        }
        let t = self.t;
        let bound = self.bps[self.next_bp];
        let min_step = 10.0 * (t.next_up() - t);
        let mut h_abs = self.h_abs.min(self.opts.max_step).max(min_step);
        let mut rejected = false;
        loop {
            self.count_attempt(t, h_abs, min_step)?;
            let (t_new, h, hits_bound, norm) = self.trial_step(t, h_abs, bound)?;
            h_abs = h;
            if !norm.is_finite() || self.y_prev.iter().any(|v| !v.is_finite()) {
                // A non-finite trial state: shrink the step; fail if it cannot shrink.
                self.stats.rejected += 1;
                rejected = true;
                h_abs *= 0.2;
                if h_abs < min_step {
                    return Err(Error::Integration {
                        t,
                        failure: Failure::NonFinite,
                    });
                }
                continue;
            }
            if norm < 1.0 {
                let factor = step_factor(norm, rejected);
                self.accept(t, t_new, hits_bound, h_abs, factor)?;
                return Ok(true);
            }
            self.stats.rejected += 1;
            rejected = true;
            h_abs *= (0.9 * norm.powf(-0.2)).max(0.2);
        }
    }

    /// Readies the next step at (t, y), k₀ = f(t, y): on the first, f(t₀, y₀) and the
    /// first step size (`first_step` or [`initial_step`]'s estimate, at most `max_step`);
    /// after a breakpoint, f at its right limit; else the last step's last stage (first same
    /// as last). `Ok(false)` once t_end has been reached.
    fn begin_step(&mut self) -> Result<bool> {
        if !self.started {
            self.started = true;
            if self.t_end == self.t {
                return Ok(false);
            }
            self.restart_derivative()?;
            self.h_abs = match self.opts.first_step {
                Some(h) => h,
                None => {
                    let (tmp, y_new) = (&mut self.tmp, &mut self.y_prev);
                    let h = initial_step(
                        self.sys, self.t, &self.y, &self.k[0], &self.opts, tmp, y_new,
                    )?;
                    self.stats.nfev += 1;
                    h
                }
            }
            .min(self.opts.max_step);
        } else if self.t >= self.t_end {
            return Ok(false);
        } else if self.restart {
            // The input may jump at the breakpoint: restart from the right limit.
            self.restart_derivative()?;
        } else {
            // First same as last.
            self.k.swap(0, 6);
        }
        Ok(true)
    }

    /// Counts an attempted step from `t` of size `h_abs`; fails when the size has fallen
    /// below `min_step` (ten ulps of t) or the attempts exceed `max_steps`.
    fn count_attempt(&mut self, t: f64, h_abs: f64, min_step: f64) -> Result<()> {
        if h_abs < min_step {
            return Err(Error::Integration {
                t,
                failure: Failure::StepUnderflow { h: h_abs },
            });
        }
        self.attempts += 1;
        if self.attempts > self.opts.max_steps {
            return Err(Error::Integration {
                t,
                failure: Failure::StepLimit {
                    steps: self.opts.max_steps,
                },
            });
        }
        Ok(())
    }

    /// One trial step from (t, y) of size `h_abs`, cut to end on the next breakpoint `bound`:
    /// the stages k₁ … k₆, the trial state ŷ (the last stage's argument) in `y_prev`, the
    /// error estimate e = h Σ Eᵢkᵢ in `err`. Returns its end t_new, its size h = t_new − t,
    /// whether it ends on `bound`, and the error norm of e.
    fn trial_step(&mut self, t: f64, h_abs: f64, bound: f64) -> Result<(f64, f64, bool, f64)> {
        let sys = self.sys;
        let mut t_new = t + h_abs;
        let hits_bound = t_new >= bound;
        if hits_bound {
            t_new = bound;
        }
        let h = t_new - t;
        // Stages at a breakpoint see the input's left limit.
        let stage_cap = if hits_bound { bound.next_down() } else { t_new };
        for s in 1..7 {
            stage(&mut self.tmp, &self.y, &self.k, s, h);
            let ts = (t + C[s] * h).min(stage_cap);
            if s == 6 {
                self.y_prev.copy_from_slice(&self.tmp);
            }
            sys.rhs(ts, &self.tmp, &mut self.k[s])?;
        }
        self.stats.nfev += 6;
        error_estimate(&mut self.err, &self.k, h);
        let norm = sys.error_norm(&self.err, &self.y, &self.y_prev, &self.opts);
        Ok((t_new, h, hits_bound, norm))
    }

    /// Accepts the trial step (t, t_new] of size `h_abs` (its state in `y_prev`): it becomes
    /// the last step, a breakpoint it ends on is passed, and the next step size is
    /// h_abs·`factor`. Fails when the new state's largest |yᵢ| exceeds the divergence guard.
    fn accept(
        &mut self,
        t: f64,
        t_new: f64,
        hits_bound: bool,
        h_abs: f64,
        factor: f64,
    ) -> Result<()> {
        self.stats.accepted += 1;
        self.t_prev = t;
        self.t = t_new;
        std::mem::swap(&mut self.y, &mut self.y_prev);
        self.restart = hits_bound;
        if hits_bound {
            self.next_bp = (self.next_bp + 1).min(self.bps.len() - 1);
        }
        self.h_abs = h_abs * factor;
        let big = self.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if big > self.opts.divergence_guard {
            return Err(Error::Integration {
                t: t_new,
                failure: Failure::Diverged {
                    norm: big,
                    guard: self.opts.divergence_guard,
                },
            });
        }
        Ok(())
    }

    /// The output row of the last step without `t_eval`: its end state, or the state at
    /// `t_stop` on its continuous extension when a terminal event cut the step there.
    fn push_step_row(&self, out: &mut Trajectory, t_stop: f64) -> Result<()> {
        if t_stop < self.t {
            let start = out.y.len();
            out.y.resize(start + self.y.len(), 0.0);
            self.interpolate(t_stop, &mut out.y[start..])?;
            out.t.push(t_stop);
        } else {
            out.t.push(self.t);
            out.y.extend_from_slice(&self.y);
        }
        Ok(())
    }

    /// Appends y(tᵢ) for times tᵢ in the last step (t_prev, t] to `out`, time-major.
    pub fn interpolate_into(&self, times: &[f64], out: &mut Vec<f64>) {
        let mut d = Vec::with_capacity(5 * self.y.len());
        let s = self.keep_dense(&mut d);
        let (start, len) = (out.len(), times.len() * self.y.len());
        out.reserve(len);
        write_rows(&mut out.spare_capacity_mut()[..len], times, s, &d);
        // SAFETY: write_rows wrote all `len` values after `start`.
        unsafe { out.set_len(start + len) };
    }

    /// Appends the last step's extension [y, c₀ … c₃] (5n values) to `kept`.
    fn keep_dense(&self, kept: &mut Vec<f64>) -> DenseStep {
        let (n, start, h) = (self.y.len(), kept.len(), self.t - self.t_prev);
        kept.extend_from_slice(&self.y_prev);
        kept.resize(start + 5 * n, 0.0);
        dense_coefficients(&mut kept[start + n..], h, &self.k);
        DenseStep { t: self.t_prev, h }
    }

    /// y(`t`) into `out`, for `t` within the last step [t_prev, t].
    pub fn interpolate(&self, t: f64, out: &mut [f64]) -> Result<()> {
        if !(self.t_prev..=self.t).contains(&t) {
            return Err(Error::invalid(
                "t",
                format!(
                    "must lie in the last step [{}, {}], got {t}",
                    self.t_prev, self.t
                ),
            ));
        }
        let n = self.y.len();
        if out.len() != n {
            return Err(Error::invalid(
                "out",
                format!("must have length {n}, got {}", out.len()),
            ));
        }
        if t == self.t {
            out.copy_from_slice(&self.y);
            return Ok(());
        }
        let mut row = Vec::with_capacity(n);
        self.interpolate_into(&[t], &mut row);
        out.copy_from_slice(&row);
        Ok(())
    }
}

/// The step-size factor after a step accepted with error norm `norm` < 1: 0.9·norm^(−1/5),
/// at most 10 (10 for a zero norm), and at most 1 when the step was rejected before.
fn step_factor(norm: f64, rejected: bool) -> f64 {
    let mut factor = if norm == 0.0 {
        10.0
    } else {
        (0.9 * norm.powf(-0.2)).min(10.0)
    };
    if rejected {
        factor = factor.min(1.0);
    }
    factor
}

/// The first step of scipy's `select_initial_step` (Hairer, Nørsett & Wanner, II.4).
fn initial_step<S: OdeSystem + ?Sized>(
    sys: &S,
    t: f64,
    y: &[f64],
    f0: &[f64],
    o: &Options,
    y1: &mut [f64],
    f1: &mut [f64],
) -> Result<f64> {
    let n = y.len().max(1) as f64;
    let scale = |i: usize| o.atol + y[i].abs() * o.rtol;
    let norm =
        |v: &dyn Fn(usize) -> f64| ((0..y.len()).map(|i| v(i).powi(2)).sum::<f64>() / n).sqrt();
    let d0 = norm(&|i| y[i] / scale(i));
    let d1 = norm(&|i| f0[i] / scale(i));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    for i in 0..y.len() {
        y1[i] = y[i] + h0 * f0[i];
    }
    sys.rhs(t + h0, y1, f1)?;
    let d2 = norm(&|i| (f1[i] - f0[i]) / scale(i)) / h0;
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    let h = (100.0 * h0).min(h1);
    Ok(if h.is_finite() && h > 0.0 { h } else { 1e-6 })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẏ = λ y with a rotation: y = e^{σt}(cos ωt, sin ωt).
    struct Spiral;
    impl OdeSystem for Spiral {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = -0.1 * y[0] - 2.0 * y[1];
            dy[1] = 2.0 * y[0] - 0.1 * y[1];
            Ok(())
        }
    }

    #[test]
    fn reaches_end_and_counts_fsal_evaluations() {
        let tr = Problem::new(&Spiral, &[1.0, 0.0], 10.0).solve().unwrap();
        assert_eq!(*tr.t.last().unwrap(), 10.0);
        assert_eq!(tr.end, End::Completed);
        // 1 initial + 1 for the initial step + 6 per attempted step.
        let attempts = tr.stats.accepted + tr.stats.rejected;
        assert_eq!(tr.stats.nfev, 2 + 6 * attempts);
        let y = tr.state(tr.t.len() - 1).unwrap();
        let exact = [(-1.0f64).exp() * 20f64.cos(), (-1.0f64).exp() * 20f64.sin()];
        assert!((y[0] - exact[0]).abs() < 1e-7 && (y[1] - exact[1]).abs() < 1e-7);
    }

    /// Expected: each value is y + x(c₀ + x(c₁ + x(c₂ + x c₃))) evaluated as written, the same
    /// bits whether its row is computed in a block of four rows or on its own, and with
    /// more rows than times only as many rows as times written.
    #[test]
    fn dense_rows_are_the_same_numbers_in_blocks_and_alone() {
        let n = 3;
        let d: Vec<f64> = (0..5 * n)
            .map(|i| ((i * 7919) % 101) as f64 / 37.0 - 1.3)
            .collect();
        let (t, h) = (0.3, 0.7);
        let times = [0.31, 0.45, 0.52, 0.6, 0.71, 0.83, 0.99];
        let step = DenseStep { t, h };
        let mut all = vec![MaybeUninit::new(f64::NAN); times.len() * n];
        write_rows(&mut all, &times, step, &d);
        for (k, &tk) in times.iter().enumerate() {
            let mut one = vec![MaybeUninit::new(f64::NAN); n];
            write_rows(&mut one, &[tk], step, &d);
            let x = (tk - t) / h;
            for i in 0..n {
                let c = |j: usize| d[(j + 1) * n + i];
                let expected = d[i] + x * (c(0) + x * (c(1) + x * (c(2) + x * c(3))));
                // SAFETY: every entry was initialised above (NaN or written).
                let (a, b) = unsafe { (all[k * n + i].assume_init(), one[i].assume_init()) };
                assert_eq!(a.to_bits(), expected.to_bits(), "row {k}, state {i}");
                assert_eq!(b.to_bits(), expected.to_bits(), "row {k} alone, state {i}");
            }
        }
        let mut longer = vec![MaybeUninit::new(f64::NAN); (times.len() + 2) * n];
        write_rows(&mut longer, &times, step, &d);
        // SAFETY: as above.
        assert!(longer[times.len() * n..]
            .iter()
            .all(|v| unsafe { v.assume_init() }.is_nan()));
    }

    #[test]
    fn rejects_unsorted_t_eval_and_bad_tolerances() {
        let y0 = [1.0, 0.0];
        let p = Problem::new(&Spiral, &y0, 1.0);
        assert!(p.t_eval(&[0.5, 0.2]).solve().is_err());
        let bad = Options {
            rtol: 0.0,
            ..Options::default()
        };
        assert!(p.options(bad).solve().is_err());
    }

    #[test]
    fn stepping_by_hand_matches_solve() {
        // The stepper is the integrator: the same steps, bit for bit.
        let y0 = [1.0, 0.0];
        let p = Problem::new(&Spiral, &y0, 5.0);
        let tr = p.solve().unwrap();
        let mut st = p.stepper().unwrap();
        let mut k = 0;
        while st.step().unwrap() {
            k += 1;
            assert_eq!(st.t(), tr.t[k]);
            assert_eq!(st.y(), tr.state(k).unwrap());
        }
        assert_eq!(k + 1, tr.t.len());
        assert_eq!(st.stats(), tr.stats);
    }

    #[test]
    fn a_stepper_keeps_its_own_initial_state() {
        // Built from a y₀ that is gone before the first step (it compiles only because the
        // stepper borrows nothing but the system), it takes the same steps as `solve`.
        let mut st = {
            let y0 = vec![1.0, 0.0];
            Stepper::new(&Spiral, 0.0, &y0, 5.0, Options::default()).unwrap()
        };
        let tr = Problem::new(&Spiral, &[1.0, 0.0], 5.0).solve().unwrap();
        let mut k = 0;
        while st.step().unwrap() {
            k += 1;
            assert_eq!(st.y(), tr.state(k).unwrap());
        }
        assert_eq!(k + 1, tr.t.len());
    }

    #[test]
    fn events_are_located_on_the_continuous_extension() {
        // y₂ = e^{-0.1t} sin 2t vanishes at t = kπ/2; rising (y₁ > 0) at t = kπ.
        let y0 = [1.0, 0.0];
        let o = Options {
            rtol: 1e-10,
            atol: 1e-12,
            ..Options::default()
        };
        let p = Problem::new(&Spiral, &y0, 10.0).options(o);
        let ev = [
            Event::new(&|_, y| y[1], Direction::Either),
            Event::new(&|_, y| y[1], Direction::Rising),
        ];
        let tr = p.solve_with(&ev, &mut |_, _| false).unwrap();
        let either: Vec<f64> = tr
            .events
            .iter()
            .filter(|h| h.event == 0)
            .map(|h| h.t)
            .collect();
        let rising: Vec<f64> = tr
            .events
            .iter()
            .filter(|h| h.event == 1)
            .map(|h| h.t)
            .collect();
        assert_eq!(either.len(), 6); // π/2 … 3π < 10
        assert_eq!(rising.len(), 3);
        for (k, t) in either.iter().enumerate() {
            assert!(
                (t - (k + 1) as f64 * std::f64::consts::FRAC_PI_2).abs() < 1e-8,
                "{t}"
            );
        }
        for (k, t) in rising.iter().enumerate() {
            assert!(
                (t - (k + 1) as f64 * std::f64::consts::PI).abs() < 1e-8,
                "{t}"
            );
        }
        assert!(tr.events.windows(2).all(|w| w[0].t <= w[1].t));
        // A terminal event ends the trajectory at its time, with the state there.
        let ev = [Event::new(&|_, y| y[1], Direction::Falling).terminal()];
        let tr = p.solve_with(&ev, &mut |_, _| false).unwrap();
        let t_hit = std::f64::consts::FRAC_PI_2; // the first fall of sin 2t
        assert_eq!(tr.end, End::Event(0));
        assert!((tr.t.last().unwrap() - t_hit).abs() < 1e-8);
        let y = tr.state(tr.t.len() - 1).unwrap();
        assert!(
            y[1].abs() < 1e-9 && (y[0] - (-0.1 * t_hit).exp() * (2.0 * t_hit).cos()).abs() < 1e-8
        );
        // With output times, none after the event.
        let te: Vec<f64> = (0..=100).map(|k| 0.1 * k as f64).collect();
        let tr = p.t_eval(&te).solve_with(&ev, &mut |_, _| false).unwrap();
        assert_eq!(tr.t.len(), te.iter().filter(|&&t| t <= t_hit).count());
        // A value that is not finite, at the start or later, ends the run with an error
        // naming the event.
        for t_bad in [0.0, 2.0] {
            let g = move |t: f64, y: &[f64]| if t >= t_bad { f64::NAN } else { y[1] };
            let ev = [
                Event::new(&|_, y| y[0], Direction::Either),
                Event::new(&g, Direction::Either),
            ];
            match p.solve_with(&ev, &mut |_, _| false) {
                Err(Error::InvalidArgument { name, reason }) => {
                    assert_eq!(name, "events[1]");
                    assert!(reason.contains("NaN"), "{reason}");
                }
                r => panic!("{:?}", r.map(|tr| tr.end)),
            }
        }
    }

    #[test]
    fn a_watch_stops_early_and_keeps_the_trajectory() {
        let y0 = [1.0, 0.0];
        let p = Problem::new(&Spiral, &y0, 10.0);
        let tr = p.solve_with(&[], &mut |t, _| t > 2.0).unwrap();
        assert_eq!(tr.end, End::Stopped);
        let last = *tr.t.last().unwrap();
        assert!(last > 2.0 && last < 10.0);
        assert_eq!(tr.y.len(), tr.t.len() * 2);
        // A cancel flag ends it with an error instead.
        let flag = Cancel::stopped();
        let r = p.cancel(&flag).solve();
        assert!(matches!(
            r,
            Err(Error::Integration {
                failure: Failure::Interrupted,
                ..
            })
        ));
    }
}
