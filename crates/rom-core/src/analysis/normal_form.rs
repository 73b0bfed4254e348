//! The Hopf normal form at a flutter point: the first and second Lyapunov coefficients,
//! criticality, and the limit-cycle amplitude they predict near onset.
//!
//! At ū₀ the Jacobian A has the critical pair λ = ±iω, A q = iω q, Aᴴ p = −iω p, pᴴq = 1
//! (q = φ and p = ψ of [`crate::linalg::eigen`]: ‖q‖₂ = 1 with its largest component real and
//! positive). With the Taylor forms B, C, D, E of the residual (Eq. 4),
//!
//! Ẇ = A W + B(W,W)/2 + C(W,W,W)/6 + D(W⁴)/24 + E(W⁵)/120 + …,
//!
//! the centre manifold W = z q + z̄ q̄ + Σ_{j+k≥2} h_jk z^j z̄^k/(j! k!) carries the
//! normal form (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Sect. 3.5
//! and 8.7; Kuznetsov, SIAM J. Numer. Anal. 36, 1999)
//!
//! ż = iω z + c₁ z|z|² + c₂ z|z|⁴ + O(|z|⁶).
//!
//! Matching the coefficients of z^j z̄^k/(j! k!) in the invariance equation gives
//!
//! (i(j−k)ω I − A) h_jk = N_jk − Σ_l [c_l j!k!/((j−l−1)!(k−l)!) + c̄_l j!k!/((j−l)!(k−l−1)!)] h_{j−l,k−l},
//!
//! N_jk = j!k! Σ_{m≥2} Σ_{multisets {(a_i,b_i)}, Σ = (j,k)} Tₘ(h_{a₁b₁}, …) / Π(a_i! b_i!) Π(mult!),
//!
//! with h₁₀ = q, h₀₁ = q̄, h_kj = h̄_jk, and the resonant c_k of j = k + 1 found from the
//! solvability condition by a bordered solve [[iωI − A, q], [pᴴ, 0]] (so pᴴh_{k+1,k} = 0).
//! This reproduces Kuznetsov's formulas term by term: h₂₀ = (2iωI − A)⁻¹B(q,q),
//! h₁₁ = −A⁻¹B(q,q̄), c₁ = ½pᴴ[C(q,q,q̄) + B(q̄,h₂₀) + 2B(q,h₁₁)], then h₃₀, h₂₁, h₃₁, h₂₂ and
//! c₂ = (1/12)pᴴ[E(q,q,q,q̄,q̄) + D(q,q,q,h̄₂₀) + 3D(q,q̄,q̄,h₂₀) + 6D(q,q,q̄,h₁₁) + …] as in
//! MatCont's `nf_GH` and DDE-BifTool's `nmfm_genh`.
//!
//! **Normalisation.** c₁, c₂ refer to the coordinate z of W = z q + z̄ q̄ with q as above and
//! real time τ. The first and second Lyapunov coefficients are l₁ = Re c₁/ω and
//! l₂ = Re c₂/ω (MatCont's L1, L2; l₂ is Kuznetsov's second Lyapunov coefficient at a
//! Bautin point, where l₁ = 0). Rescaling q by s scales c₁ by |s|⁻² and c₂ by |s|⁻⁴;
//! Im c₂ also depends on the (free) resonant part of the cubic coordinate change, Re c₂
//! does not. Convention-free are the signs and combinations such as Re c₂ α₁/(Re c₁)².
//!
//! **Amplitudes.** With μ = ū − ū₀ and α₁ = Re dλ/dū, the radius obeys
//! ṙ = r(α₁μ + Re c₁ r² + Re c₂ r⁴). The cubic truncation gives r² = −α₁μ/Re c₁, the
//! quintic the positive roots of Re c₂ r⁴ + Re c₁ r² + α₁μ = 0, with a fold of cycles at
//! r² = −Re c₁/(2 Re c₂), μ = (Re c₁)²/(4 α₁ Re c₂) when Re c₁ Re c₂ < 0. An output
//! y = c·W oscillates with half peak-to-peak 2r|c·q| to leading order. These are local
//! predictions. The cubic one has relative error O(μ). The quintic truncation leaves out
//! μ ∂_ū(Re c₁) r² and μ² ∂²_ū(Re λ)/2, which are of the same order as Re c₂ r⁴ when
//! r² = O(μ); it is consistent only near a degenerate point (small l₁, where μ ~ l₁² and
//! r² ~ l₁ make them higher order). Elsewhere it can be worse than the cubic one (for the
//! supercritical aerofoil at ū/ū_L = 1.001 the cubic error is 4e-4, the quintic 1e-2),
//! in particular near a flutter point whose neighbouring mode is close, and a fold far
//! from ū₀ is out of its reach.
//!
//! **Terms.** N_jk is the coefficient j!k! [zʲz̄ᵏ] of R(W(z)) on the manifold of the
//! lower orders (the linear part A h_jk is not yet in it). It comes term by term from the
//! analytic forms ([`Residual::form`]) when the model has them, otherwise from `Curve`'s
//! matrix-free finite differences of the residual along that manifold: 48 residual values
//! per order and step, in one batch, whatever n (the forms' polarisation needed thousands).
//!
//! ```
//! use rom_core::{analysis::normal_form, HopfNormalForm};
//! // ṙ = μr + a r³ in the plane: l₁ = 2a/ω, amplitude √(−μ/a).
//! let model = HopfNormalForm::new(1.0, -0.5, 0.0, 2.0)?;
//! let nf = normal_form::hopf(&model, 2.0, &Default::default(), &Default::default())?;
//! assert_eq!(nf.criticality, normal_form::Criticality::Supercritical);
//! assert!((nf.l1 + 1.0).abs() < 1e-12);
//! let amp = nf.amplitude(2.01, "x", 3)?;
//! assert!((amp[0] - 0.02f64.sqrt()).abs() < 1e-12);
//! # Ok::<(), rom_core::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::linalg::eigen::{self, dot_h, ModeSelector};
use crate::linalg::jacobian::jacobian;
use crate::model::{residual_checked, Residual, Theta};
use crate::rom::stencil::{stencil_weights, taylor_terms, Stencil};
use crate::rom::Rom;
use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64 as C64;
use std::cell::Cell;
use std::collections::BTreeMap;

const ZERO: C64 = C64::new(0.0, 0.0);

/// Stencil half-width L of the finite differences along the manifold (`Curve`): the
/// central stencil on ±h…±Lh gives the Taylor coefficients of order ≤ 2L = 12 along each
/// line, exactly when R(W(z)) is a polynomial of degree ≤ 12 in τ there.
pub const HALF_WIDTH: usize = 6;

