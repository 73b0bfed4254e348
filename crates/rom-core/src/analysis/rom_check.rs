//! How good a reduced model is at one ū: an a-posteriori estimate of the error of its
//! limit-cycle amplitude from a few hundred full-order residual evaluations along its
//! orbit.
//!
//! The reduced model's periodic orbit z(t) (period T, ω = 2π/T) is lifted to
//! W_r(t) = Φz + Φ̄z̄. Were it an orbit of the full model, the *defect*
//! d(t) = R(W_r(t), ū) − Ẇ_r(t) would vanish. It splits with the modal projector
//! P = Σ_j (φ_j ψ_jᴴ + φ̄_j ψ̄_jᴴ) into the part inside the modes' span, Ψᴴd = Ψᴴ R(W_r) − ż
//! (the truncation of the reduced polynomial), and the part outside, d_⊥ = (I − P)d (what
//! drives the modes left out).
//!
//! **The correction.** The true orbit is W_r + δW. To first order, the modes left out
//! respond linearly to d_⊥, harmonic by harmonic (d_⊥ is T-periodic and the complement of
//! the span is invariant under A):
//!
//! e_⊥(t) = Σ_k (ikω I − A)⁻¹ d̂_⊥,k e^{ikωt},  then projected by I − P,
//!
//! and feed back into the retained modes as the periodic forcing
//! g(t) = Ψᴴ R(W_r + e_⊥) − ż (which also carries the truncation defect). The reduced
//! orbit's first-order response to g, with its period free, solves the periodic linear
//! problem ζ̇ = J(t)ζ + g(t) + (δT/T) f, ζ(T) = ζ(0), f(y₀)·ζ(0) = 0 — by the monodromy
//! M: (M − I)ζ₀ + δT f(y₀) = −η(T), η the response from η(0) = 0. Then
//! δW = Φζ + Φ̄ζ̄ + e_⊥, the orbit's samples at the phases jT/N of the corrected period.
//!
//! **Corrections until the amplitude settles.** One correction is a block Gauss–Seidel
//! sweep (the slaved modes from the reduced orbit, then the reduced orbit from them) of
//! the full model's periodic-orbit problem, with the equilibrium's A for the modes left
//! out and the reduced orbit's monodromy for those kept. It is repeated from the
//! corrected orbit X (period T*, its rate Ẋ by spectral differentiation, its defect
//! R(X) − Ẋ): a chord iteration towards the full model's own orbit. The defect's decrease
//! q from one correction to the next (of its part a correction acts on: the in-span part
//! and the harmonics up to [`CheckOptions::harmonics`] of the rest) estimates the
//! iteration's contraction, and so the remaining change of each judged amplitude,
//! q/(1 − q)·|ΔA_s|. They stop when that is below [`CheckOptions::rtol`]·|A − A_s| +
//! [`AMPLITUDE_ATOL`]·A_s at two corrections in a row (the amplitudes overshoot and turn
//! where the defect falls steadily), or, once the defect is at its floor
//! [`DEFECT_FLOOR`], when the last change itself is. The estimate is then the corrected orbit's own: the error of the
//! reduced amplitude (A − A*)/A*, A* the half peak-to-peak of the output c·X (its
//! trigonometric interpolant, the extremes refined by parabolas), and of the period
//! (T − T*)/T*.
//!
//! **Where it refuses.** Where a correction does not reduce the defect, or the amplitude
//! is still moving after [`CheckOptions::max_corrections`], the reduced orbit is too far
//! from the full one for this iteration ([`Error::NotFound`], "does not settle"): a single
//! first-order correction there can be several times off or of the wrong sign (on the
//! subcritical aerofoil's upper branch, with pitch stiffness varying tenfold over a
//! cycle, the reduced orbits are 6–26 % off in frequency; on the supercritical aerofoil at
//! 1.2 U_F with the critical pair alone, one correction gave the plunge's error as −15 %
//! where it is +3.4 %). [`crate::analysis::harmonic_balance`] then finds the full model's
//! orbit by Newton–Krylov.
//!
//! **Cost.** (2s + 1)N + 1 residual evaluations for s corrections (N samples per period:
//! R(W_r), then two batches per correction, and the equilibrium check), one factorisation
//! per harmonic kept for all corrections (dense below [`crate::stability::DENSE_MAX_DIM`]
//! states, sparse LU of ikωI − A or ikωE − Â above), and two reduced-model integrations
//! per correction. On the aerofoil and the Goland wing's table (BENCHMARKS) s = 1–9.
//!
//! ```
//! use rom_core::prelude::*;
//! use rom_core::analysis::rom_check::{self, CheckOptions};
//! let af = Aerofoil::new(AerofoilParams { beta3: 3.0, ..Default::default() })?;
//! let uf = stability::flutter(&af, Some(1.0), Some(20.0))?.u;
//! let rom = Rom::build(&af, uf, &[ModeSelector::Critical], RomOptions::default())?;
//! // The full-order residuals along the ROM's orbit, evaluated here in-process.
//! let mut eval = |w: &[f64], th: &[Theta], out: &mut [f64]| af.residual_batch(w, th, out);
//! let opts = CheckOptions::default();
//! let ctl = Default::default(); // no progress, no cancellation
//! let c = rom_check::check(&rom, &af, 1.05 * uf, Some("alpha"), &opts, &mut eval, &ctl)?;
//! // The true error of this ROM's pitch amplitude is −1.16 % (the full model's orbit).
//! assert!((c.amplitude_error + 0.0116).abs() < 2e-4);
//! assert_eq!(c.evaluations, (2 * c.corrections + 1) * opts.samples + 1);
//! # Ok::<(), rom_core::Error>(())
//! ```

use crate::analysis::harmonic_balance::periodic_amplitudes;
use crate::analysis::lco::{self, AmplitudeOptions, Status};
use crate::analysis::orbit::{self, norm, Family, Member, OrbitOptions, RomFamily};
use crate::error::{Error, Result};
use crate::integrate::ode::{OdeSystem, Problem};
use crate::model::{Cancel, Control, Output, Residual, Theta};
use crate::rom::{Rom, RomOptions};
use faer::Mat;
use num_complex::Complex64 as C64;
use std::f64::consts::PI;

const ZERO: C64 = C64::new(0.0, 0.0);

/// The relative defect (RMS of R(X) − Ẋ over that of Ẇ_r) below which a correction is not
/// asked to reduce it further: about the truncation error of the rate by spectral
/// differentiation on N ≥ 16 samples of a smooth orbit (the harmonics from N/2 up).
pub const DEFECT_FLOOR: f64 = 1e-7;

/// Outputs whose amplitude on the reduced orbit is below this fraction of the largest
/// (or of the largest state's) do not oscillate: a relative error of theirs is noise.
pub const QUIET_OUTPUT: f64 = 1e-8;

/// A corrected amplitude below this fraction of the reduced one: the corrections take the
/// orbit to the equilibrium.
pub const COLLAPSE: f64 = 1e-3;

/// The absolute part of the corrections' stopping test, relative to the amplitude: an
/// amplitude known to this is known to the accuracy of its reading from N samples.
pub const AMPLITUDE_ATOL: f64 = 1e-6;

