//! Periodic orbits of a full-order model by harmonic balance (time-spectral collocation)
//! and a matrix-free Newton–Krylov method: the full model's own limit cycle, started from
//! a reduced model's, at a cost that grows with n only through residual evaluations and
//! the linear solves of its equilibrium Jacobian.
//!
//! # Equations
//! In the phase θ = ωt the orbit W(θ) is 2π-periodic and ω W′(θ) = R(W(θ), ū). At the N
//! samples θ_j = 2πj/N (N even) with the Fourier differentiation matrix D (symbol ik for
//! |k| < N/2, 0 at the Nyquist harmonic; Trefethen, *Spectral Methods in MATLAB*, ch. 3),
//! the unknowns X = (W_0 … W_{N−1}, ω) solve the nN + 1 equations
//!
//! F_j = ω (D W)_j − R(W_j, ū) = 0,  p = Σ_j ⟨(D W_s)_j, W_j − W_{s,j}⟩ = 0,
//!
//! the last a phase condition against the start W_s (it fixes the shift along the orbit).
//!
//! # Newton–Krylov
//! Each Newton step solves [ω D⊗I − diag J_j, D W; (D W_s)ᵀ, 0] δX = −(F, p) by restarted
//! GMRES, matrix-free: J_j v_j = (R(W_j + εv_j) − R(W_j − εv_j))/(2ε), all N samples in
//! one batch of 2N evaluations per product. It is preconditioned on the right by the
//! linear part, (ω₀ D⊗I − I⊗A)⁻¹ with A = ∂R/∂W at the equilibrium, which the Fourier
//! transform in θ splits into one solve (ikω₀ I − A) y_k = x_k per harmonic k = 0..N/2
//! (dense LU up to 200 states, sparse LU of the pencil above; N/2 factorisations, since
//! k = 0 and the Nyquist harmonic share the shift 0, each kept while ω stays within 2 % of
//! the ω₀ they were made at): exact where the orbit is linear, so that GMRES iterates
//! only on what the nonlinearity adds. Steps are damped by halving until ‖F‖ falls. The
//! iteration has converged when ‖F‖ ≤ tol·‖ω D W‖, or, where the residual's round-off
//! keeps it above that (a stiff model's residual is a small difference of large terms),
//! when no step reduces it any more and it is below [`FLOOR`].
//!
//! *Cost:* N evaluations per residual, 2N per Krylov iteration and 2N per GMRES cycle (its
//! true residual), N/2 factorisations, and O(N² n) for the transforms per preconditioner
//! application; memory about (m + 8) N n values for GMRES(m) (m = 40 by default: 300 MB
//! at n = 12,000, N = 64). *Why not shooting:* shooting a large stiff model
//! needs an implicit integration per Krylov iteration and its monodromy is dominated by
//! the stiff modes; collocation treats all modes alike and the preconditioner removes the
//! stiff linear ones.

use crate::analysis::rom_check::{Evaluator, Fourier, Resolvent};
use crate::error::{Error, Result};
use crate::model::{Control, Residual, Theta};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;

/// Settings of [`periodic_orbit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceOptions {
    /// Converged when ‖F‖ ≤ `tol`·‖ω D W‖ (RMS norms over the samples), or at the
    /// residual's round-off floor when that is below [`FLOOR`] (module docs).
    pub tol: f64,
    /// Newton steps at most.
    pub max_iter: usize,
    /// Krylov vectors before a GMRES restart.
    pub restart: usize,
    /// Krylov iterations per Newton step at most.
    pub max_krylov: usize,
}

impl Default for BalanceOptions {
    fn default() -> Self {
        BalanceOptions {
            tol: 1e-9,
            max_iter: 20,
            restart: 40,
            max_krylov: 400,
        }
    }
}

/// The most samples per period (the transforms cost O(N² n)).
pub const MAX_SAMPLES: usize = 1024;

