//! The nonlinear reduced-order model of Eq. (11), built once at ū₀ on m eigenmodes:
//!
//! ż = Λz + Ψᴴ F(Φz + Φ̄z̄) + Σ_{j=1..p} θʲ/j! Ψᴴ(∂ʲR(W₀) + ∂ʲA w + ∂ʲF(w))
//!     + Ψᴴ b_e W_g(τ) + Ψᴴ b_a(τ),   θ = ū − ū₀,  w = Φz + Φ̄z̄,
//!
//! with F truncated at `order` K ≤ 5 and p = `param_order` ≤ 3. The Taylor terms come from
//! [`crate::rom::tensor`] on a real basis e_r of the modes' span (Re φ, Im φ for a complex mode, φ
//! for a real one), are projected with Ψᴴ, and are kept as a polynomial in the real
//! coordinates x of w = Φz + Φ̄z̄ = Σ x_r e_r: the same terms as Eqs. (46)–(52) in (z, z̄),
//! since x is a linear function of them, but evaluated in real arithmetic. The linear θ⁰
//! term is the exact Λz (for a real mode ψᴴAφ(z + z̄) = λz, footnote 1).

#[cfg(feature = "rom-file")]
pub mod file;
pub mod model;
pub mod poly;
pub(crate) mod stencil;
pub mod tensor;

use crate::error::{Error, Result};
use crate::integrate::ode::{Event, OdeSystem, Options, Trajectory};
use crate::integrate::simulation::{Record, Simulation};
use crate::linalg::eigen::{self, ModeSelector};
use crate::model::{Output, Residual};
use crate::rom::poly::{Collapsed, ReducedPoly, MAX_MODES};
use crate::rom::tensor::{
    binomial, multi_indices, EvalPoint, Evaluations, FdOptions, FdPlan, Projection,
    TaylorCoefficients,
};
use crate::{linalg::shift_invert, stability};
use faer::Mat;
use num_complex::Complex64 as C64;
use std::collections::BTreeMap;

/// How the Taylor terms are obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// From the model's analytic forms.
    Analytic,
    /// Matrix-free central differences of the residual alone.
    FiniteDifference(FdOptions),
    /// The model's analytic forms where it has them ([`tensor::has_forms`]), else central
    /// differences with these options: the default, which suits a model of one's own (no
    /// forms) and the built-in ones alike. A build resolves it ([`Method::resolved`]); a
    /// built model records which it took.
    Auto(FdOptions),
}

impl Method {
    /// [`Method::Auto`] with `fd`, resolved for `model` at `u0`.
    pub fn auto<M: Residual + ?Sized>(model: &M, u0: f64, fd: FdOptions) -> Result<Method> {
        Method::Auto(fd).resolved(model, u0)
    }

    /// This method with [`Method::Auto`] resolved for `model` at `u0` (the others as they
    /// are); an error only when two of the model's states do not fit in memory.
    pub fn resolved<M: Residual + ?Sized>(self, model: &M, u0: f64) -> Result<Method> {
        Ok(match self {
            Method::Auto(_) if tensor::has_forms(model, u0)? => Method::Analytic,
            Method::Auto(fd) => Method::FiniteDifference(fd),
            m => m,
        })
    }
}

/// What a ROM is built with besides the model, ū₀ and its modes.
///
/// ```
/// use rom_core::prelude::*;
/// // Cubic in the modal coordinates, linear in ū − ū₀, from residual evaluations alone.
/// let opts = RomOptions {
///     order: 3,
///     param_order: 1,
///     method: Method::FiniteDifference(FdOptions::default()),
/// };
/// assert_eq!(RomOptions::default().order, 5);
/// # let _ = opts;
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RomOptions {
    /// Highest degree K of the terms in the modal coordinates (1 to 5; default 5).
    pub order: usize,
    /// Highest power of ū − ū₀ (0 to 3; default 3).
    pub param_order: usize,
    /// How the Taylor terms are obtained (default: the model's analytic forms).
    pub method: Method,
}

impl Default for RomOptions {
    fn default() -> Self {
        RomOptions {
            order: 5,
            param_order: 3,
            method: Method::Auto(FdOptions::default()),
        }
    }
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

/// The modes a reduced model is built on: eigenvalues at ū₀ (Im λ ≥ 0) with right and left
/// eigenvectors scaled as in Eq. (8): ψᴴφ = 1 and ψᴴφ̄ = 0 for a complex mode; a real mode
/// has real vectors with ψᴴφ = ½, so that w = Φz + Φ̄z̄ holds for every mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Eigenvalues λ_j.
    pub eigenvalues: Vec<C64>,
    /// Right eigenvectors φ_j (m × n).
    pub phi: Vec<Vec<C64>>,
    /// Left eigenvectors ψ_j (m × n).
    pub psi: Vec<Vec<C64>>,
}

/// Relative tolerance of [`Modes::check_eigenpairs`]: well above the rounding of Aφ from
/// a linear part, and above the O(√ε) error of its difference for a well-scaled residual,
/// far below what a wrong eigenvalue leaves (a relative error δ in λ gives about δ/2).
pub const EIGENPAIR_TOL: f64 = 1e-6;

/// The right residual of [`Modes::check_eigenpairs`] ({} is its size).
const RIGHT: &str = "‖Aφ − λφ‖ is {} of ‖Aφ‖ + |λ|‖φ‖";

/// The left residual of [`Modes::check_eigenpairs`].
const LEFT: &str = "‖Aᴴψ − λ̄ψ‖ is {} of ‖Aᴴψ‖ + |λ|‖ψ‖";

/// The left residual of a model known only by evaluations, along a probe state v.
const LEFT_PROBE: &str =
    "|ψᴴAv − λψᴴv| along a probe state v of signs ±1 is {} of ‖ψ‖(‖Av‖ + |λ|‖v‖)";

/// The refusal of a mode whose residual, `formula` with its size `ratio`, is too large.
fn not_an_eigenpair(
    which: &str,
    j: usize,
    lambda: C64,
    u0: f64,
    formula: &str,
    ratio: f64,
) -> Error {
    Error::invalid(
        which,
        format!(
            "mode {j} (λ = {lambda:.6e}) is not an eigenpair of A at u0 = {u0}: {} (allowed \
             {EIGENPAIR_TOL:.0e}); give the eigenvalue that belongs to the vectors",
            formula.replace("{}", &format!("{ratio:.2e}"))
        ),
    )
}

/// Relative tolerance of the biorthonormality check of [`Modes::new`].
pub const BIORTHONORMAL_TOL: f64 = 1e-8;

/// The eigenpairs among which `selectors` choose on a large model: the rightmost complex
/// pair if one selector is `Critical`, and the pair nearest each target (Im ≥ 0), found
/// by shift-invert on the model's sparse linear part; a pair found twice is kept once.
fn candidates<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    selectors: &[ModeSelector],
) -> Result<eigen::Eigen> {
    let opts = shift_invert::ShiftInvertOptions::default();
    let mut found: Vec<eigen::Eigen> = Vec::new();
    if selectors.contains(&ModeSelector::Critical) {
        found.push(stability::rightmost(model, u0, 1)?);
    }
    let targets: Vec<C64> = selectors
        .iter()
        .filter_map(|s| match *s {
            ModeSelector::Near(t) => Some(t),
            ModeSelector::Critical => None,
        })
        .collect();
    if let Some(t) = targets
        .iter()
        .find(|t| !(t.re.is_finite() && t.im.is_finite()))
    {
        return Err(Error::invalid("modes", format!("target {t} is not finite")));
    }
    if !targets.is_empty() {
        let linear = shift_invert::linear(model, u0)?;
        for t in targets {
            found.push(shift_invert::nearest_linear(
                &linear,
                1,
                C64::new(t.re, t.im.abs()),
                &opts,
            )?);
        }
    }
    let n = model.dim();
    let mut keep: Vec<(C64, Vec<C64>, Vec<C64>, f64)> = Vec::new();
    for e in &found {
        for j in 0..e.values.len() {
            let l = e.values[j];
            if keep
                .iter()
                .any(|(k, ..)| (k - l).norm() <= 1e-8 * l.norm().max(1.0))
            {
                continue;
            }
            keep.push((
                l,
                (0..n).map(|i| e.right[(i, j)]).collect(),
                (0..n).map(|i| e.left[(i, j)]).collect(),
                e.overlap[j],
            ));
        }
    }
    Ok(eigen::Eigen {
        values: keep.iter().map(|k| k.0).collect(),
        right: Mat::from_fn(n, keep.len(), |i, j| keep[j].1[i]),
        left: Mat::from_fn(n, keep.len(), |i, j| keep[j].2[i]),
        overlap: keep.iter().map(|k| k.3).collect(),
    })
}