/// Default step for a reduced model, whose right-hand side is a polynomial of degree ≤ 5
/// in its coordinates: along the manifold of the orders below 3, R(W(z)) has degree ≤ 10
/// and c₁ is exact to round-off; c₂'s truncation (degree up to 20) is O(h⁸), about 1e-8
/// relative at this step, where round-off is of the same size.
pub const ROM_STEP: f64 = 0.1;

/// Default relative tolerance below which l₁ counts as zero (see [`Criticality`]).
pub const DEGENERATE_TOL: f64 = 1e-6;

/// Where the forms B–E come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FormsMethod {
    /// The model's analytic forms when it has them, otherwise finite differences.
    Auto,
    /// The model's analytic forms ([`Residual::form`]); an error if it has none.
    Analytic,
    /// Matrix-free finite differences of the residual alone.
    FiniteDifference,
}

/// Settings of the normal-form computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalFormOptions {
    /// Where the forms come from.
    pub method: FormsMethod,
    /// Finite-difference step. `None`: for a full-order model, the best-agreeing of the
    /// candidate steps [`MODEL_STEPS`] (from the middle three outwards, towards smaller
    /// differences: three to six computations; the differences to the neighbouring steps
    /// are reported as `fd_error`), for a reduced model [`ROM_STEP`].
    pub fd_step: Option<f64>,
    /// l₁ is degenerate when |Re c₁| ≤ `degenerate_tol` × `c1_scale` of [`NormalForm`] (see
    /// [`Criticality`]).
    pub degenerate_tol: f64,
}

impl Default for NormalFormOptions {
    fn default() -> Self {
        NormalFormOptions {
            method: FormsMethod::Auto,
            fd_step: None,
            degenerate_tol: DEGENERATE_TOL,
        }
    }
}

/// The model's analytic multilinear forms Tₖ(x₁, …, x_k) at its equilibrium W₀ = 0 and one
/// ū ([`Residual::form`]), for complex arguments.
pub struct Forms<'a, M: ?Sized> {
    model: &'a M,
    u: f64,
}

impl<'a, M: Residual + ?Sized> Forms<'a, M> {
    /// The model's analytic forms at ū; an error naming `method` if it has none.
    pub fn analytic(model: &'a M, u: f64) -> Result<Self> {
        if !crate::rom::tensor::has_forms(model, u)? {
            return Err(crate::rom::tensor::no_forms());
        }
        Ok(Forms { model, u })
    }

    /// Tₖ(x₁, …, x_k), k = `args.len()` ∈ 1..=5, each argument of length n.
    pub fn eval(&self, args: &[&[C64]]) -> Result<Vec<C64>> {
        let mut out = vec![ZERO; self.model.dim()];
        if !self.model.form(args.len(), 0, self.u, args, &mut out) {
            return Err(Error::invalid("method", "the model has no analytic forms"));
        }
        Ok(out)
    }
}

/// Lines through the origin of the z-plane on which `Curve` samples the residual.
pub(crate) const LINES: usize = 4;

/// Matrix-free finite differences of the residual along the centre manifold (see the
/// module docs): N_jk = j!k! [zʲz̄ᵏ] R(W(z)) for W(z) = Σ h_ab zᵃz̄ᵇ/(a!b!) over the
/// coefficients known so far, a real state for every complex z.
///
/// R is evaluated on the lines z = τe^{iθ_t}, θ_t = πt/`LINES`, at τ = ±l h/(2‖q‖∞),
/// l = 1..[`HALF_WIDTH`] (so that the linear part zq + z̄q̄ has max-norm ≤ lh). One central
/// stencil per line gives the Taylor coefficients g_m(θ_t) of τ ↦ R(W(τe^{iθ_t})) − R(0)
/// for m ≤ 2L (the stencil of [`crate::rom::stencil`], which the Taylor forms also use),
/// and since g_m(θ + π) = (−1)ᵐ g_m(θ), the Fourier sum
/// [zʲz̄ᵏ] = (1/LINES) Σ_t g_{j+k}(θ_t) e^{−i(j−k)θ_t} is free of aliasing for j < LINES.
/// All of one curve's 2L·LINES points go to the model in one batch.
pub(crate) struct Curve<'a, M: ?Sized> {
    model: &'a M,
    u: f64,
    r0: Vec<f64>,
    evals: Cell<usize>,
}

impl<'a, M: Residual + ?Sized> Curve<'a, M> {
    /// Finite differences of `model` at ū (evaluates R(0)).
    pub(crate) fn new(model: &'a M, u: f64) -> Result<Self> {
        let n = model.dim();
        let mut r0 = vec![0.0; n];
        residual_checked(model, &vec![0.0; n], Theta::at(u), &mut r0)?;
        Ok(Curve {
            model,
            u,
            r0,
            evals: Cell::new(1),
        })
    }

    /// Residual evaluations spent so far.
    pub(crate) fn residual_evals(&self) -> usize {
        self.evals.get()
    }

    /// N_jk for each of `pairs` (j + k ≤ 2L, j < `LINES`) on the curve of `mf`, with state
    /// step `h`.
    fn terms(&self, mf: &Manifold, pairs: &[(usize, usize)], h: f64) -> Result<Vec<Vec<C64>>> {
        let n = self.model.dim();
        let l_max = HALF_WIDTH;
        let q = mf.get(1, 0).expect("the manifold starts at q");
        let c = h / (2.0 * max_norm(&q));
        let thetas: Vec<f64> = (0..LINES)
            .map(|t| std::f64::consts::PI * t as f64 / LINES as f64)
            .collect();
        // Points (t, l, ±) in that order.
        let count = LINES * 2 * l_max;
        let mut points = crate::error::try_zeros(count * n, "the points along the manifold")?;
        let mut slots = points.chunks_mut(n.max(1));
        for &theta in &thetas {
            for l in 1..=l_max {
                for sign in [1.0, -1.0] {
                    let w = mf.state(C64::from_polar(sign * l as f64 * c, theta));
                    slots.next().expect("a slot per point").copy_from_slice(&w);
                }
            }
        }
        let mut r = crate::error::try_zeros(count * n, "the residuals along the manifold")?;
        self.model
            .residual_batch(&points, &vec![Theta::at(self.u); count], &mut r)?;
        crate::model::check_residual_finite(&r, n, 0)?;
        self.evals.set(self.evals.get() + count);
        // Each line is one stencil along τ ↦ W(τe^{iθ_t}), through R(0) (index `count`).
        let weights = stencil_weights(l_max);
        let value = |p: usize| match p {
            p if p == count => &self.r0[..],
            p => &r[p * n..(p + 1) * n],
        };
        let m_max = pairs.iter().map(|&(j, k)| j + k).max().unwrap_or(0);
        let mut acc = vec![vec![ZERO; n]; pairs.len()];
        for (t, &theta) in thetas.iter().enumerate() {
            let at: Vec<_> = (0..l_max)
                .map(|l| {
                    let p = (t * l_max + l) * 2;
                    (p, p + 1)
                })
                .collect();
            let stencil = Stencil {
                base: count,
                pairs: &at,
                h: c,
            };
            let g = taylor_terms(m_max, n, &value, &stencil, &weights, false);
            for (a, &(j, k)) in acc.iter_mut().zip(pairs) {
                let e = C64::from_polar(1.0, -(j as f64 - k as f64) * theta);
                a.iter_mut()
                    .zip(&g[j + k - 1])
                    .for_each(|(x, gi)| *x += e * gi);
            }
        }
        let mut out = Vec::with_capacity(pairs.len());
        for (a, &(j, k)) in acc.into_iter().zip(pairs) {
            let f = factorial(j) * factorial(k) / LINES as f64;
            out.push(a.into_iter().map(|x| x * f).collect());
        }
        Ok(out)
    }
}

