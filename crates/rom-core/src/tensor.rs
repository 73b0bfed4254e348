//! The Taylor terms of a residual on a subspace: the multilinear forms B, C, D, E of
//! Eq. (4) and their ū-derivatives, analytic or by matrix-free finite differences.
//!
//! On the span of real basis vectors e₁…e_q, with w = Σ x_r e_r, the residual expands as
//!
//! R(W₀ + w; ū₀ + θ) = Σ_{j ≤ p} θʲ/j! Σ_{k ≤ K} Σ_{|β| = k} a^{(j)}_β x^β,
//! a^{(j)}_β = ∂ʲ_ū Tₖ(e_β) / Π_r β_r!,
//!
//! where Tₖ is the k-th derivative form (T₀ = R(W₀), T₁ = A, T₂ = B, … T₅ = E) and β runs
//! over sorted multi-indices (monomials of degree k in q variables). Symmetry of Tₖ makes
//! these C(q+k−1, k) coefficients a complete description of Tₖ on the subspace (the
//! "exploiting symmetry" count of Table 1 when q = 2m).
//!
//! The finite-difference path uses only real residual evaluations. Along a direction d,
//! one central stencil R(W₀ + l h d), l = 0, ±1, …, ±L, yields every directional term
//! Tₖ(d, …, d)/k! for k = 1..2L at once (Eq. 53 generalised to all orders). The directions
//! are the principal lattice d_a = Σ (a_r/K) e_r, a ∈ ℕ^q, |a| = K, whose C(q+K−1, K)
//! members are unisolvent for homogeneous polynomials of degree K on the subspace, and
//! therefore (after multiplication by (Σ a_r/K)^{K−k} = 1) for every degree k ≤ K; each
//! order is recovered by least squares on the lattice — the polarisation identities in
//! their least-evaluation form. A stencil in ū over the same directions gives the
//! ū-derivatives. Evaluations: (1 + C(q+K−1, K)·2L) per ū point, with 1, 3 or 5 ū points.

use crate::error::{Error, Result};
use crate::model::{Residual, Theta};
use faer::linalg::solvers::{DenseSolveCore, SolveLstsq};
use faer::Mat;
use num_complex::Complex64 as C64;

/// All sorted multi-indices (r₁ ≤ … ≤ r_k) over `q` variables, in lexicographic order.
pub fn multi_indices(q: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut cur = Vec::with_capacity(k);
    fn rec(q: usize, k: usize, start: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for r in start..q {
            cur.push(r);
            rec(q, k, r, cur, out);
            cur.pop();
        }
    }
    rec(q, k, 0, &mut cur, &mut out);
    out
}

/// Π over distinct indices of (multiplicity)!; the multinomial weight of a sorted index.
pub fn multiplicity_factorial(idx: &[usize]) -> f64 {
    let mut f = 1.0;
    let mut run = 1;
    for w in idx.windows(2) {
        if w[0] == w[1] {
            run += 1;
            f *= run as f64;
        } else {
            run = 1;
        }
    }
    f
}

/// The binomial coefficient C(a, b).
pub fn binomial(a: usize, b: usize) -> usize {
    if b > a {
        return 0;
    }
    let b = b.min(a - b);
    (0..b).fold(1usize, |acc, i| acc * (a - i) / (i + 1))
}

