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
use crate::model::{check_residual_finite, Theta};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// The step of the central difference at an equilibrium: √ε. There R(±h e) = ±hAe + O(h³)
/// and the rounding of the residual is relative to hAe, so the difference quotient
/// carries O(ε|A|) whatever h, and a small step only shrinks the truncation error O(h²)
/// (also that of a nonlinearity coupling all the m columns of a colour, O(m h²)); √ε
/// keeps the residual's own offset from exact equilibrium, O(ε), at O(ε/h) = O(√ε).
pub const CENTRAL_STEP: f64 = 1.4901161193847656e-8;

/// At most this many state values are perturbed in one batched call (2^22 values, 32 MiB),
/// so that memory stays O(n) for any number of colours.
const BATCH_VALUES: usize = 1 << 22;

/// A batched residual `eval(points, thetas, out)`: k points point-major (k·n values in and
/// out) at the k parameter values.
pub type BatchedResidual<'a> = dyn FnMut(&[f64], &[Theta], &mut [f64]) -> Result<()> + 'a;

/// Where the Jacobian of an n-state model may have nonzeros, with a column colouring.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    n: usize,
    /// Column pointers (n + 1) and sorted row indices, as a CSC structure.
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    /// The colour of each column, and the number of colours.
    colour: Vec<usize>,
    colours: usize,
}

impl Pattern {
    /// The pattern of the (row, column) `entries` of an n × n matrix (duplicates allowed;
    /// the diagonal is not added), coloured. Errors name `what` when an entry is out of
    /// range.
    pub fn new(n: usize, entries: &[(usize, usize)], what: &str) -> Result<Pattern> {
        if let Some(&(i, j)) = entries.iter().find(|&&(i, j)| i >= n || j >= n) {
            return Err(Error::invalid(
                what,
                format!("entry ({i}, {j}) lies outside the {n} × {n} matrix"),
            ));
        }
        let mut by_col = entries.to_vec();
        by_col.sort_unstable_by_key(|&(i, j)| (j, i));
        by_col.dedup();
        let mut col_ptr = vec![0usize; n + 1];
        for &(_, j) in &by_col {
            col_ptr[j + 1] += 1;
        }
        for j in 0..n {
            col_ptr[j + 1] += col_ptr[j];
        }
        let rows: Vec<usize> = by_col.iter().map(|&(i, _)| i).collect();
        // The columns of each row, to find the columns a column shares a row with.
        let mut row_ptr = vec![0usize; n + 1];
        for &(i, _) in &by_col {
            row_ptr[i + 1] += 1;
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        let mut next = row_ptr.clone();
        let mut cols = vec![0usize; by_col.len()];
        for &(i, j) in &by_col {
            cols[next[i]] = j;
            next[i] += 1;
        }
        const NONE: usize = usize::MAX;
        let mut colour = vec![NONE; n];
        // forbidden[c] == j marks colour c as taken by a neighbour of column j.
        let mut forbidden: Vec<usize> = Vec::new();
        let mut colours = 0;
        for j in 0..n {
            for &i in &rows[col_ptr[j]..col_ptr[j + 1]] {
                for &k in &cols[row_ptr[i]..row_ptr[i + 1]] {
                    if colour[k] != NONE {
                        forbidden[colour[k]] = j;
                    }
                }
            }
            let c = (0..colours).find(|&c| forbidden[c] != j).unwrap_or(colours);
            if c == colours {
                colours += 1;
                forbidden.push(NONE);
            }
            colour[j] = c;
        }
        Ok(Pattern {
            n,
            col_ptr,
            rows,
            colour,
            colours,
        })
    }

    /// The full n × n pattern (n colours): the dense difference, batched.
    pub fn dense(n: usize) -> Pattern {
        Pattern {
            n,
            col_ptr: (0..=n).map(|j| j * n).collect(),
            rows: (0..n * n).map(|p| p % n.max(1)).collect(),
            colour: (0..n).collect(),
            colours: n,
        }
    }

    /// The pattern of a sparse matrix's stored entries (zeros included).
    pub fn of(a: &SymbolicSparseColMat<usize>, what: &str) -> Result<Pattern> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(Error::invalid(
                what,
                format!("must be square, got {} × {}", a.nrows(), a.ncols()),
            ));
        }
        let mut entries = Vec::new();
        for j in 0..n {
            entries.extend(a.row_idx_of_col(j).map(|i| (i, j)));
        }
        Pattern::new(n, &entries, what)
    }

    /// The matrix dimension n.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.rows.len()
    }

    /// The (row, column) entries, column by column.
    pub fn entries(&self) -> Vec<(usize, usize)> {
        (0..self.n)
            .flat_map(|j| {
                self.rows[self.col_ptr[j]..self.col_ptr[j + 1]]
                    .iter()
                    .map(move |&i| (i, j))
            })
            .collect()
    }

    /// The number of colours (a Jacobian costs twice as many residual evaluations).
    pub fn colours(&self) -> usize {
        self.colours
    }

    /// The colour of each column.
    pub fn colouring(&self) -> &[usize] {
        &self.colour
    }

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