impl Modes {
    /// The modes chosen by `selectors` at ū₀: from the dense eigen-decomposition of A(ū₀)
    /// for a small model, otherwise (a model with a sparse linear part) from a few
    /// eigenpairs by shift-invert, never the full spectrum: for `Critical` the rightmost
    /// complex pair ([`stability::rightmost`]), for `Near(t)` the eigenpair nearest t.
    pub fn select<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        selectors: &[ModeSelector],
    ) -> Result<Modes> {
        let eig = if stability::is_dense(model, u0)? {
            eigen::eigen(model, u0)?
        } else {
            candidates(model, u0, selectors)?
        };
        let sel = eigen::select_modes(&eig, selectors)?;
        Ok(Modes {
            eigenvalues: sel.iter().map(|&k| eig.values[k]).collect(),
            phi: sel.iter().map(|&k| eig.phi(k)).collect::<Result<_>>()?,
            psi: sel.iter().map(|&k| eig.psi(k)).collect::<Result<_>>()?,
        })
    }

    /// Checks that the modes are eigenpairs of A(ū₀): ‖Aφ − λφ‖ ≤ [`EIGENPAIR_TOL`]·(‖Aφ‖ +
    /// |λ|‖φ‖) for every mode, and the same for the left vectors, ‖Aᴴψ − λ̄ψ‖. A comes from
    /// the model's linear part: a Jacobian it gives (dense or sparse), the coloured
    /// difference of its pattern (2·colours evaluations), or its descriptor pair (E, Â),
    /// for which the right residual is ‖Âφ − λEφ‖ of ‖Âφ‖ + |λ|‖Eφ‖ (no solve with E,
    /// whose rounding at large n would exceed the tolerance) and Aᴴψ = ÂᴴE⁻ᴴψ. A model known
    /// only by evaluations has Aφ from central differences of the residual along Re φ and
    /// Im φ (4 evaluations per mode), and its left vectors are checked along two probe
    /// states (4 evaluations; see `check_by_differences`), all in one batch.
    /// An error names the mode and whether its eigenvalue or its vectors are at fault.
    /// First W = 0 is checked to be the equilibrium at ū₀ ([`crate::linalg::jacobian::check_equilibrium`]).
    pub fn check_eigenpairs<M: Residual + ?Sized>(&self, model: &M, u0: f64) -> Result<()> {
        use crate::model::LinearPart;
        crate::linalg::jacobian::check_equilibrium(model, u0, None)?;
        let n = model.dim();
        let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
        let refuse = |j: usize, which: &str, formula: &str, r: f64, scale: f64| {
            not_an_eigenpair(which, j, self.eigenvalues[j], u0, formula, r / scale)
        };
        let linear = crate::linalg::jacobian::resolved_linear_part(model, u0)?;
        let sparse_a = |a: &faer::sparse::SparseColMat<usize, f64>, x: &[C64]| -> Vec<C64> {
            let mut y = vec![C64::new(0.0, 0.0); n];
            crate::linalg::shift_invert::apply(a.as_ref(), x, &mut y);
            y
        };
        // Right vectors: (Aφ, Bφ) with B = I, or B = E for a descriptor pair.
        for (j, (phi, lambda)) in self.phi.iter().zip(&self.eigenvalues).enumerate() {
            let (aphi, bphi, formula) = match &linear {
                LinearPart::Dense(a) => {
                    let aphi = (0..n)
                        .map(|i| (0..n).map(|c| a[(i, c)] * phi[c]).sum::<C64>())
                        .collect();
                    (aphi, phi.clone(), RIGHT)
                }
                LinearPart::Sparse(a) => (sparse_a(a, phi), phi.clone(), RIGHT),
                LinearPart::Descriptor(e, a_hat) => (
                    sparse_a(a_hat, phi),
                    sparse_a(e, phi),
                    "‖Âφ − λEφ‖ is {} of ‖Âφ‖ + |λ|‖Eφ‖",
                ),
                // Known by evaluations alone (a pattern is resolved to its sparse matrix
                // above): differences of the residual.
                LinearPart::Unknown | LinearPart::Pattern(_) => {
                    return self.check_by_differences(model, u0)
                }
            };
            let r: Vec<C64> = aphi
                .iter()
                .zip(&bphi)
                .map(|(a, b)| a - lambda * b)
                .collect();
            let scale = norm(&aphi) + lambda.norm() * norm(&bphi);
            if norm(&r) > EIGENPAIR_TOL * scale {
                return Err(refuse(j, "eigenvalues", formula, norm(&r), scale));
            }
        }
        // Aᴴψ once for all modes: Aᴴ of a Jacobian, or ÂᴴE⁻ᴴψ of a descriptor pair.
        let mass = match &linear {
            LinearPart::Descriptor(e, _) => Some(crate::model::MassMatrix::new(e.clone())?),
            _ => None,
        };
        let sparse_ah = |a: &faer::sparse::SparseColMat<usize, f64>, psi: &[C64]| -> Vec<C64> {
            let (sym, val) = (a.symbolic(), a.val());
            (0..n)
                .map(|c| {
                    sym.col_range(c)
                        .map(|p| psi[sym.row_idx()[p]] * val[p])
                        .sum()
                })
                .collect()
        };
        let ah = |psi: &[C64]| -> Result<Option<Vec<C64>>> {
            Ok(match &linear {
                LinearPart::Dense(a) => Some(
                    (0..n)
                        .map(|c| (0..n).map(|i| psi[i] * a[(i, c)]).sum::<C64>())
                        .collect(),
                ),
                LinearPart::Sparse(a) => Some(sparse_ah(a, psi)),
                LinearPart::Descriptor(_, a_hat) => {
                    // E⁻ᴴψ: real E, so E⁻ᵀ on the real and imaginary parts.
                    let mut parts: Vec<f64> = psi.iter().map(|z| z.re).collect();
                    parts.extend(psi.iter().map(|z| z.im));
                    mass.as_ref()
                        .expect("factorised above")
                        .solve_transpose(&mut parts)?;
                    let x: Vec<C64> = (0..n).map(|i| C64::new(parts[i], parts[n + i])).collect();
                    Some(sparse_ah(a_hat, &x))
                }
                _ => None,
            })
        };
        for (j, (psi, lambda)) in self.psi.iter().zip(&self.eigenvalues).enumerate() {
            let Some(ah) = ah(psi)? else { break };
            let r: Vec<C64> = ah
                .iter()
                .zip(psi)
                .map(|(x, p)| x - lambda.conj() * p)
                .collect();
            let scale = norm(&ah) + lambda.norm() * norm(psi);
            if norm(&r) > EIGENPAIR_TOL * scale {
                return Err(refuse(j, "left", LEFT, norm(&r), scale));
            }
        }
        Ok(())
    }

    /// The check of [`Modes::check_eigenpairs`] for a model known only by evaluations, in
    /// one batch of 4m + 4 evaluations: Aφ by central differences of the residual along
    /// Re φ and Im φ; and, since Aᴴψ would need the whole Jacobian, the left vectors along
    /// two probe states v of signs ±1: ψᴴA = λψᴴ holds exactly when ψᴴ(Av) = λψᴴv for
    /// every v, and a wrong ψ (or λ) leaves |ψᴴ(Av) − λψᴴv| of order ‖ψ‖‖v‖|Δλ|/√n
    /// for such v, far above the tolerance.
    fn check_by_differences<M: Residual + ?Sized>(&self, model: &M, u0: f64) -> Result<()> {
        let n = model.dim();
        let m = self.eigenvalues.len();
        let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
        let h = crate::model::CENTRAL_STEP;
        // Directions: Re φ_j and Im φ_j for each mode, then the probes.
        let mut directions: Vec<Vec<f64>> = Vec::with_capacity(2 * m + 2);
        for phi in &self.phi {
            directions.push(phi.iter().map(|z| z.re).collect());
            directions.push(phi.iter().map(|z| z.im).collect());
        }
        directions.push(
            (0..n)
                .map(|i| if (i * 7 + 3) % 5 < 2 { -1.0 } else { 1.0 })
                .collect(),
        );
        directions.push(
            (0..n)
                .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
                .collect(),
        );
        let d = directions.len();
        let mut points = crate::error::try_zeros(2 * d * n, "the eigenpair check")?;
        let mut steps = Vec::with_capacity(d);
        for (k, dir) in directions.iter().enumerate() {
            let dn = dir.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let hd = if dn > 0.0 { h / dn } else { 0.0 };
            steps.push(hd);
            for (s, sign) in [1.0, -1.0].into_iter().enumerate() {
                let at = (2 * k + s) * n;
                for (x, di) in points[at..at + n].iter_mut().zip(dir) {
                    *x = sign * hd * di;
                }
            }
        }
        let mut out = crate::error::try_zeros(points.len(), "the eigenpair check")?;
        model.residual_batch(&points, &vec![crate::model::Theta::at(u0); 2 * d], &mut out)?;
        crate::model::check_residual_finite(&out, n, 0)?;
        // A along direction k, by the central difference.
        let along = |k: usize| -> Vec<f64> {
            let hd = steps[k];
            (0..n)
                .map(|i| {
                    if hd == 0.0 {
                        0.0
                    } else {
                        (out[2 * k * n + i] - out[(2 * k + 1) * n + i]) / (2.0 * hd)
                    }
                })
                .collect()
        };
        for (j, (phi, lambda)) in self.phi.iter().zip(&self.eigenvalues).enumerate() {
            let (re, im) = (along(2 * j), along(2 * j + 1));
            let aphi: Vec<C64> = re.iter().zip(&im).map(|(&a, &b)| C64::new(a, b)).collect();
            let r: Vec<C64> = aphi.iter().zip(phi).map(|(a, p)| a - lambda * p).collect();
            let scale = norm(&aphi) + lambda.norm() * norm(phi);
            if norm(&r) > EIGENPAIR_TOL * scale {
                return Err(not_an_eigenpair(
                    "eigenvalues",
                    j,
                    *lambda,
                    u0,
                    RIGHT,
                    norm(&r) / scale,
                ));
            }
        }
        for p in [d - 2, d - 1] {
            let (v, av) = (&directions[p], along(p));
            let real_norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
            for (j, (psi, lambda)) in self.psi.iter().zip(&self.eigenvalues).enumerate() {
                // ψᴴx = Σ conj(ψᵢ) xᵢ.
                let dot = |x: &[f64]| -> C64 { psi.iter().zip(x).map(|(a, b)| a.conj() * b).sum() };
                let r = (dot(&av) - lambda * dot(v)).norm();
                let scale = norm(psi) * (real_norm(&av) + lambda.norm() * real_norm(v));
                if r > EIGENPAIR_TOL * scale {
                    return Err(not_an_eigenpair(
                        "left",
                        j,
                        *lambda,
                        u0,
                        LEFT_PROBE,
                        r / scale,
                    ));
                }
            }
        }
        Ok(())
    }

    /// Modes computed elsewhere, checked: finite, of one length n, Im λ ≥ 0, real vectors
    /// for a real eigenvalue, and biorthonormal — |ψ_iᴴφ_j − δ_ij s_j| and |ψ_iᴴφ̄_j| below
    /// [`BIORTHONORMAL_TOL`]·|ψ_i||φ_j| (s_j = 1, or ½ for a real mode; ψ_iᴴφ̄_j is not
    /// checked for i = j real, where it equals ψᴴφ).
    pub fn new(eigenvalues: Vec<C64>, phi: Vec<Vec<C64>>, psi: Vec<Vec<C64>>) -> Result<Modes> {
        let m = eigenvalues.len();
        if m == 0 {
            return Err(Error::invalid("eigenvalues", "needs at least one mode"));
        }
        if m > MAX_MODES {
            return Err(Error::invalid(
                "eigenvalues",
                format!("at most {MAX_MODES} modes are supported, got {m}"),
            ));
        }
        if phi.len() != m || psi.len() != m {
            return Err(Error::invalid(
                "right",
                format!(
                    "needs one right and one left vector per eigenvalue: {m} eigenvalues, {} right, {} left",
                    phi.len(),
                    psi.len()
                ),
            ));
        }
        let n = phi[0].len();
        let finite = |v: &[C64]| v.iter().all(|x| x.re.is_finite() && x.im.is_finite());
        for (j, l) in eigenvalues.iter().enumerate() {
            if !finite(&[*l]) {
                return Err(Error::invalid(
                    "eigenvalues",
                    format!("entry {j} is not finite"),
                ));
            }
            if l.im < 0.0 {
                return Err(Error::invalid(
                    "eigenvalues",
                    format!("entry {j} = {l}: give the member of a pair with Im λ ≥ 0"),
                ));
            }
            for (name, v) in [("right", &phi[j]), ("left", &psi[j])] {
                if v.len() != n || n == 0 {
                    return Err(Error::invalid(
                        name,
                        format!("vector {j} has length {}, expected {n}", v.len()),
                    ));
                }
                if !finite(v) {
                    return Err(Error::invalid(name, format!("vector {j} is not finite")));
                }
                if l.im == 0.0 && v.iter().any(|x| x.im != 0.0) {
                    return Err(Error::invalid(
                        name,
                        format!("vector {j} belongs to the real eigenvalue {l} and must be real"),
                    ));
                }
            }
        }
        let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
        for i in 0..m {
            for j in 0..m {
                let scale = BIORTHONORMAL_TOL * norm(&psi[i]) * norm(&phi[j]);
                let expect = if i != j {
                    0.0
                } else if eigenvalues[j].im == 0.0 {
                    0.5
                } else {
                    1.0
                };
                let d = eigen::dot_h(&psi[i], &phi[j]);
                if (d - expect).norm() > scale.max(BIORTHONORMAL_TOL * expect) {
                    return Err(Error::invalid(
                        "left",
                        format!(
                            "the modes are not biorthonormal: ψ_{i}ᴴφ_{j} = {d:.3e}, expected {expect}"
                        ),
                    ));
                }
                let real_self = i == j && eigenvalues[j].im == 0.0;
                let conj: Vec<C64> = phi[j].iter().map(|x| x.conj()).collect();
                let dc = eigen::dot_h(&psi[i], &conj);
                if !real_self && dc.norm() > scale {
                    return Err(Error::invalid(
                        "left",
                        format!(
                            "the modes are not biorthonormal: ψ_{i}ᴴφ̄_{j} = {dc:.3e}, expected 0"
                        ),
                    ));
                }
            }
        }
        Ok(Modes {
            eigenvalues,
            phi,
            psi,
        })
    }

    /// Number of modes m.
    pub fn len(&self) -> usize {
        self.eigenvalues.len()
    }

    /// Whether there are no modes.
    pub fn is_empty(&self) -> bool {
        self.eigenvalues.is_empty()
    }

    /// Which modes have real eigenvalues.
    pub fn real(&self) -> Vec<bool> {
        self.eigenvalues.iter().map(|l| l.im == 0.0).collect()
    }

    /// The projection rows (Re ψ_j, Im ψ_j) per mode: Ψᴴ r = v_{2j} − i v_{2j+1}.
    fn projection(&self) -> Projection {
        Projection::Rows(
            self.psi
                .iter()
                .flat_map(|ps| {
                    [
                        ps.iter().map(|x| x.re).collect(),
                        ps.iter().map(|x| x.im).collect(),
                    ]
                })
                .collect(),
        )
    }
}

