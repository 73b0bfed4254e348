//! The linear stability problem (Sect. 2.2, Eqs. 5–9): right and left eigenvectors of the
//! Jacobian A(ū), their biorthonormal scaling, eigenvalue tracing over ū, the flutter (Hopf)
//! point, and the choice of modes for a reduced-order model.
//!
//! Right eigenvectors satisfy Aφ = λφ, left eigenvectors Aᴴψ = λ̄ψ. For distinct eigenvalues
//! ψᵢᴴφⱼ = 0 (i ≠ j) holds by construction; each pair is scaled so that ψᴴφ = 1 for a
//! complex λ (hence Ψᴴ Φ = I and Ψᴴ Φ̄ = O, Eq. 8) and ψᴴφ = ½ with real φ, ψ for a real λ
//! (footnote 1), so that w = Φz + Φ̄z̄ holds for every mode. Each φ has unit 2-norm and its
//! largest component real and positive.

use crate::error::{Error, Result};
use crate::linalg::jacobian::jacobian;
use crate::model::{Residual, Theta};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{Mat, MatRef, Par};
use num_complex::Complex64 as C64;

/// Relative size of |ψᴴφ| / (|ψ||φ|) below which a mode counts as defective.
pub const DEFECTIVE_OVERLAP: f64 = 1e-8;

/// Imaginary parts below this (relative to |λ|) count as a real eigenvalue.
pub const REAL_TOL: f64 = 1e-12;

/// Eigenpairs of a real matrix (all of them, or a computed subset), scaled as Eq. (8) and
/// footnote 1.
#[derive(Debug, Clone)]
pub struct Eigen {
    /// Eigenvalues, sorted by decreasing real part, then decreasing imaginary part.
    pub values: Vec<C64>,
    /// Right eigenvectors φ as columns (n × m: all n modes from [`decompose`], or the m
    /// modes a partial solver such as [`crate::linalg::shift_invert`] computed).
    pub right: Mat<C64>,
    /// Left eigenvectors ψ as columns (n × m).
    pub left: Mat<C64>,
    /// |ψᴴφ| / (|ψ||φ|) before scaling: near zero for a defective or repeated eigenvalue.
    pub overlap: Vec<f64>,
}

fn is_real(l: C64) -> bool {
    l.im.abs() <= REAL_TOL * l.norm().max(1e-300)
}

