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

use crate::error::{finite, non_negative, positive, Error, Failure, Result};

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
    let (k0, k1, k2, k3, k4, k5) = (
        &k[0][..n],
        &k[1][..n],
        &k[2][..n],
        &k[3][..n],
        &k[4][..n],
        &k[5][..n],
    );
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

/// err = h Σ_s E_s k_s (E_1 = 0), one pass over the state.
#[inline]
fn error_estimate(err: &mut [f64], k: &[Vec<f64>], h: f64) {
    let n = err.len();
    let e: [f64; 7] = E.map(|x| h * x);
    let (k0, k2, k3, k4, k5, k6) = (
        &k[0][..n],
        &k[2][..n],
        &k[3][..n],
        &k[4][..n],
        &k[5][..n],
        &k[6][..n],
    );
    for i in 0..n {
        err[i] =
            e[0] * k0[i] + e[2] * k2[i] + e[3] * k3[i] + e[4] * k4[i] + e[5] * k5[i] + e[6] * k6[i];
    }
}

/// Appends y(tᵢ) for every output time tᵢ of one accepted step (t, t + h] to `out`:
/// y(t + xh) = y + h Σₛ bₛ(x) kₛ with bₛ(x) = Σⱼ P[s][j] x^(j+1), the fourth-order continuous
/// extension. One pass over the step's output times, written straight into the (reserved)
/// output buffer; the sums run in the same order for every time, so each value is the
/// same floating-point number whichever times share a step.
#[inline]
fn dense_output(out: &mut Vec<f64>, times: &[f64], t: f64, h: f64, y: &[f64], k: &[Vec<f64>]) {
    let n = y.len();
    let (k0, k1, k2, k3, k4, k5, k6) = (
        &k[0][..n],
        &k[1][..n],
        &k[2][..n],
        &k[3][..n],
        &k[4][..n],
        &k[5][..n],
        &k[6][..n],
    );
    let start = out.len();
    out.resize(start + times.len() * n, 0.0);
    for (row, &ti) in out[start..].chunks_exact_mut(n).zip(times) {
        let x = (ti - t) / h;
        // bₛ accumulated over j in order, all seven s side by side.
        let mut b = [0.0; 7];
        let mut xp = x;
        for pj in &P_T {
            for (bs, p) in b.iter_mut().zip(pj) {
                *bs += p * xp;
            }
            xp *= x;
        }
        let row = &mut row[..n];
        for i in 0..n {
            let acc = 0.0
                + b[0] * k0[i]
                + b[1] * k1[i]
                + b[2] * k2[i]
                + b[3] * k3[i]
                + b[4] * k4[i]
                + b[5] * k5[i]
                + b[6] * k6[i];
            row[i] = y[i] + h * acc;
        }
    }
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
    if let Some(i) = t_eval.iter().position(|t| !t.is_finite()) {
        return Err(Error::invalid(
            "t_eval",
            format!("must be finite, entry {i} is {}", t_eval[i]),
        ));
    }
    if t_eval.windows(2).any(|p| p[1] < p[0]) {
        return Err(Error::invalid(
            "t_eval",
            "must be sorted in increasing order",
        ));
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

/// Integrates `sys` from `(t0, y0)` to `t_end`; outputs at `t_eval` or, when `None`, at
/// every accepted step (and at `t0`).
pub fn integrate<S: OdeSystem + ?Sized>(
    sys: &S,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    t_eval: Option<&[f64]>,
    opts: &Options,
) -> Result<Trajectory> {
    integrate_with(sys, t0, y0, t_end, t_eval, opts, &mut |_, _| false)
}

/// As [`integrate`], calling `stop(t, y)` after every accepted step; integration ends with
/// [`Failure::Interrupted`] when it returns `true`.
#[allow(clippy::too_many_arguments)]
pub fn integrate_with<S: OdeSystem + ?Sized>(
    sys: &S,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    t_eval: Option<&[f64]>,
    opts: &Options,
    stop: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<Trajectory> {
    opts.validate()?;
    let n = sys.dim();
    finite("t0", t0)?;
    finite("t_end", t_end)?;
    non_negative("t_end - t0", t_end - t0)?;
    crate::error::finite_vector("y0", y0, n)?;
    if let Some(te) = t_eval {
        check_t_eval(te, t0, t_end)?;
    }

    let mut bps: Vec<f64> = sys
        .breakpoints()
        .into_iter()
        .filter(|&b| b > t0 && b < t_end)
        .collect();
    bps.sort_by(f64::total_cmp);
    bps.dedup();
    bps.push(t_end);
    let mut next_bp = 0;

    // With t_eval the output size is known: reserve it once.
    let rows = t_eval.map_or(0, <[f64]>::len);
    let mut out = Trajectory {
        t: Vec::with_capacity(rows),
        y: Vec::with_capacity(rows * n),
        n,
        stats: Stats::default(),
    };
    let mut te_idx = 0;
    let emit = |out: &mut Trajectory, t: f64, y: &[f64]| {
        out.t.push(t);
        out.y.extend_from_slice(y);
    };
    match t_eval {
        None => emit(&mut out, t0, y0),
        Some(te) => {
            while te_idx < te.len() && te[te_idx] == t0 {
                emit(&mut out, t0, y0);
                te_idx += 1;
            }
        }
    }
    if t_end == t0 {
        return Ok(out);
    }

    let mut k = vec![vec![0.0; n]; 7];
    let mut y = y0.to_vec();
    let mut y_new = vec![0.0; n];
    let mut tmp = vec![0.0; n];
    let mut err = vec![0.0; n];
    let mut t = t0;
    sys.rhs(t, &y, &mut k[0])?;
    out.stats.nfev += 1;
    if k[0].iter().any(|v| !v.is_finite()) {
        return Err(Error::Integration {
            t,
            failure: Failure::NonFinite,
        });
    }

    let mut h_abs = match opts.first_step {
        Some(h) => h,
        None => {
            let h = initial_step(sys, t, &y, &k[0], opts, &mut tmp, &mut y_new)?;
            out.stats.nfev += 1;
            h
        }
    }
    .min(opts.max_step);

    let mut steps = 0usize;
    while t < t_end {
        let bound = bps[next_bp];
        let min_step = 10.0 * (t.next_up() - t);
        h_abs = h_abs.min(opts.max_step).max(min_step);
        let mut rejected = false;
        loop {
            if h_abs < min_step {
                return Err(Error::Integration {
                    t,
                    failure: Failure::StepUnderflow { h: h_abs },
                });
            }
            steps += 1;
            if steps > opts.max_steps {
                return Err(Error::Integration {
                    t,
                    failure: Failure::StepLimit {
                        steps: opts.max_steps,
                    },
                });
            }
            let mut t_new = t + h_abs;
            let hits_bound = t_new >= bound;
            if hits_bound {
                t_new = bound;
            }
            let h = t_new - t;
            h_abs = h;
            // Stages at a breakpoint see the input's left limit.
            let stage_cap = if hits_bound { bound.next_down() } else { t_new };
            for s in 1..7 {
                stage(&mut tmp, &y, &k, s, h);
                let ts = (t + C[s] * h).min(stage_cap);
                if s == 6 {
                    y_new.copy_from_slice(&tmp);
                }
                sys.rhs(ts, &tmp, &mut k[s])?;
            }
            out.stats.nfev += 6;
            error_estimate(&mut err, &k, h);
            let norm = sys.error_norm(&err, &y, &y_new, opts);
            if !norm.is_finite() || y_new.iter().any(|v| !v.is_finite()) {
                // A non-finite trial state: shrink the step; fail if it cannot shrink.
                out.stats.rejected += 1;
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
                let mut factor = if norm == 0.0 {
                    10.0
                } else {
                    (0.9 * norm.powf(-0.2)).min(10.0)
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                // Dense output on (t, t_new].
                if let Some(te) = t_eval {
                    let end = te_idx + te[te_idx..].partition_point(|&s| s <= t_new);
                    if end > te_idx {
                        let times = &te[te_idx..end];
                        dense_output(&mut out.y, times, t, h, &y, &k);
                        out.t.extend_from_slice(times);
                        te_idx = end;
                    }
                }
                out.stats.accepted += 1;
                t = t_new;
                std::mem::swap(&mut y, &mut y_new);
                if t_eval.is_none() {
                    emit(&mut out, t, &y);
                }
                let big = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if big > opts.divergence_guard {
                    return Err(Error::Integration {
                        t,
                        failure: Failure::Diverged {
                            norm: big,
                            guard: opts.divergence_guard,
                        },
                    });
                }
                if hits_bound {
                    next_bp = (next_bp + 1).min(bps.len() - 1);
                    // The input may jump here: restart from the right limit.
                    if t < t_end {
                        sys.rhs(t, &y, &mut k[0])?;
                        out.stats.nfev += 1;
                    }
                } else {
                    k.swap(0, 6);
                }
                h_abs *= factor;
                break;
            } else {
                out.stats.rejected += 1;
                rejected = true;
                h_abs *= (0.9 * norm.powf(-0.2)).max(0.2);
            }
        }
        if stop(t, &y) {
            return Err(Error::Integration {
                t,
                failure: Failure::Interrupted,
            });
        }
    }
    Ok(out)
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
        let tr = integrate(&Spiral, 0.0, &[1.0, 0.0], 10.0, None, &Options::default()).unwrap();
        assert_eq!(*tr.t.last().unwrap(), 10.0);
        // 1 initial + 1 for the initial step + 6 per attempted step.
        let attempts = tr.stats.accepted + tr.stats.rejected;
        assert_eq!(tr.stats.nfev, 2 + 6 * attempts);
        let y = tr.state(tr.t.len() - 1).unwrap();
        let exact = [(-1.0f64).exp() * 20f64.cos(), (-1.0f64).exp() * 20f64.sin()];
        assert!((y[0] - exact[0]).abs() < 1e-7 && (y[1] - exact[1]).abs() < 1e-7);
    }

    #[test]
    fn rejects_unsorted_t_eval_and_bad_tolerances() {
        let o = Options::default();
        assert!(integrate(&Spiral, 0.0, &[1.0, 0.0], 1.0, Some(&[0.5, 0.2]), &o).is_err());
        let bad = Options { rtol: 0.0, ..o };
        assert!(integrate(&Spiral, 0.0, &[1.0, 0.0], 1.0, None, &bad).is_err());
    }
}
