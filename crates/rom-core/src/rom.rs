//! The nonlinear reduced-order model of Eq. (11), built once at ū₀ on m eigenmodes:
//!
//! ż = Λz + Ψᴴ F(Φz + Φ̄z̄) + Σ_{j=1..p} θʲ/j! Ψᴴ(∂ʲR(W₀) + ∂ʲA w + ∂ʲF(w))
//!     + Ψᴴ b_e W_g(τ) + Ψᴴ b_a(τ),   θ = ū − ū₀,  w = Φz + Φ̄z̄,
//!
//! with F truncated at `order` K ≤ 5 and p = `param_order` ≤ 3. The Taylor terms come from
//! [`crate::tensor`] on a real basis e_r of the modes' span (Re φ, Im φ for a complex mode, φ
//! for a real one), are projected with Ψᴴ, and are kept as a polynomial in the real
//! coordinates x of w = Φz + Φ̄z̄ = Σ x_r e_r: the same terms as Eqs. (46)–(52) in (z, z̄),
//! since x is a linear function of them, but evaluated in real arithmetic. The linear θ⁰
//! term is the exact Λz (for a real mode ψᴴAφ(z + z̄) = λz, footnote 1).

use crate::eigen::{self, ModeSelector};
use crate::error::{Error, Result};
use crate::gust::Gust;
use crate::model::{Residual, Theta};
use crate::ode::{integrate_with, OdeSystem, Options, Trajectory};
use crate::poly::{Collapsed, ReducedPoly, MAX_MODES};
use crate::tensor::{self, binomial, multi_indices, FdOptions, TaylorCoefficients};
use num_complex::Complex64 as C64;
use std::collections::BTreeMap;

/// How the Taylor terms are obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// From the model's analytic forms.
    Analytic,
    /// Matrix-free central differences of the residual alone.
    FiniteDifference(FdOptions),
}

/// Numbers of terms of one order of the reduced polynomial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TermCount {
    /// Order k of the state derivative.
    pub order: usize,
    /// Terms of the direct expansion, (2m)ᵏ (Table 1).
    pub direct: usize,
    /// Terms exploiting symmetry, C(2m+k−1, k) (Table 1).
    pub symmetric: usize,
    /// Monomials actually stored: the non-zero ones in the q real coordinates (q = 2m for
    /// complex modes, one per real mode), so stored ≤ symmetric, with equality for complex
    /// modes and non-vanishing forms. Order 1 counts only ū-derivative terms; Λ is stored as
    /// its diagonal.
    pub stored: usize,
}

/// A reduced-order model built at ū₀.
#[derive(Debug, Clone)]
pub struct Rom {
    /// Reduced velocity of the expansion.
    pub u0: f64,
    /// Highest state order K.
    pub order: usize,
    /// Highest ū-derivative p.
    pub param_order: usize,
    /// The modes' eigenvalues at ū₀ (Im ≥ 0).
    pub eigenvalues: Vec<C64>,
    /// Which modes have real eigenvalues.
    pub real: Vec<bool>,
    /// Real coordinates of w: x_r = Re(κ_r z_{j_r}) as (j_r, κ_r).
    pub coords: Vec<(usize, C64)>,
    /// Right eigenvectors φ (m × n).
    pub phi: Vec<Vec<C64>>,
    /// Left eigenvectors ψ (m × n).
    pub psi: Vec<Vec<C64>>,
    /// The reduced polynomial dynamics.
    pub poly: ReducedPoly,
    /// Ψᴴ b_e: the response of ż to unit gust velocity.
    pub gust_input: Vec<C64>,
    /// Initial-condition forcing: (rate, weights on W(0), Ψᴴ direction).
    pub forcing: Vec<(f64, Vec<f64>, Vec<C64>)>,
    /// Residual evaluations spent building the model (0 when analytic).
    pub residual_evals: usize,
    /// For a finite-difference build with error estimation: `fd_error[j][k]`, the estimated
    /// error of the real-basis Taylor coefficients of state order k and ū-derivative j.
    pub fd_error: Option<Vec<Vec<f64>>>,
    /// Term counts per order 0..=K.
    pub term_counts: Vec<TermCount>,
    /// How the terms were obtained.
    pub method: Method,
    /// Names of the full-order states.
    pub state_names: Vec<String>,
    /// Whether the model requires ū > 0 ([`Residual::positive_u`]).
    pub positive_u: bool,
}

