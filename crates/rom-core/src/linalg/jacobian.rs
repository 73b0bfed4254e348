//! The linear part A(ū) = ∂R/∂W of any model at its equilibrium, from what the model
//! knows of it ([`LinearPart`]): its dense or sparse matrix, its descriptor pair, the
//! coloured central difference of its sparsity pattern ([`crate::linalg::fd_jacobian`]), or,
//! for small models only, the dense central difference; and the check that W = 0 is an
//! equilibrium, which every analysis applies where it takes the linear part.

use crate::error::{Error, Result};
use crate::model::{check_residual_finite, LinearPart, Pattern, Residual, Theta, CENTRAL_STEP};
use faer::sparse::SparseColMat;
use faer::Mat;

/// Above this many states a model that knows nothing of its linear part is refused by
/// the analyses that need it, rather than differenced column by column: 2n residual
/// evaluations and 8n² bytes (72 MB at 3000 states) grow past what a user would wait for.
pub const DENSE_FD_MAX_DIM: usize = 3000;

/// The error for a model of `n` states whose linear part would have to be differenced
/// densely (names `jac_sparsity`, the argument that avoids it).
pub fn too_large_for_dense(n: usize) -> Error {
    Error::invalid(
        "jac_sparsity",
        format!(
            "the model has {n} states and no sparse linear part: differencing its Jacobian \
             densely would take {} residual evaluations and {:.1} GB; give the model its \
             Jacobian's sparsity pattern (jac_sparsity), its sparse Jacobian (jacobian) or \
             its descriptor form (mass)",
            2 * n as u128,
            8.0 * (n as f64).powi(2) / 1e9
        ),
    )
}

/// The sparse A(ū) of a [`LinearPart::Pattern`], by coloured central differences of the
/// model's batched residual at the equilibrium.
pub fn coloured_jacobian<M: Residual + ?Sized>(
    model: &M,
    pattern: &Pattern,
    u: f64,
) -> Result<SparseColMat<usize, f64>> {
    let n = model.dim();
    if pattern.dim() != n {
        return Err(Error::invalid(
            "jac_sparsity",
            format!("is {0} × {0} for a model of {n} states", pattern.dim()),
        ));
    }
    pattern.jacobian(
        &vec![0.0; n],
        Theta::at(u),
        CENTRAL_STEP,
        &mut |w, th, out| model.residual_batch(w, th, out),
    )
}

/// Checks that a matrix `what` returned by a model is n × n.
fn check_square(what: &str, rows: usize, cols: usize, n: usize) -> Result<()> {
    if rows != n || cols != n {
        return Err(Error::residual(format!(
            "{what} is {rows} × {cols} for a model of dimension {n}"
        )));
    }
    Ok(())
}

/// A(ū) as a sparse matrix, for any model: its sparse Jacobian, the coloured difference
/// of its pattern, its dense Jacobian with the zeros dropped, or (up to
/// [`DENSE_FD_MAX_DIM`] states) the dense difference, after [`check_equilibrium`]. A
/// descriptor pair is refused (its A = E⁻¹Â is dense; use [`linear_part`] and factor
/// Â − σE).
pub fn sparse_jacobian<M: Residual + ?Sized>(
    model: &M,
    u: f64,
) -> Result<SparseColMat<usize, f64>> {
    let n = model.dim();
    let dense = |d: Mat<f64>| -> Result<SparseColMat<usize, f64>> {
        check_square("the Jacobian", d.nrows(), d.ncols(), n)?;
        Ok(sparse_from_dense(&d))
    };
    let a = match resolved_linear_part(model, u)? {
        LinearPart::Sparse(a) => a,
        LinearPart::Dense(d) => dense(d)?,
        LinearPart::Unknown => return dense(jacobian(model, u)?),
        LinearPart::Pattern(_) => unreachable!("linear_part resolves a pattern"),
        LinearPart::Descriptor(..) => {
            return Err(Error::invalid(
                "model",
                "has a descriptor form E dW/dt = Â W, whose A = E⁻¹Â is not sparse",
            ))
        }
    };
    check_equilibrium(model, u, Some(probe_scale(a.as_ref())))?;
    Ok(a)
}