/// Settings of [`check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Samples of the orbit per period, N (full-order evaluations: N per batch), even, in
    /// 16..=[`MAX_SAMPLES`].
    pub samples: usize,
    /// Highest harmonic k of the slaved response solved for (one solve each).
    pub harmonics: usize,
    /// Longest reduced simulation towards the limit cycle, in periods of the critical mode.
    pub max_periods: usize,
    /// The periodic-orbit iteration and the integrations.
    pub orbit: OrbitOptions,
    /// The most corrections of the orbit (2N evaluations each).
    pub max_corrections: usize,
    /// The relative accuracy asked of the estimated error: the corrections stop once the
    /// judged amplitude's remaining change is below `rtol`·|A − A*| + [`AMPLITUDE_ATOL`]·A*.
    pub rtol: f64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            samples: 64,
            harmonics: 7,
            max_periods: 20_000,
            orbit: OrbitOptions::default(),
            max_corrections: 16,
            rtol: 0.01,
        }
    }
}

/// The most samples per period [`check`] takes. The forcing of the reduced response is
/// interpolated through every sample's harmonic (N/2 of them), evaluated at every step of
/// its integration, and the corrected orbit's rate is the N × N differentiation matrix
/// applied to it: the cost grows as N² per correction, about 4 s per correction at this N
/// for the aerofoil.
pub const MAX_SAMPLES: usize = 4096;

impl CheckOptions {
    /// `Ok` for even samples in 16..=[`MAX_SAMPLES`], `rtol` in (0, 1) and at least one
    /// correction, else an error naming the setting.
    pub fn validate(&self) -> Result<()> {
        if !(self.rtol > 0.0 && self.rtol < 1.0) {
            return Err(Error::invalid(
                "rtol",
                format!("must be in (0, 1), got {}", self.rtol),
            ));
        }
        if self.max_corrections == 0 {
            return Err(Error::invalid("max_corrections", "must be at least 1"));
        }
        if !(16..=MAX_SAMPLES).contains(&self.samples) || !self.samples.is_multiple_of(2) {
            return Err(Error::invalid(
                "samples",
                format!(
                    "must be even and between 16 and {MAX_SAMPLES}, got {}",
                    self.samples
                ),
            ));
        }
        Ok(())
    }
}

/// A reduced model's a-posteriori check at one ū.
#[derive(Debug, Clone, PartialEq)]
pub struct RomCheck {
    /// The parameter value ū.
    pub u: f64,
    /// The state or output whose amplitude is judged.
    pub state: String,
    /// The reduced model's limit-cycle amplitude of `state` (half peak-to-peak).
    pub amplitude: f64,
    /// The corrected orbit's amplitude A*.
    pub corrected_amplitude: f64,
    /// The estimated relative error of `amplitude`, (A − A*)/A*.
    pub amplitude_error: f64,
    /// The reduced orbit's period T.
    pub period: f64,
    /// The estimated relative error of the period, (T − T*)/T*.
    pub period_error: f64,
    /// RMS over the period of ‖d‖ relative to the RMS of ‖Ẇ_r‖.
    pub defect: f64,
    /// The same of the part inside the modes' span, P d.
    pub defect_inside: f64,
    /// The same of the part outside, (I − P) d.
    pub defect_outside: f64,
    /// The same of the corrected orbit's defect R(X) − Ẋ.
    pub corrected_defect: f64,
    /// Corrections made.
    pub corrections: usize,
    /// Full-order residual evaluations spent (the batches along the orbit, and those of
    /// the linear part when it is differenced).
    pub evaluations: usize,
}

/// A batched evaluator of the full-order residual: k states (point-major) and their Θ.
pub type Evaluator<'a> = dyn FnMut(&[f64], &[Theta], &mut [f64]) -> Result<()> + 'a;

/// The reduced model's stable limit cycle at `u`: a reduced simulation from a small
/// disturbance of the critical mode until the cycle has settled, then Newton shooting.
pub fn limit_cycle(
    rom: &Rom,
    u: f64,
    opts: &CheckOptions,
    ctl: &Control<'_>,
) -> Result<orbit::Orbit> {
    let cancel = ctl.cancel;
    let family = RomFamily::new(rom);
    let u = family.check_u(u)?;
    let c = critical_mode(rom)?;
    let omega = rom.eigenvalues[c].im;
    let period = 2.0 * PI / omega;
    let sys = family.system(u)?;
    // A disturbance of 1e-3 of the critical mode's largest state.
    let scale = rom.phi[c].iter().fold(0.0f64, |a, x| a.max(x.norm()));
    let mut z = vec![ZERO; rom.m()];
    z[c] = C64::new(1e-3 / (2.0 * scale).max(f64::MIN_POSITIVE), 0.0);
    let mut y = family.active_state(&z);
    let start = z[c].re;
    let chunk = 50.0 * period;
    let t: Vec<f64> = (0..=1600).map(|k| chunk * (k as f64 / 1600.0)).collect();
    let settle = AmplitudeOptions {
        tail: 0.5,
        settle_tol: 1e-4,
        decay_tol: 1e-9,
    };
    let mut previous = f64::NAN;
    for _ in 0..opts.max_periods.div_ceil(50) {
        let tr = Problem::new(&*sys, &y, chunk)
            .t_eval(&t)
            .options(opts.orbit.ode)
            .cancel(cancel)
            .solve()?;
        let signal: Vec<f64> = (0..t.len())
            .map(|k| tr.state(k).map(|s| s[c]))
            .collect::<Result<_>>()?;
        let a = lco::amplitude(&t, &[&signal], &settle)?;
        y = tr.state(t.len() - 1)?.to_vec();
        match a.status {
            _ if a.values[0] < 1e-6 * start => {
                return Err(Error::NotFound(format!(
                    "the reduced model has no stable limit cycle at u = {u}: its response \
                     from a small disturbance decays"
                )))
            }
            Status::Decayed => {
                return Err(Error::NotFound(format!(
                    "the reduced model has no stable limit cycle at u = {u}: its response \
                     from a small disturbance decays"
                )))
            }
            Status::Settled if (a.values[0] - previous).abs() <= 1e-4 * a.values[0] => {
                let period =
                    crossing_period(&t[t.len() / 2..], &signal[t.len() / 2..]).unwrap_or(a.period);
                return orbit::periodic_orbit(&family, u, &y, period, &opts.orbit, ctl);
            }
            _ => previous = a.values[0],
        }
    }
    Err(Error::NotFound(format!(
        "the reduced model's response at u = {u} had not settled on a limit cycle after {} \
         periods",
        opts.max_periods
    )))
}