pub(crate) fn dot_h(a: &[C64], b: &[C64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

fn col(m: &Mat<C64>, j: usize) -> Vec<C64> {
    (0..m.nrows()).map(|i| m[(i, j)]).collect()
}

pub(crate) fn norm(v: &[C64]) -> f64 {
    v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt()
}

/// Rotates `v` so that its largest component is real and positive.
fn rotate_largest_real(v: &mut [C64]) {
    let big = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .unwrap_or(C64::new(1.0, 0.0));
    if big.norm() > 0.0 {
        let phase = big.conj() / big.norm();
        v.iter_mut().for_each(|x| *x *= phase);
    }
}

/// Scales one eigenpair by the convention of this module and returns its overlap
/// |ψᴴφ| / (|ψ||φ|) before scaling: φ gets unit norm with its largest component real and
/// positive; ψ is scaled so that ψᴴφ = 1 (complex λ) or ψᴴφ = ½ with φ, ψ real (`real`:
/// the imaginary parts left after rotating each vector's largest component real are
/// dropped). A defective pair (overlap ≤ [`DEFECTIVE_OVERLAP`]) keeps a unit-norm ψ.
pub(crate) fn scale_pair(phi: &mut [C64], psi: &mut [C64], real: bool) -> f64 {
    if real {
        rotate_largest_real(psi);
        psi.iter_mut().for_each(|x| x.im = 0.0);
    }
    rotate_largest_real(phi);
    if real {
        phi.iter_mut().for_each(|x| x.im = 0.0);
    }
    let nphi = norm(phi);
    phi.iter_mut().for_each(|x| *x /= nphi);
    let c = dot_h(psi, phi);
    let ov = c.norm() / (norm(psi) * norm(phi)).max(1e-300);
    if ov > DEFECTIVE_OVERLAP {
        let target = if real { 0.5 } else { 1.0 };
        let s = (C64::new(target, 0.0) / c).conj();
        psi.iter_mut().for_each(|x| *x *= s);
    } else {
        let np = norm(psi);
        psi.iter_mut().for_each(|x| *x /= np);
    }
    ov
}

/// Unpacks faer's real Schur-form eigenvectors (a complex pair occupies two real columns,
/// v = re + i·im for the member with positive imaginary part).
fn unpack(u: &Mat<f64>, im: &[f64]) -> Vec<Vec<C64>> {
    let n = u.nrows();
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    while j < n {
        if im[j] == 0.0 {
            out.push((0..n).map(|i| C64::new(u[(i, j)], 0.0)).collect());
            j += 1;
        } else {
            let v: Vec<C64> = (0..n).map(|i| C64::new(u[(i, j)], u[(i, j + 1)])).collect();
            let conj: Vec<C64> = v.iter().map(|x| x.conj()).collect();
            out.push(v);
            out.push(conj);
            j += 2;
        }
    }
    out
}

/// Balances a square matrix by a diagonal similarity B = D⁻¹AD with D_ii powers of two
/// (exact in floating point), so that each row and column have comparable norms — the
/// scaling of LAPACK's `gebal` (Parlett & Reinsch 1969). Eigenvalues are unchanged; the
/// eigenvectors of A are φ = Dx and ψ = D⁻¹y for those of B. Without it, a stiff model
/// (entries spanning many decades, e.g. a finely discretised structure) loses its small
/// eigenvalues to round-off relative to the largest entries.
fn balance(a: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>) {
    let n = a.nrows();
    let mut b = a.to_owned();
    let mut d = vec![1.0f64; n];
    const RADIX: f64 = 2.0;
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0f64, 0.0f64);
            for j in 0..n {
                if j != i {
                    c += b[(j, i)].abs();
                    r += b[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c > g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                for j in 0..n {
                    b[(i, j)] /= f;
                    b[(j, i)] *= f;
                }
                d[i] *= f;
            }
        }
        if converged {
            break;
        }
    }
    (b, d)
}

/// Eigen-decomposition of a real square matrix with left and right eigenvectors from one
/// Schur factorisation of the balanced matrix, scaled biorthonormally.
pub fn decompose(a: MatRef<'_, f64>) -> Result<Eigen> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(Error::invalid("a", "must be square"));
    }
    if (0..n).any(|i| (0..n).any(|j| !a[(i, j)].is_finite())) {
        return Err(Error::invalid("a", "must be finite"));
    }
    let (mut s_re, mut s_im) = (
        faer::diag::Diag::<f64>::zeros(n),
        faer::diag::Diag::<f64>::zeros(n),
    );
    let (mut ul, mut ur) = (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n));
    let (b, d) = balance(a);
    let par = Par::Seq;
    let mut mem = MemBuffer::new(evd::evd_scratch::<f64>(
        n,
        ComputeEigenvectors::Yes,
        ComputeEigenvectors::Yes,
        par,
        Default::default(),
    ));
    evd::evd_real(
        b.as_ref(),
        s_re.as_mut(),
        s_im.as_mut(),
        Some(ul.as_mut()),
        Some(ur.as_mut()),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|_| Error::EigenFailed)?;
    let re: Vec<f64> = (0..n).map(|i| s_re[i]).collect();
    let im: Vec<f64> = (0..n).map(|i| s_im[i]).collect();
    let vals: Vec<C64> = (0..n).map(|i| C64::new(re[i], im[i])).collect();
    // Back from the balanced matrix: φ = Dx, ψ = D⁻¹y.
    for i in 0..n {
        for j in 0..n {
            ur[(i, j)] *= d[i];
            ul[(i, j)] /= d[i];
        }
    }
    // faer returns left vectors with wᴴA = λwᴴ, i.e. Aᴴw = λ̄w: already the ψ of Eq. (6).
    let rights = unpack(&ur, &im);
    let lefts = unpack(&ul, &im);

    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| {
        (vals[j].re, vals[j].im)
            .partial_cmp(&(vals[i].re, vals[i].im))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut values = Vec::with_capacity(n);
    let mut right = Mat::<C64>::zeros(n, n);
    let mut left = Mat::<C64>::zeros(n, n);
    let mut overlap = Vec::with_capacity(n);
    for (k, &j) in order.iter().enumerate() {
        let real = is_real(vals[j]);
        let lambda = if real {
            C64::new(vals[j].re, 0.0)
        } else {
            vals[j]
        };
        let mut phi = rights[j].clone();
        let mut psi = lefts[j].clone();
        let ov = scale_pair(&mut phi, &mut psi, real);
        for i in 0..n {
            right[(i, k)] = phi[i];
            left[(i, k)] = psi[i];
        }
        values.push(lambda);
        overlap.push(ov);
    }
    Ok(Eigen {
        values,
        right,
        left,
        overlap,
    })
}