/// Where the nonlinear terms N_jk of the recursion come from.
enum Terms<'a, 'm, M: ?Sized> {
    /// The analytic forms, term by term.
    Forms(&'a Forms<'m, M>),
    /// Finite differences along the manifold with state step h.
    Curve(&'a Curve<'m, M>, f64),
}

impl<M: Residual + ?Sized> Terms<'_, '_, M> {
    /// N_jk for each of `pairs` on the manifold `mf` so far.
    fn get(&self, mf: &Manifold, pairs: &[(usize, usize)]) -> Result<Vec<Vec<C64>>> {
        match self {
            Terms::Forms(forms) => pairs
                .iter()
                .map(|&(j, k)| nonlinear(forms, mf, j, k))
                .collect(),
            Terms::Curve(curve, h) => curve.terms(mf, pairs, *h),
        }
    }
}

fn factorial(k: usize) -> f64 {
    (1..=k).product::<usize>() as f64
}

fn max_norm(v: &[C64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.norm()))
}

fn conj(v: &[C64]) -> Vec<C64> {
    v.iter().map(|x| x.conj()).collect()
}

/// The type of a Hopf bifurcation, from the sign of l₁.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criticality {
    /// l₁ < 0: stable limit cycles grow from the flutter point above it.
    Supercritical,
    /// l₁ > 0: unstable limit cycles exist on the stable side.
    Subcritical,
    /// |Re c₁| ≤ tol × `c1_scale` (all terms zero included), or, with automatically
    /// stepped finite-difference forms, ≤ 10 × the estimated error of c₁: a Bautin point,
    /// or a linear model; the quintic coefficient decides, and the predictions take
    /// Re c₁ = 0.
    Degenerate,
}

impl Criticality {
    /// "supercritical", "subcritical" or "degenerate".
    pub fn name(&self) -> &'static str {
        match self {
            Criticality::Supercritical => "supercritical",
            Criticality::Subcritical => "subcritical",
            Criticality::Degenerate => "degenerate",
        }
    }
}

/// The Hopf normal form at a flutter point (see the module docs for the normalisation).
#[derive(Debug, Clone, PartialEq)]
pub struct NormalForm {
    /// The Hopf point ū₀.
    pub u: f64,
    /// Frequency ω = Im λ at ū₀.
    pub omega: f64,
    /// The critical eigenvalue at ū₀ (real part ≈ 0).
    pub eigenvalue: C64,
    /// dλ/dū at ū₀; its real part α₁ is the transversality coefficient.
    pub dlambda_du: C64,
    /// Right eigenvector q (A q = iω q, ‖q‖₂ = 1), in the model's coordinates.
    pub q: Vec<C64>,
    /// Left eigenvector p (Aᴴ p = −iω p, pᴴq = 1).
    pub p: Vec<C64>,
    /// Cubic normal-form coefficient c₁.
    pub c1: C64,
    /// Quintic normal-form coefficient c₂.
    pub c2: C64,
    /// First Lyapunov coefficient l₁ = Re c₁/ω.
    pub l1: f64,
    /// Second Lyapunov coefficient l₂ = Re c₂/ω.
    pub l2: f64,
    /// |c₁'s cubic part| + |its part through h₂₀, h₁₁| (the scale of the degeneracy test).
    pub c1_scale: f64,
    /// Supercritical, subcritical or degenerate.
    pub criticality: Criticality,
    /// Whether analytic forms were used.
    pub analytic: bool,
    /// Residual evaluations spent on the forms (0 when analytic).
    pub residual_evals: usize,
    /// The finite-difference step used (`None` when analytic).
    pub fd_step: Option<f64>,
    /// Estimated errors (|Δc₁|, |Δc₂|) of the finite-difference forms, when the step was
    /// chosen automatically: the larger difference to the neighbouring candidate steps.
    pub fd_error: Option<(f64, f64)>,
    /// |c·q| of each named output y = c·W (states first): y's amplitude is 2r|c·q|.
    pub gains: Vec<(String, f64)>,
}

impl NormalForm {
    /// α₁ = Re dλ/dū.
    pub fn alpha1(&self) -> f64 {
        self.dlambda_du.re
    }

    /// Re c₁ as the predictions use it: zero when l₁ is degenerate.
    fn re_c1(&self) -> f64 {
        if self.criticality == Criticality::Degenerate {
            0.0
        } else {
            self.c1.re
        }
    }

    /// The limit-cycle radii r > 0 predicted at ū by the cubic (`order` 3) or quintic
    /// (`order` 5) truncation, ascending; empty where there are none.
    pub fn radii(&self, u: f64, order: usize) -> Result<Vec<f64>> {
        let u = crate::error::finite("u", u)?;
        let mu = u - self.u;
        let (a, b, c) = (self.c2.re, self.re_c1(), self.alpha1() * mu);
        // Roots ρ = r² of a ρ² + b ρ + c = 0.
        let mut rho = Vec::new();
        match order {
            3 => {
                if b != 0.0 {
                    rho.push(-c / b);
                }
            }
            5 => {
                if a == 0.0 {
                    if b != 0.0 {
                        rho.push(-c / b);
                    }
                } else {
                    let disc = b * b - 4.0 * a * c;
                    if disc >= 0.0 {
                        let q = -0.5 * (b + b.signum() * disc.sqrt());
                        if q != 0.0 {
                            rho.push(q / a);
                            rho.push(c / q);
                        } else {
                            rho.push(0.0);
                        }
                    }
                }
            }
            _ => {
                return Err(Error::invalid(
                    "order",
                    format!("must be 3 or 5, got {}", order as i64),
                ))
            }
        }
        let mut r: Vec<f64> = rho
            .into_iter()
            .filter(|x| *x > 0.0 && x.is_finite())
            .map(f64::sqrt)
            .collect();
        r.sort_by(f64::total_cmp);
        r.dedup();
        Ok(r)
    }