/// The most states for which the shifted solves use dense LUs (a model with a sparse
/// linear part above it takes sparse ones).
const DENSE_MAX: usize = 200;

/// A stalled iteration is accepted as converged at its round-off floor only below this
/// relative residual.
pub const FLOOR: f64 = 1e-5;

/// The preconditioner is refactorised when ω has moved by more than this fraction from the
/// ω₀ its factorisations were made at.
const REFACTOR: f64 = 0.02;

/// A periodic orbit of the full-order model by [`periodic_orbit`].
#[derive(Debug, Clone, PartialEq)]
pub struct BalancedOrbit {
    /// The parameter value ū.
    pub u: f64,
    /// The period T = 2π/ω.
    pub period: f64,
    /// The number n of states of each sample.
    pub n: usize,
    /// The states W(t_j) at t_j = jT/N, point-major N × n.
    pub w: Vec<f64>,
    /// ‖F‖/‖ω D W‖ at the accepted iterate.
    pub residual: f64,
    /// Newton steps taken.
    pub newton_steps: usize,
    /// GMRES iterations over all Newton steps.
    pub krylov_iterations: usize,
    /// Full-order residual evaluations spent (the linear part's included where it is
    /// differenced).
    pub evaluations: usize,
}

impl BalancedOrbit {
    /// Half the peak-to-peak of each state over the orbit ([`periodic_amplitudes`]).
    pub fn amplitudes(&self) -> Vec<f64> {
        periodic_amplitudes(&self.w, self.n, self.period)
    }
}

/// Half the peak-to-peak of each component of a T-periodic signal from N equally spaced
/// samples (point-major, `len` per sample, N even), by its trigonometric interpolant
/// (harmonics below N/2): its extremes on a grid 16 times finer than the samples, each
/// refined by the parabola through it and its two neighbours (error O(h³) in the grid
/// spacing h).
pub fn periodic_amplitudes(samples: &[f64], len: usize, period: f64) -> Vec<f64> {
    let big_n = samples.len() / len.max(1);
    let f = Fourier::new(samples, len, period, (big_n / 2).saturating_sub(1));
    let fine = 16 * big_n;
    let h = period / fine as f64;
    let (mut hi, mut lo) = (vec![(f64::MIN, 0.0); len], vec![(f64::MAX, 0.0); len]);
    let mut v = vec![0.0; len];
    for k in 0..fine {
        let t = h * k as f64;
        f.at(t, &mut v);
        for i in 0..len {
            if v[i] > hi[i].0 {
                hi[i] = (v[i], t);
            }
            if v[i] < lo[i].0 {
                lo[i] = (v[i], t);
            }
        }
    }
    // The vertex of the parabola through (t − h, t, t + h).
    let vertex = |i: usize, (y0, t): (f64, f64)| {
        let (ym, yp) = (f.component_at(i, t - h), f.component_at(i, t + h));
        let curvature = ym - 2.0 * y0 + yp;
        if curvature == 0.0 {
            y0
        } else {
            y0 - (yp - ym).powi(2) / (8.0 * curvature)
        }
    };
    (0..len)
        .map(|i| 0.5 * (vertex(i, hi[i]) - vertex(i, lo[i])))
        .collect()
}

/// The Fourier differentiation matrix of period 2π on N (even) points, row-major.
pub(crate) fn differentiation(big_n: usize) -> Result<Vec<f64>> {
    let h = 2.0 * PI / big_n as f64;
    let mut d = crate::error::try_zeros(big_n * big_n, "the differentiation matrix")?;
    for i in 0..big_n {
        for j in 0..big_n {
            if i != j {
                let k = i as f64 - j as f64;
                let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
                d[i * big_n + j] = 0.5 * sign / (0.5 * k * h).tan();
            }
        }
    }
    Ok(d)
}

/// Y = D X for point-major samples X (N × n): (D X)_j = Σ_l D_jl X_l.
pub(crate) fn derivative(d: &[f64], x: &[f64], n: usize) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    derivative_into(d, x, n, &mut y);
    y
}

