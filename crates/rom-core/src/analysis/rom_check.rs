//! How good a reduced model is at one ū: an a-posteriori estimate of the error of its
//! limit-cycle amplitude from a few full-order residual evaluations along its orbit.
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
//! δW = Φζ + Φ̄ζ̄ + e_⊥ and, with the output y = c·W, the amplitude changes by
//! δA = (c·δW(t_max) − c·δW(t_min))/2 at the extremes of c·W_r (envelope theorem). The
//! estimated relative error of the reduced amplitude is (A − (A + δA))/(A + δA).
//!
//! **Cost.** 2N + 1 residual evaluations (N samples per period, two batches, and the
//! equilibrium check), one factorisation
//! and solve per harmonic (dense below [`crate::stability::DENSE_MAX_DIM`] states, sparse
//! LU of ikωI − A or ikωE − Â above), and reduced-model integrations.
//!
//! **What it neglects.** The slaved response uses A at the equilibrium rather than the
//! Jacobian J(t) along the orbit, and the correction is one block Gauss–Seidel sweep (the
//! slaved modes from the reduced orbit, then the reduced orbit from them), not a Newton
//! step of the coupled problem. Both are higher order near the Hopf point, where the
//! estimate is within a few per cent of the true error (the supercritical aerofoil, up to
//! 1.2 U_F). On orbits of large amplitude with strongly varying stiffness (the
//! subcritical aerofoil's upper branch, whose pitch stiffness varies tenfold over a cycle)
//! it can be several times too small; there the reduced orbit is far from the true one
//! (its frequency 6–26 % off, states off by 26–200 % of their amplitude), and no
//! first-order estimate from it holds: a full Newton step of the full-order orbit problem
//! from it, by Fourier collocation with J(t), was 2–10 times too large in trials. The
//! check therefore measures its correction's own second-order part, the amplitude of
//! y + δy itself against A + δA: where that part exceeds both |δA| and
//! [`SECOND_ORDER_FLOOR`]·A, the estimate is refused as out of its validity
//! ([`Error::NotFound`]), as it is where A + δA ≤ 0. On the subcritical aerofoil this
//! refuses six of the seven estimates of the pitch that are 3–8 times off, and none of
//! the pitch on the supercritical one. (Neither the fixed-point iteration of the slaved response with J(t), nor a GMRES solve of the coupled Newton step preconditioned by
//! these two solves, improved on the sweep in trials on the aerofoil: the first diverges,
//! the second was further off for the supercritical cases. Nor did an Anderson-accelerated
//! iteration of e_⊥ = (d/dt − A)⁻¹[(I − P)R(W_r + e_⊥) − Ae_⊥] with the reduced orbit held
//! fixed: for the critical pair alone it does not converge in 10 sweeps, and its estimates
//! are worse on both aerofoils, of the wrong sign from 1.1 U_F.)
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
//! assert!((c.amplitude_error + 0.0111).abs() < 5e-4);
//! assert_eq!(c.evaluations, 2 * opts.samples + 1);
//! # Ok::<(), rom_core::Error>(())
//! ```

use crate::analysis::lco::{self, AmplitudeOptions, Status};
use crate::analysis::orbit::{self, norm, Family, Member, OrbitOptions, RomFamily};
use crate::error::{Error, Result};
use crate::integrate::ode::{OdeSystem, Problem};
use crate::model::{Control, Output, Residual, Theta};
use crate::rom::{Rom, RomOptions};
use faer::Mat;
use num_complex::Complex64 as C64;
use std::f64::consts::PI;
use std::sync::atomic::AtomicBool;

const ZERO: C64 = C64::new(0.0, 0.0);

/// The check refuses to estimate where the second-order part of its correction, the
/// amplitude of y + δy less A + δA, exceeds both |δA| and this fraction of A.
pub const SECOND_ORDER_FLOOR: f64 = 1e-3;

/// Settings of [`check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Samples of the orbit per period, N (full-order evaluations: N per batch), in
    /// 16..=[`MAX_SAMPLES`].
    pub samples: usize,
    /// Highest harmonic k of the slaved response solved for (one solve each).
    pub harmonics: usize,
    /// Longest reduced simulation towards the limit cycle, in periods of the critical mode.
    pub max_periods: usize,
    /// The periodic-orbit iteration and the integrations.
    pub orbit: OrbitOptions,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            samples: 64,
            harmonics: 7,
            max_periods: 20_000,
            orbit: OrbitOptions::default(),
        }
    }
}

/// The most samples per period [`check`] takes. The forcing of the reduced response is
/// interpolated through every sample's harmonic (N/2 of them), evaluated at every step of
/// its integration: the cost grows as N², about 4 s at this N for the aerofoil.
pub const MAX_SAMPLES: usize = 4096;