/// The mean spacing of the upward crossings of a signal through its mean (linearly
/// interpolated), robust to the extra maxima that harmonics put into a cycle.
fn crossing_period(t: &[f64], y: &[f64]) -> Option<f64> {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let ups: Vec<f64> = (1..y.len())
        .filter(|&k| y[k - 1] < mean && y[k] >= mean)
        .map(|k| {
            let (a, b) = (y[k - 1] - mean, y[k] - mean);
            t[k - 1] + (t[k] - t[k - 1]) * (-a / (b - a))
        })
        .collect();
    (ups.len() >= 2).then(|| (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64)
}

/// The reduced model's critical mode: the complex mode of largest real part.
fn critical_mode(rom: &Rom) -> Result<usize> {
    (0..rom.m())
        .filter(|&j| !rom.real[j])
        .max_by(|&a, &b| rom.eigenvalues[a].re.total_cmp(&rom.eigenvalues[b].re))
        .ok_or_else(|| Error::invalid("rom", "has no complex mode, so no limit cycle"))
}

/// The linear solves (σI − A)x = b at the shifts σ = ikω, each factorised once.
pub(crate) enum Resolvent {
    Dense(Mat<f64>, Vec<(C64, faer::linalg::solvers::FullPivLu<C64>)>),
    Sparse(
        Box<crate::linalg::shift_invert::Linear>,
        Vec<(C64, crate::linalg::shift_invert::ShiftedLu)>,
    ),
}

impl Resolvent {
    pub(crate) fn new<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Resolvent> {
        Self::dense_up_to(model, u, crate::stability::DENSE_MAX_DIM)
    }

    /// Dense LUs for at most `dense_max` states (or [`crate::stability::DENSE_MAX_DIM`],
    /// whichever is larger) or a model without a sparse linear part, sparse ones otherwise.
    pub(crate) fn dense_up_to<M: Residual + ?Sized>(
        model: &M,
        u: f64,
        dense_max: usize,
    ) -> Result<Resolvent> {
        let dense = model.dim() <= dense_max || crate::stability::is_dense(model, u)?;
        Ok(if dense {
            Resolvent::Dense(crate::linalg::jacobian::jacobian(model, u)?, Vec::new())
        } else {
            Resolvent::Sparse(
                Box::new(crate::linalg::shift_invert::linear(model, u)?),
                Vec::new(),
            )
        })
    }

    /// Drops the factorisations made so far.
    pub(crate) fn forget(&mut self) {
        match self {
            Resolvent::Dense(_, lus) => lus.clear(),
            Resolvent::Sparse(_, lus) => lus.clear(),
        }
    }

    /// x = (σI − A)⁻¹ b.
    pub(crate) fn solve(&mut self, sigma: C64, b: &[C64]) -> Result<Vec<C64>> {
        match self {
            Resolvent::Dense(a, lus) => {
                use faer::linalg::solvers::Solve;
                let n = a.nrows();
                let i = match lus.iter().position(|(s, _)| *s == sigma) {
                    Some(i) => i,
                    None => {
                        let s = Mat::from_fn(n, n, |i, j| {
                            (if i == j { sigma } else { ZERO }) - C64::new(a[(i, j)], 0.0)
                        });
                        lus.push((sigma, s.full_piv_lu()));
                        lus.len() - 1
                    }
                };
                let x = lus[i].1.solve(Mat::from_fn(n, 1, |i, _| b[i]));
                Ok((0..n).map(|i| x[(i, 0)]).collect())
            }
            Resolvent::Sparse(linear, lus) => {
                let i = match lus.iter().position(|(s, _)| *s == sigma) {
                    Some(i) => i,
                    None => {
                        lus.push((sigma, linear.shifted(sigma)?));
                        lus.len() - 1
                    }
                };
                // (A − σI)⁻¹ of the factorisation, negated.
                let mut x = b.to_vec();
                lus[i].1.solve(&mut x)?;
                x.iter_mut().for_each(|v| *v = -*v);
                Ok(x)
            }
        }
    }
}

/// A model whose evaluations are counted.
pub(crate) struct Counted<'a, M: ?Sized> {
    model: &'a M,
    count: std::sync::atomic::AtomicUsize,
}

impl<'a, M: ?Sized> Counted<'a, M> {
    /// `model`, its evaluations counted from zero.
    pub(crate) fn new(model: &'a M) -> Self {
        Counted {
            model,
            count: 0.into(),
        }
    }
    /// The evaluations so far.
    pub(crate) fn evaluations(&self) -> usize {
        self.count.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl<M: Residual + ?Sized> Residual for Counted<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn positive_u(&self) -> bool {
        self.model.positive_u()
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.count
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.model.residual(w, theta, out)
    }
    fn residual_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        self.count
            .fetch_add(theta.len(), std::sync::atomic::Ordering::Relaxed);
        self.model.residual_batch(w, theta, out)
    }
    fn linear_part(&self, u: f64) -> Result<crate::model::LinearPart> {
        self.model.linear_part(u)
    }
    fn analysis_cache(&self) -> Option<crate::linalg::shift_invert::AnalysisCache> {
        self.model.analysis_cache()
    }
    fn mode_frequencies(&self, count: usize) -> Option<Vec<f64>> {
        self.model.mode_frequencies(count)
    }
    fn flutter_range(&self) -> (f64, f64) {
        self.model.flutter_range()
    }
}

/// The output named `name` (a state or one of the model's outputs), or, for `None`, the
/// state with the largest amplitude on the sampled orbit `w` (N × n, point-major).
fn judged_output(rom: &Rom, name: Option<&str>, w: &[f64]) -> Result<Output> {
    let n = rom.n();
    match name {
        Some(name) => {
            if let Some(i) = rom.state_names.iter().position(|s| s == name) {
                return Ok(Output::state(name, i));
            }
            rom.outputs
                .iter()
                .find(|o| o.name == name)
                .cloned()
                .ok_or_else(|| {
                    Error::invalid(
                        "state",
                        format!("the model has no state or output `{name}`"),
                    )
                })
        }
        None => {
            let amp = |i: usize| {
                let (lo, hi) = w
                    .chunks_exact(n)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                        (lo.min(s[i]), hi.max(s[i]))
                    });
                hi - lo
            };
            let i = (0..n)
                .max_by(|&a, &b| amp(a).total_cmp(&amp(b)))
                .unwrap_or(0);
            Ok(Output::state(rom.state_names[i].clone(), i))
        }
    }
}

/// The trigonometric interpolant of N samples of a real T-periodic vector signal
/// (point-major, `len` per sample) up to harmonic `top` < N/2:
/// x(t) = ĉ₀ + 2 Re Σ_{k=1..top} ĉ_k e^{ikωt}, ĉ_k = (1/N) Σ_j x_j e^{−ikωt_j}.
pub(crate) struct Fourier {
    coef: Vec<Vec<C64>>,
    omega: f64,
}

impl Fourier {
    pub(crate) fn new(samples: &[f64], len: usize, period: f64, top: usize) -> Fourier {
        let n = samples.len() / len;
        let coef = (0..=top)
            .map(|k| {
                let mut c = vec![ZERO; len];
                for (j, x) in samples.chunks_exact(len).enumerate() {
                    let e = C64::from_polar(1.0 / n as f64, -2.0 * PI * (k * j) as f64 / n as f64);
                    c.iter_mut().zip(x).for_each(|(ci, xi)| *ci += e * xi);
                }
                c
            })
            .collect();
        Fourier {
            coef,
            omega: 2.0 * PI / period,
        }
    }

    /// Component `i` of the interpolant at t.
    pub(crate) fn component_at(&self, i: usize, t: f64) -> f64 {
        let mut x = self.coef[0][i].re;
        for (k, c) in self.coef.iter().enumerate().skip(1) {
            x += (c[i] * C64::from_polar(2.0, k as f64 * self.omega * t)).re;
        }
        x
    }

    /// The interpolant at t into `out`.
    pub(crate) fn at(&self, t: f64, out: &mut [f64]) {
        out.iter_mut()
            .zip(&self.coef[0])
            .for_each(|(o, c)| *o = c.re);
        for (k, c) in self.coef.iter().enumerate().skip(1) {
            let e = C64::from_polar(2.0, k as f64 * self.omega * t);
            out.iter_mut().zip(c).for_each(|(o, ck)| *o += (ck * e).re);
        }
    }
}

/// The reduced orbit with its response ζ̇ = J(y)ζ + g(t): state (y, ζ).
struct Forced<'a> {
    f: &'a dyn Member,
    g: &'a Fourier,
    d: usize,
}

impl OdeSystem for Forced<'_> {
    fn dim(&self) -> usize {
        2 * self.d
    }
    fn rhs(&self, t: f64, s: &[f64], ds: &mut [f64]) -> Result<()> {
        let d = self.d;
        let (y, zeta) = s.split_at(d);
        let (dy, dzeta) = ds.split_at_mut(d);
        self.f.rhs(t, y, dy)?;
        self.f.jvp(t, y, zeta, dzeta)?;
        let mut g = vec![0.0; d];
        self.g.at(t, &mut g);
        dzeta.iter_mut().zip(&g).for_each(|(a, b)| *a += b);
        Ok(())
    }
}