/// The eigen-decomposition of a model's Jacobian A(ū).
pub fn eigen<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Eigen> {
    let u = model.check_u(u)?;
    decompose(jacobian(model, u)?.as_ref())
}

impl Eigen {
    /// `Ok(k)` when `k` indexes a mode.
    fn index(&self, k: usize) -> Result<usize> {
        if k < self.values.len() {
            Ok(k)
        } else {
            Err(Error::invalid(
                "k",
                format!(
                    "must be below the number of modes {}, got {k}",
                    self.values.len()
                ),
            ))
        }
    }

    /// The right eigenvector of mode `k`.
    pub fn phi(&self, k: usize) -> Result<Vec<C64>> {
        Ok(col(&self.right, self.index(k)?))
    }

    /// The left eigenvector of mode `k`.
    pub fn psi(&self, k: usize) -> Result<Vec<C64>> {
        Ok(col(&self.left, self.index(k)?))
    }

    /// Whether mode `k` has a real eigenvalue.
    pub fn is_real(&self, k: usize) -> Result<bool> {
        Ok(self.values[self.index(k)?].im == 0.0)
    }

    /// `Ok` when mode `k` can be used in a projection (its ψᴴφ does not vanish).
    pub fn check_mode(&self, k: usize) -> Result<()> {
        let k = self.index(k)?;
        let overlap = self.overlap.get(k).copied().unwrap_or(0.0);
        if overlap > DEFECTIVE_OVERLAP {
            Ok(())
        } else {
            Err(Error::DefectiveMode {
                lambda: format!("{:.6}", self.values[k]),
                overlap,
            })
        }
    }
}

/// How modes are chosen at ū₀.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModeSelector {
    /// The least-damped complex pair: the one whose real part crosses zero at a Hopf point.
    Critical,
    /// The eigenvalue nearest to a target; a complex pair is represented by its member with
    /// positive imaginary part.
    Near(C64),
}

/// A target matches an eigenvalue within this fraction of its modulus (plus 1e-6).
pub const TARGET_TOLERANCE: f64 = 0.25;

/// Indices (into `eig.values`) of the selected modes, each with Im λ ≥ 0, in the given
/// order; every selected mode is checked for defectiveness.
pub fn select_modes(eig: &Eigen, modes: &[ModeSelector]) -> Result<Vec<usize>> {
    if modes.is_empty() {
        return Err(Error::invalid("modes", "must select at least one mode"));
    }
    let n = eig.values.len();
    let mut out: Vec<usize> = Vec::with_capacity(modes.len());
    for s in modes {
        let k = match *s {
            ModeSelector::Critical => (0..n)
                .filter(|&k| eig.values[k].im > 0.0)
                .max_by(|&a, &b| eig.values[a].re.total_cmp(&eig.values[b].re))
                .ok_or_else(|| {
                    Error::invalid("modes", "\"critical\": the spectrum has no complex pair")
                })?,
            ModeSelector::Near(t) => {
                if !(t.re.is_finite() && t.im.is_finite()) {
                    return Err(Error::invalid("modes", format!("target {t} is not finite")));
                }
                let t = C64::new(t.re, t.im.abs());
                let k = (0..n)
                    .filter(|&k| eig.values[k].im >= 0.0)
                    .min_by(|&a, &b| {
                        (eig.values[a] - t)
                            .norm()
                            .total_cmp(&(eig.values[b] - t).norm())
                    })
                    .ok_or_else(|| Error::invalid("modes", "empty spectrum"))?;
                let d = (eig.values[k] - t).norm();
                if d > TARGET_TOLERANCE * t.norm() + 1e-6 {
                    return Err(Error::invalid(
                        "modes",
                        format!(
                            "target {t} matches no eigenvalue (nearest {:.6}, distance {d:.3e})",
                            eig.values[k]
                        ),
                    ));
                }
                k
            }
        };
        if out.contains(&k) {
            return Err(Error::invalid(
                "modes",
                format!("eigenvalue {:.6} is selected twice", eig.values[k]),
            ));
        }
        eig.check_mode(k)?;
        out.push(k);
    }
    Ok(out)
}