    /// |c·q| of the named state or output; an error naming `state` if there is none.
    pub fn gain(&self, name: &str) -> Result<f64> {
        self.gains
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, g)| g)
            .ok_or_else(|| {
                let names: Vec<&str> = self.gains.iter().map(|(n, _)| n.as_str()).collect();
                Error::invalid(
                    "state",
                    format!("no state or output {name:?}; have {}", names.join(", ")),
                )
            })
    }

    /// Predicted amplitudes (half peak-to-peak, leading order 2r|c·q|) of the named state
    /// or output at ū, ascending; `order` 3 or 5.
    pub fn amplitude(&self, u: f64, state: &str, order: usize) -> Result<Vec<f64>> {
        let g = self.gain(state)?;
        Ok(self
            .radii(u, order)?
            .into_iter()
            .map(|r| 2.0 * r * g)
            .collect())
    }

    /// The fold of cycles of the quintic truncation, (ū, r), when Re c₁ Re c₂ < 0.
    pub fn fold(&self) -> Option<(f64, f64)> {
        let (b, a, al) = (self.re_c1(), self.c2.re, self.alpha1());
        if b * a < 0.0 && al != 0.0 {
            let u = self.u + b * b / (4.0 * a * al);
            let r = (-b / (2.0 * a)).sqrt();
            (u.is_finite() && r.is_finite()).then_some((u, r))
        } else {
            None
        }
    }

    /// The fold as (ū, amplitude of the named state or output).
    pub fn fold_amplitude(&self, state: &str) -> Result<Option<(f64, f64)>> {
        let g = self.gain(state)?;
        Ok(self.fold().map(|(u, r)| (u, 2.0 * r * g)))
    }
}

/// The centre-manifold coefficients h_jk (j ≥ k stored; h_kj = h̄_jk).
struct Manifold {
    h: BTreeMap<(usize, usize), Vec<C64>>,
}

impl Manifold {
    fn get(&self, j: usize, k: usize) -> Option<Vec<C64>> {
        if j >= k {
            self.h.get(&(j, k)).cloned()
        } else {
            self.h.get(&(k, j)).map(|v| conj(v))
        }
    }

    /// The real state W(z) = Σ_{a>b} 2 Re(h_ab zᵃz̄ᵇ)/(a!b!) + Σ_a Re(h_aa)|z|^{2a}/(a!)².
    fn state(&self, z: C64) -> Vec<f64> {
        let n = self.h.values().next().map_or(0, |v| v.len());
        let mut w = vec![0.0; n];
        for (&(a, b), h) in &self.h {
            let f = z.powu(a as u32) * z.conj().powu(b as u32) / (factorial(a) * factorial(b));
            let f = if a > b { 2.0 * f } else { f };
            w.iter_mut().zip(h).for_each(|(wi, hi)| *wi += (f * hi).re);
        }
        w
    }
}

/// All multisets of parts (indices into `parts`, non-decreasing) with 2 ≤ size ≤ 5 whose
/// sum is `rem`.
fn multisets(
    parts: &[(usize, usize)],
    start: usize,
    rem: (usize, usize),
    cur: &mut Vec<usize>,
    out: &mut Vec<Vec<usize>>,
) {
    if rem == (0, 0) {
        if cur.len() >= 2 {
            out.push(cur.clone());
        }
        return;
    }
    if cur.len() == 5 {
        return;
    }
    for (i, &(a, b)) in parts.iter().enumerate().skip(start) {
        if a <= rem.0 && b <= rem.1 {
            cur.push(i);
            multisets(parts, i, (rem.0 - a, rem.1 - b), cur, out);
            cur.pop();
        }
    }
}

/// N_jk (see the module docs) from the analytic forms, term by term.
fn nonlinear<M: Residual + ?Sized>(
    forms: &Forms<'_, M>,
    mf: &Manifold,
    j: usize,
    k: usize,
) -> Result<Vec<C64>> {
    let mut parts = Vec::new();
    let mut vecs = Vec::new();
    for a in 0..=j {
        for b in 0..=k {
            if (a, b) == (0, 0) || (a, b) == (j, k) {
                continue;
            }
            if let Some(v) = mf.get(a, b) {
                parts.push((a, b));
                vecs.push(v);
            }
        }
    }
    let mut sets = Vec::new();
    multisets(&parts, 0, (j, k), &mut Vec::new(), &mut sets);
    let n = vecs[0].len();
    let mut acc = vec![ZERO; n];
    for set in sets {
        let mut w = factorial(j) * factorial(k);
        for &i in &set {
            w /= factorial(parts[i].0) * factorial(parts[i].1);
        }
        let mut run = 1;
        for pair in set.windows(2) {
            if pair[0] == pair[1] {
                run += 1;
                w /= run as f64;
            } else {
                run = 1;
            }
        }
        let args: Vec<&[C64]> = set.iter().map(|&i| vecs[i].as_slice()).collect();
        let t = forms.eval(&args)?;
        acc.iter_mut().zip(&t).for_each(|(a, x)| *a += x * w);
    }
    Ok(acc)
}

/// The linear solves of the centre-manifold recursion at a Hopf point λ = iω with
/// A q = iωq, pᴴA = iωpᴴ, pᴴq = 1: (imωI − A) x = b for m = 0, 2, 3, and the bordered
/// system [[iωI − A, q], [pᴴ, 0]] [x; s] = [b; 0], i.e. s = pᴴb and x with pᴴx = 0. Each
/// matrix is factorised once, for all the steps of a finite-difference plan.
enum LinearSolves {
    /// Dense LUs (small models): of imωI − A for m = 0, 2, 3, and of the bordered matrix.
    Dense {
        shifted: Vec<faer::linalg::solvers::FullPivLu<C64>>,
        bordered: faer::linalg::solvers::FullPivLu<C64>,
    },
    /// Sparse LUs of the model's linear part (a matrix or a descriptor pair): of A − imωI,
    /// and of A − σI at σ = iω(1 + η) next to the critical eigenvalue, where the singular
    /// bordered system is solved by deflation: x = P(σI − A)⁻¹P(b − sq) with P = I − qpᴴ,
    /// refined with the exact operator until the residual stops falling.
    Sparse {
        linear: Box<crate::linalg::shift_invert::Linear>,
        shifted: Vec<crate::linalg::shift_invert::ShiftedLu>,
        near: Box<crate::linalg::shift_invert::ShiftedLu>,
        q: Vec<C64>,
        p: Vec<C64>,
        omega: f64,
    },
}