/// Checks `rom` against its full-order `model` at `u` (see the module docs), judging the
/// amplitude of `state` (a state or output name; `None`: the model's output with the
/// largest estimated error, or for a model without outputs its state of largest
/// amplitude).
/// The full-order residuals along the orbit are evaluated by `eval` (batches of
/// [`CheckOptions::samples`] points), so that they can run wherever the caller likes.
/// [`Error::NotFound`] where the corrections do not settle: the reduced model is then too
/// far from the full one for this estimate.
pub fn check<M: Residual + ?Sized>(
    rom: &Rom,
    model: &M,
    u: f64,
    state: Option<&str>,
    opts: &CheckOptions,
    eval: &mut Evaluator<'_>,
    ctl: &Control<'_>,
) -> Result<RomCheck> {
    let cancel = ctl.cancel;
    Ok(check_detailed(rom, model, u, state, opts, eval, cancel)?.0)
}

/// The defect's part outside the modes' span (samples) and the relative sizes of the
/// defect, its part inside and its part outside ([`Samples::split_defect`]).
type Split = (Vec<f64>, [f64; 3]);

/// The slaved response by harmonic: (k, x_k) with e_⊥(t) = Re Σ_k w_k x_k e^{ikωt}
/// (w₀ = 1, else 2).
type Harmonics = Vec<(usize, Vec<C64>)>;

/// The slaved response of a check by harmonic and the judged output.
type Slaved = (Harmonics, Output);

/// The reduced model's stable limit cycle at `u` ([`limit_cycle`]) lifted to the full
/// state: `samples` states W_r(t_j) = Φz + Φ̄z̄ at t_j = jT/N (point-major N × n) and the
/// period T, the start [`crate::analysis::harmonic_balance::periodic_orbit`] takes.
pub fn lifted_cycle(
    rom: &Rom,
    u: f64,
    samples: usize,
    opts: &CheckOptions,
    ctl: &Control<'_>,
) -> Result<(Vec<f64>, f64)> {
    crate::analysis::harmonic_balance::check_samples(samples)?;
    let orbit = limit_cycle(rom, u, opts, ctl)?;
    let family = RomFamily::new(rom);
    let sys = family.system(orbit.u)?;
    let s = Samples::new(rom, &family, &*sys, &orbit, samples, opts, ctl.cancel)?;
    Ok((s.w, s.period))
}

/// The full-order state Φz + conj(Φz) of modal coordinates z.
fn lift(rom: &Rom, z: &[C64], out: &mut [f64]) {
    out.iter_mut().for_each(|o| *o = 0.0);
    for (ph, zj) in rom.phi.iter().zip(z) {
        for (o, p) in out.iter_mut().zip(ph) {
            *o += 2.0 * (p * zj).re;
        }
    }
}

/// The reduced orbit sampled at N equally spaced times of its period, with the maps
/// between the reduced model's coordinates and full-order states. Full-order samples are
/// point-major N × n, reduced ones N × d.
struct Samples<'a> {
    rom: &'a Rom,
    family: &'a RomFamily<'a>,
    sys: &'a dyn Member,
    period: f64,
    t: Vec<f64>,
    /// The reduced model's rates f(y_j).
    fs: Vec<Vec<f64>>,
    /// W_r = Φz and Ẇ_r = Φż on the samples.
    w: Vec<f64>,
    wdot: Vec<f64>,
}

impl<'a> Samples<'a> {
    fn new(
        rom: &'a Rom,
        family: &'a RomFamily<'a>,
        sys: &'a dyn Member,
        orbit: &orbit::Orbit,
        big_n: usize,
        opts: &CheckOptions,
        cancel: &Cancel<'_>,
    ) -> Result<Self> {
        let (n, d, period) = (rom.n(), family.dim(), orbit.period);
        let t: Vec<f64> = (0..big_n)
            .map(|j| period * j as f64 / big_n as f64)
            .collect();
        let tr = Problem::new(sys, &orbit.y0, period)
            .t_eval(&t)
            .options(opts.orbit.ode)
            .cancel(cancel)
            .solve()?;
        let mut w = crate::error::try_zeros(big_n * n, "the orbit samples")?;
        let mut wdot = crate::error::try_zeros(big_n * n, "the orbit samples")?;
        let mut fs = Vec::with_capacity(big_n);
        for (j, &tj) in t.iter().enumerate() {
            let y = tr.state(j)?.to_vec();
            let mut f = vec![0.0; d];
            sys.rhs(tj, &y, &mut f)?;
            let (z, zd) = (family.modal(&y), family.modal(&f));
            lift(rom, &z, &mut w[j * n..(j + 1) * n]);
            lift(rom, &zd, &mut wdot[j * n..(j + 1) * n]);
            fs.push(f);
        }
        Ok(Samples {
            rom,
            family,
            sys,
            period,
            t,
            fs,
            w,
            wdot,
        })
    }

    fn len(&self) -> usize {
        self.t.len()
    }

    fn lift(&self, z: &[C64], out: &mut [f64]) {
        lift(self.rom, z, out);
    }

    /// Ψᴴw.
    fn project(&self, w: &[C64]) -> Vec<C64> {
        self.rom
            .psi
            .iter()
            .map(|ps| ps.iter().zip(w).map(|(a, b)| a.conj() * b).sum())
            .collect()
    }

    /// Ψᴴv of full-order samples in the reduced model's active coordinates.
    fn modal(&self, v: &[f64]) -> Vec<f64> {
        let (n, d) = (self.rom.n(), self.family.dim());
        let mut out = vec![0.0; self.len() * d];
        for j in 0..self.len() {
            let vc: Vec<C64> = v[j * n..(j + 1) * n]
                .iter()
                .map(|&x| C64::new(x, 0.0))
                .collect();
            out[j * d..(j + 1) * d].copy_from_slice(&self.family.active_state(&self.project(&vc)));
        }
        out
    }

    /// The full-order samples of reduced-coordinate samples ζ.
    fn lifted(&self, zeta: &[f64]) -> Result<Vec<f64>> {
        let (n, d) = (self.rom.n(), self.family.dim());
        let mut out = crate::error::try_zeros(self.len() * n, "the corrected orbit")?;
        for j in 0..self.len() {
            self.lift(
                &self.family.modal(&zeta[j * d..(j + 1) * d]),
                &mut out[j * n..(j + 1) * n],
            );
        }
        Ok(out)
    }

    /// The part outside the modal span of the defect d = R(X) − Ẋ (`r` the residuals on
    /// the samples, `rate` Ẋ), with the relative sizes ‖d‖, ‖d_∥‖, ‖d_⊥‖ over ‖Ẇ_r‖.
    fn split_defect(&self, r: &[f64], rate: &[f64]) -> Result<Split> {
        let n = self.rom.n();
        let mut outside = crate::error::try_zeros(self.len() * n, "the defect")?;
        let (mut sq_d, mut sq_in, mut sq_out, mut sq_rate) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..self.len() {
            let span = j * n..(j + 1) * n;
            let dj = sub(&r[span.clone()], &rate[span.clone()]);
            let dc: Vec<C64> = dj.iter().map(|&x| C64::new(x, 0.0)).collect();
            let mut inside = vec![0.0; n];
            self.lift(&self.project(&dc), &mut inside);
            for i in 0..n {
                outside[j * n + i] = dj[i] - inside[i];
            }
            sq_d += norm(&dj).powi(2);
            sq_in += norm(&inside).powi(2);
            sq_out += norm(&outside[span.clone()]).powi(2);
            sq_rate += norm(&self.wdot[span]).powi(2);
        }
        let rel = |x: f64| (x / sq_rate.max(f64::MIN_POSITIVE)).sqrt();
        Ok((outside, [rel(sq_d), rel(sq_in), rel(sq_out)]))
    }