/// Eigenvalues over a sequence of ū, one continuous branch per column: each branch at the
/// next ū takes the eigenpair that best matches it in eigenvector overlap and distance from
/// its first-order prediction λ + (dλ/dū)Δū (a greedy assignment on the combined cost).
pub fn trace<M: Residual + ?Sized>(model: &M, us: &[f64]) -> Result<Vec<Vec<C64>>> {
    let mut out: Vec<Vec<C64>> = Vec::with_capacity(us.len());
    let mut prev: Option<Eigen> = None;
    for (i, &u) in us.iter().enumerate() {
        model
            .check_u(u)
            .map_err(|_| Error::invalid("us", format!("entry {i} must be positive, got {u}")))?;
        let e = eigen(model, u)?;
        let n = e.values.len();
        let row = match &prev {
            None => {
                let r = e.values.clone();
                prev = Some(e);
                r
            }
            Some(p) => {
                let scale = p.values.iter().map(|l| l.norm()).fold(1e-12, f64::max);
                // First-order prediction λ(u) ≈ λ(u_prev) + (dλ/dū)(u − u_prev).
                let du = u - us[i - 1];
                // dλ/dū of every mode at once (one batch of residuals), from the modes
                // that can be scaled; a defective one is predicted to stay put.
                let good: Vec<usize> = (0..n)
                    .filter(|&a| p.overlap[a] > DEFECTIVE_OVERLAP)
                    .collect();
                let vecs: Vec<(Vec<C64>, Vec<C64>)> = good
                    .iter()
                    .map(|&a| Ok((p.phi(a)?, p.psi(a)?)))
                    .collect::<Result<_>>()?;
                let refs: Vec<(&[C64], &[C64])> = vecs
                    .iter()
                    .map(|(f, g)| (f.as_slice(), g.as_slice()))
                    .collect();
                let slopes = eigenvalue_derivatives(model, us[i - 1], &refs)?;
                let mut predicted = p.values.clone();
                for (&a, d) in good.iter().zip(slopes) {
                    let d = d * du;
                    if d.re.is_finite() && d.im.is_finite() {
                        predicted[a] += d;
                    }
                }
                let mut cost = vec![vec![0.0; n]; n];
                for (a, ca) in cost.iter_mut().enumerate() {
                    let pa = col(&p.right, a);
                    for (b, cab) in ca.iter_mut().enumerate() {
                        let ov = dot_h(&pa, &col(&e.right, b)).norm();
                        *cab = (1.0 - ov) + (predicted[a] - e.values[b]).norm() / scale;
                    }
                }
                let mut assign = vec![usize::MAX; n];
                let mut taken = vec![false; n];
                for _ in 0..n {
                    let mut best = (f64::INFINITY, 0, 0);
                    for a in (0..n).filter(|&a| assign[a] == usize::MAX) {
                        for b in (0..n).filter(|&b| !taken[b]) {
                            if cost[a][b] < best.0 {
                                best = (cost[a][b], a, b);
                            }
                        }
                    }
                    assign[best.1] = best.2;
                    taken[best.2] = true;
                }
                // Reorder the new decomposition to follow the previous branches.
                let mut values = Vec::with_capacity(n);
                let mut right = Mat::<C64>::zeros(n, n);
                let mut left = Mat::<C64>::zeros(n, n);
                let mut overlap = Vec::with_capacity(n);
                for (a, &b) in assign.iter().enumerate() {
                    values.push(e.values[b]);
                    overlap.push(e.overlap[b]);
                    for r in 0..n {
                        right[(r, a)] = e.right[(r, b)];
                        left[(r, a)] = e.left[(r, b)];
                    }
                }
                let r = values.clone();
                prev = Some(Eigen {
                    values,
                    right,
                    left,
                    overlap,
                });
                r
            }
        };
        out.push(row);
    }
    Ok(out)
}