/// The polarisation identity: a symmetric k-linear form from its diagonal,
/// T(x₁, …, x_k) = 1/(2ᵏ k!) Σ_{ε ∈ {±1}ᵏ} ε₁⋯ε_k T(s, …, s), s = Σ ε_i x_i,
/// given `diag(s)` = T(s, …, s). Exact for any symmetric form.
pub fn polarize(args: &[&[C64]], mut diag: impl FnMut(&[C64]) -> Vec<C64>) -> Vec<C64> {
    let k = args.len();
    let len = args.first().map_or(0, |a| a.len());
    let mut acc: Option<Vec<C64>> = None;
    let mut s = vec![C64::new(0.0, 0.0); len];
    for mask in 0..(1u32 << k) {
        let mut sign = 1.0;
        s.iter_mut().for_each(|x| *x = C64::new(0.0, 0.0));
        for (i, a) in args.iter().enumerate() {
            let e = if mask & (1 << i) != 0 {
                sign = -sign;
                -1.0
            } else {
                1.0
            };
            s.iter_mut().zip(a.iter()).for_each(|(x, y)| *x += y * e);
        }
        let v = diag(&s);
        let acc = acc.get_or_insert_with(|| vec![C64::new(0.0, 0.0); v.len()]);
        acc.iter_mut().zip(&v).for_each(|(a, b)| *a += b * sign);
    }
    let scale = 1.0 / ((1u64 << k) as f64 * (1..=k).product::<usize>() as f64);
    acc.unwrap_or_default()
        .into_iter()
        .map(|x| x * scale)
        .collect()
}

/// Taylor coefficients of a residual on a real subspace (see the module docs).
#[derive(Debug, Clone)]
pub struct TaylorCoefficients {
    /// Number of real basis vectors q.
    pub q: usize,
    /// Residual length n.
    pub n: usize,
    /// Highest state order K.
    pub order: usize,
    /// Highest ū-derivative p.
    pub param_order: usize,
    /// `coef[j][k]`: for each sorted index of degree k (order of [`multi_indices`]), the
    /// n-vector a^{(j)}_β, flattened (index-major).
    pub coef: Vec<Vec<Vec<f64>>>,
    /// Residual evaluations spent (0 for the analytic path).
    pub residual_evals: usize,
}

impl TaylorCoefficients {
    /// a^{(j)}_β for the `b`-th multi-index of degree k.
    pub fn get(&self, j: usize, k: usize, b: usize) -> &[f64] {
        &self.coef[j][k][b * self.n..(b + 1) * self.n]
    }

    /// ∂ʲ_ū Tₖ(s, …, s) at subspace coordinates `s` (complex, length q):
    /// k! Σ_β a_β s^β.
    pub fn diagonal(&self, j: usize, k: usize, s: &[C64]) -> Vec<C64> {
        let mut out = vec![C64::new(0.0, 0.0); self.n];
        let fact: f64 = (1..=k).product::<usize>() as f64;
        for (b, idx) in multi_indices(self.q, k).iter().enumerate() {
            let mono: C64 = idx.iter().map(|&r| s[r]).product::<C64>() * fact;
            for (o, a) in out.iter_mut().zip(self.get(j, k, b)) {
                *o += mono * a;
            }
        }
        out
    }

    /// ∂ʲ_ū Tₖ(x₁, …, x_k) for arguments given by subspace coordinates, by polarisation.
    pub fn form(&self, j: usize, k: usize, args: &[&[C64]]) -> Vec<C64> {
        if k == 0 {
            return self.diagonal(j, 0, &[]);
        }
        polarize(args, |s| self.diagonal(j, k, s))
    }
}

/// `Ok` when the state order K ∈ 1..=5 and the ū order p ∈ 0..=3.
pub fn check_orders(order: usize, param_order: usize) -> Result<()> {
    // Printed as signed: a negative request arrives here wrapped to a huge usize.
    if !(1..=5).contains(&order) {
        return Err(Error::invalid(
            "order",
            format!("must be an integer in 1..=5, got {}", order as i64),
        ));
    }
    if param_order > 3 {
        return Err(Error::invalid(
            "param_order",
            format!("must be an integer in 0..=3, got {}", param_order as i64),
        ));
    }
    Ok(())
}