/// The nonzero entries of a dense matrix as a sparse one.
pub fn sparse_from_dense(d: &Mat<f64>) -> SparseColMat<usize, f64> {
    let (rows, cols) = (d.nrows(), d.ncols());
    let mut col_ptr = Vec::with_capacity(cols + 1);
    let (mut row_idx, mut val) = (Vec::new(), Vec::new());
    col_ptr.push(0);
    for j in 0..cols {
        for i in 0..rows {
            if d[(i, j)] != 0.0 {
                row_idx.push(i);
                val.push(d[(i, j)]);
            }
        }
        col_ptr.push(row_idx.len());
    }
    let symbolic =
        faer::sparse::SymbolicSparseColMat::new_checked(rows, cols, col_ptr, None, row_idx);
    SparseColMat::new(symbolic, val)
}

/// The model's [`Residual::linear_part`] at `u`, checked for size, with a pattern resolved
/// into the sparse matrix of its coloured difference, after [`check_equilibrium`] at `u`
/// (one more evaluation, R(0, ū), when that is exactly zero).
pub fn linear_part<M: Residual + ?Sized>(model: &M, u: f64) -> Result<LinearPart> {
    let part = resolved_linear_part(model, u)?;
    let scale = match &part {
        LinearPart::Dense(a) => Some(dense_probe_scale(a)),
        LinearPart::Sparse(a) => Some(probe_scale(a.as_ref())),
        _ => None,
    };
    check_equilibrium(model, u, scale)?;
    Ok(part)
}

/// [`linear_part`] without the equilibrium check, for a linearisation that is not about
/// the equilibrium (the Newton matrix of an implicit integration).
pub fn resolved_linear_part<M: Residual + ?Sized>(model: &M, u: f64) -> Result<LinearPart> {
    let n = model.dim();
    let part = model.linear_part(u)?;
    match &part {
        LinearPart::Dense(a) => check_square("the Jacobian", a.nrows(), a.ncols(), n)?,
        LinearPart::Sparse(a) => check_square("the sparse Jacobian", a.nrows(), a.ncols(), n)?,
        LinearPart::Descriptor(e, a) => {
            check_square("the mass matrix E", e.nrows(), e.ncols(), n)?;
            check_square("the descriptor matrix Â", a.nrows(), a.ncols(), n)?;
        }
        LinearPart::Pattern(p) => {
            return Ok(LinearPart::Sparse(coloured_jacobian(model, p, u)?));
        }
        LinearPart::Unknown => {}
    }
    Ok(part)
}

/// How far from zero the residual at W = 0 may be: [`check_equilibrium`] allows
/// ‖R(0, ū)‖∞ up to this fraction of the residual of a unit state, ‖A v‖∞ with ‖v‖∞ = 1.
pub const EQUILIBRIUM_TOL: f64 = 1e-8;