    /// Half the peak-to-peak of each full-order state over the reduced orbit.
    fn amplitudes_of_states(&self) -> Vec<f64> {
        periodic_amplitudes(&self.w, self.rom.n(), self.period)
    }

    /// Half the peak-to-peak of each output over the orbit X of period `period` sampled
    /// at the reduced orbit's phases ([`periodic_amplitudes`]).
    fn amplitudes(&self, outputs: &[Output], x: &[f64], period: f64) -> Vec<f64> {
        let n = self.rom.n();
        let y: Vec<f64> = x
            .chunks_exact(n)
            .flat_map(|s| outputs.iter().map(move |o| o.eval(s)))
            .collect();
        periodic_amplitudes(&y, outputs.len(), period)
    }

    /// The part of the defect R(X) − Ẋ that a correction acts on, relative as in
    /// [`Samples::split_defect`]: its part in the modes' span, and of the rest the
    /// harmonics up to `top`, those the slaved response is solved for (Parseval:
    /// Σ_j |x_j|² = N(|ĉ₀|² + 2Σ_k |ĉ_k|²) for the band-limited part).
    fn correctable(&self, r: &[f64], rate: &[f64], top: usize) -> Result<(Split, f64)> {
        let (outside, norms) = self.split_defect(r, rate)?;
        let inside = norms[1];
        let spectrum = Fourier::new(&outside, self.rom.n(), self.period, top);
        let band: f64 = spectrum
            .coef
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let w = if k == 0 { 1.0 } else { 2.0 };
                w * c.iter().map(|x| x.norm_sqr()).sum::<f64>()
            })
            .sum();
        let sq_rate: f64 = self.wdot.iter().map(|v| v * v).sum();
        let value =
            (inside * inside + self.len() as f64 * band / sq_rate.max(f64::MIN_POSITIVE)).sqrt();
        Ok(((outside, norms), value))
    }

    /// The band-limited periodic solution x of ẋ − Ax = v (harmonics up to `top`, the
    /// retained modes removed) on the samples, and its harmonics.
    fn slaved(
        &self,
        resolvent: &mut Resolvent,
        v: &[f64],
        top: usize,
    ) -> Result<(Vec<f64>, Harmonics)> {
        let n = self.rom.n();
        let omega = 2.0 * PI / self.period;
        let spectrum = Fourier::new(v, n, self.period, top);
        let peak = spectrum
            .coef
            .iter()
            .map(|c| c.iter().map(|x| x.norm()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let mut x = crate::error::try_zeros(self.len() * n, "the slaved response")?;
        let mut harmonics = Vec::new();
        for (k, b) in spectrum.coef.iter().enumerate() {
            if b.iter().map(|c| c.norm()).fold(0.0, f64::max) <= 1e-12 * peak {
                continue;
            }
            let sigma = C64::new(0.0, k as f64 * omega);
            let mut xk = resolvent.solve(sigma, b)?;
            // Remove what the near-singular solve put into the retained modes:
            // x −= Σ_j φ_j (ψ_jᴴx) + φ̄_j (ψ̄_jᴴx), with ψ̄_jᴴx = conj(ψ_jᴴx̄).
            let a = self.project(&xk);
            let bc = self.project(&xk.iter().map(|v| v.conj()).collect::<Vec<_>>());
            for ((ph, aj), bj) in self.rom.phi.iter().zip(&a).zip(&bc) {
                for (xi, p) in xk.iter_mut().zip(ph) {
                    *xi -= p * aj + (p * bj).conj();
                }
            }
            let weight = if k == 0 { 1.0 } else { 2.0 };
            for (j, tj) in self.t.iter().enumerate() {
                let ph = C64::from_polar(weight, k as f64 * omega * tj);
                for i in 0..n {
                    x[j * n + i] += (xk[i] * ph).re;
                }
            }
            harmonics.push((k, xk));
        }
        Ok((x, harmonics))
    }

    /// The reduced orbit's periodic response ζ to a forcing g (samples, N × d), its period
    /// free: ζ on the samples (with the period term δT·(t/T)·f) and δT. The response is
    /// ζ(0) + δT from the bordered system [M − I, f(y₀); f(y₀)ᵀ, 0], M the monodromy.
    fn reduced_response(
        &self,
        orbit: &orbit::Orbit,
        g: &[f64],
        opts: &CheckOptions,
        cancel: &Cancel<'_>,
    ) -> Result<(Vec<f64>, f64)> {
        let (d, big_n, period) = (self.family.dim(), self.len(), self.period);
        let mut f0 = vec![0.0; d];
        self.sys.rhs(0.0, &orbit.y0, &mut f0)?;
        let monodromy = &orbit.shot.monodromy;
        let bordered = Mat::from_fn(d + 1, d + 1, |i, j| match (i < d, j < d) {
            (true, true) => monodromy[(i, j)] - if i == j { 1.0 } else { 0.0 },
            (true, false) => f0[i],
            (false, true) => f0[j],
            (false, false) => 0.0,
        });
        let g = Fourier::new(g, d, period, big_n / 2 - 1);
        let forced = Forced {
            f: self.sys,
            g: &g,
            d,
        };
        let respond = |zeta0: &[f64]| -> Result<crate::integrate::ode::Trajectory> {
            let mut s0 = orbit.y0.clone();
            s0.extend_from_slice(zeta0);
            let mut times = self.t.clone();
            times.push(period);
            Problem::new(&forced, &s0, period)
                .t_eval(&times)
                .options(opts.orbit.ode)
                .cancel(cancel)
                .solve()
        };
        let eta = respond(&vec![0.0; d])?;
        let rhs: Vec<f64> = eta.state(big_n)?[d..]
            .iter()
            .map(|x| -x)
            .chain([0.0])
            .collect();
        let x = orbit::solve(&bordered, &rhs).ok_or_else(|| {
            Error::NotFound("the reduced orbit's response problem is singular".into())
        })?;
        let (zeta0, dt) = (&x[..d], x[d]);
        let resp = respond(zeta0)?;
        let mut zeta = vec![0.0; big_n * d];
        for j in 0..big_n {
            let s = &resp.state(j)?[d..];
            for i in 0..d {
                zeta[j * d + i] = s[i] + dt * self.t[j] / period * self.fs[j][i];
            }
        }
        Ok((zeta, dt))
    }
}

/// [`check`], also returning the first correction's slaved response by harmonic and the
/// judged output.
fn check_detailed<M: Residual + ?Sized>(
    rom: &Rom,
    model: &M,
    u: f64,
    state: Option<&str>,
    opts: &CheckOptions,
    eval: &mut Evaluator<'_>,
    cancel: &Cancel<'_>,
) -> Result<(RomCheck, Slaved)> {
    let n = model.dim();
    if n != rom.n() {
        return Err(Error::invalid(
            "model",
            format!("has {n} states, the reduced model was built on {}", rom.n()),
        ));
    }
    let u = model.check_u(u)?;
    opts.validate()?;
    let big_n = opts.samples;
    let orbit = limit_cycle(rom, u, opts, &Control::cancelled_by(cancel))?;
    let family = RomFamily::new(rom);
    let sys = family.system(u)?;
    let samples = Samples::new(rom, &family, &*sys, &orbit, big_n, opts, cancel)?;
    let period = samples.period;
    let thetas = vec![Theta::at(u); big_n];
    let mut evaluations = 0;
    let mut residuals = |x: &[f64]| -> Result<Vec<f64>> {
        let mut r = crate::error::try_zeros(big_n * n, "the residuals along the orbit")?;
        eval(x, &thetas, &mut r)?;
        crate::model::check_residual_finite(&r, n, evaluations)?;
        evaluations += big_n;
        Ok(r)
    };
    // The first iterate is the lifted reduced orbit W_r with its exact rate Ẇ_r = Φż.
    let mut it = Iterate {
        r: residuals(&samples.w)?,
        x: samples.w.clone(),
        rate: samples.wdot.clone(),
        period,
    };
    let (mut outside, [defect, defect_inside, defect_outside]) =
        samples.split_defect(&it.r, &it.rate)?;
    // The judged outputs: the one named, else every output of the model that oscillates
    // on the reduced orbit (the one with the largest estimated error is reported), else
    // its state of largest amplitude.
    let mut outputs = match state {
        None if !rom.outputs.is_empty() => rom.outputs.clone(),
        _ => vec![judged_output(rom, state, &samples.w)?],
    };
    let mut reduced = samples.amplitudes(&outputs, &samples.w, period);
    if state.is_none() && outputs.len() > 1 {
        let top = reduced.iter().cloned().fold(0.0, f64::max);
        let keep: Vec<bool> = reduced.iter().map(|&a| a > QUIET_OUTPUT * top).collect();
        let mut k = keep.iter();
        outputs.retain(|_| *k.next().unwrap_or(&false));
        let mut k = keep.iter();
        reduced.retain(|_| *k.next().unwrap_or(&false));
    }
    let largest_state = samples
        .amplitudes_of_states()
        .into_iter()
        .fold(0.0, f64::max);
    if let Some(i) = (0..outputs.len()).find(|&i| !(reduced[i] > QUIET_OUTPUT * largest_state)) {
        return Err(Error::invalid(
            "state",
            format!(
                "`{}` does not oscillate on the reduced model's orbit at u = {u} (amplitude \
                 {:.3e}); name a state or output that does",
                outputs[i].name, reduced[i]
            ),
        ));
    }
    let counted = Counted::new(model);
    let mut resolvent = Resolvent::new(&counted, u)?;
    let top = opts.harmonics.min(big_n / 2 - 1);
    let diff = crate::analysis::harmonic_balance::differentiation(big_n)?;
    let rate_of = |x: &[f64], period: f64| -> Result<Vec<f64>> {
        let mut rate = crate::error::try_zeros(x.len(), "the orbit's rate")?;
        crate::analysis::harmonic_balance::derivative_into(&diff, x, n, &mut rate);
        rate.iter_mut().for_each(|v| *v *= 2.0 * PI / period);
        Ok(rate)
    };
    // The judged amplitudes and the correctable defect of the current iterate, the latter
    // with the spectral rate as for every later iterate (so that their ratio compares
    // like with like).
    let mut amplitudes = reduced.clone();
    let mut residual = samples.correctable(&it.r, &rate_of(&it.x, period)?, top)?.1;
    let mut changes: Vec<f64> = vec![0.0; outputs.len()];
    let mut passed_before = false;
    let mut first = None;
    let mut corrections = 0;
    // At least one correction; then until the amplitudes settle. The decrease q of the
    // correctable defect estimates the iteration's contraction, and so the amplitudes'
    // remaining change q/(1 − q)·|ΔA_s|; it must be below the tolerance at two corrections
    // in a row, since the amplitudes overshoot and turn where the defect falls steadily.
    // At the defect's floor (a further correction cannot reduce it) the last change itself
    // must be below the tolerance.
    loop {
        Control::cancelled_by(cancel).check()?;
        corrections += 1;
        // One correction: the slaved response e_⊥ of ė − Ae = d_⊥, then the reduced
        // orbit's response ζ to the feedback g = Ψᴴ(R(X + e_⊥) − Ẋ); X += Φζ + Φ̄ζ̄ + e_⊥.
        let (e, harmonics) = samples.slaved(&mut resolvent, &outside, top)?;
        first.get_or_insert(harmonics);
        let mut shifted = crate::error::try_zeros(it.x.len(), "the corrected orbit")?;
        shifted
            .iter_mut()
            .zip(it.x.iter().zip(&e))
            .for_each(|(s, (a, b))| *s = a + b);
        let mut g = residuals(&shifted)?;
        g.iter_mut().zip(&it.rate).for_each(|(a, b)| *a -= b);
        let (zeta, dt) = samples.reduced_response(&orbit, &samples.modal(&g), opts, cancel)?;
        let step = samples.lifted(&zeta)?;
        it.x.iter_mut()
            .zip(step.iter().zip(&e))
            .for_each(|(x, (a, b))| *x += a + b);
        it.period += dt;
        it.rate = rate_of(&it.x, it.period)?;
        it.r = residuals(&it.x)?;
        let ((split, [corrected, _, _]), now) = samples.correctable(&it.r, &it.rate, top)?;
        outside = split;
        let next = samples.amplitudes(&outputs, &it.x, it.period);
        if !now.is_finite() || next.iter().any(|a| !a.is_finite()) {
            return Err(Error::NotFound(format!(
                "the corrected orbit's defect or amplitude at u = {u} is not finite after \
                 correction {corrections}"
            )));
        }
        if (0..outputs.len()).any(|i| next[i] < COLLAPSE * reduced[i]) {
            return Err(unsettled(
                u,
                defect,
                format!("falls to the equilibrium at correction {corrections}"),
            ));
        }
        let at_floor = now <= DEFECT_FLOOR;
        let q = now / residual;
        if !at_floor && !(q < 1.0) {
            return Err(unsettled(
                u,
                defect,
                format!(
                    "does not settle: correction {corrections} took its defect from \
                     {residual:.3e} to {now:.3e}"
                ),
            ));
        }
        let passed = (0..outputs.len()).all(|i| {
            let change = (next[i] - amplitudes[i]).abs();
            let tolerance = opts.rtol * (reduced[i] - next[i]).abs() + AMPLITUDE_ATOL * next[i];
            if at_floor {
                return change <= tolerance;
            }
            q / (1.0 - q) * change <= tolerance
        });
        let settled = passed && (passed_before || at_floor);
        passed_before = passed;
        for i in 0..outputs.len() {
            changes[i] = (next[i] - amplitudes[i]).abs();
        }
        (amplitudes, residual) = (next, now);
        if settled {
            let error = |i: usize| (reduced[i] - amplitudes[i]) / amplitudes[i];
            let i = (0..outputs.len())
                .max_by(|&a, &b| error(a).abs().total_cmp(&error(b).abs()))
                .unwrap_or(0);
            let report = RomCheck {
                u,
                state: outputs[i].name.clone(),
                amplitude: reduced[i],
                corrected_amplitude: amplitudes[i],
                amplitude_error: error(i),
                period,
                period_error: (period - it.period) / it.period,
                defect,
                defect_inside,
                defect_outside,
                corrected_defect: corrected,
                corrections,
                evaluations: evaluations + counted.evaluations(),
            };
            return Ok((report, (first.unwrap_or_default(), outputs[i].clone())));
        }
        if corrections == opts.max_corrections {
            let worst = (0..outputs.len())
                .map(|i| changes[i] / amplitudes[i])
                .fold(0.0, f64::max);
            return Err(unsettled(
                u,
                defect,
                format!(
                    "is still moving after {corrections} correction(s) (the last changed the \
                     amplitude by {worst:.2e} of itself, the defect ratio q = {q:.3}; a larger \
                     `max_corrections` may settle it)"
                ),
            ));
        }
    }
}

/// An iterate of the corrected orbit: samples X at the reduced orbit's phases jT/N
/// (point-major N × n), its period, its rate Ẋ and the residuals R(X).
struct Iterate {
    x: Vec<f64>,
    period: f64,
    rate: Vec<f64>,
    r: Vec<f64>,
}

/// The refusal of an estimate whose corrections do not settle (`why`).
fn unsettled(u: f64, defect: f64, why: String) -> Error {
    Error::NotFound(format!(
        "the reduced model is too far from the full one at u = {u} for an estimate: its \
         orbit, corrected towards the full model's (defect {defect:.3e} of the reduced \
         orbit), {why}; its error may be well beyond any estimate from it (add modes)"
    ))
}

/// a − b.
fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// Settings of [`rank_modes`] and [`choose_modes`].
#[derive(Debug, Clone, PartialEq)]
pub struct RankOptions {
    /// How many modes besides those already chosen are tried: those that take the largest
    /// part in the slaved response of the chosen set's check (one member of each pair,
    /// Im ≥ 0).
    pub candidates: usize,
    /// Orders of the trial reduced models.
    pub order: usize,
    /// ū-orders of the trial reduced models.
    pub param_order: usize,
    /// How the trial models are built; `None`: from the model's analytic forms where it
    /// has them, otherwise by finite differences.
    pub method: Option<crate::rom::Method>,
    /// The state or output whose amplitude is judged (`None`: as in [`check`]).
    pub state: Option<String>,
    /// The check of each trial model.
    pub check: CheckOptions,
}

impl Default for RankOptions {
    fn default() -> Self {
        RankOptions {
            candidates: 6,
            order: 5,
            param_order: 3,
            method: None,
            state: None,
            check: CheckOptions::default(),
        }
    }
}

/// One trial mode set and what its check found.
#[derive(Debug, Clone, PartialEq)]
pub struct RankedModes {
    /// The modes' eigenvalues at ū₀ (Im ≥ 0), the critical one first.
    pub eigenvalues: Vec<C64>,
    /// The largest estimated relative amplitude error over the checked ū (signed), +∞
    /// when a check failed.
    pub amplitude_error: f64,
    /// The checks, one per ū (empty when the model could not be built).
    pub checks: Vec<RomCheck>,
    /// Why the set could not be built or checked.
    pub failure: Option<String>,
}

/// The method of the trial models: analytic where the model gives its second-order form.
fn trial_method<M: Residual + ?Sized>(model: &M, u0: f64) -> crate::rom::Method {
    let n = model.dim();
    let z = vec![ZERO; n];
    let mut out = vec![ZERO; n];
    if model.form(2, 0, u0, &[&z, &z], &mut out) {
        crate::rom::Method::Analytic
    } else {
        crate::rom::Method::FiniteDifference(Default::default())
    }
}

/// Eigenpairs of A(ū₀) for the candidate pool: every one of a small model; for a large
/// one those nearest the harmonics 0, iω, …, H iω that the check's slaved response
/// resolves (shift-invert, `k` each; a Krylov run that cannot separate a cluster is
/// retried with more pairs).
fn pool<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    omega: f64,
    harmonics: usize,
    k: usize,
) -> Result<crate::linalg::eigen::Eigen> {
    if crate::stability::is_dense(model, u0)? {
        return crate::linalg::eigen::eigen(model, u0);
    }
    let linear = crate::linalg::shift_invert::linear(model, u0)?;
    let opts = crate::linalg::shift_invert::ShiftInvertOptions::default();
    let n = model.dim();
    let mut found: Vec<(C64, Vec<C64>, Vec<C64>, f64)> = Vec::new();
    for m in 0..=harmonics {
        let sigma = C64::new(0.0, m as f64 * omega);
        let e = (0..4)
            .map(|extra| {
                crate::linalg::shift_invert::nearest_linear(
                    &linear,
                    (k + 3 * extra).min(n),
                    sigma,
                    &opts,
                )
            })
            .find(|r| r.is_ok())
            .unwrap_or_else(|| {
                crate::linalg::shift_invert::nearest_linear(&linear, k.min(n), sigma, &opts)
            })?;
        for j in 0..e.values.len() {
            let l = e.values[j];
            if found
                .iter()
                .any(|f| (f.0 - l).norm() <= 1e-10 * (1.0 + l.norm()))
            {
                continue;
            }
            found.push((
                l,
                (0..n).map(|i| e.right[(i, j)]).collect(),
                (0..n).map(|i| e.left[(i, j)]).collect(),
                e.overlap[j],
            ));
        }
    }
    Ok(crate::linalg::eigen::Eigen {
        values: found.iter().map(|f| f.0).collect(),
        right: Mat::from_fn(n, found.len(), |i, j| found[j].1[i]),
        left: Mat::from_fn(n, found.len(), |i, j| found[j].2[i]),
        overlap: found.iter().map(|f| f.3).collect(),
    })
}