/// Where a reduced model came from: what a ROM file records besides the model itself.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// The full-order model's description ([`Residual::description`]).
    pub model: String,
    /// Name of the parameter ū ([`Residual::parameter_name`]).
    pub parameter: String,
    /// The crate version that built it.
    pub version: String,
}

/// Term counts per order 0..=K of a reduced polynomial on m = `poly.m` modes.
pub(crate) fn term_counts(poly: &ReducedPoly, order: usize) -> Vec<TermCount> {
    let m = poly.m;
    (0..=order)
        .map(|k| TermCount {
            order: k,
            direct: (2 * m).pow(k as u32),
            symmetric: binomial(2 * m + k - 1, k),
            stored: poly.count_of_degree(k),
        })
        .collect()
}

/// A reduced-order model built at ū₀.
#[derive(Debug, Clone, PartialEq)]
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
    /// Initial-condition forcing terms.
    pub forcing: Vec<Forcing>,
    /// Residual evaluations spent building the model (0 when analytic).
    pub residual_evals: usize,
    /// For a finite-difference build with error estimation: `fd_error[j][k]`, the estimated
    /// error (max over the block) of the projected Taylor coefficients Ψᴴa^{(j)}_β of state
    /// order k and ū-derivative j, in Re/Im parts.
    pub fd_error: Option<Vec<Vec<f64>>>,
    /// Term counts per order 0..=K.
    pub term_counts: Vec<TermCount>,
    /// How the terms were obtained.
    pub method: Method,
    /// Names of the full-order states.
    pub state_names: Vec<String>,
    /// The model's named outputs y = c·w (evaluated on the reduced state as
    /// y = 2 Re Σ_j (c·φ_j) z_j by [`Rom::output_weights`]).
    pub outputs: Vec<Output>,
    /// Whether the model requires ū > 0 ([`Residual::positive_u`]).
    pub positive_u: bool,
    /// Gram matrix G = BᵀB of the reconstruction w = B s, s = (Re z, Im z) (2m × 2m,
    /// row-major): ‖w‖² = sᵀGs without forming w.
    pub gram: Vec<f64>,
    /// Where the model came from.
    pub provenance: Provenance,
}

