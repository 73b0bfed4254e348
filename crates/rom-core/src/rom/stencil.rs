//! The central finite-difference stencil behind every Taylor term lcorom takes from
//! residual evaluations alone.
//!
//! Along a smooth path τ ↦ γ(τ) in state space, g(τ) = R(γ(τ)) = Σ_k g_k τᵏ. The values at
//! τ = 0, ±h, …, ±Lh give g_1 … g_{2L} exactly for a polynomial of degree 2L, with error
//! O(h²) in g_k otherwise: the odd part (g(lh) − g(−lh))/2 = Σ_{odd k} g_k (lh)ᵏ and the
//! even part (g(lh) + g(−lh))/2 − g(0) = Σ_{even k} g_k (lh)ᵏ, l = 1..L, are two
//! Vandermonde systems in lᵏ, inverted once ([`stencil_weights`]).
//!
//! Two sets of paths use it: the straight lines γ(τ) = W₀ + τd through the principal
//! lattice of [`crate::rom::tensor`] (g_k = Tₖ(d, …, d)/k!, the directional terms of the
//! Taylor forms, and the step check that compares two steps), and the curves
//! γ(τ) = W(τe^{iθ}) on the centre manifold of [`crate::analysis::normal_form`]
//! (g_k the Taylor coefficients of the residual's composition with the manifold).

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

/// Weights turning stencil values into Taylor coefficients g_k: `w[k-1][l]` multiplies
/// R(γ(±(l+1)h)) − R(γ(0)) symmetrised, over hᵏ (k = 1..2L, l = 0..L−1). Odd k use
/// (R₊ₗ − R₋ₗ)/2 = Σ_{odd k} g_k (lh)ᵏ, even k use (R₊ₗ + R₋ₗ)/2 − R₀.
pub(crate) fn stencil_weights(l_max: usize) -> Vec<Vec<f64>> {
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

/// One stencil along a path τ ↦ γ(τ) through γ(0): the indices of the values R(γ(0))
/// (`base`) and R(γ(±l h)) (`pairs[l−1]`, l = 1..L) at step `h`.
pub(crate) struct Stencil<'p> {
    pub(crate) base: usize,
    pub(crate) pairs: &'p [(usize, usize)],
    pub(crate) h: f64,
}

/// The Taylor coefficients g_k of τ ↦ R(γ(τ)) (k = 1..=`order` ≤ 2L, each of length
/// `width`) on the stencil `st` from the values `vals`, with the weights `sw` of
/// [`stencil_weights`] for its half-width L; with `squares`, the values are variances and
/// so are the coefficients (independent errors).
pub(crate) fn taylor_terms<'a>(
    order: usize,
    width: usize,
    vals: &dyn Fn(usize) -> &'a [f64],
    st: &Stencil<'_>,
    sw: &[Vec<f64>],
    squares: bool,
) -> Vec<Vec<f64>> {
    let mut g = vec![vec![0.0; width]; order];
    let (pairs, h) = (st.pairs, st.h);
    let r0 = vals(st.base);
    for (l, &(p, m)) in pairs.iter().enumerate() {
        let (rp, rm) = (vals(p), vals(m));
        for (k, gk) in (1..).zip(g.iter_mut()) {
            let w = sw[k - 1][l];
            let wk = if squares { w * w } else { w };
            for (i, gi) in gk.iter_mut().enumerate() {
                let sym = match (k % 2 == 1, squares) {
                    (true, false) => 0.5 * (rp[i] - rm[i]),
                    (false, false) => 0.5 * (rp[i] + rm[i]) - r0[i],
                    (true, true) => 0.25 * (rp[i] + rm[i]),
                    (false, true) => 0.25 * (rp[i] + rm[i]) + r0[i],
                };
                *gi += wk * sym;
            }
        }
    }
    // Over hᵏ (h²ᵏ for variances), once per coefficient.
    for (k, gk) in (1..).zip(g.iter_mut()) {
        let s = h.powi(k);
        let s = if squares { s * s } else { s };
        gk.iter_mut().for_each(|x| *x /= s);
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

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