/// The candidate eigenvalues besides `chosen`, by evidence: the `count` modes of the pool
/// that take the largest part in the slaved response of the base model's check, measured
/// in the judged output, Σ_k w_k |c·φ_j| |ψ_jᴴ x_k|.
fn candidate_eigenvalues(
    eig: &crate::linalg::eigen::Eigen,
    chosen: &[C64],
    slaved: &Slaved,
    count: usize,
) -> Vec<C64> {
    let (harmonics, output) = slaved;
    let n = eig.right.nrows();
    let same = |a: C64, b: C64| (a - b).norm() <= 1e-8 * (1.0 + b.norm());
    let mut scored: Vec<(f64, C64)> = Vec::new();
    for j in 0..eig.values.len() {
        let l = eig.values[j];
        if l.im < 0.0 || chosen.iter().any(|&c| same(l, c)) || scored.iter().any(|s| same(l, s.1)) {
            continue;
        }
        let gain: C64 = output
            .weights
            .iter()
            .map(|&(i, c)| eig.right[(i, j)] * c)
            .sum();
        let part: f64 = harmonics
            .iter()
            .map(|(k, x)| {
                let a: C64 = (0..n).map(|i| eig.left[(i, j)].conj() * x[i]).sum();
                (if *k == 0 { 1.0 } else { 2.0 }) * a.norm()
            })
            .sum();
        scored.push((gain.norm() * part, l));
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    scored.into_iter().take(count).map(|s| s.1).collect()
}

/// Up to `count` eigenvalues of `eig` (Im ≥ 0) not among `chosen`, least damped first.
fn least_damped(eig: &crate::linalg::eigen::Eigen, chosen: &[C64], count: usize) -> Vec<C64> {
    let same = |a: C64, b: C64| (a - b).norm() <= 1e-8 * (1.0 + b.norm());
    let mut found: Vec<C64> = Vec::new();
    for &l in eig.values.iter() {
        if l.im >= 0.0 && !chosen.iter().any(|&c| same(l, c)) && !found.iter().any(|&f| same(l, f))
        {
            found.push(l);
        }
    }
    found.sort_by(|a, b| b.re.total_cmp(&a.re));
    found.truncate(count);
    found
}

/// The reduced model on the critical pair and the modes nearest `eigenvalues[1..]`.
fn build_trial<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    eigenvalues: &[C64],
    method: crate::rom::Method,
    opts: &RankOptions,
) -> Result<Rom> {
    let selectors: Vec<_> = std::iter::once(crate::linalg::eigen::ModeSelector::Critical)
        .chain(
            eigenvalues[1..]
                .iter()
                .map(|&l| crate::linalg::eigen::ModeSelector::Near(l)),
        )
        .collect();
    let modes = crate::rom::Modes::select(model, u0, &selectors)?;
    Rom::from_modes(
        model,
        u0,
        modes,
        RomOptions {
            order: opts.order,
            param_order: opts.param_order,
            method,
        },
    )
}