/// The relative offset η of the deflation shift iω(1 + η) from the critical eigenvalue.
const DEFLATION_OFFSET: f64 = 1e-7;

/// The multiples m of iω at which (imωI − A) is solved.
const MULTIPLES: [usize; 3] = [0, 2, 3];

impl LinearSolves {
    fn dense(a: &Mat<f64>, omega: f64, q: &[C64], p: &[C64]) -> Self {
        let n = a.nrows();
        let shifted = MULTIPLES
            .iter()
            .map(|&m| {
                let sigma = C64::new(0.0, m as f64 * omega);
                Mat::from_fn(n, n, |i, j| (if i == j { sigma } else { ZERO }) - a[(i, j)])
                    .full_piv_lu()
            })
            .collect();
        let sigma = C64::new(0.0, omega);
        let bordered = Mat::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
            (true, true) => (if i == j { sigma } else { ZERO }) - a[(i, j)],
            (true, false) => q[i],
            (false, true) => p[j].conj(),
            (false, false) => ZERO,
        })
        .full_piv_lu();
        LinearSolves::Dense { shifted, bordered }
    }

    fn sparse(
        linear: crate::linalg::shift_invert::Linear,
        omega: f64,
        q: &[C64],
        p: &[C64],
    ) -> Result<Self> {
        let shifted = MULTIPLES
            .iter()
            .map(|&m| linear.shifted(C64::new(0.0, m as f64 * omega)))
            .collect::<Result<Vec<_>>>()
            .map_err(|e| match e {
                Error::InvalidArgument { .. } => Error::invalid(
                    "u",
                    "the Hopf normal form is undefined: A has an eigenvalue at 0, 2iω or 3iω \
                     (resonance)",
                ),
                e => e,
            })?;
        let near = linear.shifted(C64::new(0.0, omega * (1.0 + DEFLATION_OFFSET)))?;
        Ok(LinearSolves::Sparse {
            linear: Box::new(linear),
            shifted,
            near: Box::new(near),
            q: q.to_vec(),
            p: p.to_vec(),
            omega,
        })
    }

    /// x = (imωI − A)⁻¹ b for m in [`MULTIPLES`].
    fn shifted(&self, m: usize, b: &[C64]) -> Result<Vec<C64>> {
        let i = MULTIPLES
            .iter()
            .position(|&x| x == m)
            .expect("a multiple in MULTIPLES");
        match self {
            LinearSolves::Dense { shifted, .. } => {
                let rhs = Mat::from_fn(b.len(), 1, |r, _| b[r]);
                let x = shifted[i].solve(&rhs);
                Ok((0..b.len()).map(|r| x[(r, 0)]).collect())
            }
            LinearSolves::Sparse { shifted, .. } => {
                // (A − σI)⁻¹ of the factorisation, negated.
                let mut x = b.to_vec();
                shifted[i].solve(&mut x)?;
                x.iter_mut().for_each(|v| *v = -*v);
                Ok(x)
            }
        }
    }

    /// The bordered solve: (x, s) with (iωI − A)x + sq = b and pᴴx = 0.
    fn bordered(&self, b: &[C64]) -> Result<(Vec<C64>, C64)> {
        match self {
            LinearSolves::Dense { bordered, .. } => {
                let n = b.len();
                let rhs = Mat::from_fn(n + 1, 1, |i, _| if i < n { b[i] } else { ZERO });
                let x = bordered.solve(&rhs);
                Ok(((0..n).map(|i| x[(i, 0)]).collect(), x[(n, 0)]))
            }
            LinearSolves::Sparse {
                linear,
                near,
                q,
                p,
                omega,
                ..
            } => {
                let s = dot_h(p, b);
                let project = |v: &mut Vec<C64>| {
                    let c = dot_h(p, v);
                    v.iter_mut().zip(q).for_each(|(x, qi)| *x -= c * qi);
                };
                // r = b − sq lies in the range of iωI − A (pᴴr = 0).
                let mut r: Vec<C64> = b.iter().zip(q).map(|(bi, qi)| bi - s * qi).collect();
                let scale = max_norm(&r).max(1e-300);
                let mut x = vec![ZERO; b.len()];
                let mut ax = vec![ZERO; b.len()];
                let mut last = f64::INFINITY;
                for _ in 0..8 {
                    // dx = −(A − σ'I)⁻¹ r, projected: the near-singular direction q removed.
                    let mut dx = r.clone();
                    near.solve(&mut dx)?;
                    dx.iter_mut().for_each(|v| *v = -*v);
                    project(&mut dx);
                    x.iter_mut().zip(&dx).for_each(|(a, d)| *a += d);
                    // r = b − sq − (iωI − A)x with the exact operator.
                    linear.apply(&x, &mut ax)?;
                    let iw = C64::new(0.0, *omega);
                    r = b
                        .iter()
                        .zip(q)
                        .zip(x.iter().zip(&ax))
                        .map(|((bi, qi), (xi, axi))| bi - s * qi - (iw * xi - axi))
                        .collect();
                    project(&mut r);
                    let res = max_norm(&r) / scale;
                    if res <= 1e-14 || res >= 0.5 * last {
                        break;
                    }
                    last = res;
                }
                Ok((x, s))
            }
        }
    }
}

/// `Ok` when σ = i m ω is not an eigenvalue of A (no strong resonance 1:m with the
/// critical pair, and no zero eigenvalue for m = 0), judged by the eigenvalue distance.
fn check_nonresonant(values: &[C64], omega: f64, m: usize) -> Result<()> {
    let sigma = C64::new(0.0, m as f64 * omega);
    let scale = values.iter().fold(omega.abs(), |s, l| s.max(l.norm()));
    if let Some(l) = values.iter().find(|l| (*l - sigma).norm() <= 1e-8 * scale) {
        return Err(Error::invalid(
            "u",
            format!(
                "the Hopf normal form is undefined: A has the eigenvalue {l:.6} at {m}iω (resonance)"
            ),
        ));
    }
    Ok(())
}