/// Taylor coefficients from the model's analytic forms ([`Residual::form`]).
pub fn analytic<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    order: usize,
    param_order: usize,
) -> Result<TaylorCoefficients> {
    check_orders(order, param_order)?;
    let n = model.dim();
    let q = basis.len();
    let cb: Vec<Vec<C64>> = basis
        .iter()
        .map(|e| e.iter().map(|&x| C64::new(x, 0.0)).collect())
        .collect();
    let mut out = vec![C64::new(0.0, 0.0); n];
    let mut coef = vec![vec![Vec::new(); order + 1]; param_order + 1];
    for (j, cj) in coef.iter_mut().enumerate() {
        for (k, ck) in cj.iter_mut().enumerate() {
            for idx in multi_indices(q, k) {
                let args: Vec<&[C64]> = idx.iter().map(|&r| cb[r].as_slice()).collect();
                if !model.form(k, j, u0, &args, &mut out) {
                    return Err(Error::invalid(
                        "method",
                        "\"analytic\" needs a model with analytic forms; use \"fd\"",
                    ));
                }
                let w = multiplicity_factorial(&idx);
                ck.extend(out.iter().map(|v| v.re / w));
            }
        }
    }
    Ok(TaylorCoefficients {
        q,
        n,
        order,
        param_order,
        coef,
        residual_evals: 0,
    })
}

/// Settings of the finite-difference path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdOptions {
    /// State step h along directions built from basis vectors of unit max-norm.
    pub state: f64,
    /// Reduced-velocity step, relative to ū₀.
    pub param: f64,
    /// Also estimate the error of every term by a second pass with doubled steps
    /// (doubles the residual evaluations).
    pub estimate_error: bool,
}

impl Default for FdOptions {
    /// The state step h = 0.2 spans (with l up to 3) perturbations of the size of the
    /// oscillations the reduced model is used for. The stencil with half-width L is exact
    /// for residuals polynomial of degree ≤ 2L: for the quintic aerofoil that holds at
    /// K = 5 (L = 3), where the large step only reduces the ε/hᵏ round-off (about 1e-8
    /// relative on the quintic terms). At K = 3, 4 (L = 2) the quintic terms leak into the
    /// cubic ones as O(h²) — about 1 % for the subcritical aerofoil at this h — and at
    /// K = 1, 2 the cubic into ∂ʲA (about 1e-3); build with K = 5, a smaller step, or
    /// check `estimate_error`. The ū step of 0.3 % puts the O(h²) truncation of the third
    /// ū-derivative near 7e-5 of that term (7.5(h_ū/ū)² for the aerofoil's 1/ū²); on the
    /// quintic terms its ε/h³ round-off is larger, about 2e-3.
    fn default() -> Self {
        FdOptions {
            state: 0.2,
            param: 0.003,
            estimate_error: false,
        }
    }
}

/// Stencil half-width L for state order K: 2L ≥ K.
fn half_width(order: usize) -> usize {
    order.div_ceil(2)
}

/// Weights turning stencil values into directional terms g_k = Tₖ(d,…,d)/k!:
/// `w[k-1][l]` multiplies R(W₀ + l h d) − R(W₀) symmetrised (l = 1..L), over hᵏ.
/// Odd k use (R₊ₗ − R₋ₗ)/2 = Σ_{odd k} g_k (lh)ᵏ, even k use (R₊ₗ + R₋ₗ)/2 − R₀.
fn stencil_weights(l_max: usize) -> Vec<Vec<f64>> {
    let mut w = vec![vec![0.0; l_max]; 2 * l_max];
    for parity in 0..2 {
        // Unknowns g_k for k = parity + 1, parity + 3, …; equations l = 1..L.
        let ks: Vec<usize> = (0..l_max).map(|i| 2 * i + 1 + parity).collect();
        let v = Mat::from_fn(l_max, l_max, |l, c| ((l + 1) as f64).powi(ks[c] as i32));
        let inv = v.full_piv_lu().inverse();
        for (c, &k) in ks.iter().enumerate() {
            for l in 0..l_max {
                w[k - 1][l] = inv[(c, l)];
            }
        }
    }
    w
}