/// The trial set `eigenvalues`: built at ū₀ and checked at every ū of `us`.
fn trial<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    eigenvalues: Vec<C64>,
    us: &[f64],
    method: crate::rom::Method,
    opts: &RankOptions,
    cancel: &Cancel<'_>,
) -> Result<(RankedModes, Option<(Rom, Slaved)>)> {
    let failed = |eigenvalues, checks, why: String| RankedModes {
        eigenvalues,
        amplitude_error: f64::INFINITY,
        checks,
        failure: Some(why),
    };
    let rom = match build_trial(model, u0, &eigenvalues, method, opts) {
        Ok(rom) => rom,
        Err(e) if e.aborts() => return Err(e),
        Err(e) => return Ok((failed(eigenvalues, Vec::new(), e.to_string()), None)),
    };
    let (mut checks, mut evidence) = (Vec::new(), None);
    let mut worst = 0.0f64;
    for &u in us {
        let mut eval = |w: &[f64], th: &[Theta], out: &mut [f64]| model.residual_batch(w, th, out);
        let state = opts.state.as_deref();
        match check_detailed(&rom, model, u, state, &opts.check, &mut eval, cancel) {
            Ok((c, slaved)) => {
                if c.amplitude_error.abs() > worst.abs() {
                    worst = c.amplitude_error;
                }
                checks.push(c);
                evidence.get_or_insert(slaved);
            }
            Err(e) if e.aborts() => return Err(e),
            Err(e) => {
                // The checks that passed still say which modes the slaved response is in.
                let why = format!("at u = {u}: {e}");
                return Ok((
                    failed(eigenvalues, checks, why),
                    evidence.map(|slaved| (rom, slaved)),
                ));
            }
        }
    }
    let ranked = RankedModes {
        eigenvalues,
        amplitude_error: worst,
        checks,
        failure: None,
    };
    Ok((ranked, evidence.map(|slaved| (rom, slaved))))
}