/// [`derivative`] into `y` (zeros, of X's length).
pub(crate) fn derivative_into(d: &[f64], x: &[f64], n: usize, y: &mut [f64]) {
    let big_n = x.len() / n.max(1);
    for j in 0..big_n {
        let yj = &mut y[j * n..(j + 1) * n];
        for l in 0..big_n {
            let c = d[j * big_n + l];
            if c != 0.0 {
                yj.iter_mut()
                    .zip(&x[l * n..(l + 1) * n])
                    .for_each(|(a, b)| *a += c * b);
            }
        }
    }
}

/// RMS of a vector.
fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The collocation problem at one ū: its evaluations, transforms and preconditioner.
struct Problem<'e, 'f> {
    n: usize,
    big_n: usize,
    u: f64,
    d: Vec<f64>,
    /// D W_s of the start, the phase condition's normal.
    normal: Vec<f64>,
    start: Vec<f64>,
    /// cos kθ_j and sin kθ_j, k = 0..=N/2, row k.
    cos: Vec<f64>,
    sin: Vec<f64>,
    resolvent: Resolvent,
    /// The ω₀ of the factorisations in `resolvent`.
    omega0: f64,
    eval: &'e mut Evaluator<'f>,
    evaluations: usize,
}

impl Problem<'_, '_> {
    fn thetas(&self, k: usize) -> Vec<Theta> {
        vec![Theta::at(self.u); k]
    }

    /// R at every sample, point-major.
    fn residuals(&mut self, w: &[f64]) -> Result<Vec<f64>> {
        let offset = self.evaluations;
        let r = self.trial(w)?;
        crate::model::check_residual_finite(&r, self.n, offset)?;
        Ok(r)
    }

    /// R at every sample of a trial iterate, which may be non-finite where a step went
    /// too far (the model's own errors pass through).
    fn trial(&mut self, w: &[f64]) -> Result<Vec<f64>> {
        let mut r = crate::error::try_zeros(w.len(), "the residuals at the samples")?;
        let th = self.thetas(self.big_n);
        (self.eval)(w, &th, &mut r)?;
        self.evaluations += self.big_n;
        Ok(r)
    }

    /// (F, p) at X = (w, ω), with R(w) in `r`.
    fn equations(&self, w: &[f64], omega: f64, r: &[f64]) -> Vec<f64> {
        let dw = derivative(&self.d, w, self.n);
        let mut f: Vec<f64> = dw.iter().zip(r).map(|(a, b)| omega * a - b).collect();
        let shift: Vec<f64> = w.iter().zip(&self.start).map(|(a, b)| a - b).collect();
        f.push(dot(&self.normal, &shift));
        f
    }

    /// J_j v_j at every sample by central differences, in one batch of 2N evaluations.
    fn jvp(&mut self, w: &[f64], v: &[f64]) -> Result<Vec<f64>> {
        let (n, big_n) = (self.n, self.big_n);
        let mut points = crate::error::try_zeros(2 * w.len(), "the Jacobian products' points")?;
        let mut steps = vec![0.0; big_n];
        for j in 0..big_n {
            let (wj, vj) = (&w[j * n..(j + 1) * n], &v[j * n..(j + 1) * n]);
            let size = vj.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let scale = 1.0 + wj.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let h = if size > 0.0 { 6e-6 * scale / size } else { 0.0 };
            steps[j] = h;
            for (s, sign) in [(0, 1.0), (1, -1.0)] {
                let p = &mut points[(2 * j + s) * n..(2 * j + s + 1) * n];
                p.iter_mut()
                    .zip(wj.iter().zip(vj))
                    .for_each(|(o, (a, b))| *o = a + sign * h * b);
            }
        }
        let mut r = crate::error::try_zeros(points.len(), "the Jacobian products")?;
        let th = self.thetas(2 * big_n);
        (self.eval)(&points, &th, &mut r)?;
        crate::model::check_residual_finite(&r, n, self.evaluations)?;
        self.evaluations += 2 * big_n;
        let mut jv = vec![0.0; w.len()];
        for j in 0..big_n {
            if steps[j] == 0.0 {
                continue;
            }
            let (rp, rm) = r[2 * j * n..(2 * j + 2) * n].split_at(n);
            for i in 0..n {
                jv[j * n + i] = (rp[i] - rm[i]) / (2.0 * steps[j]);
            }
        }
        Ok(jv)
    }