/// The stored parts of a [`Rom`], from which [`Rom::from_parts`] derives the rest.
pub(crate) struct Parts {
    pub u0: f64,
    pub order: usize,
    pub param_order: usize,
    pub modes: Modes,
    pub coords: Vec<(usize, C64)>,
    pub poly: ReducedPoly,
    pub gust_input: Vec<C64>,
    pub forcing: Vec<Forcing>,
    pub residual_evals: usize,
    pub fd_error: Option<Vec<Vec<f64>>>,
    pub method: Method,
    pub state_names: Vec<String>,
    pub outputs: Vec<Output>,
    pub positive_u: bool,
    pub provenance: Provenance,
}

/// G = BᵀB for the reconstruction w = B s, s = (Re z, Im z): columns b_j = 2 Re φ_j and
/// b_{m+j} = −2 Im φ_j (row-major 2m × 2m).
pub(crate) fn gram_matrix(phi: &[Vec<C64>]) -> Vec<f64> {
    let m = phi.len();
    let col = |c: usize| -> Vec<f64> {
        if c < m {
            phi[c].iter().map(|x| 2.0 * x.re).collect()
        } else {
            phi[c - m].iter().map(|x| -2.0 * x.im).collect()
        }
    };
    let cols: Vec<Vec<f64>> = (0..2 * m).map(col).collect();
    let mut g = vec![0.0; 4 * m * m];
    for i in 0..2 * m {
        for j in 0..2 * m {
            g[i * 2 * m + j] = cols[i].iter().zip(&cols[j]).map(|(a, b)| a * b).sum();
        }
    }
    g
}