/// The Hopf (flutter) point: reduced velocity, frequency and eigenvalue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flutter {
    /// Flutter speed ū_L.
    pub u: f64,
    /// Frequency Im λ in radians per unit of τ (times ū gives ω/ω_α).
    pub frequency: f64,
    /// The critical eigenvalue at ū_L (real part ≈ 0).
    pub lambda: C64,
}

/// The flutter point (`u`, λ) if λ is a Hopf crossing: a complex pair (Im λ above
/// [`REAL_TOL`]|λ|) on the imaginary axis (|Re λ| ≤ 10⁻⁶|λ|). Otherwise the sign change
/// that was bracketed is a jump (a pair born unstable where two real eigenvalues merge),
/// and the error says so.
pub fn hopf_crossing(u: f64, lambda: C64, range: (f64, f64)) -> Result<Flutter> {
    let (a, b) = range;
    if lambda.im <= REAL_TOL * lambda.norm() || lambda.re.abs() > 1e-6 * lambda.norm() {
        return Err(Error::NotFound(format!(
            "no Hopf point in [{a}, {b}]: at u = {u} the largest real part among complex \
             pairs jumps across zero (λ = {lambda:.6e}), as when two real eigenvalues merge \
             into an unstable complex pair"
        )));
    }
    Ok(Flutter {
        u,
        frequency: lambda.im,
        lambda,
    })
}

/// The largest real part among complex eigenvalues, and the index of that eigenvalue.
fn critical(e: &Eigen) -> Option<usize> {
    (0..e.values.len())
        .filter(|&k| e.values[k].im > 0.0)
        .max_by(|&a, &b| e.values[a].re.total_cmp(&e.values[b].re))
}

/// dλ/dū of the eigenpair `k` of the decomposition `e` of A(ū) ([`eigenvalue_derivatives`]).
pub fn eigenvalue_derivative<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    e: &Eigen,
    k: usize,
) -> Result<C64> {
    let n = e.values.len();
    if n != model.dim() || e.right.nrows() != n || e.left.nrows() != n {
        return Err(Error::invalid(
            "e",
            format!(
                "holds {n} modes of length {}, the model has {} states",
                e.right.nrows(),
                model.dim()
            ),
        ));
    }
    let u = model.check_u(u)?;
    let (phi, psi) = (e.phi(k)?, e.psi(k)?);
    Ok(eigenvalue_derivatives(model, u, &[(&phi, &psi)])?[0])
}