fn dot_h(a: &[C64], b: &[f64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// The real basis of the modes' span with unit max-norm vectors, and the coordinates of
/// w = Φz + Φ̄z̄ = Σ x_r e_r in it: x_r = Re(κ_r z_{j_r}), listed as (j_r, κ_r). A complex
/// mode gives e = Re φ/s_re with κ = 2s_re and e = Im φ/s_im with κ = 2i·s_im; a real mode
/// (real z, footnote 1) gives e = φ/s with κ = 2s.
fn real_basis(phi: &[Vec<C64>], real: &[bool]) -> Result<(Vec<Vec<f64>>, Vec<(usize, C64)>)> {
    let mut basis = Vec::new();
    let mut coords = Vec::new();
    let unit = |v: Vec<f64>| -> Result<(Vec<f64>, f64)> {
        let s = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if !(s > 0.0) {
            return Err(Error::invalid(
                "modes",
                "a mode has a vanishing real or imaginary part",
            ));
        }
        Ok((v.iter().map(|x| x / s).collect(), s))
    };
    for (j, ph) in phi.iter().enumerate() {
        let (e_re, s_re) = unit(ph.iter().map(|x| x.re).collect())?;
        basis.push(e_re);
        coords.push((j, C64::new(2.0 * s_re, 0.0)));
        if !real[j] {
            let (e_im, s_im) = unit(ph.iter().map(|x| x.im).collect())?;
            basis.push(e_im);
            coords.push((j, C64::new(0.0, 2.0 * s_im)));
        }
    }
    Ok((basis, coords))
}

/// The projected Taylor terms Ψᴴ a^{(j)}_β as monomials in the real coordinates, except the
/// θ⁰ linear part (which is Λ).
fn project_terms(tc: &TaylorCoefficients, psi: &[Vec<C64>]) -> BTreeMap<Vec<u8>, Vec<Vec<C64>>> {
    let mut terms = BTreeMap::new();
    for k in 0..=tc.order {
        for (b, idx) in multi_indices(tc.q, k).iter().enumerate() {
            let proj: Vec<Vec<C64>> = (0..=tc.param_order)
                .map(|j| {
                    if k == 1 && j == 0 {
                        vec![C64::new(0.0, 0.0); psi.len()]
                    } else {
                        psi.iter().map(|ps| dot_h(ps, tc.get(j, k, b))).collect()
                    }
                })
                .collect();
            terms.insert(idx.iter().map(|&r| r as u8).collect(), proj);
        }
    }
    terms
}

/// A model wrapper that counts residual evaluations and hides analytic derivatives.
struct BlackBox<'a, M: ?Sized> {
    model: &'a M,
}

impl<M: Residual + ?Sized> Residual for BlackBox<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.model.residual(w, theta, out)
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
    fn positive_u(&self) -> bool {
        self.model.positive_u()
    }
}