/// `Ok` when W = 0 is an equilibrium of the model at `u`: ‖R(0, ū)‖∞ ≤ [`EQUILIBRIUM_TOL`]
/// · s, with s = ‖A v‖∞ the residual of a unit state v of pseudo-random signs (a state
/// offset by δ from the true equilibrium leaves R(0) ≈ −Aδ). One evaluation, R(0), when
/// it is exactly zero; otherwise s is `scale` when the caller knows A, else the central
/// difference along ±√ε v (two more evaluations, one batch). lcorom expands the model
/// about W = 0, so an offset equilibrium would silently move every eigenvalue and
/// amplitude: the error names the residual and ū.
pub fn check_equilibrium<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    scale: Option<f64>,
) -> Result<()> {
    let n = model.dim();
    let inf = |x: &[f64]| x.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let mut r0 = crate::error::try_zeros(n, "the equilibrium check")?;
    model.residual_batch(&vec![0.0; n], &[Theta::at(u)], &mut r0)?;
    check_residual_finite(&r0, n, 0)?;
    let offset = inf(&r0);
    if offset == 0.0 {
        return Ok(());
    }
    let scale = match scale {
        Some(s) => s,
        None => {
            let (v, h) = (unit_probe(n), CENTRAL_STEP);
            let mut w = crate::error::try_zeros(2 * n, "the equilibrium check")?;
            for (i, vi) in v.iter().enumerate() {
                w[i] = h * vi;
                w[n + i] = -h * vi;
            }
            let mut out = crate::error::try_zeros(2 * n, "the equilibrium check")?;
            model.residual_batch(&w, &[Theta::at(u); 2], &mut out)?;
            check_residual_finite(&out, n, 1)?;
            let d: Vec<f64> = (0..n).map(|i| out[i] - out[n + i]).collect();
            inf(&d) / (2.0 * h)
        }
    };
    if offset > EQUILIBRIUM_TOL * scale {
        return Err(Error::invalid(
            "model",
            format!(
                "W = 0 is not an equilibrium at u = {u}: the residual there has max |R_i| = \
                 {offset:.3e} ({:.1e} of the residual of a unit state, {scale:.3e}; allowed \
                 {EQUILIBRIUM_TOL:.0e}); lcorom expands the model about W = 0, so shift the \
                 state by the equilibrium (W = W_model − W_eq)",
                offset / scale
            ),
        ));
    }
    Ok(())
}

/// A unit state of pseudo-random signs (deterministic: a SplitMix64 bit of the index).
fn unit_probe(n: usize) -> Vec<f64> {
    (0..n as u64)
        .map(|i| {
            let mut z = i.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            if (z ^ (z >> 31)) & 1 == 0 {
                1.0
            } else {
                -1.0
            }
        })
        .collect()
}

/// ‖A v‖∞ for the [`unit_probe`] v, of a sparse A.
fn probe_scale(a: faer::sparse::SparseColMatRef<'_, usize, f64>) -> f64 {
    let v = unit_probe(a.ncols());
    let mut av = vec![0.0; a.nrows()];
    for (j, vj) in v.iter().enumerate() {
        for p in a.symbolic().col_range(j) {
            av[a.symbolic().row_idx()[p]] += a.val()[p] * vj;
        }
    }
    av.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// ‖A v‖∞ for the [`unit_probe`] v, of a dense A.
fn dense_probe_scale(a: &Mat<f64>) -> f64 {
    let v = unit_probe(a.ncols());
    (0..a.nrows())
        .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * v[j]).sum::<f64>().abs())
        .fold(0.0, f64::max)
}

/// The Jacobian A(ū) at the equilibrium, dense n × n (for small models): from the model's
/// [`LinearPart`] (a descriptor pair solved as E⁻¹Â), otherwise by central differences of
/// the residual along every unit vector with step √ε (2n residuals in batched
/// calls), which is refused above [`DENSE_FD_MAX_DIM`] states; then [`check_equilibrium`].
pub fn jacobian<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Mat<f64>> {
    let n = model.dim();
    let a = match resolved_linear_part(model, u)? {
        LinearPart::Dense(a) => a,
        LinearPart::Sparse(a) => a.to_dense(),
        LinearPart::Descriptor(e, a) => {
            use faer::linalg::solvers::Solve;
            e.to_dense().partial_piv_lu().solve(a.to_dense())
        }
        LinearPart::Pattern(_) => unreachable!("linear_part resolves a pattern"),
        LinearPart::Unknown if n > DENSE_FD_MAX_DIM => return Err(too_large_for_dense(n)),
        // Every column its own colour: 2n residuals in batched calls.
        LinearPart::Unknown => coloured_jacobian(model, &Pattern::dense(n), u)?.to_dense(),
    };
    check_equilibrium(model, u, Some(dense_probe_scale(&a)))?;
    Ok(a)
}