/// dλ/dū = ψᴴ(∂A/∂ū)φ / ψᴴφ of each eigenpair (φ, ψ) of A(ū): with (∂A/∂ū)φ from the
/// model's form(1, 1, ..) when it has one, else from the mixed central difference of the
/// residual at the equilibrium along the real and imaginary parts d of φ,
///
///   (∂A/∂ū) d ≈ [R(hd, ū+δ) − R(−hd, ū+δ) − R(hd, ū−δ) + R(−hd, ū−δ)] / (4hδ),
///
/// with h = ε^(1/4)/‖d‖∞ and δ = ε^(1/4)·max(|ū|, 1) (truncation O(h² + δ²) against
/// rounding O(ε/(hδ))), all pairs' points in one batched call. Never forms a Jacobian.
pub fn eigenvalue_derivatives<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    pairs: &[(&[C64], &[C64])],
) -> Result<Vec<C64>> {
    let n = model.dim();
    if let Some((phi, _)) = pairs
        .iter()
        .find(|(phi, psi)| phi.len() != n || psi.len() != n)
    {
        return Err(Error::invalid(
            "e",
            format!(
                "holds modes of length {}, the model has {n} states",
                phi.len()
            ),
        ));
    }
    let u = model.check_u(u)?;
    let ratio = |dphi: &[C64], (phi, psi): &(&[C64], &[C64])| dot_h(psi, dphi) / dot_h(psi, phi);
    let mut dphi = vec![C64::new(0.0, 0.0); n];
    if let Some(first) = pairs.first() {
        if model.form(1, 1, u, &[first.0], &mut dphi) {
            let mut out = vec![ratio(&dphi, first)];
            for pair in &pairs[1..] {
                if !model.form(1, 1, u, &[pair.0], &mut dphi) {
                    return Err(Error::invalid(
                        "model",
                        "form(1, 1) is not available for every mode",
                    ));
                }
                out.push(ratio(&dphi, pair));
            }
            return Ok(out);
        }
    }
    const EPS4: f64 = 1.220703125e-4; // ε^(1/4)
    let mut delta = EPS4 * u.abs().max(1.0);
    if model.positive_u() {
        delta = delta.min(0.5 * u);
    }
    // Per pair, the directions Re φ and Im φ, each at four points.
    let mut points = crate::error::try_zeros(8 * n * pairs.len(), "the difference points")?;
    let mut thetas = Vec::with_capacity(8 * pairs.len());
    let mut steps = Vec::with_capacity(2 * pairs.len());
    for (p, (phi, _)) in pairs.iter().enumerate() {
        for (part, im) in [false, true].into_iter().enumerate() {
            let d: Vec<f64> = phi.iter().map(|z| if im { z.im } else { z.re }).collect();
            let dn = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let h = if dn > 0.0 { EPS4 / dn } else { 0.0 };
            steps.push(h);
            for (s, (sw, su)) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]
                .iter()
                .enumerate()
            {
                let at = ((p * 2 + part) * 4 + s) * n;
                for (x, di) in points[at..at + n].iter_mut().zip(&d) {
                    *x = sw * h * di;
                }
                thetas.push(Theta::at(u + su * delta));
            }
        }
    }
    let mut out = crate::error::try_zeros(points.len(), "the difference residuals")?;
    model.residual_batch(&points, &thetas, &mut out)?;
    crate::model::check_residual_finite(&out, n, 0)?;
    let mut result = Vec::with_capacity(pairs.len());
    for (p, pair) in pairs.iter().enumerate() {
        for (i, d) in dphi.iter_mut().enumerate() {
            let part = |k: usize| -> f64 {
                let h = steps[2 * p + k];
                if h == 0.0 {
                    return 0.0;
                }
                let at = |s: usize| out[((p * 2 + k) * 4 + s) * n + i];
                (at(0) - at(1) - at(2) + at(3)) / (4.0 * h * delta)
            };
            *d = C64::new(part(0), part(1));
        }
        result.push(ratio(&dphi, pair));
    }
    Ok(result)
}

/// dλ/dp = ψᴴ(∂A/∂p)φ / ψᴴφ of an eigenpair (φ, ψ) of A(ū; p), for a family of models in
/// a second parameter p, from its members `plus` and `minus` at p ± δ: along the real and
/// imaginary parts d of φ,
///
///   (∂A/∂p) d ≈ [R₊(hd) − R₊(−hd) − R₋(hd) + R₋(−hd)] / (4hδ),  h = ε^(1/4)/‖d‖∞,
///
/// each member's four points in one batched call (truncation O(h² + δ²), rounding
/// O(ε/(hδ)): δ ≈ ε^(1/4) times the scale of p balances them).
pub fn parameter_derivative<M: Residual + ?Sized>(
    plus: &M,
    minus: &M,
    delta: f64,
    u: f64,
    phi: &[C64],
    psi: &[C64],
) -> Result<C64> {
    const EPS4: f64 = 1.220703125e-4; // ε^(1/4)
    let n = plus.dim();
    if minus.dim() != n || phi.len() != n || psi.len() != n {
        return Err(Error::invalid(
            "phi",
            format!("the members and the mode must have one length, the model has {n} states"),
        ));
    }
    let delta = crate::error::positive("delta", delta)?;
    let parts: Vec<(Vec<f64>, f64)> = [false, true]
        .iter()
        .map(|&im| {
            let d: Vec<f64> = phi.iter().map(|z| if im { z.im } else { z.re }).collect();
            let dn = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            (d, if dn > 0.0 { EPS4 / dn } else { 0.0 })
        })
        .collect();
    // Points (part, ±h) of each member: R(hd), R(−hd) for d = Re φ, Im φ.
    let mut points = crate::error::try_zeros(4 * n, "the difference points")?;
    for (k, (d, h)) in parts.iter().enumerate() {
        for (s, sign) in [1.0, -1.0].iter().enumerate() {
            let at = (2 * k + s) * n;
            points[at..at + n]
                .iter_mut()
                .zip(d)
                .for_each(|(x, di)| *x = sign * h * di);
        }
    }
    let thetas = vec![Theta::at(u); 4];
    let mut rp = crate::error::try_zeros(4 * n, "the difference residuals")?;
    let mut rm = crate::error::try_zeros(4 * n, "the difference residuals")?;
    plus.residual_batch(&points, &thetas, &mut rp)?;
    minus.residual_batch(&points, &thetas, &mut rm)?;
    crate::model::check_residual_finite(&rp, n, 0)?;
    crate::model::check_residual_finite(&rm, n, 0)?;
    let dphi: Vec<C64> = (0..n)
        .map(|i| {
            let part = |k: usize| -> f64 {
                let h = parts[k].1;
                if h == 0.0 {
                    return 0.0;
                }
                let (a, b) = ((2 * k) * n + i, (2 * k + 1) * n + i);
                (rp[a] - rp[b] - rm[a] + rm[b]) / (4.0 * h * delta)
            };
            C64::new(part(0), part(1))
        })
        .collect();
    Ok(dot_h(psi, &dphi) / dot_h(psi, phi))
}