impl Rom {
    /// Builds the reduced model of `model` at `u0` on the selected modes.
    pub fn build<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        modes: &[ModeSelector],
        order: usize,
        param_order: usize,
        method: Method,
    ) -> Result<Rom> {
        let u0 = model.check_u(u0).map_err(|e| match e {
            Error::InvalidArgument { reason, .. } => Error::invalid("u0", reason),
            e => e,
        })?;
        tensor::check_orders(order, param_order)?;
        if modes.len() > MAX_MODES {
            return Err(Error::invalid(
                "modes",
                format!(
                    "at most {MAX_MODES} modes are supported, got {}",
                    modes.len()
                ),
            ));
        }
        let eig = eigen::eigen(model, u0)?;
        let sel = eigen::select_modes(&eig, modes)?;
        let m = sel.len();
        let phi: Vec<Vec<C64>> = sel.iter().map(|&k| eig.phi(k)).collect::<Result<_>>()?;
        let psi: Vec<Vec<C64>> = sel.iter().map(|&k| eig.psi(k)).collect::<Result<_>>()?;
        let eigenvalues: Vec<C64> = sel.iter().map(|&k| eig.values[k]).collect();
        let real: Vec<bool> = sel.iter().map(|&k| eig.is_real(k)).collect::<Result<_>>()?;
        let (basis, coords) = real_basis(&phi, &real)?;

        let n = model.dim();
        let (tc, gust_b, extra_evals, fd_error) = match method {
            Method::Analytic => {
                let tc = tensor::analytic(model, &basis, u0, order, param_order)?;
                (tc, crate::model::gust_input(model, u0)?, 0, None)
            }
            Method::FiniteDifference(fd) => {
                let bb = BlackBox { model };
                let tc = tensor::finite_difference(&bb, &basis, u0, order, param_order, fd)?;
                let (err, more) = if fd.estimate_error {
                    let (e, k) = tensor::finite_difference_error(&bb, &basis, u0, fd, &tc)?;
                    (Some(e), k)
                } else {
                    (None, 0)
                };
                // ∂R/∂W_g by a central difference (exact for a linear gust input).
                (tc, crate::model::gust_input(&bb, u0)?, 2 + more, err)
            }
        };
        let terms = project_terms(&tc, &psi);
        let poly = ReducedPoly::from_terms(m, param_order, terms)?;
        let term_counts = (0..=order)
            .map(|k| TermCount {
                order: k,
                direct: (2 * m).pow(k as u32),
                symmetric: binomial(2 * m + k - 1, k),
                stored: poly.count_of_degree(k),
            })
            .collect();
        let gust_input = psi.iter().map(|ps| dot_h(ps, &gust_b)).collect();
        let forcing = model
            .initial_forcing()
            .into_iter()
            .map(|f| {
                let h = psi.iter().map(|ps| dot_h(ps, &f.direction)).collect();
                (f.rate, f.weights, h)
            })
            .collect();
        debug_assert_eq!(n, basis[0].len());
        Ok(Rom {
            u0,
            order,
            param_order,
            eigenvalues,
            real,
            coords,
            phi,
            psi,
            poly,
            gust_input,
            forcing,
            residual_evals: tc.residual_evals + extra_evals,
            fd_error,
            term_counts,
            method,
            state_names: model.state_names(),
            positive_u: model.positive_u(),
        })
    }

    /// Number of modes m.
    pub fn m(&self) -> usize {
        self.phi.len()
    }

    /// Number of full-order states n.
    pub fn n(&self) -> usize {
        self.phi.first().map_or(0, |p| p.len())
    }

    /// z = Ψᴴ w.
    pub fn project(&self, w: &[f64]) -> Result<Vec<C64>> {
        crate::error::finite_vector("w", w, self.n())?;
        Ok(self.psi.iter().map(|ps| dot_h(ps, w)).collect())
    }

    /// w = Φz + Φ̄z̄ = 2 Re(Φz).
    pub fn reconstruct(&self, z: &[C64]) -> Result<Vec<f64>> {
        if z.len() != self.m() {
            return Err(Error::invalid(
                "z",
                format!("must have length {}, got {}", self.m(), z.len()),
            ));
        }
        if z.iter().any(|x| !(x.re.is_finite() && x.im.is_finite())) {
            return Err(Error::invalid("z", "must be finite"));
        }
        let mut w = vec![0.0; self.n()];
        for (ph, zj) in self.phi.iter().zip(z) {
            for (wi, p) in w.iter_mut().zip(ph) {
                *wi += 2.0 * (p * zj).re;
            }
        }
        Ok(w)
    }

    /// The reduced system at reduced velocity `u`, started from the full-order state `w0`.
    pub fn system<'a>(
        &'a self,
        u: f64,
        w0: &[f64],
        gust: Option<&'a Gust>,
    ) -> Result<ReducedSystem<'a>> {
        crate::model::check_u(self.positive_u, u)?;
        crate::error::finite_vector("w0", w0, self.n())?;
        let forcing = self
            .forcing
            .iter()
            .filter_map(|(rate, weights, h)| {
                let c: f64 = weights.iter().zip(w0).map(|(a, b)| a * b).sum();
                (c != 0.0).then(|| (*rate, h.iter().map(|x| x * c).collect()))
            })
            .collect();
        Ok(ReducedSystem {
            rom: self,
            poly: self.poly.at(u - self.u0),
            gust,
            forcing,
        })
    }

    /// Integrates the reduced model from z₀ = Ψᴴ w₀ and reconstructs w = Φz + Φ̄z̄ at every
    /// output time; `stop(t, w)` sees the reconstructed state after every step. Returns the
    /// full-order trajectory and z (time-major, m per time).
    #[allow(clippy::too_many_arguments)]
    pub fn simulate(
        &self,
        u: f64,
        t_end: f64,
        w0: &[f64],
        gust: Option<&Gust>,
        t_eval: Option<&[f64]>,
        opts: &Options,
        stop: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<(Trajectory, Vec<C64>)> {
        let sys = self.system(u, w0, gust)?;
        let z0 = self.project(w0)?;
        let m = self.m();
        let mut y0 = vec![0.0; 2 * m];
        for (j, z) in z0.iter().enumerate() {
            y0[j] = z.re;
            y0[m + j] = if self.real[j] { 0.0 } else { z.im };
        }
        // The caller watches the reconstructed full-order state.
        let mut w = vec![0.0; self.n()];
        let mut watch = |t: f64, s: &[f64]| {
            w.iter_mut().for_each(|x| *x = 0.0);
            for (j, ph) in self.phi.iter().enumerate() {
                let zj = C64::new(s[j], s[m + j]);
                for (wi, p) in w.iter_mut().zip(ph) {
                    *wi += 2.0 * (p * zj).re;
                }
            }
            stop(t, &w)
        };
        let tr = integrate_with(&sys, 0.0, &y0, t_end, t_eval, opts, &mut watch)?;
        let nt = tr.t.len();
        let mut z = Vec::with_capacity(nt * m);
        let mut w = Vec::with_capacity(nt * self.n());
        for k in 0..nt {
            let s = tr.state(k)?;
            let zk: Vec<C64> = (0..m).map(|j| C64::new(s[j], s[m + j])).collect();
            w.extend(self.reconstruct(&zk)?);
            z.extend(zk);
        }
        Ok((
            Trajectory {
                t: tr.t,
                y: w,
                n: self.n(),
                stats: tr.stats,
            },
            z,
        ))
    }
}