/// Weights of central differences in ū on points i = −P..P (P = 1 for p ≤ 2, 2 for p = 3):
/// `w[j][i + P]` gives the j-th derivative times hʲ.
fn param_weights(param_order: usize) -> (usize, Vec<Vec<f64>>) {
    let half = match param_order {
        0 => 0,
        1 | 2 => 1,
        _ => 2,
    };
    let npts = 2 * half + 1;
    // Taylor matrix V[i][d] = iᵈ/d!; derivatives = V⁻¹ values.
    let fact = |d: usize| (1..=d).product::<usize>() as f64;
    let v = Mat::from_fn(npts, npts, |i, d| {
        (i as f64 - half as f64).powi(d as i32) / fact(d)
    });
    let inv = v.full_piv_lu().inverse();
    let w = (0..=param_order)
        .map(|j| (0..npts).map(|i| inv[(j, i)]).collect())
        .collect();
    (half, w)
}

/// Taylor coefficients by matrix-free central finite differences of the residual only.
pub fn finite_difference<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    order: usize,
    param_order: usize,
    steps: FdOptions,
) -> Result<TaylorCoefficients> {
    check_orders(order, param_order)?;
    crate::error::positive("fd_step", steps.state)?;
    crate::error::positive("fd_param_step", steps.param)?;
    let n = model.dim();
    let q = basis.len();
    let l_max = half_width(order);
    let sw = stencil_weights(l_max);
    let (p_half, pw) = param_weights(param_order);
    let hu = steps.param * u0.abs().max(1e-3);
    let h = steps.state;
    let lattice = multi_indices(q, order);
    let dirs: Vec<Vec<f64>> = lattice
        .iter()
        .map(|idx| {
            let mut d = vec![0.0; n];
            for &r in idx {
                for (x, e) in d.iter_mut().zip(&basis[r]) {
                    *x += e / order as f64;
                }
            }
            d
        })
        .collect();
    let mut evals = 0usize;
    let npts = 2 * p_half + 1;
    // g[pt][dir][k-1]: directional terms at each ū point; r0[pt] = R(W₀; ū_pt).
    let mut g = vec![vec![vec![vec![0.0; n]; order]; dirs.len()]; npts];
    let mut r0 = vec![vec![0.0; n]; npts];
    let mut w = vec![0.0; n];
    let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
    for pt in 0..npts {
        let u = u0 + (pt as f64 - p_half as f64) * hu;
        model
            .check_u(u)
            .map_err(|_| Error::invalid("fd_param_step", format!("the stencil reaches u = {u}")))?;
        let th = Theta::at(u);
        model.residual(&w, th, &mut r0[pt])?;
        evals += 1;
        for (di, d) in dirs.iter().enumerate() {
            for l in 1..=l_max {
                let s = l as f64 * h;
                w.iter_mut().zip(d).for_each(|(x, y)| *x = s * y);
                model.residual(&w, th, &mut rp)?;
                w.iter_mut().zip(d).for_each(|(x, y)| *x = -s * y);
                model.residual(&w, th, &mut rm)?;
                evals += 2;
                for k in 1..=order {
                    let wk = sw[k - 1][l - 1] / h.powi(k as i32);
                    let gk = &mut g[pt][di][k - 1];
                    for i in 0..n {
                        let sym = if k % 2 == 1 {
                            0.5 * (rp[i] - rm[i])
                        } else {
                            0.5 * (rp[i] + rm[i]) - r0[pt][i]
                        };
                        gk[i] += wk * sym;
                    }
                }
            }
            w.iter_mut().for_each(|x| *x = 0.0);
        }
    }
    if g.iter()
        .flatten()
        .flatten()
        .flatten()
        .chain(r0.iter().flatten())
        .any(|x| !x.is_finite())
    {
        return Err(Error::invalid(
            "fd_step",
            "the residual returned non-finite values on the stencil",
        ));
    }
    // Least squares per order on the lattice: rows are directions, columns monomials.
    let coords: Vec<Vec<f64>> = lattice
        .iter()
        .map(|idx| {
            let mut c = vec![0.0; q];
            idx.iter().for_each(|&r| c[r] += 1.0 / order as f64);
            c
        })
        .collect();
    // The j-th ū-derivative of a quantity sampled at the ū points.
    let combine = |j: usize, vals: &dyn Fn(usize) -> f64| -> f64 {
        (0..npts).map(|pt| pw[j][pt] * vals(pt)).sum::<f64>() / hu.powi(j as i32)
    };
    let np = param_order + 1;
    let mut coef = vec![vec![Vec::new(); order + 1]; np];
    for (j, cj) in coef.iter_mut().enumerate() {
        cj[0] = (0..n).map(|i| combine(j, &|pt| r0[pt][i])).collect();
    }
    for k in 1..=order {
        let monos = multi_indices(q, k);
        let v = Mat::from_fn(dirs.len(), monos.len(), |a, b| {
            monos[b].iter().map(|&r| coords[a][r]).product::<f64>()
        });
        // One factorisation per order serves every ū-derivative: columns (j, i).
        let rhs = Mat::from_fn(dirs.len(), n * np, |a, c| {
            let (j, i) = (c / n, c % n);
            combine(j, &|pt| g[pt][a][k - 1][i])
        });
        let sol = v.qr().solve_lstsq(rhs);
        for (j, cj) in coef.iter_mut().enumerate() {
            let mut flat = Vec::with_capacity(monos.len() * n);
            for b in 0..monos.len() {
                flat.extend((0..n).map(|i| sol[(b, j * n + i)]));
            }
            cj[k] = flat;
        }
    }
    Ok(TaylorCoefficients {
        q,
        n,
        order,
        param_order,
        coef,
        residual_evals: evals,
    })
}