/// The first ū in (`u_min`, `u_max`] where the real part of a complex pair crosses zero
/// from below: bracketed on a grid, then refined by safeguarded Newton steps with
/// dλ/dū = ψᴴ(∂A/∂ū)φ/ψᴴφ.
pub fn dense_flutter<M: Residual + ?Sized>(model: &M, u_min: f64, u_max: f64) -> Result<Flutter> {
    let u_min = model
        .check_u(u_min)
        .map_err(|_| Error::invalid("u_min", format!("must be positive, got {u_min}")))?;
    if !(u_max > u_min && u_max.is_finite()) {
        return Err(Error::invalid(
            "u_max",
            format!("must be finite and greater than u_min, got {u_max}"),
        ));
    }
    // Re λ of the critical pair, less `offset`.
    let critical_at = |u: f64| -> Result<(Eigen, usize)> {
        let e = eigen(model, u)?;
        let k = critical(&e)
            .ok_or_else(|| Error::NotFound(format!("no complex eigenvalue pair at u = {u}")))?;
        Ok((e, k))
    };
    // An undamped model's imaginary-axis pairs start with Re λ = ±1e-13 from rounding:
    // then Re λ counts as positive only above the decomposition's rounding, 64ε·max|λ|.
    let offset = {
        let (e, k) = critical_at(u_min)?;
        let radius = e.values.iter().fold(0.0f64, |m, l| m.max(l.norm()));
        let tol = 64.0 * f64::EPSILON * radius;
        if e.values[k].re < 0.0 || e.values[k].re >= tol {
            0.0
        } else {
            tol
        }
    };
    let growth = |u: f64| -> Result<(f64, Eigen, usize)> {
        let (e, k) = critical_at(u)?;
        Ok((e.values[k].re - offset, e, k))
    };
    let steps = 200;
    let mut lo = u_min;
    let (mut g_lo, e_lo, k_lo) = growth(lo)?;
    let unstable_at_start = (g_lo >= 0.0).then(|| e_lo.values[k_lo]);
    let mut hi = f64::NAN;
    for s in 1..=steps {
        let u = u_min + (u_max - u_min) * s as f64 / steps as f64;
        let (g, _, _) = growth(u)?;
        if g_lo < 0.0 && g >= 0.0 {
            hi = u;
            break;
        }
        lo = u;
        g_lo = g;
    }
    if hi.is_nan() {
        return Err(Error::NotFound(match unstable_at_start {
            Some(l) => format!(
                "no flutter point in [{u_min}, {u_max}]: a complex pair is unstable already at \
                 u_min (λ = {l:.6e}), and none becomes unstable above it; the flutter point, if \
                 any, lies below u_min"
            ),
            _ => {
                format!("no flutter point in [{u_min}, {u_max}]: no complex pair becomes unstable")
            }
        }));
    }
    let mut u = 0.5 * (lo + hi);
    for _ in 0..100 {
        let (g, e, k) = growth(u)?;
        if g < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let d = eigenvalue_derivative(model, u, &e, k)?.re;
        let mut next = u - g / d;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - u).abs() <= 1e-14 * u.abs().max(1.0) || hi - lo <= 1e-14 * u.abs().max(1.0) {
            let (_, e, k) = growth(next)?;
            return hopf_crossing(next, e.values[k], (u_min, u_max));
        }
        u = next;
    }
    Err(Error::NotFound("the flutter point did not converge".into()))
}