/// The orders of the recursion: the N_jk of one order depend only on lower ones.
const ORDERS: [&[(usize, usize)]; 4] = [
    &[(2, 0), (1, 1)],
    &[(3, 0), (2, 1)],
    &[(3, 1), (2, 2)],
    &[(3, 2)],
];

/// The complex normal-form coefficients c₁, c₂ and the scale of c₁'s terms,
/// |pᴴN₂₁(q)| + |pᴴ(N₂₁ − N₂₁(q))| / 2: its cubic part (on the manifold of q alone) and the
/// rest (through h₂₀, h₁₁), whose cancellation makes l₁ degenerate.
fn coefficients<M: Residual + ?Sized>(
    terms: &Terms<'_, '_, M>,
    solves: &LinearSolves,
    q: &[C64],
    p: &[C64],
) -> Result<(C64, C64, f64)> {
    let mut mf = Manifold { h: BTreeMap::new() };
    mf.h.insert((1, 0), q.to_vec());
    // c[l] is the coefficient of z^{l+1} z̄^l.
    let mut c: Vec<C64> = vec![ZERO];
    let mut c1_scale = 0.0;
    let mut cubic = None;
    let inv_fact = |x: isize| {
        if x < 0 {
            0.0
        } else {
            1.0 / factorial(x as usize)
        }
    };
    for (order, pairs) in ORDERS.iter().enumerate() {
        // At the first order, also N₂₁ of q alone (the same evaluations).
        let wanted: Vec<(usize, usize)> = match order {
            0 => [*pairs, &[(2, 1)]].concat(),
            _ => pairs.to_vec(),
        };
        let mut found = terms.get(&mf, &wanted)?;
        if order == 0 {
            cubic = found.pop().map(|v| dot_h(p, &v));
        }
        let mut computed = Vec::with_capacity(pairs.len());
        for (&(j, k), mut rhs) in pairs.iter().zip(found) {
            let jk = factorial(j) * factorial(k);
            if (j, k) == (2, 1) {
                let cubic = cubic.expect("N₂₁ of q");
                c1_scale = (cubic.norm() + (dot_h(p, &rhs) - cubic).norm()) / jk;
            }
            for (l, cl) in c.iter().enumerate().skip(1) {
                if l > k {
                    break;
                }
                let (ji, ki, li) = (j as isize, k as isize, l as isize);
                let w1 = jk * inv_fact(ji - li - 1) * inv_fact(ki - li);
                let w2 = jk * inv_fact(ji - li) * inv_fact(ki - li - 1);
                let coef = cl * w1 + cl.conj() * w2;
                if let Some(hv) = mf.get(j - l, k - l) {
                    rhs.iter_mut().zip(&hv).for_each(|(r, x)| *r -= coef * x);
                }
            }
            let h = if j == k + 1 {
                let (h, s) = solves.bordered(&rhs)?;
                c.push(s / jk);
                h
            } else {
                solves.shifted(j - k, &rhs)?
            };
            if h.iter().any(|x| !(x.re.is_finite() && x.im.is_finite())) {
                return Err(Error::invalid(
                    "u",
                    format!("the centre-manifold coefficient h{j}{k} is not finite"),
                ));
            }
            computed.push(((j, k), h));
        }
        mf.h.extend(computed);
    }
    Ok((c[1], c[2], c1_scale))
}

/// Relative size of |Re λ|/|λ| above which ū is not accepted as a Hopf point.
pub const HOPF_TOL: f64 = 1e-6;

/// `Ok` when the critical eigenvalue λ at `u` lies on the imaginary axis (to [`HOPF_TOL`]).
fn check_hopf(u: f64, lambda: C64) -> Result<()> {
    if lambda.re.abs() > HOPF_TOL * lambda.norm() {
        return Err(Error::invalid(
            "u",
            format!(
                "{u} is not a Hopf point: the critical eigenvalue is {lambda:.6e}; \
                 use the flutter point"
            ),
        ));
    }
    Ok(())
}

/// How the forms of one normal-form computation are obtained.
enum FormsPlan {
    Analytic,
    /// Finite differences at each candidate step (more than one: selected by agreement).
    Steps(Vec<f64>),
}

/// c₁, c₂ from one set of forms.
struct Coefficients {
    c1: C64,
    c2: C64,
    c1_scale: f64,
    evals: usize,
    step: Option<f64>,
    error: Option<(f64, f64)>,
}