fn dot_h(a: &[C64], b: &[f64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// Ψᴴ r from the projected values (Re ψ_j·r, Im ψ_j·r).
fn from_projected(v: &[f64]) -> Vec<C64> {
    v.chunks_exact(2).map(|c| C64::new(c[0], -c[1])).collect()
}

/// Real basis vectors e_r and the coordinates (j_r, κ_r) of [`real_basis`].
/// One initial-condition forcing term: (decay rate, weights on W(0), Ψᴴ direction).
pub type Forcing = (f64, Vec<f64>, Vec<C64>);

type RealBasis = (Vec<Vec<f64>>, Vec<(usize, C64)>);

/// The real basis of the modes' span with unit max-norm vectors, and the coordinates of
/// w = Φz + Φ̄z̄ = Σ x_r e_r in it: x_r = Re(κ_r z_{j_r}), listed as (j_r, κ_r). A complex
/// mode gives e = Re φ/s_re with κ = 2s_re and e = Im φ/s_im with κ = 2i·s_im; a real mode
/// (real z, footnote 1) gives e = φ/s with κ = 2s.
fn real_basis(phi: &[Vec<C64>], real: &[bool]) -> Result<RealBasis> {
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

/// The round-off levels of a finite-difference build's coefficients and the tolerance.
type Noise<'a> = (&'a [Vec<Vec<f64>>], f64);

/// The projected Taylor terms Ψᴴ a^{(j)}_β as monomials in the real coordinates, except the
/// θ⁰ linear part (which is Λ). With `noise` (finite-difference builds), a monomial whose
/// every coefficient lies within `tol` times its round-off bound is left out.
fn project_terms(
    tc: &TaylorCoefficients,
    noise: Option<Noise<'_>>,
) -> BTreeMap<Vec<u8>, Vec<Vec<C64>>> {
    let mut terms = BTreeMap::new();
    let m = tc.len / 2;
    for k in 0..=tc.order {
        for (b, idx) in multi_indices(tc.q, k).iter().enumerate() {
            let proj: Vec<Vec<C64>> = (0..=tc.param_order)
                .map(|j| {
                    if k == 1 && j == 0 {
                        vec![C64::new(0.0, 0.0); m]
                    } else {
                        from_projected(tc.get(j, k, b))
                    }
                })
                .collect();
            if let Some((bound, tol)) = noise {
                // The θ⁰ linear term is Λ, not stored.
                let is_noise = (0..=tc.param_order).all(|j| {
                    if k == 1 && j == 0 {
                        return true;
                    }
                    let level = &bound[j][k][b * tc.len..(b + 1) * tc.len];
                    tc.get(j, k, b)
                        .iter()
                        .zip(level)
                        .all(|(c, l)| c.abs() <= tol * l)
                });
                if is_noise {
                    continue;
                }
            }
            terms.insert(idx.iter().map(|&r| r as u8).collect(), proj);
        }
    }
    terms
}

/// A finite-difference ROM build laid out as plan → evaluate → assemble: the evaluation
/// points of the build (and, with error estimation, of its doubled-step pass), the basis
/// and projection they need, and the assembly into a [`Rom`]. [`Rom::from_modes`] runs it
/// in-process; a caller can instead evaluate the points anywhere (a process pool, a
/// cluster, MPI) with [`tensor::evaluate_batch`] and hand the values to
/// [`FdBuild::refined`], which gives the build to evaluate instead where the step check
/// asks for a smaller step, and then to [`FdBuild::finish`].
#[derive(Debug, Clone)]
pub struct FdBuild {
    /// The build's plan, and the doubled-step plan when the error is estimated.
    pub plans: Vec<FdPlan>,
    /// The real basis of the modes' span (q vectors of length n).
    pub basis: Vec<Vec<f64>>,
    /// The projection onto the left eigenvectors applied to every residual.
    pub projection: Projection,
    modes: Modes,
    coords: Vec<(usize, C64)>,
    u0: f64,
    fd: FdOptions,
    /// Evaluations spent by the builds this one replaced (at larger steps).
    spent: usize,
}

impl FdBuild {
    /// Plans the build of a reduced model of `model` at `u0` on `modes`.
    pub fn new<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        modes: Modes,
        order: usize,
        param_order: usize,
        fd: FdOptions,
    ) -> Result<FdBuild> {
        let u0 = check_u0(model, u0)?;
        tensor::check_orders(order, param_order)?;
        if modes.phi.first().is_some_and(|p| p.len() == model.dim()) {
            modes.check_eigenpairs(model, u0)?;
        }
        // The gust terms come from differences in W_g, but a gust input the model declares
        // is still checked (its length and values): a wrong one is an error, not ignored.
        model.gust_input(u0)?;
        if modes.phi[0].len() != model.dim() {
            return Err(Error::invalid(
                "modes",
                format!(
                    "the mode vectors have length {}, the model has {} states",
                    modes.phi[0].len(),
                    model.dim()
                ),
            ));
        }
        let (basis, coords) = real_basis(&modes.phi, &modes.real())?;
        let check = |u: f64| model.check_u(u);
        let u_scale = tensor::param_scale(model, u0);
        let mut plans = vec![FdPlan::new(
            basis.len(),
            u0,
            u_scale,
            order,
            param_order,
            fd,
            true,
            &check,
        )?];
        if fd.estimate_error {
            plans.push(FdPlan::new(
                basis.len(),
                u0,
                u_scale,
                order,
                param_order,
                tensor::doubled(fd),
                false,
                &check,
            )?);
        }
        Ok(FdBuild {
            plans,
            projection: modes.projection(),
            basis,
            modes,
            coords,
            u0,
            fd,
            spent: 0,
        })
    }

    /// The build to run instead of this one where its step check fails (see
    /// [`FdOptions::step_tolerance`]): the same at a smaller state step
    /// ([`FdPlan::refined`]; with a doubled-step pass, if any, at the new step), or, after
    /// [`tensor::MAX_HALVINGS`] halvings, the refusal; `None` where the check passes and
    /// [`FdBuild::finish`] may assemble. The evaluations of the build replaced, its
    /// doubled-step pass included, count in the model's `residual_evals`; a driver's
    /// progress starts again with each build.
    ///
    /// ```
    /// # use rom_core::prelude::*;
    /// # use rom_core::rom::FdBuild;
    /// # let af = Aerofoil::new(AerofoilParams::default())?;
    /// # let modes = Modes::select(&af, 6.2851, &[ModeSelector::Critical])?;
    /// let mut build = FdBuild::new(&af, 6.2851, modes, 3, 1, FdOptions::default())?;
    /// let rom = loop {
    ///     let evals = build.evaluate(&af, 64, &Default::default())?;
    ///     match build.refined(&af, &evals)? {
    ///         Some(next) => build = next,
    ///         None => break build.finish(&af, &evals)?,
    ///     }
    /// };
    /// assert_eq!(rom.m(), 1);
    /// # Ok::<(), rom_core::Error>(())
    /// ```
    pub fn refined<M: Residual + ?Sized>(
        &self,
        model: &M,
        evals: &Evaluations,
    ) -> Result<Option<FdBuild>> {
        let first = self.first_evaluations(evals)?;
        let Some(plan) = self.plans[0].refined(&first)? else {
            return Ok(None);
        };
        let fd = FdOptions {
            state: plan.steps.state,
            ..self.fd
        };
        let mut plans = vec![plan];
        if fd.estimate_error {
            let check = |u: f64| model.check_u(u);
            let scale = tensor::param_scale(model, self.u0);
            plans.push(FdPlan::new(
                self.basis.len(),
                self.u0,
                scale,
                self.plans[0].order(),
                self.plans[0].param_order(),
                tensor::doubled(fd),
                false,
                &check,
            )?);
        }
        Ok(Some(FdBuild {
            plans,
            fd,
            spent: self.spent + self.len(),
            ..self.clone()
        }))
    }

    /// The evaluations of the first plan among `evals` (of every plan, in order).
    fn first_evaluations(&self, evals: &Evaluations) -> Result<Evaluations> {
        let len = self.projection.len();
        if evals.len != len
            || evals.values.len() != self.len() * len
            || evals.scales.len() != self.len() * len
        {
            return Err(Error::invalid(
                "evals",
                format!(
                    "must hold {} evaluations projected to length {len} and their scales, got \
                     {} values and {} scales of length {}",
                    self.len(),
                    evals.values.len(),
                    evals.scales.len(),
                    evals.len
                ),
            ));
        }
        let p = self.plans[0].len();
        Ok(Evaluations {
            values: evals.values[..p * len].to_vec(),
            scales: evals.scales[..p * len].to_vec(),
            len,
        })
    }

    /// Total residual evaluations of the build.
    pub fn len(&self) -> usize {
        self.plans.iter().map(|p| p.len()).sum()
    }

    /// Whether the build needs no evaluations (never).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th evaluation point over all plans, in order.
    pub fn point(&self, mut i: usize) -> Result<EvalPoint> {
        for p in &self.plans {
            if i < p.len() {
                return p.point(i);
            }
            i -= p.len();
        }
        Err(Error::invalid(
            "i",
            format!("the build has {} points, got index {i}", self.len()),
        ))
    }

    /// Evaluates every point in-process, in parallel batches (rayon), reporting the points
    /// done through `ctl` and stopping between batches once it is cancelled.
    pub fn evaluate<M: Residual + ?Sized>(
        &self,
        model: &M,
        batch_size: usize,
        ctl: &crate::model::Control<'_>,
    ) -> Result<Evaluations> {
        let total = self.len();
        let mut all = Evaluations {
            values: crate::error::try_with_capacity(
                self.len() * self.projection.len(),
                "the projected evaluations",
            )?,
            scales: crate::error::try_with_capacity(
                self.len() * self.projection.len(),
                "the evaluations' round-off scales",
            )?,
            len: self.projection.len(),
        };
        let mut offset = 0;
        for p in &self.plans {
            let progress = |d: usize, _: usize| (ctl.progress)(offset + d, total);
            let part = crate::model::Control {
                progress: &progress,
                cancel: ctl.cancel,
            };
            let e = p
                .evaluate(model, &self.basis, &self.projection, batch_size, &part)
                .map_err(|e| e.at_evaluation(offset))?;
            all.values.extend(e.values);
            all.scales.extend(e.scales);
            offset += p.len();
        }
        Ok(all)
    }

    /// Assembles the reduced model from the evaluations of every point (in order).
    pub fn finish<M: Residual + ?Sized>(&self, model: &M, evals: &Evaluations) -> Result<Rom> {
        let len = self.projection.len();
        let first = self.first_evaluations(evals)?;
        if let Some(d) = self.plans[0].step_check(&first)? {
            return Err(d.error(self.fd.step_tolerance, self.plans[0].halvings()));
        }
        let mut offset = 0;
        let mut forms = Vec::new();
        for p in &self.plans {
            let part = Evaluations {
                values: evals.values[offset * len..(offset + p.len()) * len].to_vec(),
                scales: evals.scales[offset * len..(offset + p.len()) * len].to_vec(),
                len,
            };
            forms.push(p.assemble(&part).map_err(|e| e.at_evaluation(offset))?);
            offset += p.len();
        }
        let first = &forms[0];
        let fd_error = forms
            .get(1)
            .map(|second| tensor::block_differences(&first.coefficients, &second.coefficients));
        let gust = from_projected(first.gust_input.as_deref().unwrap_or(&[]));
        let terms = project_terms(
            &first.coefficients,
            Some((&first.noise, self.fd.drop_tolerance)),
        );
        Rom::assemble(
            model,
            self.u0,
            self.modes.clone(),
            self.coords.clone(),
            &first.coefficients,
            terms,
            gust,
            Method::FiniteDifference(self.fd),
            self.spent + self.len(),
            fd_error,
        )
    }
}

fn check_u0<M: Residual + ?Sized>(model: &M, u0: f64) -> Result<f64> {
    model.check_u(u0).map_err(|e| match e {
        Error::InvalidArgument { reason, .. } => Error::invalid("u0", reason),
        e => e,
    })
}

impl Rom {
    /// Builds the reduced model of `model` at `u0` on the modes chosen by `modes` from the
    /// dense eigen-decomposition of A(ū₀).
    ///
    /// ```
    /// use rom_core::prelude::*;
    /// let af = Aerofoil::new(AerofoilParams::default())?;
    /// // The critical pair and the gust mode of the paper, cubic terms, linear in ū.
    /// let modes = [ModeSelector::Critical, ModeSelector::Near((-0.1393).into())];
    /// let cubic = RomOptions { order: 3, param_order: 1, ..Default::default() };
    /// let rom = Rom::build(&af, 6.2851, &modes, cubic)?;
    /// assert_eq!((rom.m(), rom.n()), (2, 10));
    /// // The same from residual evaluations alone.
    /// let by_differences = RomOptions { method: Method::FiniteDifference(FdOptions::default()), ..cubic };
    /// let fd = Rom::build(&af, 6.2851, &modes, by_differences)?;
    /// assert_eq!(fd.m(), 2);
    /// # Ok::<(), rom_core::Error>(())
    /// ```
    pub fn build<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        modes: &[ModeSelector],
        options: RomOptions,
    ) -> Result<Rom> {
        let u0 = check_u0(model, u0)?;
        tensor::check_orders(options.order, options.param_order)?;
        if modes.len() > MAX_MODES {
            return Err(Error::invalid(
                "modes",
                format!(
                    "at most {MAX_MODES} modes are supported, got {}",
                    modes.len()
                ),
            ));
        }
        let modes = Modes::select(model, u0, modes)?;
        Rom::from_modes(model, u0, modes, options)
    }

    /// Builds the reduced model on modes computed elsewhere (see [`Modes::new`]); nothing
    /// of lcorom's eigen-analysis is used. A finite-difference build evaluates in parallel.
    pub fn from_modes<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        modes: Modes,
        options: RomOptions,
    ) -> Result<Rom> {
        let RomOptions {
            order,
            param_order,
            method,
        } = options;
        let method = match method {
            Method::Auto(_) => method.resolved(model, check_u0(model, u0)?)?,
            m => m,
        };
        match method {
            Method::Analytic => {
                let u0 = check_u0(model, u0)?;
                if modes.phi.first().is_some_and(|p| p.len() == model.dim()) {
                    modes.check_eigenpairs(model, u0)?;
                }
                let (basis, coords) = real_basis(&modes.phi, &modes.real())?;
                let projection = modes.projection();
                let tc =
                    tensor::analytic_projected(model, &basis, &projection, u0, order, param_order)?;
                let b = crate::model::gust_input(model, u0)?;
                let gust = modes.psi.iter().map(|ps| dot_h(ps, &b)).collect();
                let terms = project_terms(&tc, None);
                Rom::assemble(model, u0, modes, coords, &tc, terms, gust, method, 0, None)
            }
            // (`Auto` is resolved above.)
            Method::FiniteDifference(fd) | Method::Auto(fd) => {
                // The build calls only the residual: the model's analytic forms are unused.
                let mut build = FdBuild::new(model, u0, modes, order, param_order, fd)?;
                let batch = tensor::default_batch_size(model.dim());
                loop {
                    let evals = build.evaluate(model, batch, &Default::default())?;
                    match build.refined(model, &evals)? {
                        Some(next) => build = next,
                        None => return build.finish(model, &evals),
                    }
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble<M: Residual + ?Sized>(
        model: &M,
        u0: f64,
        modes: Modes,
        coords: Vec<(usize, C64)>,
        tc: &TaylorCoefficients,
        terms: BTreeMap<Vec<u8>, Vec<Vec<C64>>>,
        gust_input: Vec<C64>,
        method: Method,
        residual_evals: usize,
        fd_error: Option<Vec<Vec<f64>>>,
    ) -> Result<Rom> {
        let m = modes.len();
        let (order, param_order) = (tc.order, tc.param_order);
        let poly = ReducedPoly::from_terms(m, param_order, terms)?;
        let psi = &modes.psi;
        let forcing = model
            .initial_forcing()
            .into_iter()
            .map(|f| {
                let h = psi.iter().map(|ps| dot_h(ps, &f.direction)).collect();
                (f.rate, f.weights, h)
            })
            .collect();
        let outputs = model.outputs();
        if let Some(o) = outputs
            .iter()
            .find(|o| o.weights.iter().any(|&(i, _)| i >= model.dim()))
        {
            return Err(Error::invalid(
                "outputs",
                format!(
                    "output `{}` names a state beyond the model's {}",
                    o.name,
                    model.dim()
                ),
            ));
        }
        Ok(Rom::from_parts(Parts {
            u0,
            order,
            param_order,
            modes,
            coords,
            poly,
            gust_input,
            forcing,
            residual_evals,
            fd_error,
            method,
            state_names: model.state_names(),
            outputs,
            positive_u: model.positive_u(),
            provenance: Provenance {
                model: model.description(),
                parameter: model.parameter_name(),
                version: env!("CARGO_PKG_VERSION").to_string(),
            },
        }))
    }

    /// The model of its stored parts, with the fields that follow from them (which modes
    /// are real, the term counts, the Gram matrix): the one place a `Rom` is assembled,
    /// whether built or loaded.
    pub(crate) fn from_parts(p: Parts) -> Rom {
        let real = p.modes.real();
        let term_counts = term_counts(&p.poly, p.order);
        let gram = gram_matrix(&p.modes.phi);
        Rom {
            u0: p.u0,
            order: p.order,
            param_order: p.param_order,
            eigenvalues: p.modes.eigenvalues,
            real,
            coords: p.coords,
            phi: p.modes.phi,
            psi: p.modes.psi,
            poly: p.poly,
            gust_input: p.gust_input,
            forcing: p.forcing,
            residual_evals: p.residual_evals,
            fd_error: p.fd_error,
            term_counts,
            method: p.method,
            state_names: p.state_names,
            outputs: p.outputs,
            positive_u: p.positive_u,
            gram,
            provenance: p.provenance,
        }
    }

    /// The modal weights c·φ_j of a linear output y = c·w, so that y = 2 Re Σ_j c_j z_j.
    pub fn output_weights(&self, output: &Output) -> Vec<C64> {
        self.phi
            .iter()
            .map(|ph| output.weights.iter().map(|&(i, c)| ph[i] * c).sum())
            .collect()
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
        gust: Option<&'a dyn crate::model::Input>,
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

    /// Integrates the reduced model from z₀ = Ψᴴ w₀ as `sim` asks. Returns the trajectory
    /// of what `sim.record` names — the reconstructed w = Φz + Φ̄z̄ (O(n·m) per output time)
    /// or only the chosen outputs c·w = 2 Re((cᵀΦ) z) (O(m) each) — and z (time-major, m
    /// per time).
    ///
    /// ```
    /// use rom_core::prelude::*;
    /// let af = Aerofoil::new(AerofoilParams::default())?;
    /// let cubic = RomOptions { order: 3, param_order: 1, ..Default::default() };
    /// let rom = Rom::build(&af, 6.2851, &[ModeSelector::Critical], cubic)?;
    /// // A 1-cosine gust below the flutter speed, output every unit of time.
    /// let gust = Gust::one_minus_cosine(0.05, 20.0, 5.0)?;
    /// let t: Vec<f64> = (0..=100).map(f64::from).collect();
    /// let w0 = [0.0; 10];
    /// let (tr, z) = rom.simulate(&Simulation::new(6.0, 100.0, &w0).gust(&gust).t_eval(&t))?;
    /// assert_eq!(tr.t.len(), 101);
    /// assert_eq!(z.len(), 101 * rom.m());
    /// // The response starts from rest and is excited by the gust.
    /// assert_eq!(tr.state(0)?[1], 0.0);
    /// assert!(tr.component(1)?.iter().any(|a| a.abs() > 1e-4));
    /// # Ok::<(), rom_core::Error>(())
    /// ```
    pub fn simulate(&self, sim: &Simulation<'_>) -> Result<(Trajectory, Vec<C64>)> {
        self.run_reduced(sim, None)
    }

    /// As [`Rom::simulate`], calling `watch(t, recorded)` after every step; the run ends
    /// there, keeping what it has computed ([`crate::integrate::ode::End::Stopped`]), when it returns
    /// `true`.
    pub fn simulate_watched(
        &self,
        sim: &Simulation<'_>,
        watch: &mut dyn FnMut(f64, &[f64]) -> bool,
    ) -> Result<(Trajectory, Vec<C64>)> {
        self.run_reduced(sim, Some(watch))
    }

    /// The full-order state W = Σⱼ 2 Re(φⱼ zⱼ) of the reduced state s = (Re z, Im z).
    fn full_state(&self, s: &[f64], out: &mut [f64]) {
        let m = self.m();
        out.iter_mut().for_each(|x| *x = 0.0);
        for (j, ph) in self.phi.iter().enumerate() {
            let zj = C64::new(s[j], s[m + j]);
            for (wi, p) in out.iter_mut().zip(ph) {
                *wi += 2.0 * (p * zj).re;
            }
        }
    }

    /// The run behind both: what is recorded is formed after each step only for a watch.
    fn run_reduced(
        &self,
        sim: &Simulation<'_>,
        mut watch: Option<Watch<'_>>,
    ) -> Result<(Trajectory, Vec<C64>)> {
        sim.check_record(self.n())?;
        if sim.integrator != crate::integrate::simulation::Integrator::Rk45 {
            return Err(Error::invalid(
                "integrator",
                "a reduced model is integrated by RK45 (its dynamics are not stiff)",
            ));
        }
        let sys = self.system(sim.u, sim.w0, sim.gust)?;
        let z0 = self.project(sim.w0)?;
        let m = self.m();
        let mut y0 = vec![0.0; 2 * m];
        for (j, z) in z0.iter().enumerate() {
            y0[j] = z.re;
            y0[m + j] = if self.real[j] { 0.0 } else { z.im };
        }
        // Output weights in modal coordinates: y = Σⱼ 2 Re(aⱼ zⱼ).
        let weights: Vec<Vec<C64>> = match sim.record {
            Record::States => Vec::new(),
            Record::Outputs(outs) => outs
                .iter()
                .map(|o| {
                    self.phi
                        .iter()
                        .map(|ph| o.weights.iter().map(|&(i, c)| c * ph[i]).sum())
                        .collect()
                })
                .collect(),
        };
        let len = sim.recorded_len(self.n());
        let record = |s: &[f64], out: &mut [f64]| match sim.record {
            Record::States => self.full_state(s, out),
            Record::Outputs(_) => {
                for (o, a) in out.iter_mut().zip(&weights) {
                    *o = a
                        .iter()
                        .enumerate()
                        .map(|(j, aj)| 2.0 * (aj * C64::new(s[j], s[m + j])).re)
                        .sum();
                }
            }
        };
        // The events are functions of the full-order state: g(t, W(s)).
        let n = self.n();
        type Lifted<'g> = Box<dyn Fn(f64, &[f64]) -> f64 + Sync + 'g>;
        let lifted: Vec<Lifted<'_>> = sim
            .events
            .iter()
            .map(|e| {
                let g = e.g;
                Box::new(move |t: f64, s: &[f64]| {
                    let mut w = vec![0.0; n];
                    self.full_state(s, &mut w);
                    g(t, &w)
                }) as Lifted<'_>
            })
            .collect();
        let events: Vec<Event<'_>> = sim
            .events
            .iter()
            .zip(&lifted)
            .map(|(e, g)| Event { g: &**g, ..*e })
            .collect();
        let mut buf = vec![0.0; len];
        let mut tr = sim
            .problem(&sys, &y0)
            .solve_with(&events, &mut |t, s| match &mut watch {
                Some(w) => {
                    record(s, &mut buf);
                    w(t, &buf)
                }
                None => false,
            })?;
        for hit in &mut tr.events {
            let mut w = vec![0.0; n];
            self.full_state(&hit.y, &mut w);
            hit.y = w;
        }
        let nt = tr.t.len();
        let mut z = Vec::with_capacity(nt * m);
        let mut y = vec![0.0; nt * len];
        for k in 0..nt {
            let s = tr.state(k)?;
            record(s, &mut y[k * len..(k + 1) * len]);
            z.extend((0..m).map(|j| C64::new(s[j], s[m + j])));
        }
        Ok((Trajectory { y, n: len, ..tr }, z))
    }
}

/// The reduced dynamics at one ū as a real ODE in (Re z, Im z).
pub struct ReducedSystem<'a> {
    rom: &'a Rom,
    poly: Collapsed<'a>,
    gust: Option<&'a dyn crate::model::Input>,
    forcing: Vec<(f64, Vec<C64>)>,
}

impl ReducedSystem<'_> {
    /// The real coordinates x_r = Re(κ_r z_{j_r}) of w = Σ x_r e_r.
    fn real_coordinates(&self, z: &[C64]) -> [f64; 2 * MAX_MODES] {
        let mut x = [0.0; 2 * MAX_MODES];
        for (xr, &(j, k)) in x.iter_mut().zip(&self.rom.coords) {
            *xr = (k * z[j]).re;
        }
        x
    }

    /// z = Re z + i Im z from the real state s = (Re z, Im z).
    fn complex_state(&self, s: &[f64]) -> [C64; MAX_MODES] {
        let m = self.rom.m();
        let mut z = [C64::new(0.0, 0.0); MAX_MODES];
        for j in 0..m {
            z[j] = C64::new(s[j], s[m + j]);
        }
        z
    }

    /// ṡ = (Re ż, Im ż) from ż; a real mode's amplitude stays real (footnote 1).
    fn real_rates(&self, zdot: &[C64], ds: &mut [f64]) {
        let m = self.rom.m();
        for (j, (w, &real)) in zdot.iter().zip(&self.rom.real).enumerate() {
            ds[j] = w.re;
            ds[m + j] = if real { 0.0 } else { w.im };
        }
    }

    /// The gust and initial-condition forcing terms of ż at time t, added to `out`.
    fn add_inputs(&self, t: f64, out: &mut [C64]) {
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
            if x < crate::integrate::simulation::FORCING_CUTOFF {
                let e = (-x).exp();
                out.iter_mut().zip(h).for_each(|(o, f)| *o += f * e);
            }
        }
    }

    /// The right-hand side ṡ at (t, s), s = (Re z, Im z) (length 2m), into `ds`, its
    /// Jacobian ∂ṡ/∂s into `jac` (2m × 2m, column-major: column c is ∂ṡ/∂s_c) and its
    /// derivative in ū, ∂ṡ/∂ū = (Re, Im) ∂p/∂θ (θ = ū − ū₀; Λ and the inputs do not depend
    /// on ū), into `du` (length 2m), all exact.
    /// With ż = Λz + p(x) + g(t) and x_r = Re(κ_r z_{j_r}) = Re κ_r Re z_{j_r} − Im κ_r Im z_{j_r}:
    ///
    /// ∂ż_i/∂Re z_j = λ_i δ_ij + Σ_{r: j_r = j} ∂p_i/∂x_r Re κ_r,
    /// ∂ż_i/∂Im z_j = iλ_i δ_ij − Σ_{r: j_r = j} ∂p_i/∂x_r Im κ_r,
    ///
    /// with p, ∂p/∂x and ∂p/∂θ from one pass over the polynomial
    /// ([`Collapsed::eval_jacobian_add`]);
    /// the rows of a real mode's Im z are zero, as its ṡ is. The gust and the
    /// initial-condition forcing do not depend on the state.
    pub fn linearise(
        &self,
        t: f64,
        s: &[f64],
        ds: &mut [f64],
        jac: &mut [f64],
        du: &mut [f64],
    ) -> Result<()> {
        let rom = self.rom;
        let (m, d) = (rom.m(), 2 * rom.m());
        if s.len() != d || ds.len() != d || du.len() != d || jac.len() != d * d {
            return Err(Error::invalid(
                "jac",
                format!(
                    "needs a state, rates and ū-derivative of length {d} and {} entries, got \
                     {}, {}, {} and {}",
                    d * d,
                    s.len(),
                    ds.len(),
                    du.len(),
                    jac.len()
                ),
            ));
        }
        let z = self.complex_state(s);
        let x = self.real_coordinates(&z[..m]);
        let q = rom.coords.len();
        let mut zdot = [C64::new(0.0, 0.0); MAX_MODES];
        for ((o, l), zi) in zdot.iter_mut().zip(&rom.eigenvalues).zip(&z[..m]) {
            *o = l * zi;
        }
        let zero = C64::new(0.0, 0.0);
        let mut p = vec![zero; q * m];
        let mut dtheta = [zero; MAX_MODES];
        self.poly
            .eval_jacobian_add(&x[..q], &mut zdot[..m], &mut p, &mut dtheta[..m])?;
        self.add_inputs(t, &mut zdot[..m]);
        self.real_rates(&zdot[..m], ds);
        self.real_rates(&dtheta[..m], du);
        // ∂ż/∂s as complex columns, then split into real rows.
        let mut dz = vec![zero; d * m];
        for (j, l) in rom.eigenvalues.iter().enumerate() {
            dz[j * m + j] += l;
            dz[(m + j) * m + j] += C64::new(0.0, 1.0) * l;
        }
        for (r, &(j, k)) in rom.coords.iter().enumerate() {
            for i in 0..m {
                let pr = p[r * m + i];
                dz[j * m + i] += pr * k.re;
                dz[(m + j) * m + i] -= pr * k.im;
            }
        }
        for (col, dzc) in jac.chunks_exact_mut(d).zip(dz.chunks_exact(m)) {
            self.real_rates(dzc, col);
        }
        Ok(())
    }

    /// ż at time t for complex z, into `out` (length m).
    pub fn zdot(&self, t: f64, z: &[C64], out: &mut [C64]) {
        let rom = self.rom;
        let x = self.real_coordinates(z);
        for ((o, l), zi) in out.iter_mut().zip(&rom.eigenvalues).zip(z) {
            *o = l * zi;
        }
        self.poly
            .eval_add(&x[..rom.coords.len()], out)
            .expect("x holds every real coordinate");
        self.add_inputs(t, out);
    }
}

impl OdeSystem for ReducedSystem<'_> {
    fn dim(&self) -> usize {
        2 * self.rom.m()
    }

    fn rhs(&self, t: f64, s: &[f64], ds: &mut [f64]) -> Result<()> {
        let m = self.rom.m();
        let z = self.complex_state(s);
        let mut out = [C64::new(0.0, 0.0); MAX_MODES];
        self.zdot(t, &z[..m], &mut out[..m]);
        self.real_rates(&out[..m], ds);
        Ok(())
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.gust.map_or_else(Vec::new, |g| g.breakpoints())
    }

    /// Exact: dż = Λ dz + Dp(x)·dx with dz = v_Re + i v_Im and dx_r = Re(κ_r dz_{j_r})
    /// ([`Collapsed::jvp_add`], one pass over the polynomial); a real mode's Im row is zero.
    fn jvp(&self, _t: f64, s: &[f64], v: &[f64], out: &mut [f64]) -> Result<()> {
        let rom = self.rom;
        let m = rom.m();
        let (z, dz) = (self.complex_state(s), self.complex_state(v));
        let (x, dx) = (
            self.real_coordinates(&z[..m]),
            self.real_coordinates(&dz[..m]),
        );
        let q = rom.coords.len();
        let mut dzdot = [C64::new(0.0, 0.0); MAX_MODES];
        for ((o, l), d) in dzdot.iter_mut().zip(&rom.eigenvalues).zip(&dz[..m]) {
            *o = l * d;
        }
        self.poly.jvp_add(&x[..q], &dx[..q], &mut dzdot[..m])?;
        self.real_rates(&dzdot[..m], out);
        Ok(())
    }

    /// The local error is controlled on the reconstructed full-order state w = B s,
    /// s = (Re z, Im z), in the root-mean-square norm ‖w_e‖/√n over atol + rtol·‖w‖/√n,
    /// through the Gram matrix G = BᵀB: O(m²) per step for any n.
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        let rom = self.rom;
        let n = rom.n().max(1) as f64;
        let g = &rom.gram;
        let quad = |s: &[f64]| -> f64 {
            let d = s.len();
            let mut acc = 0.0;
            for i in 0..d {
                let gi = &g[i * d..(i + 1) * d];
                acc += s[i] * gi.iter().zip(s).map(|(a, b)| a * b).sum::<f64>();
            }
            // G is positive semidefinite: clip round-off below zero, keep NaN (a rejected
            // step).
            if acc < 0.0 {
                0.0
            } else {
                acc
            }
        };
        let scale = quad(y).max(quad(y_new));
        (quad(e) / n).sqrt() / (opts.atol + opts.rtol * (scale / n).sqrt())
    }
}

/// A callback after each step of a reduced run, (t, z) → stop?
type Watch<'a> = &'a mut dyn FnMut(f64, &[f64]) -> bool;