/// The reduced dynamics at one ū as a real ODE in (Re z, Im z).
pub struct ReducedSystem<'a> {
    rom: &'a Rom,
    poly: Collapsed<'a>,
    gust: Option<&'a Gust>,
    forcing: Vec<(f64, Vec<C64>)>,
}

impl ReducedSystem<'_> {
    /// ż at time t for complex z, into `out` (length m).
    pub fn zdot(&self, t: f64, z: &[C64], out: &mut [C64]) {
        let rom = self.rom;
        let mut x = [0.0; 2 * MAX_MODES];
        for (xr, &(j, k)) in x.iter_mut().zip(&rom.coords) {
            *xr = (k * z[j]).re;
        }
        for ((o, l), zi) in out.iter_mut().zip(&rom.eigenvalues).zip(z) {
            *o = l * zi;
        }
        self.poly
            .eval_add(&x[..rom.coords.len()], out)
            .expect("x holds every real coordinate");
        if let Some(g) = self.gust {
            let wg = g.value(t);
            if wg != 0.0 {
                out.iter_mut()
                    .zip(&self.rom.gust_input)
                    .for_each(|(o, b)| *o += b * wg);
            }
        }
        for (rate, h) in &self.forcing {
            let x = rate * t;
            if x < crate::model::FORCING_CUTOFF {
                let e = (-x).exp();
                out.iter_mut().zip(h).for_each(|(o, f)| *o += f * e);
            }
        }
    }
}

impl OdeSystem for ReducedSystem<'_> {
    fn dim(&self) -> usize {
        2 * self.rom.m()
    }

    fn rhs(&self, t: f64, s: &[f64], ds: &mut [f64]) -> Result<()> {
        let m = self.rom.m();
        let mut z = [C64::new(0.0, 0.0); MAX_MODES];
        for j in 0..m {
            z[j] = C64::new(s[j], s[m + j]);
        }
        let mut out = [C64::new(0.0, 0.0); MAX_MODES];
        self.zdot(t, &z[..m], &mut out[..m]);
        for j in 0..m {
            ds[j] = out[j].re;
            // A real mode's amplitude stays real (footnote 1).
            ds[m + j] = if self.rom.real[j] { 0.0 } else { out[j].im };
        }
        Ok(())
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.gust.map_or_else(Vec::new, |g| g.breakpoints())
    }

    /// The local error is controlled on the reconstructed full-order state w = 2 Re(Φz),
    /// so that rtol and atol mean what they mean for the full-order model.
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        let rom = self.rom;
        let m = rom.m();
        let n = rom.n();
        let mut w = [[0.0; 3]; 64];
        if n > w.len() {
            return crate::ode::rms_scaled(e, y, y_new, opts);
        }
        for (j, ph) in rom.phi.iter().enumerate() {
            let zs = [e, y, y_new].map(|s| C64::new(s[j], s[m + j]));
            for (wi, p) in w.iter_mut().zip(ph) {
                for (x, z) in wi.iter_mut().zip(zs) {
                    *x += 2.0 * (p * z).re;
                }
            }
        }
        let sum: f64 = w[..n]
            .iter()
            .map(|[err, a, b]| {
                let q = err / (opts.atol + opts.rtol * a.abs().max(b.abs()));
                q * q
            })
            .sum();
        (sum / n as f64).sqrt()
    }
}