    /// The Newton matrix applied to δX = (δW, δω) at X = (w, ω).
    fn apply(&mut self, w: &[f64], dw: &[f64], omega: f64, x: &[f64]) -> Result<Vec<f64>> {
        let len = w.len();
        let (v, domega) = (&x[..len], x[len]);
        let jv = self.jvp(w, v)?;
        let dv = derivative(&self.d, v, self.n);
        let mut y: Vec<f64> = (0..len)
            .map(|i| omega * dv[i] - jv[i] + domega * dw[i])
            .collect();
        y.push(dot(&self.normal, v));
        Ok(y)
    }

    /// The preconditioner (ω₀ D⊗I − I⊗A)⁻¹ on the W part (identity on δω), harmonic by
    /// harmonic.
    fn precondition(&mut self, x: &[f64]) -> Result<Vec<f64>> {
        let omega = self.omega0;
        let (n, big_n) = (self.n, self.big_n);
        let half = big_n / 2;
        let mut y = vec![0.0; x.len()];
        y[n * big_n] = x[n * big_n];
        for k in 0..=half {
            // x̂_k = Σ_j x_j e^{−ikθ_j}.
            let mut b = vec![C64::new(0.0, 0.0); n];
            for j in 0..big_n {
                let e = C64::new(self.cos[k * big_n + j], -self.sin[k * big_n + j]);
                b.iter_mut()
                    .zip(&x[j * n..(j + 1) * n])
                    .for_each(|(a, v)| *a += e * v);
            }
            // D's symbol is 0 at the Nyquist harmonic, so there the operator is −A.
            let sigma = if k == half {
                C64::new(0.0, 0.0)
            } else {
                C64::new(0.0, k as f64 * omega)
            };
            let s = self.resolvent.solve(sigma, &b)?;
            // x_j = (1/N)(x̂_0 + 2 Σ_{0<k<N/2} Re(x̂_k e^{ikθ_j}) + x̂_{N/2}(−1)ʲ).
            let weight = (if k == 0 || k == half { 1.0 } else { 2.0 }) / big_n as f64;
            for j in 0..big_n {
                let e = C64::new(self.cos[k * big_n + j], self.sin[k * big_n + j]);
                y[j * n..(j + 1) * n]
                    .iter_mut()
                    .zip(&s)
                    .for_each(|(a, v)| *a += weight * (e * v).re);
            }
        }
        Ok(y)
    }
}

/// c·x in a new vector allocated fallibly (a Krylov basis vector: N·n values each).
fn scaled(x: &[f64], c: f64) -> Result<Vec<f64>> {
    let mut v = crate::error::try_with_capacity(x.len(), "the Krylov basis")?;
    v.extend(x.iter().map(|a| a * c));
    Ok(v)
}

/// How [`gmres`] solves: to `rtol` relative, `restart` vectors per cycle, `max_iter`
/// iterations at most, and whether the true residual must confirm convergence.
#[derive(Clone, Copy)]
struct Krylov {
    rtol: f64,
    restart: usize,
    max_iter: usize,
    verify: bool,
}

