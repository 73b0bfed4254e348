//! Sparse factorisations of real matrices for the solves inside a model's evaluation (the
//! wing's mass matrix, the mass matrix E of a descriptor model). Their solves use faer's
//! parallelism on a worker of a rayon pool and run sequentially on any other thread: an
//! evaluation made on a caller's own thread then never hands work to rayon's global pool,
//! whose threads a forked process would not have.

use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
#[cfg(feature = "wing")]
use faer::sparse::linalg::cholesky::{self, LltRef, SymbolicCholesky};
use faer::sparse::linalg::lu::{self, LuRef, NumericLu, SymbolicLu};
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Par};

/// faer's parallelism for the work of a model's evaluation: its global setting on a worker
/// of a rayon pool, none elsewhere.
pub(crate) fn evaluation_par() -> Par {
    if rayon::current_thread_index().is_some() {
        faer::get_global_parallelism()
    } else {
        Par::Seq
    }
}

/// The sparse Cholesky factorisation A = LLᵀ of a symmetric positive definite matrix.
#[cfg(feature = "wing")]
#[derive(Debug)]
pub(crate) struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

#[cfg(feature = "wing")]
impl Cholesky {
    /// A's factorisation from its lower triangle; `None` if A is not positive definite (or
    /// the factors do not fit in memory).
    pub(crate) fn new(a: SparseColMatRef<'_, usize, f64>) -> Option<Cholesky> {
        let symbolic = cholesky::factorize_symbolic_cholesky(
            a.symbolic(),
            faer::Side::Lower,
            Default::default(),
            Default::default(),
        )
        .ok()?;
        let mut values = crate::error::try_zeros(symbolic.len_val(), "").ok()?;
        let par = evaluation_par();
        let scratch = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
        let mut buffer = MemBuffer::try_new(scratch).ok()?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a,
                faer::Side::Lower,
                Default::default(),
                par,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .ok()?;
        Some(Cholesky { symbolic, values })
    }

    /// x ← A⁻¹x, column by column.
    pub(crate) fn solve_in_place(&self, x: MatMut<'_, f64>) {
        let par = evaluation_par();
        let scratch = self.symbolic.solve_in_place_scratch::<f64>(x.ncols(), par);
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            x,
            par,
            MemStack::new(&mut MemBuffer::new(scratch)),
        );
    }
}

/// The sparse LU factorisation of a square matrix.
#[derive(Debug)]
pub(crate) struct Lu {
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
}

impl Lu {
    /// A's factorisation; an error naming `name` if A is singular.
    pub(crate) fn new(a: SparseColMatRef<'_, usize, f64>, name: &str) -> Result<Lu> {
        let symbolic = lu::factorize_symbolic_lu(a.symbolic(), Default::default())
            .map_err(|e| Error::invalid(name, format!("symbolic LU failed: {e:?}")))?;
        let par = evaluation_par();
        let scratch = symbolic.factorize_numeric_lu_scratch::<f64>(par, Default::default());
        let mut buffer = MemBuffer::try_new(scratch).map_err(|_| Error::OutOfMemory {
            what: format!("the sparse LU of {name}"),
            bytes: scratch.unaligned_bytes_required(),
        })?;
        let mut numeric = NumericLu::new();
        symbolic
            .factorize_numeric_lu(
                &mut numeric,
                a,
                par,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|_| Error::invalid(name, "is singular"))?;
        Ok(Lu { symbolic, numeric })
    }

    /// x ← A⁻¹x, or A⁻ᵀx with `transpose`, column by column; [`Error::OutOfMemory`] naming
    /// `name` if the solve's workspace (the size of x) cannot be allocated.
    pub(crate) fn solve_in_place(
        &self,
        x: MatMut<'_, f64>,
        transpose: bool,
        name: &str,
    ) -> Result<()> {
        let par = evaluation_par();
        let lu = LuRef::new_unchecked(&self.symbolic, &self.numeric);
        let scratch = if transpose {
            self.symbolic
                .solve_transpose_in_place_scratch::<f64>(x.ncols(), par)
        } else {
            self.symbolic.solve_in_place_scratch::<f64>(x.ncols(), par)
        };
        let mut buffer = MemBuffer::try_new(scratch).map_err(|_| Error::OutOfMemory {
            what: format!("a solve with {name}"),
            bytes: scratch.unaligned_bytes_required(),
        })?;
        let stack = MemStack::new(&mut buffer);
        if transpose {
            lu.solve_transpose_in_place_with_conj(Conj::No, x, par, stack);
        } else {
            lu.solve_in_place_with_conj(Conj::No, x, par, stack);
        }
        Ok(())
    }
}