#[allow(clippy::too_many_arguments)]
fn coefficients_by<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    plan: &FormsPlan,
    solves: &LinearSolves,
    q: &[C64],
    p: &[C64],
    omega: f64,
    ctl: &crate::model::Control<'_>,
) -> Result<Coefficients> {
    let steps = match plan {
        FormsPlan::Analytic => {
            let forms = Forms::analytic(model, u)?;
            let (c1, c2, c1_scale) = coefficients(&Terms::Forms(&forms), solves, q, p)?;
            return Ok(Coefficients {
                c1,
                c2,
                c1_scale,
                evals: 0,
                step: None,
                error: None,
            });
        }
        FormsPlan::Steps(s) => s,
    };
    let curve = Curve::new(model, u)?;
    let mut runs: Vec<Option<(C64, C64, f64)>> = vec![None; steps.len()];
    let mut first_err = None;
    let mut done = 0;
    let mut run = |i: usize, runs: &mut Vec<Option<(C64, C64, f64)>>| -> Result<bool> {
        ctl.check()?;
        (ctl.progress)(done, steps.len());
        done += 1;
        match coefficients(&Terms::Curve(&curve, steps[i]), solves, q, p) {
            Ok(c) => runs[i] = Some(c),
            Err(err) => {
                first_err.get_or_insert(err);
            }
        }
        Ok(runs[i].is_some())
    };
    // The relative difference between two runs, against scales that do not vanish with c₁
    // or c₂: the size s₁ of c₁'s terms, and s₁²/ω for c₂ (r² ~ ω/|c₁| makes c₂r⁴
    // comparable to c₁r²), with the two differences themselves.
    let diff = |a: &(C64, C64, f64), b: &(C64, C64, f64)| {
        let s1 = a.2.max(a.0.norm()).max(1e-300);
        let s2 = a.1.norm().max(s1 * s1 / omega.abs()).max(1e-300);
        let err = ((a.0 - b.0).norm(), (a.1 - b.1).norm());
        (err.0 / s1 + err.1 / s2, err)
    };
    // Truncation falls and round-off grows as h decreases, so the differences between
    // neighbouring steps fall and then rise: starting from the middle three steps, the
    // window of runs grows towards smaller differences until the step that agrees best
    // with both neighbours is inside it (or agrees with them to CONVERGED). Where a step
    // fails (a stencil outside the residual's domain), every step is run instead.
    let n_steps = steps.len();
    let (mut lo, mut hi) = if n_steps >= 3 {
        let mid = (n_steps - 1) / 2;
        (mid - 1, mid + 1)
    } else {
        (0, n_steps - 1)
    };
    let mut failed = false;
    for i in lo..=hi {
        failed |= !run(i, &mut runs)?;
    }
    // The best of the successful runs `ok` (indices into `runs`, in order), each judged by
    // its differences to its neighbours in `ok`.
    let best = |ok: &[usize], runs: &[Option<(C64, C64, f64)>]| {
        let d = |a: usize, b: usize| diff(runs[a].as_ref().unwrap(), runs[b].as_ref().unwrap());
        (1..ok.len().saturating_sub(1))
            .map(|w| (ok[w], d(ok[w - 1], ok[w]), d(ok[w], ok[w + 1])))
            .min_by(|a, b| (a.1 .0 + a.2 .0).total_cmp(&(b.1 .0 + b.2 .0)))
    };
    while !failed && n_steps >= 3 {
        let window: Vec<usize> = (lo..=hi).collect();
        let Some((i, left, right)) = best(&window, &runs) else {
            break;
        };
        if left.0 + right.0 <= CONVERGED {
            break;
        }
        if i == lo + 1 && lo > 0 && left.0 < right.0 {
            lo -= 1;
            failed = !run(lo, &mut runs)?;
        } else if i == hi - 1 && hi + 1 < n_steps && right.0 < left.0 {
            hi += 1;
            failed = !run(hi, &mut runs)?;
        } else {
            break;
        }
    }
    if failed {
        // The runs so far are the window lo..=hi.
        for i in (0..lo).chain(hi + 1..n_steps) {
            run(i, &mut runs)?;
        }
    }
    (ctl.progress)(n_steps, n_steps);
    let evals = curve.residual_evals();
    let pick = |i: usize, err: Option<(f64, f64)>| {
        let (c1, c2, c1_scale) = runs[i].expect("a successful run");
        Ok(Coefficients {
            c1,
            c2,
            c1_scale,
            evals,
            step: Some(steps[i]),
            error: err,
        })
    };
    let ok: Vec<usize> = (0..n_steps).filter(|&i| runs[i].is_some()).collect();
    match (ok.len(), best(&ok, &runs)) {
        (0, _) => Err(first_err.unwrap_or_else(|| Error::invalid("fd_step", "no step succeeded"))),
        (1, _) if n_steps == 1 => pick(ok[0], None),
        (1, _) => Err(first_err.unwrap_or_else(|| Error::invalid("fd_step", "one step succeeded"))),
        (2, _) => pick(
            ok[0],
            Some(diff(runs[ok[0]].as_ref().unwrap(), runs[ok[1]].as_ref().unwrap()).1),
        ),
        (_, Some((i, l, r))) => pick(i, Some((l.1 .0.max(r.1 .0), l.1 .1.max(r.1 .1)))),
        (_, None) => Err(Error::invalid("fd_step", "no step has two neighbours")),
    }
}

/// The relative difference of c₁, c₂ between neighbouring steps below which the step search
/// stops growing: the coefficients agree to this with both neighbours.
const CONVERGED: f64 = 1e-9;

/// Candidate steps h of the automatic choice for a full-order model, in state units along
/// directions of unit max-norm (the stencil reaches 6h). For a smooth residual with
/// nonlinear scale ρ the truncation error of Tₖ is O((h/ρ)^{13−k}) and the round-off
/// O(ε/h^k), so the best step depends on the model: for a rational test residual with
/// ρ ≈ 1 the steps 0.005, 0.01, 0.02 give errors 8e-6, 1e-7, 3e-6 on Re c₂ ≈ −2.8, while a
/// polynomial residual (the aerofoil) has only round-off and prefers the largest steps.
/// The candidate that agrees best with both its neighbours is taken.
pub const MODEL_STEPS: [f64; 6] = [0.005, 0.01, 0.02, 0.04, 0.08, 0.16];

/// A map from a model's coordinates to those the coefficients are reported in.
type Lift<'a> = dyn Fn(&[C64]) -> Vec<C64> + 'a;

/// The normal form of `model` at `u`. `lift` maps the model's coordinates to those the
/// coefficients are reported in (none for a full-order model, W = Φz + Φ̄z̄ for a reduced
/// one): q is scaled to ‖lift(q)‖₂ = 1 (and p to keep pᴴq = 1), so that c₁, c₂, l₁ and l₂
/// are the same numbers whichever object they are computed from.
fn normal_form<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    plan: &FormsPlan,
    opts: &NormalFormOptions,
    lift: Option<&Lift<'_>>,
    gains: impl Fn(&[C64]) -> Vec<(String, f64)>,
    ctl: &crate::model::Control<'_>,
) -> Result<NormalForm> {
    let unit = |q: Vec<C64>, p: Vec<C64>| -> (Vec<C64>, Vec<C64>) {
        let Some(lift) = lift else { return (q, p) };
        let s = lift(&q).iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
        if s == 0.0 {
            return (q, p);
        }
        (
            q.iter().map(|x| x / s).collect(),
            p.iter().map(|x| x * s).collect(),
        )
    };
    // The critical pair and the solves: from the full decomposition of a small model,
    // by shift-invert on the sparse linear part of a large one (no n × n matrix).
    let (lambda, q, p, solves) = if crate::stability::is_dense(model, u)? {
        let a = jacobian(model, u)?;
        let e = eigen::decompose(a.as_ref())?;
        let k = eigen::select_modes(&e, &[ModeSelector::Critical])?[0];
        let lambda = e.values[k];
        check_hopf(u, lambda)?;
        for m in MULTIPLES {
            check_nonresonant(&e.values, lambda.im, m)?;
        }
        let (q, p) = unit(e.phi(k)?, e.psi(k)?);
        let solves = LinearSolves::dense(&a, lambda.im, &q, &p);
        (lambda, q, p, solves)
    } else {
        let e = crate::stability::rightmost(model, u, 1)?;
        let lambda = e.values[0];
        check_hopf(u, lambda)?;
        let (q, p) = unit(e.phi(0)?, e.psi(0)?);
        let linear = crate::linalg::shift_invert::linear(model, u)?;
        let solves = LinearSolves::sparse(linear, lambda.im, &q, &p)?;
        (lambda, q, p, solves)
    };
    let omega = lambda.im;
    let co = coefficients_by(model, u, plan, &solves, &q, &p, omega, ctl)?;
    let (c1, c2, c1_scale) = (co.c1, co.c2, co.c1_scale);
    let dlambda_du = eigen::eigenvalue_derivatives(model, u, &[(&q, &p)])?[0];
    // Finite differences: also below ten times the estimated error of c₁.
    let noise = co.error.map_or(0.0, |e| 10.0 * e.0);
    let threshold = (opts.degenerate_tol * c1_scale).max(noise);
    let criticality = if c1.re.abs() <= threshold || c1_scale == 0.0 {
        Criticality::Degenerate
    } else if c1.re < 0.0 {
        Criticality::Supercritical
    } else {
        Criticality::Subcritical
    };
    let nf = NormalForm {
        u,
        omega,
        eigenvalue: lambda,
        dlambda_du,
        gains: gains(&q),
        q,
        p,
        c1,
        c2,
        l1: c1.re / omega,
        l2: c2.re / omega,
        c1_scale,
        criticality,
        analytic: matches!(plan, FormsPlan::Analytic),
        residual_evals: co.evals,
        fd_step: co.step,
        fd_error: co.error,
    };
    if [nf.c1, nf.c2, nf.dlambda_du]
        .iter()
        .any(|x| !(x.re.is_finite() && x.im.is_finite()))
    {
        return Err(Error::invalid(
            "u",
            "the normal-form coefficients are not finite",
        ));
    }
    Ok(nf)
}