/// Restarted GMRES with right preconditioning for J δ = b from δ = 0 (Saad, *Iterative
/// Methods for Sparse Linear Systems*, §9.3): the Krylov space of J M⁻¹, the iterate
/// δ = M⁻¹V y; stops when the least-squares residual (with `verify`, the true residual
/// b − Jδ) is below `rtol`·‖b‖, or after `max_iter` iterations (see [`Krylov`]). Returns δ and the
/// iterations taken.
fn gmres(
    apply: &mut dyn FnMut(&[f64]) -> Result<Vec<f64>>,
    precondition: &mut dyn FnMut(&[f64]) -> Result<Vec<f64>>,
    b: &[f64],
    solve: &Krylov,
    ctl: &Control<'_>,
) -> Result<(Vec<f64>, usize)> {
    let Krylov {
        rtol,
        restart,
        max_iter,
        verify,
    } = *solve;
    let norm = |v: &[f64]| dot(v, v).sqrt();
    let target = rtol * norm(b);
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut iterations = 0;
    while iterations < max_iter {
        ctl.check()?;
        let beta = norm(&r);
        if beta <= target {
            break;
        }
        let m = restart.min(max_iter - iterations);
        let mut v: Vec<Vec<f64>> = crate::error::try_with_capacity(m + 1, "the Krylov basis")?;
        v.push(scaled(&r, 1.0 / beta)?);
        let mut h = vec![vec![0.0; m]; m + 1];
        let (mut cs, mut sn) = (vec![0.0; m], vec![0.0; m]);
        let mut g = vec![0.0; m + 1];
        g[0] = beta;
        let mut k = 0;
        while k < m {
            ctl.check()?;
            let mut w = apply(&precondition(&v[k])?)?;
            // Modified Gram–Schmidt against the basis, then the previous rotations.
            for (i, vi) in v.iter().enumerate() {
                let c = dot(&w, vi);
                h[i][k] = c;
                w.iter_mut().zip(vi).for_each(|(a, b)| *a -= c * b);
            }
            let next = norm(&w);
            h[k + 1][k] = next;
            for i in 0..k {
                let t = cs[i] * h[i][k] + sn[i] * h[i + 1][k];
                h[i + 1][k] = -sn[i] * h[i][k] + cs[i] * h[i + 1][k];
                h[i][k] = t;
            }
            let rho = h[k][k].hypot(next);
            (cs[k], sn[k]) = if rho > 0.0 {
                (h[k][k] / rho, next / rho)
            } else {
                (1.0, 0.0)
            };
            h[k][k] = rho;
            h[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            k += 1;
            iterations += 1;
            if g[k].abs() <= target || next == 0.0 {
                break;
            }
            v.push(scaled(&w, 1.0 / next)?);
        }
        // The least-squares solution of the Hessenberg system, then δ += M⁻¹ V y (one
        // more preconditioner application instead of keeping M⁻¹V).
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let s: f64 = (i + 1..k).map(|j| h[i][j] * y[j]).sum();
            y[i] = if h[i][i] != 0.0 {
                (g[i] - s) / h[i][i]
            } else {
                0.0
            };
        }
        let mut vy = vec![0.0; b.len()];
        for (vi, yi) in v.iter().zip(&y) {
            vy.iter_mut().zip(vi).for_each(|(a, b)| *a += yi * b);
        }
        let dx = precondition(&vy)?;
        x.iter_mut().zip(&dx).for_each(|(a, b)| *a += b);
        if (g[k].abs() <= target && !verify) || iterations >= max_iter {
            break;
        }
        // The true residual, to restart from or to confirm the estimate's convergence
        // (with differenced products the two can differ).
        let jx = apply(&x)?;
        r = b.iter().zip(&jx).map(|(a, c)| a - c).collect();
    }
    Ok((x, iterations))
}

/// `Ok` for a number of samples N that is even and in 8..=[`MAX_SAMPLES`], else an error
/// naming `samples`.
pub fn check_samples(big_n: usize) -> Result<()> {
    if !big_n.is_multiple_of(2) || !(8..=MAX_SAMPLES).contains(&big_n) {
        return Err(Error::invalid(
            "samples",
            format!("must be even and between 8 and {MAX_SAMPLES}, got {big_n}"),
        ));
    }
    Ok(())
}