/// Estimated error of each block of finite-difference coefficients, `err[j][k]` =
/// max |a(h) − a(2h)| over the block's entries, from a second pass with doubled steps
/// (for the O(h²) truncation of the stencils this is about three times the error at h;
/// where round-off dominates it is an upper bound).
pub fn finite_difference_error<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    steps: FdOptions,
    first: &TaylorCoefficients,
) -> Result<(Vec<Vec<f64>>, usize)> {
    let doubled = FdOptions {
        state: 2.0 * steps.state,
        param: 2.0 * steps.param,
        estimate_error: false,
    };
    let second = finite_difference(model, basis, u0, first.order, first.param_order, doubled)?;
    let err = first
        .coef
        .iter()
        .zip(&second.coef)
        .map(|(cj, dj)| {
            cj.iter()
                .zip(dj)
                .map(|(a, b)| {
                    a.iter()
                        .zip(b)
                        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                })
                .collect()
        })
        .collect();
    Ok((err, second.residual_evals))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multi_index_counts_are_binomial() {
        for q in 1..6 {
            for k in 0..6 {
                assert_eq!(multi_indices(q, k).len(), binomial(q + k - 1, k));
            }
        }
        assert_eq!(multiplicity_factorial(&[0, 0, 1, 2, 2, 2]), 12.0);
    }

    #[test]
    fn stencil_weights_reproduce_monomials() {
        // For p(s) = sᵏ the symmetrised stencil must return g_k = 1 and g_j = 0 otherwise.
        let l_max = 3;
        let w = stencil_weights(l_max);
        for k in 1..=6 {
            for kk in 1..=6 {
                let g: f64 = (1..=l_max)
                    .map(|l| {
                        let (p, m) = ((l as f64).powi(k), (-(l as f64)).powi(k));
                        let sym = if kk % 2 == 1 {
                            0.5 * (p - m)
                        } else {
                            0.5 * (p + m)
                        };
                        w[kk - 1][l - 1] * sym
                    })
                    .sum();
                let expect = if k as usize == kk { 1.0 } else { 0.0 };
                assert!((g - expect).abs() < 1e-12, "k={k} kk={kk} g={g}");
            }
        }
    }
}