/// The Hopf normal form of a full-order model at its Hopf point ū (find one with
/// [`eigen::dense_flutter`]); named outputs are the states and [`Residual::outputs`].
///
/// `ctl` is told the finite-difference steps done (of the candidates) and can cancel
/// between them.
pub fn hopf<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    opts: &NormalFormOptions,
    ctl: &crate::model::Control<'_>,
) -> Result<NormalForm> {
    let u = model.check_u(u)?;
    let steps = match opts.fd_step {
        Some(h) => vec![crate::error::positive("fd_step", h)?],
        None => MODEL_STEPS.to_vec(),
    };
    let plan = match opts.method {
        FormsMethod::Analytic => {
            Forms::analytic(model, u)?;
            FormsPlan::Analytic
        }
        FormsMethod::FiniteDifference => FormsPlan::Steps(steps),
        FormsMethod::Auto => match Forms::analytic(model, u) {
            Ok(_) => FormsPlan::Analytic,
            Err(_) => FormsPlan::Steps(steps),
        },
    };
    let names = model.state_names();
    let outputs = model.outputs();
    let gains = |q: &[C64]| {
        let mut g: Vec<(String, f64)> = names
            .iter()
            .zip(q)
            .map(|(nm, x)| (nm.clone(), x.norm()))
            .collect();
        g.extend(outputs.iter().map(|o| {
            let y: C64 = o.weights.iter().map(|&(i, c)| q[i] * c).sum();
            (o.name.clone(), y.norm())
        }));
        g
    };
    normal_form(model, u, &plan, opts, None, gains, ctl)
}

/// The Hopf normal form of a reduced model at its Hopf point ū (the ROM as a model in its
/// real coordinates, [`crate::rom::model`]), from finite differences with one step
/// ([`ROM_STEP`]); the named outputs are the full-order states,
/// W = Φz + Φ̄z̄. The coefficients are in the full-order model's normalisation
/// (‖W(q)‖₂ = 1 for the lifted critical vector), so they equal [`hopf`]'s of the model
/// for an exact reduced model.
pub fn hopf_rom(
    rom: &Rom,
    u: f64,
    opts: &NormalFormOptions,
    ctl: &crate::model::Control<'_>,
) -> Result<NormalForm> {
    if opts.method == FormsMethod::Analytic {
        return Err(Error::invalid(
            "method",
            "a reduced model has no analytic forms; use \"fd\" or \"auto\"",
        ));
    }
    let u = rom.check_u(u)?;
    let h = crate::error::positive("fd_step", opts.fd_step.unwrap_or(ROM_STEP))?;
    let lift = |q: &[C64]| rom.lift(q);
    let gains = |q: &[C64]| {
        let w = rom.lift(q);
        rom.state_names
            .iter()
            .zip(&w)
            .map(|(nm, x)| (nm.clone(), x.norm()))
            .collect()
    };
    let plan = FormsPlan::Steps(vec![h]);
    normal_form(rom, u, &plan, opts, Some(&lift), gains, ctl)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Aerofoil, AerofoilParams};

    /// Finite differences along a manifold equal the analytic forms' terms, order by order.
    /// Expected: N_jk summed term by term from the aerofoil's analytic forms
    /// ([`Residual::form`]) on the same manifold, whose h_jk are pseudo-random vectors
    /// (not solutions of the recursion: the identity holds for any curve). The aerofoil is
    /// quintic, so R(W(z)) has degree 5(j + k − 1) in z and the stencil's truncation, not
    /// only round-off, separates the two at the highest order.
    #[test]
    fn differences_along_the_manifold_match_the_analytic_terms() {
        let af = Aerofoil::new(AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        })
        .unwrap();
        let u = 6.0;
        let forms = Forms::analytic(&af, u).unwrap();
        let curve = Curve::new(&af, u).unwrap();
        let mut seed = 7u64;
        let mut random = |size: f64| -> Vec<C64> {
            let mut next = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            (0..af.dim())
                .map(|_| C64::new(size * next(), size * next()))
                .collect()
        };
        let mut mf = Manifold { h: BTreeMap::new() };
        mf.h.insert((1, 0), random(2.0));
        for pairs in ORDERS {
            let fd = curve.terms(&mf, pairs, 0.04).unwrap();
            for (&(j, k), f) in pairs.iter().zip(&fd) {
                let exact = nonlinear(&forms, &mf, j, k).unwrap();
                let scale = max_norm(&exact);
                let err = exact
                    .iter()
                    .zip(f)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).norm()));
                println!("N{j}{k}: |fd − analytic| = {err:.3e} (scale {scale:.3e})");
                // N₂₀ = N₁₁ = 0 exactly: the aerofoil has no quadratic terms.
                assert!(err <= 1e-7 * scale, "N{j}{k}: {err:.3e}");
                // h_kk is real on a real manifold (h_kj = h̄_jk).
                let h: Vec<C64> = random(0.5);
                let h = if j == k {
                    h.iter().map(|x| C64::new(x.re, 0.0)).collect()
                } else {
                    h
                };
                mf.h.insert((j, k), h);
            }
        }
        assert_eq!(
            curve.residual_evals(),
            1 + ORDERS.len() * 2 * HALF_WIDTH * LINES
        );
    }
}
