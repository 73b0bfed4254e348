//! Sparse Jacobians from residual evaluations: a sparsity pattern, its column colouring,
//! and the coloured central difference.
//!
//! Columns j and k of A = ∂R/∂W may share a colour when no row has a nonzero in both
//! (structurally orthogonal columns). One perturbation W = ±h Σ_{j ∈ c} e_j then gives every
//! column of colour c at once: row i of (R(+h e_c) − R(−h e_c))/(2h) is A_ij for the one
//! column j of colour c with A_ij structurally nonzero. A Jacobian costs 2·(colours)
//! residual evaluations, in one batched call ([`crate::Residual::residual_batch`]) or a few, for
//! any n; a banded pattern of half-bandwidth b needs at most 2b + 1 colours.
//!
//! The colouring is greedy in column order (each column takes the smallest colour not
//! used by a column it shares a row with): deterministic, so the same pattern gives the
//! same evaluations, and the same Jacobian bit for bit, on any executor.

use crate::error::{Error, Result};
use crate::model::{check_residual_finite, Pattern, Theta};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// At most this many state values are perturbed in one batched call (2^22 values, 32 MiB),
/// so that memory stays O(n) for any number of colours.
const BATCH_VALUES: usize = 1 << 22;

/// A batched residual `eval(points, thetas, out)`: k points point-major (k·n values in and
/// out) at the k parameter values.
pub type BatchedResidual<'a> = dyn FnMut(&[f64], &[Theta], &mut [f64]) -> Result<()> + 'a;

impl Pattern {
    /// The Jacobian at the state `w0` and parameters `theta` by the coloured central
    /// difference with step `h` on every perturbed state, from `eval(points, thetas, out)`,
    /// a batched residual (points point-major, k·n values in and out). Costs
    /// 2·[`Pattern::colours`] evaluations, at most 2²² state values per call.
    /// Entries outside the pattern are taken to be zero (not checked).
    pub fn jacobian(
        &self,
        w0: &[f64],
        theta: Theta,
        h: f64,
        eval: &mut BatchedResidual<'_>,
    ) -> Result<SparseColMat<usize, f64>> {
        let n = self.n;
        if w0.len() != n {
            return Err(Error::invalid(
                "w0",
                format!("has length {}, expected {n}", w0.len()),
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::invalid(
                "h",
                format!("must be finite and positive, got {h}"),
            ));
        }
        let mut vals = vec![0.0; self.rows.len()];
        // Members of each colour, in column order.
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); self.colours];
        for (j, &c) in self.colour.iter().enumerate() {
            members[c].push(j);
        }
        let per_call = (BATCH_VALUES / n.max(1)).max(2) / 2;
        let mut first = 0;
        while first < self.colours {
            let last = (first + per_call).min(self.colours);
            let k = 2 * (last - first);
            let mut points = crate::error::try_zeros(k * n, "the perturbed states")?;
            for (b, c) in (first..last).enumerate() {
                let (plus, minus) = points[2 * b * n..(2 * b + 2) * n].split_at_mut(n);
                plus.copy_from_slice(w0);
                minus.copy_from_slice(w0);
                for &j in &members[c] {
                    plus[j] += h;
                    minus[j] -= h;
                }
            }
            let mut out = crate::error::try_zeros(k * n, "the perturbed residuals")?;
            eval(&points, &vec![theta; k], &mut out)?;
            check_residual_finite(&out, n, 0)?;
            for (b, c) in (first..last).enumerate() {
                let (plus, minus) = out[2 * b * n..(2 * b + 2) * n].split_at(n);
                for &j in &members[c] {
                    // The actual steps, as represented in floating point.
                    let step = (w0[j] + h) - (w0[j] - h);
                    let col = self.col_ptr[j]..self.col_ptr[j + 1];
                    for (v, &i) in vals[col.clone()].iter_mut().zip(&self.rows[col]) {
                        *v = (plus[i] - minus[i]) / step;
                    }
                }
            }
            first = last;
        }
        let symbolic =
            SymbolicSparseColMat::new_checked(n, n, self.col_ptr.clone(), None, self.rows.clone());
        Ok(SparseColMat::new(symbolic, vals))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::CENTRAL_STEP;

    /// A tridiagonal pattern needs three colours (columns j, j+3, … share one).
    #[test]
    fn a_tridiagonal_pattern_has_three_colours_and_no_shared_row_within_one() {
        let n: usize = 10;
        let mut e = Vec::new();
        for j in 0..n {
            for i in j.saturating_sub(1)..(j + 2).min(n) {
                e.push((i, j));
            }
        }
        let p = Pattern::new(n, &e, "pattern").unwrap();
        assert_eq!(p.colours(), 3);
        for j in 0..n {
            assert_eq!(p.colouring()[j], j % 3);
        }
        assert_eq!(p.nnz(), 3 * n - 2);
    }

    /// The coloured difference of R(W) = A W + (W·W) 1 ⊙ W (cubic, so central differences
    /// at 0 are exact up to rounding) equals A.
    #[test]
    fn the_coloured_difference_of_a_banded_model_equals_its_matrix() {
        let n: usize = 40;
        let mut e = Vec::new();
        let a = |i: usize, j: usize| (1.0 + i as f64) * 0.1 - (j as f64) * 0.03 + 0.5;
        for j in 0..n {
            for i in j.saturating_sub(2)..(j + 3).min(n) {
                e.push((i, j));
            }
        }
        let p = Pattern::new(n, &e, "pattern").unwrap();
        assert_eq!(p.colours(), 5);
        let mut calls = 0;
        let mut eval = |w: &[f64], th: &[Theta], out: &mut [f64]| -> Result<()> {
            calls += th.len();
            for (x, r) in w.chunks(n).zip(out.chunks_mut(n)) {
                let s: f64 = x.iter().map(|v| v * v).sum();
                for i in 0..n {
                    r[i] = (i.saturating_sub(2)..(i + 3).min(n))
                        .map(|j| a(i, j) * x[j])
                        .sum::<f64>()
                        + s * x[i];
                }
            }
            Ok(())
        };
        let j = p
            .jacobian(&vec![0.0; n], Theta::at(1.0), CENTRAL_STEP, &mut eval)
            .unwrap();
        assert_eq!(calls, 2 * p.colours());
        let d = j.to_dense();
        for c in 0..n {
            for r in 0..n {
                let want = if r.abs_diff(c) <= 2 { a(r, c) } else { 0.0 };
                assert!((d[(r, c)] - want).abs() < 1e-9, "({r}, {c})");
            }
        }
    }

    #[test]
    fn entries_outside_the_matrix_are_refused() {
        let e = Pattern::new(3, &[(0, 3)], "jac_sparsity").unwrap_err();
        assert!(e.to_string().contains("jac_sparsity"), "{e}");
    }
}