impl CheckOptions {
    /// `Ok` for samples in 16..=[`MAX_SAMPLES`], else an error naming `samples`.
    pub fn validate(&self) -> Result<()> {
        if !(16..=MAX_SAMPLES).contains(&self.samples) {
            return Err(Error::invalid(
                "samples",
                format!("must be between 16 and {MAX_SAMPLES}, got {}", self.samples),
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
    /// The first-order corrected amplitude A + δA.
    pub corrected_amplitude: f64,
    /// The estimated relative error of `amplitude`, (A − (A + δA))/(A + δA).
    pub amplitude_error: f64,
    /// The reduced orbit's period T.
    pub period: f64,
    /// The estimated relative error of the period, −δT/(T + δT).
    pub period_error: f64,
    /// RMS over the period of ‖d‖ relative to the RMS of ‖Ẇ_r‖.
    pub defect: f64,
    /// The same of the part inside the modes' span, P d.
    pub defect_inside: f64,
    /// The same of the part outside, (I − P) d.
    pub defect_outside: f64,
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
/// [`Error::NotFound`] where the corrected amplitude A + δA is not positive: the reduced
/// model is then too far from the full one for a first-order estimate.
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
    /// ż_j, the modal rates.
    zdot: Vec<Vec<C64>>,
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
        cancel: &AtomicBool,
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
        let (mut fs, mut zdot) = (Vec::with_capacity(big_n), Vec::with_capacity(big_n));
        for (j, &tj) in t.iter().enumerate() {
            let y = tr.state(j)?.to_vec();
            let mut f = vec![0.0; d];
            sys.rhs(tj, &y, &mut f)?;
            let (z, zd) = (family.modal(&y), family.modal(&f));
            lift(rom, &z, &mut w[j * n..(j + 1) * n]);
            lift(rom, &zd, &mut wdot[j * n..(j + 1) * n]);
            fs.push(f);
            zdot.push(zd);
        }
        Ok(Samples {
            rom,
            family,
            sys,
            period,
            t,
            fs,
            zdot,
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
    fn lifted(&self, zeta: &[f64]) -> Vec<f64> {
        let (n, d) = (self.rom.n(), self.family.dim());
        let mut out = vec![0.0; self.len() * n];
        for j in 0..self.len() {
            self.lift(
                &self.family.modal(&zeta[j * d..(j + 1) * d]),
                &mut out[j * n..(j + 1) * n],
            );
        }
        out
    }

    /// The part outside the modal span of the defect d = R(W_r) − Ẇ_r (`r` the residuals
    /// on the samples), with the relative sizes ‖d‖, ‖d_∥‖, ‖d_⊥‖ over ‖Ẇ_r‖.
    fn split_defect(&self, r: &[f64]) -> Result<(Vec<f64>, [f64; 3])> {
        let n = self.rom.n();
        let mut outside = crate::error::try_zeros(self.len() * n, "the defect")?;
        let (mut sq_d, mut sq_in, mut sq_out, mut sq_rate) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..self.len() {
            let span = j * n..(j + 1) * n;
            let dj: Vec<f64> = r[span.clone()]
                .iter()
                .zip(&self.wdot[span.clone()])
                .map(|(a, b)| a - b)
                .collect();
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
        cancel: &AtomicBool,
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

/// [`check`], also returning the slaved response's harmonics and the judged output.
fn check_detailed<M: Residual + ?Sized>(
    rom: &Rom,
    model: &M,
    u: f64,
    state: Option<&str>,
    opts: &CheckOptions,
    eval: &mut Evaluator<'_>,
    cancel: &AtomicBool,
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
    let (w, period) = (&samples.w, samples.period);
    // The defect d = R(W_r) − Ẇ_r and its split.
    let thetas = vec![Theta::at(u); big_n];
    let mut r = crate::error::try_zeros(big_n * n, "the defect")?;
    eval(w, &thetas, &mut r)?;
    crate::model::check_residual_finite(&r, n, 0)?;
    let (outside, [defect, defect_inside, defect_outside]) = samples.split_defect(&r)?;
    // The slaved response e_⊥ of ė − Ae = d_⊥, then the reduced orbit's response to the
    // feedback g = Ψᴴ R(W_r + e_⊥) − ż (which also carries the in-span defect).
    let counted = Counted {
        model,
        count: 0.into(),
    };
    let mut resolvent = Resolvent::new(&counted, u)?;
    let top = opts.harmonics.min(big_n / 2 - 1);
    let (e, harmonics) = samples.slaved(&mut resolvent, &outside, top)?;
    let shifted: Vec<f64> = w.iter().zip(&e).map(|(a, b)| a + b).collect();
    let mut r2 = crate::error::try_zeros(big_n * n, "the feedback")?;
    eval(&shifted, &thetas, &mut r2)?;
    crate::model::check_residual_finite(&r2, n, big_n)?;
    let g: Vec<f64> = samples
        .modal(&r2)
        .iter()
        .zip((0..big_n).flat_map(|j| family.active_state(&samples.zdot[j])))
        .map(|(a, b)| a - b)
        .collect();
    let (zeta, dt) = samples.reduced_response(&orbit, &g, opts, cancel)?;
    // δW on the samples and the amplitude of the judged output: the one named, else the
    // model's output with the largest estimated error, else its state of largest amplitude.
    let dwz = samples.lifted(&zeta);
    let dw: Vec<f64> = dwz.iter().zip(&e).map(|(a, b)| a + b).collect();
    let judge = |output: &Output| -> (f64, f64, f64) {
        let (y, dy): (Vec<f64>, Vec<f64>) = (0..big_n)
            .map(|j| {
                let span = j * n..(j + 1) * n;
                (output.eval(&w[span.clone()]), output.eval(&dw[span]))
            })
            .unzip();
        amplitude_change(&y, &dy, period)
    };
    let relative = |(a, d, _): (f64, f64, f64)| (d / (a + d)).abs();
    let output = match state {
        None if !rom.outputs.is_empty() => rom
            .outputs
            .iter()
            .max_by(|a, b| relative(judge(a)).total_cmp(&relative(judge(b))))
            .cloned()
            .unwrap_or_else(|| unreachable!("the outputs are not empty")),
        _ => judged_output(rom, state, w)?,
    };
    let (amplitude, delta, direct) = judge(&output);
    let corrected = amplitude + delta;
    if !(corrected > 0.0) {
        // An amplitude is positive: a first-order correction that takes it to zero or
        // below is far outside its validity, and its "error" would be meaningless.
        return Err(Error::NotFound(format!(
            "the reduced model is too far from the full one at u = {u} for a first-order \
             estimate: the correction {delta:.4e} of the amplitude {amplitude:.4e} of `{}` \
             leaves none (its error is of the order of 100 % or more; add modes)",
            output.name
        )));
    }
    // The correction's own second-order part: the amplitude of y + δy against A + δA.
    let second = (direct - amplitude - delta).abs();
    if second > delta.abs().max(SECOND_ORDER_FLOOR * amplitude) {
        return Err(Error::NotFound(format!(
            "the reduced model is too far from the full one at u = {u} for a first-order \
             estimate: the correction changes the amplitude {amplitude:.4e} of `{}` by \
             {delta:.4e} to first order but by {:.4e} in full, so its error may be well \
             beyond the estimate (add modes)",
            output.name,
            direct - amplitude
        )));
    }
    let report = RomCheck {
        u,
        state: output.name.clone(),
        amplitude,
        corrected_amplitude: corrected,
        amplitude_error: -delta / corrected,
        period,
        period_error: -dt / (period + dt),
        defect,
        defect_inside,
        defect_outside,
        evaluations: 2 * big_n + counted.count.into_inner(),
    };
    Ok((report, (harmonics, output)))
}

/// Half the peak-to-peak A of the periodic samples `y`, its first-order change δA by the
/// perturbation `dy` (read off their trigonometric interpolants at the extremes of y,
/// located on a grid 16 times finer), and the amplitude of y + dy itself on that grid.
fn amplitude_change(y: &[f64], dy: &[f64], period: f64) -> (f64, f64, f64) {
    let top = y.len() / 2 - 1;
    let (fy, fd) = (
        Fourier::new(y, 1, period, top),
        Fourier::new(dy, 1, period, top),
    );
    let fine = 16 * y.len();
    let (mut hi, mut lo) = ((f64::NEG_INFINITY, 0.0), (f64::INFINITY, 0.0));
    let (mut hi_sum, mut lo_sum) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut v, mut d) = ([0.0], [0.0]);
    for k in 0..fine {
        let tk = period * k as f64 / fine as f64;
        fy.at(tk, &mut v);
        fd.at(tk, &mut d);
        if v[0] > hi.0 {
            hi = (v[0], tk);
        }
        if v[0] < lo.0 {
            lo = (v[0], tk);
        }
        hi_sum = hi_sum.max(v[0] + d[0]);
        lo_sum = lo_sum.min(v[0] + d[0]);
    }
    let (mut a, mut b) = ([0.0], [0.0]);
    fd.at(hi.1, &mut a);
    fd.at(lo.1, &mut b);
    (
        0.5 * (hi.0 - lo.0),
        0.5 * (a[0] - b[0]),
        0.5 * (hi_sum - lo_sum),
    )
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
    cancel: &AtomicBool,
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
                return Ok((
                    failed(eigenvalues, checks, format!("at u = {u}: {e}")),
                    None,
                ))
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
    // The evidence for the candidates: the slaved response of the base model's check at
    // the first ū. Without it (the base set cannot be checked: a linear reduced model
    // without a limit cycle, say) the candidates are the least damped modes, and the base
    // set is ranked with its failure.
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