/// The periodic orbit of `model` at `u` near the start `w0` (N × n point-major samples of
/// one period at t_j = jT/N, N even, 8 ≤ N ≤ [`MAX_SAMPLES`]) with period `period`, by
/// harmonic balance and Newton–Krylov (module docs), its residuals from `eval` (batches
/// of N and 2N states). [`Error::NotFound`] when Newton stalls, collapses to the
/// equilibrium or does not converge in `opts.max_iter` steps.
pub fn periodic_orbit<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    w0: &[f64],
    period: f64,
    opts: &BalanceOptions,
    eval: &mut Evaluator<'_>,
    ctl: &Control<'_>,
) -> Result<BalancedOrbit> {
    let n = model.dim();
    let u = model.check_u(u)?;
    crate::error::positive("period", period)?;
    crate::error::positive("tol", opts.tol)?;
    if n == 0 || !w0.len().is_multiple_of(n) {
        return Err(Error::invalid(
            "w0",
            format!("must hold N samples of {n} states, got {} values", w0.len()),
        ));
    }
    let big_n = w0.len() / n;
    check_samples(big_n)?;
    crate::error::finite_vector("w0", w0, w0.len())?;
    if !(2.0 * PI / period).is_finite() {
        return Err(Error::invalid(
            "period",
            format!("is too small, got {period:e}"),
        ));
    }
    if opts.restart == 0 || opts.max_krylov == 0 {
        return Err(Error::invalid(
            "opts",
            "restart and max_krylov must be at least 1",
        ));
    }
    let d = differentiation(big_n)?;
    let normal = derivative(&d, w0, n);
    if rms(&normal) == 0.0 {
        return Err(Error::invalid(
            "w0",
            "is constant over the period: no orbit to start from",
        ));
    }
    let half = big_n / 2;
    let (mut cos, mut sin) = (vec![0.0; (half + 1) * big_n], vec![0.0; (half + 1) * big_n]);
    for k in 0..=half {
        for j in 0..big_n {
            let a = 2.0 * PI * ((k * j) % big_n) as f64 / big_n as f64;
            cos[k * big_n + j] = a.cos();
            sin[k * big_n + j] = a.sin();
        }
    }
    let counted = crate::analysis::rom_check::Counted::new(model);
    // N/2 factorisations: dense ones only for small n.
    let resolvent = Resolvent::dense_up_to(&counted, u, DENSE_MAX)?;
    let linear_evals = counted.evaluations();
    let mut p = Problem {
        n,
        big_n,
        u,
        d,
        normal,
        start: w0.to_vec(),
        cos,
        sin,
        resolvent,
        omega0: 2.0 * PI / period,
        eval,
        evaluations: 0,
    };
    let mut w = w0.to_vec();
    let mut omega = 2.0 * PI / period;
    let size0 = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let r = p.residuals(&w)?;
    let mut f = p.equations(&w, omega, &r);
    let mut krylov = 0;
    // A zero rate (the iterates at the equilibrium) never counts as converged.
    let measure = |f: &[f64], dw: &[f64], omega: f64| {
        let rate = omega.abs() * rms(dw);
        if rate > 0.0 {
            rms(&f[..f.len() - 1]) / rate
        } else {
            f64::INFINITY
        }
    };
    let done =
        |w, omega: f64, residual, newton_steps, krylov_iterations, evaluations| BalancedOrbit {
            u,
            period: 2.0 * PI / omega,
            n,
            w,
            residual,
            newton_steps,
            krylov_iterations,
            evaluations: evaluations + linear_evals,
        };
    for step in 0..=opts.max_iter {
        let dw = derivative(&p.d, &w, n);
        let rel = measure(&f, &dw, omega);
        if rel <= opts.tol {
            return Ok(done(w, omega, rel, step, krylov, p.evaluations));
        }
        if step == opts.max_iter {
            break;
        }
        ctl.check()?;
        if (omega - p.omega0).abs() > REFACTOR * p.omega0 {
            p.omega0 = omega;
            p.resolvent.forget();
        }
        let b: Vec<f64> = f.iter().map(|v| -v).collect();
        let norm_f = dot(&f, &f).sqrt();
        // The step from the least-squares residual's convergence first; where it does not
        // reduce ‖F‖ (the differenced products made that estimate optimistic), again with
        // the true residual confirmed.
        let mut accepted = None;
        for verify in [false, true] {
            let (delta, its) = {
                let pr = std::cell::RefCell::new(&mut p);
                let mut apply = |x: &[f64]| pr.borrow_mut().apply(&w, &dw, omega, x);
                let mut pre = |x: &[f64]| pr.borrow_mut().precondition(x);
                // Inexact Newton: the linear solve to a fraction of the current residual.
                let solve = Krylov {
                    rtol: (0.1 * rel).clamp(1e-6, 1e-3),
                    restart: opts.restart,
                    max_iter: opts.max_krylov,
                    verify,
                };
                gmres(&mut apply, &mut pre, &b, &solve, ctl)?
            };
            krylov += its;
            // Damped step: halve until ‖F‖ falls.
            let mut s = 1.0;
            accepted = loop {
                let wt: Vec<f64> = w.iter().zip(&delta).map(|(a, b)| a + s * b).collect();
                let ot = omega + s * delta[w.len()];
                if ot > 0.0 {
                    let rt = p.trial(&wt)?;
                    let ft = p.equations(&wt, ot, &rt);
                    // A non-finite residual compares false: the step is halved.
                    if dot(&ft, &ft).sqrt() < (1.0 - 1e-4 * s) * norm_f {
                        break Some((wt, ot, ft));
                    }
                }
                s *= 0.5;
                if s < 1.0 / 64.0 {
                    break None;
                }
            };
            if accepted.is_some() {
                break;
            }
        }
        let Some((wt, ot, ft)) = accepted else {
            if rel <= FLOOR {
                // The residual's own round-off keeps it above `tol`: converged at its floor.
                return Ok(done(w, omega, rel, step, krylov, p.evaluations));
            }
            return Err(Error::NotFound(format!(
                "harmonic balance at u = {u}: Newton's step does not reduce the residual \
                 (relative {rel:.3e} after {step} steps); start closer to the orbit"
            )));
        };
        (w, omega, f) = (wt, ot, ft);
        let size = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if size < 1e-3 * size0 {
            return Err(Error::NotFound(format!(
                "harmonic balance at u = {u}: the iterates fall to the equilibrium (largest \
                 state {size:.3e} from {size0:.3e}); start closer to the orbit"
            )));
        }
    }
    Err(Error::NotFound(format!(
        "harmonic balance at u = {u} did not converge in {} Newton steps (relative \
         residual {:.3e})",
        opts.max_iter,
        measure(&f, &derivative(&p.d, &w, n), omega)
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected: D differentiates trigonometric polynomials of degree < N/2 exactly.
    #[test]
    fn the_differentiation_matrix_is_exact_on_trigonometric_polynomials() {
        let big_n = 16;
        let d = differentiation(big_n).unwrap();
        let th: Vec<f64> = (0..big_n)
            .map(|j| 2.0 * PI * j as f64 / big_n as f64)
            .collect();
        let x: Vec<f64> = th
            .iter()
            .map(|t| (3.0 * t).sin() + 0.5 * (7.0 * t).cos())
            .collect();
        let dx = derivative(&d, &x, 1);
        for (j, t) in th.iter().enumerate() {
            let exact = 3.0 * (3.0 * t).cos() - 3.5 * (7.0 * t).sin();
            assert!((dx[j] - exact).abs() < 1e-12, "{j}: {} {exact}", dx[j]);
        }
    }
}