/// The default ū of the checks: 5 % above ū₀ (by 0.05·max(|ū₀|, 1) for a parameter that
/// need not be positive).
pub fn default_check_speed<M: Residual + ?Sized>(model: &M, u0: f64) -> f64 {
    if model.positive_u() {
        1.05 * u0
    } else {
        u0 + 0.05 * u0.abs().max(1.0)
    }
}

/// Mode sets ranked by evidence, best first: the modes `chosen` (the critical pair when
/// empty) alone and with each of [`RankOptions::candidates`] further modes, each built at
/// `u0` and [`check`]ed at every ū of `us` against the model; ranked by the largest
/// estimated amplitude error (sets that could not be built or checked last). The
/// candidates are the modes that take the largest part in the slaved response of the
/// base set's check at `us[0]` (in the judged output): every mode of a small model is
/// considered, and those nearest the harmonics 0, iω, …, H iω of a large one
/// ([`CheckOptions::harmonics`]); where the base set cannot be checked, the least damped
/// of those modes. `ctl` is told the sets checked (of 1 + candidates) and can cancel.
/// Orders, check settings and `state` are checked first (an error naming them, rather
/// than every set failing alike).
pub fn rank_modes<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    chosen: &[C64],
    us: &[f64],
    opts: &RankOptions,
    ctl: &Control<'_>,
) -> Result<Vec<RankedModes>> {
    let cancel = ctl.cancel;
    let u0 = model.check_u(u0)?;
    if us.is_empty() {
        return Err(Error::invalid("u", "needs at least one value"));
    }
    for &u in us {
        model.check_u(u)?;
    }
    // Settings that would fail every trial are the caller's error, not a set's failure.
    crate::rom::tensor::check_orders(opts.order, opts.param_order)?;
    opts.check.validate()?;
    if let Some(name) = &opts.state {
        let known =
            model.state_names().contains(name) || model.outputs().iter().any(|o| &o.name == name);
        if !known {
            return Err(Error::invalid(
                "state",
                format!("the model has no state or output `{name}`"),
            ));
        }
    }
    let critical =
        crate::rom::Modes::select(model, u0, &[crate::linalg::eigen::ModeSelector::Critical])?
            .eigenvalues[0];
    let mut base = vec![critical];
    base.extend(
        chosen
            .iter()
            .filter(|c| (**c - critical).norm() > 1e-8 * (1.0 + critical.norm())),
    );
    let method = opts.method.unwrap_or_else(|| trial_method(model, u0));
    // The evidence for the candidates: the slaved response of the base model's first
    // check that passed (the base set is ranked with its failure if a later ū refuses).
    // Without it (no ū can be checked: a linear reduced model without a limit cycle, say)
    // the candidates are the least damped modes.
    let (first, evidence) = trial(model, u0, base.clone(), us, method, opts, cancel)?;
    let eig = pool(
        model,
        u0,
        critical.im,
        opts.check.harmonics,
        2 * opts.candidates + 2,
    )?;
    let extra = match &evidence {
        Some((_, slaved)) => candidate_eigenvalues(&eig, &base, slaved, opts.candidates),
        None => least_damped(&eig, &base, opts.candidates),
    };
    let total = 1 + extra.len();
    (ctl.progress)(1, total);
    let mut ranked = vec![first];
    for l in extra {
        let mut set = base.clone();
        set.push(l);
        ranked.push(trial(model, u0, set, us, method, opts, cancel)?.0);
        (ctl.progress)(ranked.len(), total);
    }
    ranked.sort_by(|a, b| a.amplitude_error.abs().total_cmp(&b.amplitude_error.abs()));
    Ok(ranked)
}

/// `n_modes` modes chosen greedily by evidence: from the critical pair, the candidate
/// whose addition checks best at `us` ([`rank_modes`]), until there are `n_modes`; the
/// eigenvalues (critical first) and the ranking of the last step.
pub fn choose_modes<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    n_modes: usize,
    us: &[f64],
    opts: &RankOptions,
    ctl: &Control<'_>,
) -> Result<(Vec<C64>, Vec<RankedModes>)> {
    if n_modes == 0 || n_modes > crate::rom::poly::MAX_MODES {
        return Err(Error::invalid(
            "n_modes",
            format!("must be 1..={}, got {n_modes}", crate::rom::poly::MAX_MODES),
        ));
    }
    let mut chosen: Vec<C64> = Vec::new();
    loop {
        let ranked = rank_modes(model, u0, &chosen, us, opts, ctl)?;
        let size = 1 + chosen.len();
        if size >= n_modes {
            let base = ranked
                .iter()
                .find(|r| r.eigenvalues.len() == size)
                .map(|r| r.eigenvalues.clone())
                .unwrap_or_default();
            return Ok((base, ranked));
        }
        if !ranked.iter().any(|r| r.eigenvalues.len() == size + 1) {
            return Err(Error::invalid(
                "n_modes",
                format!("the model has no mode to add to the {size} chosen, got {n_modes}"),
            ));
        }
        let best = ranked
            .iter()
            .find(|r| r.eigenvalues.len() == size + 1 && r.failure.is_none())
            .ok_or_else(|| {
                Error::NotFound(format!(
                    "no candidate mode gives a reduced model that can be checked at u = {us:?} \
                     (with {size} modes chosen)"
                ))
            })?;
        if size + 1 == n_modes {
            let modes = best.eigenvalues.clone();
            return Ok((modes, ranked));
        }
        chosen = best.eigenvalues[1..].to_vec();
    }
}
