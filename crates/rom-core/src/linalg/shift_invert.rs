//! A few eigenpairs of a large sparse Jacobian by shift-invert Krylov–Schur, and the flutter
//! point by Newton iteration on the critical eigenvalue.
//!
//! For a shift σ ∈ ℂ the operator (A − σI)⁻¹ has the eigenvalues μ = 1/(λ − σ) with the same
//! eigenvectors as A, so its eigenvalues of largest modulus belong to the λ nearest σ. A
//! Krylov–Schur iteration finds them, each application of the operator one pair of
//! triangular solves with faer's sparse LU of A − σI. The left eigenvectors (Aᴴψ = λ̄ψ) come
//! from the same factorisation: (A − σI)⁻ᴴ = (Aᴴ − σ̄I)⁻¹ has the eigenvalues μ̄ and the
//! eigenvectors ψ (the two Krylov runs go in parallel). Each left vector is matched to its
//! right one by eigenvalue and overlap (ψᵢᴴφⱼ = 0 for λᵢ ≠ λⱼ), each eigenvalue is refined by one two-sided inverse step (the Rayleigh quotient of
//! (A − σI)⁻¹, which unlike ψᴴAφ/ψᴴφ never multiplies a stiff A), and the pairs are
//! scaled biorthonormally as in [`crate::linalg::eigen`]: ψᴴφ = 1 for a complex λ, φ and ψ real
//! with ψᴴφ = ½ for a real one.
//!
//! Nothing on this path is dense n × n when the model provides
//! a sparse [`crate::model::LinearPart`]: memory is O(n·p + nnz(LU)) with a Krylov space of
//! p = max(2k + 12, 48) vectors. (faer's own `matrix_free::eigen::partial_eigen` keeps at
//! least 64 vectors and orthogonalises one column at a time; on the test model with
//! n = 10⁵ it took six times longer and three times the memory, hence the compact
//! implementation here.) A model without a sparse Jacobian falls back to the dense
//! [`crate::linalg::jacobian::jacobian`], converted to sparse: fine for small models only.
//!
//! A model with a descriptor form E Ẇ = Â W ([`crate::model::LinearPart::Descriptor`], A = E⁻¹Â)
//! is solved without forming A, whose rows E⁻¹(·) may be dense: (A − σI)⁻¹ = (Â − σE)⁻¹E
//! and (A − σI)⁻ᴴ = Eᴴ(Â − σE)⁻ᴴ, one sparse LU of Â − σE, and Ax = E⁻¹(Âx) by a sparse
//! LU of E ([`Linear`]).

use crate::error::{finite, positive, try_with_capacity, Error, Result};
use crate::linalg::eigen::{dot_h, norm, scale_pair, Eigen, Flutter, DEFECTIVE_OVERLAP};
use crate::model::{LinearPart, Residual};
use faer::diag::DiagRef;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::lu::{self as sparse_lu, LuRef, NumericLu};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::{Accum, Conj, Mat, MatMut, MatRef, Par};
use num_complex::Complex64 as C64;
use rayon::prelude::*;
use std::sync::{Arc, Mutex, OnceLock};

/// |ψᴴφ| / (|ψ||φ|) above which a left vector belongs to a right one: the inverse of the
/// largest eigenvalue condition number accepted (a left vector of another eigenvalue is
/// orthogonal to φ up to rounding).
const MATCH_OVERLAP: f64 = 1e-6;

/// Tolerances and limits of the shift-invert solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftInvertOptions {
    /// Krylov–Schur convergence: a Ritz pair of (A − σI)⁻¹ is accepted when its residual is
    /// below `tol` times the largest Ritz value's modulus.
    pub tol: f64,
    /// Largest number of Krylov–Schur restarts.
    pub max_restarts: usize,
    /// Eigenvalues with |Im λ| ≤ `real_tol`·|λ| count as real (their vectors are made real).
    pub real_tol: f64,
    /// Newton iteration of [`flutter_near_shift`]: convergence when |Δū| ≤ `u_tol`·ū.
    pub u_tol: f64,
    /// Largest number of Newton steps of [`flutter_near_shift`].
    pub max_newton: usize,
}

impl Default for ShiftInvertOptions {
    fn default() -> Self {
        ShiftInvertOptions {
            tol: 1e-12,
            max_restarts: 1000,
            real_tol: 1e-9,
            u_tol: 1e-13,
            max_newton: 60,
        }
    }
}

impl ShiftInvertOptions {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<()> {
        positive("tol", self.tol)?;
        positive("real_tol", self.real_tol)?;
        positive("u_tol", self.u_tol)?;
        if self.max_restarts == 0 {
            return Err(Error::invalid("max_restarts", "must be at least 1"));
        }
        if self.max_newton == 0 {
            return Err(Error::invalid("max_newton", "must be at least 1"));
        }
        Ok(())
    }
}

/// The Jacobian A(ū) as a sparse matrix ([`crate::linalg::jacobian::sparse_jacobian`]).
pub use crate::linalg::jacobian::sparse_jacobian;

/// An LU factorisation computed when first needed.
type LazyLu = OnceLock<Lu<usize, C64>>;

/// The linear part A(ū) of a model as the shift-invert solves see it: a sparse matrix A,
/// or a sparse descriptor pair (E, Â) with A = E⁻¹Â never formed.
#[derive(Debug, Clone)]
pub struct Linear {
    /// A, or Â of the descriptor pair (shared with its factorisations).
    a: Arc<SparseColMat<usize, f64>>,
    /// E and, once [`Linear::apply`] needs it, its LU factorisation (None: E = I).
    e: Option<(Arc<SparseColMat<usize, f64>>, LazyLu)>,
    /// The sparsity of Â − σE, one for every σ (and every ū with the same sparsity
    /// pattern, [`Linear::share_analysis`]).
    shape: OnceLock<Arc<Shape>>,
    /// The model's store of that sparsity between analyses, if it keeps one.
    cache: Option<AnalysisCache>,
}

/// The sparsity analysis of a model's pencil kept between analyses: a model that holds one
/// and returns it from [`Residual::analysis_cache`] has the merged pattern of Â − σE and its
/// fill-reducing ordering (COLAMD, 0.4–0.7 s for the wing at n = 1.2·10⁵) computed once for
/// all its eigen-analyses, flutter searches and traces, as long as its linear part keeps
/// that sparsity (checked entry by entry; another pattern replaces the kept one). Clones
/// share one store. The store is only ever tried, never waited for: an analysis that finds
/// it busy (another thread's analysis at that instant, or a lock left held in a process
/// forked at that instant) orders its pencil itself, so it can neither block nor hang.
#[derive(Debug, Clone, Default)]
pub struct AnalysisCache(Arc<Mutex<Option<Arc<Shape>>>>);

impl AnalysisCache {
    /// Whether no analysis is available: none kept yet, or the store busy.
    pub fn is_empty(&self) -> bool {
        self.lock().is_none_or(|g| g.is_none())
    }

    /// The store, unless another thread holds it (a poisoned store is still whole: it is
    /// only ever replaced in one assignment).
    fn lock(&self) -> Option<std::sync::MutexGuard<'_, Option<Arc<Shape>>>> {
        match self.0.try_lock() {
            Ok(g) => Some(g),
            Err(std::sync::TryLockError::Poisoned(e)) => Some(e.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => None,
        }
    }

    /// The kept shape, if Â (`a`) and E's entries fit it.
    fn fitting(
        &self,
        a: SparseColMatRef<'_, usize, f64>,
        e_entries: &[(usize, usize)],
    ) -> Option<Arc<Shape>> {
        // The check (O(nnz)) outside the lock.
        let kept = self.lock()?.clone();
        kept.filter(|s| s.fits(a, e_entries))
    }

    fn keep(&self, shape: &Arc<Shape>) {
        if let Some(mut g) = self.lock() {
            *g = Some(shape.clone());
        }
    }
}

/// The sparsity of Â − σE for every σ: the merged pattern, where Â's and E's entries sit in
/// its values, and its symbolic LU analysis.
#[derive(Debug)]
struct Shape {
    pattern: SymbolicSparseColMat<usize>,
    a_pos: Vec<usize>,
    e_pos: Vec<usize>,
    analysis: Arc<sparse_lu::SymbolicLu<usize>>,
}

impl Linear {
    /// A sparse square matrix A.
    pub fn matrix(a: SparseColMat<usize, f64>) -> Result<Self> {
        if a.nrows() != a.ncols() {
            return Err(Error::invalid("a", "must be square"));
        }
        Ok(Linear {
            a: Arc::new(a),
            e: None,
            shape: OnceLock::new(),
            cache: None,
        })
    }

    /// The pencil E Ẇ = Â W: A = E⁻¹Â with E invertible (factorised when first needed).
    pub fn descriptor(e: SparseColMat<usize, f64>, a: SparseColMat<usize, f64>) -> Result<Self> {
        let n = a.nrows();
        if a.ncols() != n || e.nrows() != n || e.ncols() != n {
            return Err(Error::invalid(
                "e",
                format!(
                    "E ({} × {}) and Â ({} × {}) must be square of one size",
                    e.nrows(),
                    e.ncols(),
                    a.nrows(),
                    a.ncols()
                ),
            ));
        }
        if let Some(v) = by_column(e.as_ref()).find(|v| !v.is_finite()) {
            return Err(Error::invalid("e", format!("must be finite, has {v}")));
        }
        Ok(Linear {
            a: Arc::new(a),
            e: Some((Arc::new(e), OnceLock::new())),
            shape: OnceLock::new(),
            cache: None,
        })
    }

    /// This linear part with the model's store of its sparsity analysis (see
    /// [`AnalysisCache`]): its analysis is taken from there when the pattern fits, and kept
    /// there when computed.
    pub fn with_cache(mut self, cache: Option<AnalysisCache>) -> Self {
        self.cache = cache;
        self
    }

    /// Takes over the sparsity and symbolic analysis of `other` (the same model at another
    /// ū) when the two have the same pattern, so that a factorisation here is numeric only.
    pub fn share_analysis(&self, other: &Linear) {
        let same = |x: SparseColMatRef<'_, usize, f64>, y: SparseColMatRef<'_, usize, f64>| {
            let (x, y) = (x.symbolic(), y.symbolic());
            x.nrows() == y.nrows()
                && x.col_ptr() == y.col_ptr()
                && x.col_nnz() == y.col_nnz()
                && x.row_idx() == y.row_idx()
        };
        let e_same = match (&self.e, &other.e) {
            (None, None) => true,
            (Some((x, _)), Some((y, _))) => same((**x).as_ref(), (**y).as_ref()),
            _ => false,
        };
        if let Some(s) = other.shape.get() {
            if e_same && same((*self.a).as_ref(), (*other.a).as_ref()) {
                let _ = self.shape.set(s.clone());
            }
        }
    }

    /// The dimension n.
    pub fn dim(&self) -> usize {
        self.a.nrows()
    }

    /// y = A x (Âx followed by a solve with E for a descriptor pair).
    pub fn apply(&self, x: &[C64], y: &mut [C64]) -> Result<()> {
        apply((*self.a).as_ref(), x, y);
        if let Some((e, lu)) = &self.e {
            let n = self.dim();
            let lu = match lu.get() {
                Some(lu) => lu,
                None => {
                    let ec = complex((**e).as_ref())?;
                    let symbolic = SymbolicLu::try_new(ec.symbolic())
                        .map_err(|e| Error::invalid("e", format!("symbolic LU failed: {e:?}")))?;
                    let f = Lu::try_new_with_symbolic(symbolic, ec.as_ref())
                        .map_err(|_| Error::invalid("e", "is singular"))?;
                    lu.get_or_init(|| f)
                }
            };
            lu.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(y, n, 1));
            if !y.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
                return Err(Error::invalid("e", "is singular"));
            }
        }
        Ok(())
    }

    /// Computes the sparsity and symbolic analysis of Â − σE now, once for the factorisations
    /// that follow (which may run in parallel).
    pub fn analyse(&self) -> Result<()> {
        if self.shape.get().is_none() {
            let e_entries = e_entries(self.a.nrows(), self.e.as_ref().map(|(e, _)| e));
            let kept = self.cache.as_ref();
            let sh = match kept.and_then(|c| c.fitting((*self.a).as_ref(), &e_entries)) {
                Some(sh) => sh,
                None => {
                    let sh = Arc::new(Shape::new((*self.a).as_ref(), &e_entries)?);
                    if let Some(c) = kept {
                        c.keep(&sh);
                    }
                    sh
                }
            };
            let _ = self.shape.set(sh);
        }
        Ok(())
    }

    /// The factorisation of A − σI.
    pub fn shifted(&self, sigma: C64) -> Result<ShiftedLu> {
        self.analyse()?;
        ShiftedLu::build(
            self.a.clone(),
            self.e.as_ref().map(|(e, _)| e),
            sigma,
            &self.shape,
        )
    }
}

/// The linear part of a model at ū as the pencil that shift-invert factors: its
/// descriptor pair (E, Â) when it has one, else its sparse Jacobian
/// ([`crate::linalg::jacobian::linear_part`]).
pub fn linear<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Linear> {
    match crate::linalg::jacobian::linear_part(model, u)? {
        LinearPart::Descriptor(e, a) => Linear::descriptor(e, a).map_err(|err| {
            Error::residual(format!("the descriptor pair (E, Â) is unusable: {err}"))
        }),
        LinearPart::Sparse(a) => Linear::matrix(a),
        _ => Linear::matrix(sparse_jacobian(model, u)?),
    }
    .map(|a| a.with_cache(model.analysis_cache()))
}

/// A copy of a sparse matrix.
fn owned(a: SparseColMatRef<'_, usize, f64>) -> Result<SparseColMat<usize, f64>> {
    let s = a
        .symbolic()
        .to_owned()
        .map_err(|e| Error::invalid("a", format!("{e:?}")))?;
    Ok(SparseColMat::new(s, a.val().to_vec()))
}

/// A real sparse matrix as a complex one.
fn complex(a: SparseColMatRef<'_, usize, f64>) -> Result<SparseColMat<usize, C64>> {
    let (s, val) = (a.symbolic(), a.val());
    let rows = s.row_idx();
    let mut t = Vec::with_capacity(val.len());
    for j in 0..a.ncols() {
        for p in s.col_range(j) {
            t.push(Triplet::new(rows[p], j, C64::new(val[p], 0.0)));
        }
    }
    SparseColMat::try_new_from_triplets(a.nrows(), a.ncols(), &t)
        .map_err(|e| Error::invalid("a", format!("{e:?}")))
}

/// y = Aᵀ x for a real sparse A and a complex x.
fn apply_transpose(a: SparseColMatRef<'_, usize, f64>, x: &[C64], y: &mut [C64]) {
    let (s, val) = (a.symbolic(), a.val());
    let rows = s.row_idx();
    for (j, yj) in y.iter_mut().enumerate().take(a.ncols()) {
        *yj = s.col_range(j).map(|p| x[rows[p]] * val[p]).sum();
    }
}

/// y = A x for a real sparse A and a complex x.
pub fn apply(a: SparseColMatRef<'_, usize, f64>, x: &[C64], y: &mut [C64]) {
    y.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
    let (s, val) = (a.symbolic(), a.val());
    let rows = s.row_idx();
    for (j, &xj) in x.iter().enumerate().take(a.ncols()) {
        for p in s.col_range(j) {
            y[rows[p]] += xj * val[p];
        }
    }
}

/// The sparse LU factorisation of A − σI, for solves with A − σI and with its adjoint
/// Aᴴ − σ̄I; the shift can be moved at the cost of a numeric refactorisation only. For a
/// descriptor pair (A = E⁻¹Â) it factorises Â − σE and applies E around the solves.
#[derive(Debug, Clone)]
pub struct ShiftedLu {
    lu: Factors,
    /// Â and E, and the sparsity of Â − σE, all shared with the linear part and its other
    /// factorisations: the values of Â − σE exist only while it is factorised.
    a: Arc<SparseColMat<usize, f64>>,
    shape: Arc<Shape>,
    e: Option<Arc<SparseColMat<usize, f64>>>,
    n: usize,
    sigma: C64,
}

/// A sparse matrix's values column by column (the order of [`Shape`]'s positions), which is
/// not the storage order of a matrix with room left in its columns.
fn by_column<'a>(m: SparseColMatRef<'a, usize, f64>) -> impl Iterator<Item = f64> + 'a {
    let (s, v) = (m.symbolic(), m.val());
    (0..m.ncols()).flat_map(move |j| s.col_range(j).map(move |q| v[q]))
}

/// A sparse matrix's entries (i, j) in the order of [`by_column`].
fn entries<'a>(m: SparseColMatRef<'a, usize, f64>) -> impl Iterator<Item = (usize, usize)> + 'a {
    let s = m.symbolic();
    (0..m.ncols()).flat_map(move |j| s.col_range(j).map(move |q| (s.row_idx()[q], j)))
}

/// E's entries (i, j) column by column: the identity's diagonal without a descriptor.
fn e_entries(n: usize, e: Option<&Arc<SparseColMat<usize, f64>>>) -> Vec<(usize, usize)> {
    match e {
        None => (0..n).map(|j| (j, j)).collect(),
        Some(e) => entries((**e).as_ref()).collect(),
    }
}

impl Shape {
    /// Whether Â (`a`) and E's entries are those this shape was made from, entry by entry
    /// (the same pattern), so that its positions and analysis serve them.
    fn fits(&self, a: SparseColMatRef<'_, usize, f64>, e_entries: &[(usize, usize)]) -> bool {
        let (p, s, n) = (&self.pattern, a.symbolic(), a.nrows());
        let at =
            |pos: usize, i: usize, j: usize| p.col_range(j).contains(&pos) && p.row_idx()[pos] == i;
        p.nrows() == n
            && a.ncols() == n
            && self.a_pos.len() == s.compute_nnz()
            && self.e_pos.len() == e_entries.len()
            && entries(a)
                .zip(&self.a_pos)
                .all(|((i, j), &pos)| at(pos, i, j))
            && e_entries
                .iter()
                .zip(&self.e_pos)
                .all(|(&(i, j), &pos)| at(pos, i, j))
    }

    /// The merged pattern of Â and E's entries, their positions in it, and its analysis.
    fn new(a: SparseColMatRef<'_, usize, f64>, e_entries: &[(usize, usize)]) -> Result<Self> {
        let n = a.nrows();
        let a_entries: Vec<(usize, usize)> = entries(a).collect();
        let t: Vec<Triplet<usize, usize, f64>> = a_entries
            .iter()
            .copied()
            .chain(e_entries.iter().copied())
            .map(|(i, j)| Triplet::new(i, j, 0.0))
            .collect();
        let merged = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t)
            .map_err(|e| Error::invalid("a", format!("{e:?}")))?;
        let pattern = merged
            .symbolic()
            .to_owned()
            .map_err(|e| Error::invalid("a", format!("{e:?}")))?;
        let at = |(i, j): (usize, usize)| -> usize {
            let range = pattern.col_range(j);
            let start = range.start;
            start
                + pattern.row_idx()[range]
                    .binary_search(&i)
                    .expect("the entry was inserted")
        };
        let a_pos = a_entries.into_iter().map(at).collect();
        let e_pos = e_entries.iter().map(|&ij| at(ij)).collect();
        let analysis = sparse_lu::factorize_symbolic_lu(pattern.as_ref(), Default::default())
            .map_err(|e| Error::invalid("a", format!("symbolic LU failed: {e:?}")))?;
        Ok(Shape {
            pattern,
            a_pos,
            e_pos,
            analysis: Arc::new(analysis),
        })
    }
}

impl ShiftedLu {
    /// Factorises A − σI (A square, finite).
    pub fn new(a: SparseColMatRef<'_, usize, f64>, sigma: C64) -> Result<Self> {
        Self::build(Arc::new(owned(a)?), None, sigma, &OnceLock::new())
    }

    /// Factorises Â − σE (E = I when `None`) on the sparsity `shape` (computed here when
    /// empty), whose symbolic analysis it reuses.
    fn build(
        a: Arc<SparseColMat<usize, f64>>,
        e: Option<&Arc<SparseColMat<usize, f64>>>,
        sigma: C64,
        shape: &OnceLock<Arc<Shape>>,
    ) -> Result<Self> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(Error::invalid("a", "must be square"));
        }
        finite("sigma", sigma.re)?;
        finite("sigma", sigma.im)?;
        if let Some(v) = by_column((*a).as_ref()).find(|v| !v.is_finite()) {
            return Err(Error::invalid("a", format!("must be finite, has {v}")));
        }
        let shape = match shape.get() {
            Some(sh) => sh.clone(),
            None => {
                let sh = Arc::new(Shape::new((*a).as_ref(), &e_entries(n, e))?);
                shape.get_or_init(|| sh).clone()
            }
        };
        debug_assert_eq!(a.compute_nnz(), shape.a_pos.len());
        let mut f = ShiftedLu {
            lu: Factors::new(shape.analysis.clone()),
            a,
            shape,
            e: e.cloned(),
            n,
            sigma,
        };
        f.factorise(sigma)?;
        Ok(f)
    }

    /// Moves the shift to `sigma`: a numeric refactorisation, the symbolic analysis kept.
    pub fn reshift(&mut self, sigma: C64) -> Result<()> {
        finite("sigma", sigma.re)?;
        finite("sigma", sigma.im)?;
        self.factorise(sigma)
    }

    /// Factorises Â − σE at `sigma`, its values assembled on the kept sparsity for the
    /// factorisation only.
    fn factorise(&mut self, sigma: C64) -> Result<()> {
        let shape = &self.shape;
        let nnz = shape.pattern.compute_nnz();
        let mut values: Vec<C64> = try_with_capacity(nnz, "the values of Â − σE")?;
        values.resize(nnz, C64::new(0.0, 0.0));
        for (&p, v) in shape.a_pos.iter().zip(by_column((*self.a).as_ref())) {
            values[p] += C64::new(v, 0.0);
        }
        match &self.e {
            Some(e) => {
                for (&p, v) in shape.e_pos.iter().zip(by_column((**e).as_ref())) {
                    values[p] -= sigma * v;
                }
            }
            None => shape.e_pos.iter().for_each(|&p| values[p] -= sigma),
        }
        self.sigma = sigma;
        self.lu
            .factorise(SparseColMatRef::new(shape.pattern.as_ref(), &values), sigma)?;
        drop(values);
        self.check()
    }

    /// The factors of Â − σE; an error after a failed refactorisation.
    fn factors(&self) -> Result<&Factors> {
        if self.lu.factorised {
            Ok(&self.lu)
        } else {
            Err(singular(self.sigma))
        }
    }

    /// A zero pivot shows as a non-finite solution.
    fn check(&self) -> Result<()> {
        let mut x = vec![C64::new(1.0, 0.0); self.n];
        self.solve(&mut x)
    }

    /// The shift σ.
    pub fn sigma(&self) -> C64 {
        self.sigma
    }

    /// x ← (A − σI)⁻¹ x (= (Â − σE)⁻¹E x).
    pub fn solve(&self, x: &mut [C64]) -> Result<()> {
        if let Some(e) = &self.e {
            let t = x.to_vec();
            apply((**e).as_ref(), &t, x);
        }
        self.factors()?
            .solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(x, self.n, 1));
        check_solution(x, self.sigma)
    }

    /// x ← (A − σI)⁻ᴴ x = (Aᴴ − σ̄I)⁻¹ x (= Eᵀ(Â − σE)⁻ᴴ x).
    pub fn solve_adjoint(&self, x: &mut [C64]) -> Result<()> {
        self.factors()?.solve_transpose_in_place_with_conj(
            Conj::Yes,
            MatMut::from_column_major_slice_mut(x, self.n, 1),
        );
        if let Some(e) = &self.e {
            let t = x.to_vec();
            apply_transpose((**e).as_ref(), &t, x);
        }
        check_solution(x, self.sigma)
    }
}

/// A sparse LU of Â − σE: the symbolic analysis (shared by every shift) and the numeric
/// factors, whose storage a refactorisation at another shift reuses, so that it neither
/// grows the factors' vectors again nor holds two factorisations at once.
#[derive(Debug, Clone)]
struct Factors {
    symbolic: Arc<sparse_lu::SymbolicLu<usize>>,
    numeric: NumericLu<usize, C64>,
    /// Whether `numeric` holds the factors of the last matrix given (false after a failure).
    factorised: bool,
}

impl Factors {
    fn new(symbolic: Arc<sparse_lu::SymbolicLu<usize>>) -> Self {
        Factors {
            symbolic,
            numeric: NumericLu::new(),
            factorised: false,
        }
    }

    /// The numeric factorisation of `a` = Â − σE (the analysed pattern) into the kept
    /// storage: [`Error::OutOfMemory`] when an allocation fails, else a structurally
    /// singular `a` is σ on an eigenvalue.
    fn factorise(&mut self, a: SparseColMatRef<'_, usize, C64>, sigma: C64) -> Result<()> {
        self.factorised = false;
        let par = faer::get_global_parallelism();
        let scratch = self
            .symbolic
            .factorize_numeric_lu_scratch::<C64>(par, Default::default());
        let out_of_memory = || Error::OutOfMemory {
            what: "the sparse LU of Â − σE".into(),
            bytes: scratch.unaligned_bytes_required(),
        };
        let mut buffer = MemBuffer::try_new(scratch).map_err(|_| out_of_memory())?;
        self.symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                a,
                par,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|e| match e {
                faer::sparse::linalg::LuError::Generic(_) => out_of_memory(),
                faer::sparse::linalg::LuError::SymbolicSingular { .. } => singular(sigma),
            })?;
        self.factorised = true;
        Ok(())
    }

    fn lu(&self) -> LuRef<'_, usize, C64> {
        LuRef::new_unchecked(&self.symbolic, &self.numeric)
    }

    /// x ← (Â − σE)⁻¹ x, or its conjugate.
    fn solve_in_place_with_conj(&self, conj: Conj, x: MatMut<'_, C64>) {
        let par = faer::get_global_parallelism();
        let scratch = self.symbolic.solve_in_place_scratch::<C64>(x.ncols(), par);
        self.lu().solve_in_place_with_conj(
            conj,
            x,
            par,
            MemStack::new(&mut MemBuffer::new(scratch)),
        );
    }

    /// x ← (Â − σE)⁻ᵀ x, or its conjugate.
    fn solve_transpose_in_place_with_conj(&self, conj: Conj, x: MatMut<'_, C64>) {
        let par = faer::get_global_parallelism();
        let scratch = self
            .symbolic
            .solve_transpose_in_place_scratch::<C64>(x.ncols(), par);
        self.lu().solve_transpose_in_place_with_conj(
            conj,
            x,
            par,
            MemStack::new(&mut MemBuffer::new(scratch)),
        );
    }
}

fn singular(sigma: C64) -> Error {
    Error::invalid(
        "sigma",
        format!("A − σI is singular at σ = {sigma}: σ is an eigenvalue; move the shift"),
    )
}

fn check_solution(x: &[C64], sigma: C64) -> Result<()> {
    if x.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
        Ok(())
    } else {
        Err(singular(sigma))
    }
}

/// (A − σI)⁻¹, or (A − σI)⁻ᴴ when `adjoint`, applied by the solves of one factorisation.
struct Inverse<'a> {
    f: &'a ShiftedLu,
    adjoint: bool,
}

/// A fixed, well-spread start vector (a Weyl sequence: no zero entries, no structure).
fn start_vector(n: usize) -> Vec<C64> {
    let g = 0.618_033_988_749_894_9;
    (0..n)
        .map(|i| {
            let x = (i as f64 * g).fract();
            let y = (i as f64 * g * g + 0.3).fract();
            C64::new(0.5 + x, y - 0.5)
        })
        .collect()
}

/// A unit direction orthogonal to the first `k` columns of `basis`, for an Arnoldi process
/// that has found an invariant subspace: a Weyl sequence like [`start_vector`]'s, offset
/// by `seed`. `None` when nothing is left after orthogonalisation (they span the space).
fn fresh_direction(basis: &Mat<C64>, k: usize, seed: usize) -> Option<Vec<C64>> {
    let g = 0.618_033_988_749_894_9;
    let offset = 7919.0 * (seed + 1) as f64;
    let mut w: Vec<C64> = (0..basis.nrows())
        .map(|i| {
            let k = i as f64 + offset;
            C64::new((k * g).fract() - 0.5, (k * g * g + 0.1).fract() - 0.5)
        })
        .collect();
    let before = norm(&w);
    orthogonalise(basis, k, &mut w);
    let after = norm(&w);
    (after > 1e-8 * before).then(|| {
        w.iter_mut().for_each(|v| *v /= after);
        w
    })
}

/// x ← (A − σI)⁻¹x, or (A − σI)⁻ᴴx for the adjoint operator.
fn apply_inverse(op: &Inverse<'_>, x: &mut [C64]) -> Result<()> {
    if op.adjoint {
        op.f.solve_adjoint(x)
    } else {
        op.f.solve(x)
    }
}

/// w ← w − V(Vᴴw) twice for the first `k` columns V of `basis` (classical Gram–Schmidt
/// with one re-orthogonalisation, which keeps the basis orthonormal to working precision);
/// returns the coefficients Vᴴw. Each pass is two blocked matrix–vector products that
/// stream V once each (memory-bound at large n: a column-at-a-time modified Gram–Schmidt
/// was three to four times slower on the wing's n = 1.2·10⁵).
fn orthogonalise(basis: &Mat<C64>, k: usize, w: &mut [C64]) -> Vec<C64> {
    let n = w.len();
    let one = C64::new(1.0, 0.0);
    let v = basis.as_ref().subcols(0, k);
    let mut h = vec![C64::new(0.0, 0.0); k];
    let mut c = vec![C64::new(0.0, 0.0); k];
    for _ in 0..2 {
        matmul(
            MatMut::from_column_major_slice_mut(&mut c, k, 1),
            Accum::Replace,
            v.adjoint(),
            MatRef::from_column_major_slice(w, n, 1),
            one,
            Par::Seq,
        );
        matmul(
            MatMut::from_column_major_slice_mut(w, n, 1),
            Accum::Add,
            v,
            MatRef::from_column_major_slice(&c, k, 1),
            -one,
            Par::Seq,
        );
        h.iter_mut().zip(&c).for_each(|(hi, ci)| *hi += ci);
    }
    h
}

/// V·y for the first y.len() columns of V, into a new vector.
fn combine(v: MatRef<'_, C64>, y: &[C64]) -> Vec<C64> {
    let n = v.nrows();
    let mut out = vec![C64::new(0.0, 0.0); n];
    matmul(
        MatMut::from_column_major_slice_mut(&mut out, n, 1),
        Accum::Replace,
        v.subcols(0, y.len()),
        MatRef::from_column_major_slice(y, y.len(), 1),
        C64::new(1.0, 0.0),
        Par::Seq,
    );
    out
}

/// Rows of V replaced in blocks of this many by V·Q at a restart (a buffer of this many
/// rows instead of a second basis).
const RESTART_ROWS: usize = 2048;

/// The Ritz values a [`krylov_schur`] run must converge.
struct Want<'a> {
    /// How many: the `count` wanted ones of largest |θ|.
    count: usize,
    /// Which Ritz values θ of the inverse are wanted at all.
    filter: &'a dyn Fn(C64) -> bool,
    /// Whether a run that cannot converge `count` of them (its restarts spent, or its space
    /// invariant) returns those among them that have converged instead of failing.
    at_most: bool,
}

impl Want<'_> {
    /// The `count` Ritz values of largest |θ|, all of them converged.
    fn nearest(count: usize) -> Want<'static> {
        Want {
            count,
            filter: &|_| true,
            at_most: false,
        }
    }
}

/// The `m` eigenpairs of largest |μ| of the operator by the Krylov–Schur method (Stewart
/// 2001) in its Krylov-decomposition form: an orthonormal basis V (n × s) and a Rayleigh
/// quotient G (s × s) with Op·V = V G + v gᵀ. Arnoldi steps extend the decomposition to
/// s = p vectors; the eigenpairs (θ, y) of G give Ritz pairs (θ, V y) with residual
/// |gᵀy| (‖y‖ = 1); a Ritz pair is accepted when that is below `tol`·max|θ|. Otherwise
/// the decomposition is cut to the span of the `keep` leading Ritz vectors (orthonormalised:
/// V ← VQ, G ← QᴴGQ, gᵀ ← gᵀQ, exact since that span is G-invariant) and extended again.
/// Memory is (p + 1) vectors of length n with p = max(2m + 8, 48): a space wider than 2m
/// converges much faster next to a cluster (the wing's lag states: 3.2 s against 17 s for
/// six pairs at n = 12006). Only the Ritz values that `want` filters count: its `count`
/// wanted ones of largest |θ| must converge, and they lead the restart, so that unwanted
/// eigenvalues near the shift (a cluster of real lag eigenvalues) need not converge at all.
fn krylov_schur(
    op: &Inverse<'_>,
    want: &Want<'_>,
    opts: &ShiftInvertOptions,
) -> Result<Vec<(C64, Vec<C64>)>> {
    let (m, wanted) = (want.count, want.filter);
    let n = op.f.n;
    let p = (2 * m + 8).max(48).min(n);
    let keep = (m + (p - m) / 2).min(p - 1).max(m);
    // The basis V in columns 0..len of one n × (p + 1) block: the last one is the residual
    // direction v of Op·V = V G + v gᵀ.
    let mut basis = Mat::<C64>::zeros(n, p + 1);
    set_start_vector(&mut basis);
    let mut g = Mat::<C64>::zeros(p, p);
    // Coefficients of the last basis vector in Op·V (the row gᵀ) before the extension.
    let mut row: Vec<C64> = Vec::new();
    let restarts = opts.max_restarts.max(1);
    for restart in 0..restarts {
        // Columns 0..keep hold the kept Ritz vectors after a restart, the residual next.
        let start = if restart == 0 { 0 } else { keep };
        let (beta, size) = arnoldi_extend(op, &mut basis, &mut g, &row, start)?;
        let gs = g.as_ref().submatrix(0, 0, size, size).to_owned();
        let ev = gs.eigen().map_err(|_| Error::EigenFailed)?;
        let (theta, y) = (ev.S(), ev.U());
        let (order, top) = ritz_order(theta, wanted);
        if size < m && !want.at_most {
            return Err(Error::NotFound(format!(
                "the Krylov space became invariant at dimension {size} < {m}"
            )));
        }
        let converged = |j: usize| wanted(theta[j]) && ritz_residual(y, j, beta) <= opts.tol * top;
        let ritz = |j: usize| ritz_pair(&basis, theta[j], y, j);
        if size >= m && order[..m].iter().all(|&j| converged(j)) {
            return Ok(order[..m].iter().map(|&j| ritz(j)).collect());
        }
        if want.at_most && (restart + 1 == restarts || size < p) {
            return Ok(order
                .iter()
                .take(m)
                .filter(|&&j| converged(j))
                .map(|&j| ritz(j))
                .collect());
        }
        if size < p {
            return Err(Error::NotFound(
                "the Krylov space became invariant early".into(),
            ));
        }
        row = restart_on_ritz_vectors(&mut basis, &mut g, &gs, y, &order[..keep], beta);
    }
    Err(Error::NotFound(format!(
        "shift-invert Krylov–Schur did not converge {m} eigenpairs in {} restarts",
        opts.max_restarts
    )))
}

/// Column 0 of `basis` ← x/‖x‖ for the [`start_vector`] x: the first Krylov vector.
fn set_start_vector(basis: &mut Mat<C64>) {
    let mut x = start_vector(basis.nrows());
    let nx = norm(&x);
    x.iter_mut().for_each(|v| *v /= nx);
    basis.col_as_slice_mut(0).copy_from_slice(&x);
}

/// Arnoldi steps extending Op·V = V G + v gᵀ from `start` columns to p (G is p × p): G's
/// row `start` first takes the row gᵀ kept by a restart; then for j = start..p,
/// w = Op vⱼ, G[0..=j, j] = Vᴴw ([`orthogonalise`]), β = ‖w − VVᴴw‖, vⱼ₊₁ = w/β and
/// G[j + 1, j] = β. If β ≤ 10⁻¹⁴‖Op vⱼ‖ the space is invariant: β = 0 (G's subdiagonal
/// entry stays 0) and the process goes on from a [`fresh_direction`], or stops when none is
/// left. Returns the last β (the residual gᵀ = β e_sᵀ) and the dimension s reached.
fn arnoldi_extend(
    op: &Inverse<'_>,
    basis: &mut Mat<C64>,
    g: &mut Mat<C64>,
    row: &[C64],
    start: usize,
) -> Result<(f64, usize)> {
    let p = g.nrows();
    for (i, r) in row.iter().enumerate() {
        g[(start, i)] = *r;
    }
    let mut beta = 0.0;
    let mut size = p;
    for j in start..p {
        let mut w = basis.col_as_slice(j).to_vec();
        apply_inverse(op, &mut w)?;
        let scale = norm(&w);
        let h = orthogonalise(basis, j + 1, &mut w);
        for (i, hi) in h.iter().enumerate() {
            g[(i, j)] = *hi;
        }
        beta = norm(&w);
        if beta <= 1e-14 * scale {
            // An invariant subspace: the Ritz pairs of G are exact. As ARPACK does, go
            // on from a new direction orthogonal to it (G's subdiagonal entry stays 0),
            // so that repeated eigenvalues, which one start vector cannot resolve, still
            // give m pairs; stop when the basis spans the whole space.
            let fresh = (j + 1 < p)
                .then(|| fresh_direction(basis, j + 1, j))
                .flatten();
            beta = 0.0;
            match fresh {
                Some(v) => {
                    basis.col_as_slice_mut(j + 1).copy_from_slice(&v);
                    continue;
                }
                None => {
                    size = j + 1;
                    break;
                }
            }
        }
        w.iter_mut().for_each(|v| *v /= beta);
        basis.col_as_slice_mut(j + 1).copy_from_slice(&w);
        if j + 1 < p {
            g[(j + 1, j)] = C64::new(beta, 0.0);
        }
    }
    Ok((beta, size))
}

/// The indices of the Ritz values θ: by decreasing |θ|, then (a stable sort) the wanted ones
/// first; and top = max |θ|, the scale of the convergence test.
fn ritz_order(theta: DiagRef<'_, C64>, wanted: &dyn Fn(C64) -> bool) -> (Vec<usize>, f64) {
    let mut order: Vec<usize> = (0..theta.dim()).collect();
    order.sort_by(|&a, &b| theta[b].norm().total_cmp(&theta[a].norm()));
    let top = theta[order[0]].norm();
    order.sort_by_key(|&j| !wanted(theta[j]));
    (order, top)
}

/// The residual ‖Op·Vy − θVy‖/‖y‖ = β|yₛ|/‖y‖ of the Ritz pair from column `j` y of `y`
/// (s × s), for the residual gᵀ = β e_sᵀ.
fn ritz_residual(y: MatRef<'_, C64>, j: usize, beta: f64) -> f64 {
    let size = y.nrows();
    let ynorm = (0..size).map(|i| y[(i, j)].norm_sqr()).sum::<f64>().sqrt();
    beta * y[(size - 1, j)].norm() / ynorm
}

/// The Ritz pair (θ, Vy/‖Vy‖) for the eigenvalue `theta` and column `j` y of `y`.
fn ritz_pair(basis: &Mat<C64>, theta: C64, y: MatRef<'_, C64>, j: usize) -> (C64, Vec<C64>) {
    let yj: Vec<C64> = (0..y.nrows()).map(|i| y[(i, j)]).collect();
    let mut v = combine(basis.as_ref(), &yj);
    let nv = norm(&v);
    v.iter_mut().for_each(|x| *x /= nv);
    (theta, v)
}

/// The restart: the decomposition of dimension s cut to the span of the Ritz vectors V yᵢ,
/// i ∈ `kept` (k of them). With Q (s × k) the orthonormal factor of the thin QR of those
/// yᵢ: V ← VQ ([`rotate_basis`]), the residual direction v moves to column k, G ← QᴴGQ
/// (`gs`: G's leading s × s part, the rest of G zeroed), and the returned row is
/// gᵀQ = β·(row s − 1 of Q). Exact, since the span of the yᵢ is G-invariant.
fn restart_on_ritz_vectors(
    basis: &mut Mat<C64>,
    g: &mut Mat<C64>,
    gs: &Mat<C64>,
    y: MatRef<'_, C64>,
    kept: &[usize],
    beta: f64,
) -> Vec<C64> {
    let (size, keep) = (gs.nrows(), kept.len());
    let yk = Mat::<C64>::from_fn(size, keep, |i, c| y[(i, kept[c])]);
    let q = yk.qr().compute_thin_Q();
    let new_g = q.adjoint() * gs * &q;
    rotate_basis(basis, q.as_ref(), size);
    let residual = basis.col_as_slice(size).to_vec();
    basis.col_as_slice_mut(keep).copy_from_slice(&residual);
    let row = (0..keep).map(|c| q[(size - 1, c)] * beta).collect();
    g.fill(C64::new(0.0, 0.0));
    for i in 0..keep {
        for j in 0..keep {
            g[(i, j)] = new_g[(i, j)];
        }
    }
    row
}

/// V ← VQ in place for the first `size` columns V of `basis` and Q (size × k): the first k
/// columns become VQ, computed a block of [`RESTART_ROWS`] rows at a time (one buffer of
/// that many rows instead of a second basis).
fn rotate_basis(basis: &mut Mat<C64>, q: MatRef<'_, C64>, size: usize) {
    let (n, keep) = (basis.nrows(), q.ncols());
    let mut block = Mat::<C64>::zeros(RESTART_ROWS.min(n), keep);
    let mut r0 = 0;
    while r0 < n {
        let rows = RESTART_ROWS.min(n - r0);
        let mut b = block.as_mut().subrows_mut(0, rows);
        matmul(
            b.as_mut(),
            Accum::Replace,
            basis.as_ref().submatrix(r0, 0, rows, size),
            q,
            C64::new(1.0, 0.0),
            Par::Seq,
        );
        basis
            .as_mut()
            .submatrix_mut(r0, 0, rows, keep)
            .copy_from(b.as_ref());
        r0 += rows;
    }
}

/// `Ok` for a number of eigenpairs `k` in 1..=n.
fn check_count(k: usize, n: usize) -> Result<()> {
    if k == 0 || k > n {
        return Err(Error::invalid(
            "k",
            format!("must be between 1 and n = {n}, got {k}"),
        ));
    }
    Ok(())
}

/// The `k` eigenpairs of the sparse matrix A nearest the shift σ, with left eigenvectors,
/// scaled biorthonormally; `values` sorted as in [`crate::linalg::eigen::decompose`] (decreasing
/// real part, then decreasing imaginary part). A real σ gives complex eigenvalues in
/// conjugate pairs; a σ in the upper half-plane favours the members with Im λ > 0 (the
/// ones [`crate::linalg::eigen::select_modes`] uses).
pub fn nearest_matrix(
    a: SparseColMatRef<'_, usize, f64>,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
) -> Result<Eigen> {
    nearest_linear(&Linear::matrix(owned(a)?)?, k, sigma, opts)
}

/// The `k` eigenpairs of A nearest σ as [`nearest_matrix`], for a matrix or a descriptor
/// pair.
pub fn nearest_linear(
    a: &Linear,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
) -> Result<Eigen> {
    opts.validate()?;
    let n = a.dim();
    check_count(k, n)?;
    // `at_sigma`: whether the pairs come from σ itself (else from the moved shift, already
    // refined at the pairs' own eigenvalues).
    let (found, at_sigma) = match nearest_at(a, k, sigma, opts, false) {
        // σ on (or within rounding of) an eigenvalue: A − σI is singular, or the Krylov
        // space of its huge inverse collapses onto that one eigenvector, or the other
        // Ritz values, converged only relative to that huge one, do not pair with the left
        // run's. A shift moved by 10⁻⁷|σ| off the eigenvalue finds it as the nearest.
        Err(Error::InvalidArgument { name, .. }) if name == "sigma" => {
            (nearest_at(a, k, nudged(sigma), opts, true)?, false)
        }
        Err(e @ Error::NotFound(_)) => (
            nearest_at(a, k, nudged(sigma), opts, true).map_err(|_| e)?,
            false,
        ),
        // λ = σ + 1/μ overflowed: a shift beyond the range of the spectrum's scale.
        Err(Error::EigenFailed) => return Err(too_far(sigma)),
        r => (r?, true),
    };
    // The Ritz values are converged relative to the largest eigenvalue of (A − σI)⁻¹, so
    // each λ = σ + 1/μ carries an error of order tol·|λ − σ|²/|λ_nearest − σ|: far from the
    // spectrum, or with σ within rounding of one eigenvalue, the others stop being
    // eigenvalues. Each pair's backward error is checked on A itself; where one fails,
    // every pair is refined at its own eigenvalue, from σ and, where that fails too (or
    // is not computed: a near-singular shift's solves), from σ moved off an eigenvalue it
    // may sit on; a failure then means σ is too far to separate the eigenvalues nearest it.
    if backward_errors_pass(a, &found)? {
        return Ok(found);
    }
    if !at_sigma {
        return Err(too_far(sigma));
    }
    let refined = |shift: C64| -> Result<Option<Eigen>> {
        match nearest_at(a, k, shift, opts, true) {
            Ok(r) if backward_errors_pass(a, &r)? && distinct(&r.values) => Ok(Some(r)),
            Ok(_) | Err(Error::EigenFailed) => Ok(None),
            Err(e) => Err(e),
        }
    };
    match refined(sigma) {
        Ok(Some(r)) => return Ok(r),
        Ok(None) | Err(Error::NotFound(_)) | Err(Error::DefectiveMode { .. }) => {}
        Err(Error::InvalidArgument { name, .. }) if name == "sigma" => {}
        Err(e) => return Err(e),
    }
    refined(nudged(sigma))?.ok_or_else(|| too_far(sigma))
}

/// The refusal of a shift whose eigenpairs are not eigenpairs of A to [`BACKWARD_TOL`].
fn too_far(sigma: C64) -> Error {
    Error::invalid(
        "sigma",
        format!(
            "the eigenpairs found nearest σ = {sigma} are not eigenpairs of A to \
             {BACKWARD_TOL:.0e} (‖Aφ − λφ‖ relative to (‖A‖₁ + |λ|)‖φ‖): σ is too far from the \
             spectrum to separate the eigenvalues nearest it; give a shift nearer the \
             eigenvalues of interest"
        ),
    )
}

/// Largest backward error ‖Aφ − λφ‖/((‖A‖₁ + |λ|)‖φ‖) (‖Âφ − λEφ‖/((‖Â‖₁ + |λ|‖E‖₁)‖φ‖)
/// for a descriptor pair) of the pairs [`nearest_linear`] returns.
pub const BACKWARD_TOL: f64 = 1e-6;

/// The 1-norm of a sparse matrix: its largest column sum of |aᵢⱼ|.
fn norm1(a: SparseColMatRef<'_, usize, f64>) -> f64 {
    (0..a.ncols())
        .map(|j| a.val_of_col(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Whether every right pair of `e` has a backward error on `a` of at most [`BACKWARD_TOL`].
fn backward_errors_pass(a: &Linear, e: &Eigen) -> Result<bool> {
    let n = a.dim();
    let (mut ax, mut ex) = (vec![C64::new(0.0, 0.0); n], vec![C64::new(0.0, 0.0); n]);
    let norm_a = norm1((*a.a).as_ref());
    let norm_e = a.e.as_ref().map_or(1.0, |(m, _)| norm1((**m).as_ref()));
    for (j, &l) in e.values.iter().enumerate() {
        let phi: Vec<C64> = (0..n).map(|i| e.right[(i, j)]).collect();
        apply((*a.a).as_ref(), &phi, &mut ax);
        match &a.e {
            Some((m, _)) => apply((**m).as_ref(), &phi, &mut ex),
            None => ex.copy_from_slice(&phi),
        }
        let r: Vec<C64> = ax.iter().zip(&ex).map(|(p, q)| p - l * q).collect();
        if !(norm(&r) <= BACKWARD_TOL * (norm_a + l.norm() * norm_e) * norm(&phi)) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Whether no two eigenvalues coincide (to 10⁻⁸ relative).
fn distinct(values: &[C64]) -> bool {
    values.iter().enumerate().all(|(i, a)| {
        values[i + 1..]
            .iter()
            .all(|b| (a - b).norm() > 1e-8 * (1.0 + a.norm()))
    })
}

/// The factorisation of A − σI, or of A − σ′I with σ′ = [`nudged`] σ when σ is an
/// eigenvalue (a shift placed at a mode's own frequency).
fn shifted_off_eigenvalues(a: &Linear, sigma: C64) -> Result<ShiftedLu> {
    match a.shifted(sigma) {
        Err(Error::InvalidArgument { name, .. }) if name == "sigma" => a.shifted(nudged(sigma)),
        r => r,
    }
}

/// A shift moved off an eigenvalue it may sit on: by 10⁻⁷·max(|σ|, 1) at 45° (off the real
/// axis, so that a real eigenvalue's conjugate-symmetric neighbours are not favoured).
fn nudged(sigma: C64) -> C64 {
    let d = 1e-7 * sigma.norm().max(1.0) * std::f64::consts::FRAC_1_SQRT_2;
    sigma + C64::new(d, d)
}

/// [`nearest_linear`] at one shift. With `own_shifts` (a shift next to an eigenvalue, whose
/// solves amplify rounding for every other eigenvalue) each pair is refined with an LU at
/// its own eigenvalue instead of the search's.
fn nearest_at(
    a: &Linear,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
    own_shifts: bool,
) -> Result<Eigen> {
    let n = a.dim();
    let f = a.shifted(sigma)?;
    // Two spare pairs so that the k nearest appear in both the right and the left set.
    let m = (k + 2).min(n);
    let (right, left) = rayon::join(
        || krylov_schur(&f_op(&f, false), &Want::nearest(m), opts),
        || krylov_schur(&f_op(&f, true), &Want::nearest(m), opts),
    );
    let (right, left) = (right?, left?);
    let lam = |mu: C64| sigma + C64::new(1.0, 0.0) / mu;
    // Right eigenvalues, nearest σ first.
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| right[j].0.norm().total_cmp(&right[i].0.norm()));
    let left_lam: Vec<C64> = left.iter().map(|(nu, _)| lam(nu.conj())).collect();
    let mut taken = vec![false; m];
    let mut pairs = Vec::with_capacity(k);
    for &j in order.iter().take(k) {
        let l = lam(right[j].0);
        let phi = &right[j].1;
        // The left vector of the same eigenvalue: among the left pairs near λ (the two
        // Krylov runs agree to the eigenvalue's condition, which is poor in the lag states'
        // clusters) the one least orthogonal to φ, since ψᵢᴴφⱼ = 0 for λᵢ ≠ λⱼ.
        let near = 1e-3 * (1.0 + l.norm());
        let overlap = |i: usize| dot_h(&left[i].1, phi).norm() / (norm(&left[i].1) * norm(phi));
        let best = (0..m)
            .filter(|&i| !taken[i] && (left_lam[i] - l).norm() <= near)
            .map(|i| (i, overlap(i)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .filter(|&(_, ov)| ov > MATCH_OVERLAP);
        let psi = match best {
            Some((i, _)) => {
                taken[i] = true;
                left[i].1.clone()
            }
            // The left run resolved the cluster differently: the left vector of λ itself,
            // by inverse iteration on the adjoint with a shift at λ (one more LU).
            None => left_vector(a, l, phi, sigma)?,
        };
        pairs.push((phi.clone(), psi));
    }
    // Each eigenvalue refined by one more two-sided inverse step with the same shift, or
    // by two at its own (cubic convergence of the two-sided Rayleigh quotient).
    let refined = pairs
        .into_iter()
        .map(|(mut phi, mut psi)| {
            let mut l = inverse_step(&f, &mut phi, &mut psi)?;
            if own_shifts {
                let g = shifted_off_eigenvalues(a, l)?;
                for _ in 0..2 {
                    l = inverse_step(&g, &mut phi, &mut psi)?;
                }
            }
            Ok((l, phi, psi))
        })
        .collect::<Result<Vec<_>>>()?;
    finish(n, refined, opts)
}

/// Eigenvalues with Im λ > [`OSCILLATORY`]·|λ| count as oscillatory (damping ratio below
/// 0.995) in [`oscillatory_near`].
pub const OSCILLATORY: f64 = 0.1;

/// At most `k` oscillatory eigenvalues (Im λ > [`OSCILLATORY`]·|λ|) of A nearest σ,
/// nearest first: eigenvalues only, from one Krylov–Schur run on (A − σI)⁻¹ whose wanted
/// set leaves out real and heavily damped eigenvalues, so that a cluster of them nearer σ
/// (an aeroelastic model's lag states) need not converge. Fewer than `k` (none, perhaps)
/// when only those converge in `opts.max_restarts` restarts. For placing shifts, not for
/// eigenpairs: `opts.tol` may be loose.
pub fn oscillatory_near(
    a: &Linear,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
) -> Result<Vec<C64>> {
    opts.validate()?;
    let n = a.dim();
    check_count(k, n)?;
    let f = shifted_off_eigenvalues(a, sigma)?;
    let lam = |mu: C64| f.sigma() + C64::new(1.0, 0.0) / mu;
    let wanted = |mu: C64| {
        let l = lam(mu);
        l.im > OSCILLATORY * l.norm()
    };
    let want = Want {
        count: k,
        filter: &wanted,
        at_most: true,
    };
    let ritz = krylov_schur(&f_op(&f, false), &want, opts)?;
    Ok(ritz.into_iter().map(|(mu, _)| lam(mu)).collect())
}

/// An estimate of the modulus of A's eigenvalues nearest 0, 1/‖A⁻¹x‖ after six steps of
/// the power method on A⁻¹ (A − σ′I for the nudged σ′ where A is singular): the scale, not
/// a converged eigenvalue, which a cluster of near-equal slow eigenvalues would deny.
pub fn slowest_modulus(a: &Linear) -> Result<f64> {
    let f = shifted_off_eigenvalues(a, C64::new(0.0, 0.0))?;
    let mut x = start_vector(a.dim());
    let mut growth = 0.0;
    for _ in 0..6 {
        let before = norm(&x);
        f.solve(&mut x)?;
        let after = norm(&x);
        growth = after / before;
        x.iter_mut().for_each(|v| *v /= after);
    }
    if growth.is_finite() && growth > 0.0 {
        Ok(1.0 / growth)
    } else {
        Err(Error::NotFound(
            "the power method on the inverse of the linear part did not give a scale".into(),
        ))
    }
}

/// The left eigenvector of the converged right pair (λ, φ): three steps of
/// ψ ← (A − sI)⁻ᴴψ from the fixed start vector with s at λ ([`nudged`] off it), which
/// converge at the rate |λ − s|/|λ′ − s| ≈ 10⁻⁷|λ|/|λ′ − λ| even inside a cluster of
/// near-equal eigenvalues λ′. An error when the result is orthogonal to φ (a defective
/// or unconverged pair); `sigma` is the search's shift, for the message.
fn left_vector(a: &Linear, lambda: C64, phi: &[C64], sigma: C64) -> Result<Vec<C64>> {
    let f = a.shifted(nudged(lambda))?;
    let mut psi = start_vector(a.dim());
    for _ in 0..3 {
        f.solve_adjoint(&mut psi)?;
        let s = norm(&psi);
        psi.iter_mut().for_each(|x| *x /= s);
    }
    if dot_h(&psi, phi).norm() / norm(phi) > MATCH_OVERLAP {
        Ok(psi)
    } else {
        Err(Error::NotFound(format!(
            "no left eigenvector matches the right eigenvalue {lambda:.6} (σ = {sigma}): \
             inverse iteration on the adjoint found one orthogonal to it"
        )))
    }
}

fn f_op(f: &ShiftedLu, adjoint: bool) -> Inverse<'_> {
    Inverse { f, adjoint }
}

/// Refines each eigenvalue by its two-sided Rayleigh quotient, scales each pair, sorts.
fn finish(
    n: usize,
    pairs: Vec<(C64, Vec<C64>, Vec<C64>)>,
    opts: &ShiftInvertOptions,
) -> Result<Eigen> {
    let mut modes: Vec<(C64, Vec<C64>, Vec<C64>, f64)> = pairs
        .into_iter()
        .map(|(mut l, mut phi, mut psi)| {
            let real = l.im.abs() <= opts.real_tol * l.norm();
            if real {
                l.im = 0.0;
            }
            let ov = scale_pair(&mut phi, &mut psi, real);
            (l, phi, psi, ov)
        })
        .collect();
    if modes
        .iter()
        .any(|m| !(m.0.re.is_finite() && m.0.im.is_finite()))
    {
        return Err(Error::EigenFailed);
    }
    modes.sort_by(|x, y| {
        (y.0.re, y.0.im)
            .partial_cmp(&(x.0.re, x.0.im))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let k = modes.len();
    let right = Mat::<C64>::from_fn(n, k, |i, j| modes[j].1[i]);
    let left = Mat::<C64>::from_fn(n, k, |i, j| modes[j].2[i]);
    Ok(Eigen {
        values: modes.iter().map(|m| m.0).collect(),
        right,
        left,
        overlap: modes.iter().map(|m| m.3).collect(),
    })
}

/// The `k` eigenpairs of a model's Jacobian A(ū) nearest σ (see [`nearest_matrix`]).
pub fn nearest<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
) -> Result<Eigen> {
    let u = model.check_u(u)?;
    nearest_linear(&linear(model, u)?, k, sigma, opts)
}

/// The critical mode in a frequency band without the full spectrum: the complex eigenvalue
/// with the largest real part among those with ω_lo ≤ Im λ ≤ ω_hi, searched with `k`
/// eigenpairs nearest each of `shifts` shifts σ = iω spread evenly over the band. Returns
/// the decomposition from the shift that found it and the mode's index in it.
///
/// A mode of the band is found when it is among the `k` nearest some shift: take
/// `shifts`·`k` above the number of eigenvalues in the band's neighbourhood.
pub fn critical<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    band: (f64, f64),
    k: usize,
    shifts: usize,
    opts: &ShiftInvertOptions,
) -> Result<(Eigen, usize)> {
    let u = model.check_u(u)?;
    let (lo, hi) = band;
    if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
        return Err(Error::invalid(
            "band",
            format!("must be finite with 0 ≤ low ≤ high, got ({lo}, {hi})"),
        ));
    }
    if shifts == 0 {
        return Err(Error::invalid("shifts", "must be at least 1"));
    }
    let a = linear(model, u)?;
    let mut best: Option<(Eigen, usize)> = None;
    for s in 0..shifts {
        let w = if shifts == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * s as f64 / (shifts - 1) as f64
        };
        let e = nearest_linear(&a, k, C64::new(0.0, w), opts)?;
        let found = (0..e.values.len())
            .filter(|&j| e.values[j].im > 0.0 && (lo..=hi).contains(&e.values[j].im))
            .max_by(|&x, &y| e.values[x].re.total_cmp(&e.values[y].re));
        if let Some(j) = found {
            let better = match &best {
                None => true,
                Some((b, i)) => e.values[j].re > b.values[*i].re,
            };
            if better {
                best = Some((e, j));
            }
        }
    }
    best.ok_or_else(|| {
        Error::NotFound(format!(
            "no complex eigenvalue with imaginary part in [{lo}, {hi}] at u = {u}"
        ))
    })
}

/// One tracked eigenpair: λ, φ, ψ (ψᴴφ = 1) at ū.
#[derive(Debug, Clone)]
struct Tracked {
    u: f64,
    lambda: C64,
    phi: Vec<C64>,
    psi: Vec<C64>,
}

/// One step of two-sided inverse iteration with the shift σ of `f`: φ′ = (A − σI)⁻¹φ,
/// ψ′ = (A − σI)⁻ᴴψ, returned normalised, and the eigenvalue estimate σ + ψᴴφ′/ψ′ᴴφ′ —
/// the two-sided Rayleigh quotient of (A − σI)⁻¹ at (φ′, ψ), which never multiplies by A.
/// (ψᴴAφ amplifies the rounding in φ by ‖A‖: for the wing at N = 10⁴, ‖A‖ ≈ 10²⁰, it left
/// λ uncertain by 3·10⁻⁴|λ|; this estimate amplifies it by |λ − σ| only.) Falls back to
/// ψᴴAφ/ψᴴφ when ψ′ᴴφ′ vanishes.
fn inverse_step(f: &ShiftedLu, phi: &mut [C64], psi: &mut [C64]) -> Result<C64> {
    let old = psi.to_vec();
    f.solve(phi)?;
    f.solve_adjoint(psi)?;
    let l = f.sigma() + dot_h(&old, phi) / dot_h(psi, phi);
    let (np, nq) = (norm(phi), norm(psi));
    phi.iter_mut().for_each(|x| *x /= np);
    psi.iter_mut().for_each(|x| *x /= nq);
    if l.re.is_finite() && l.im.is_finite() {
        Ok(l)
    } else {
        Err(Error::NotFound(
            "the inverse-iteration estimate is not finite".into(),
        ))
    }
}

/// ‖b − a·c/|c|‖ for unit vectors a, b with c = aᴴb: how far b moved from a's direction.
fn vector_change(a: &[C64], b: &[C64]) -> f64 {
    let c = dot_h(a, b);
    let rot = if c.norm() > 0.0 {
        c / c.norm()
    } else {
        C64::new(1.0, 0.0)
    };
    a.iter()
        .zip(b)
        .map(|(x, y)| (y - x * rot).norm_sqr())
        .sum::<f64>()
        .sqrt()
}

/// Sweeps of [`inverse_iteration`] (two solves each) that keep a shift rather than
/// factorising at the current λ: a new LU is made only when the vectors, converging at the
/// current shift, would need more sweeps than this. A numeric LU of the wing costs about
/// 30 solves (15 sweeps); 4 leaves room for a rate that slows on the way.
const SWEEPS_PER_LU: f64 = 4.0;

/// The sweeps for a change falling from `moved` (the last sweep's) at the rate
/// `moved`/`before` (the sweep before's) to reach `target`: 0 when it is there, infinite
/// when it no longer falls.
fn sweeps_to(target: f64, moved: f64, before: f64) -> f64 {
    if moved <= target {
        0.0
    } else if moved >= before {
        f64::INFINITY
    } else {
        (target / moved).ln() / (moved / before).ln()
    }
}

/// Two-sided inverse iteration at ū from the shift σ (a prediction of λ) and the vectors of
/// a nearby ū: φ ← (A − sI)⁻¹φ, ψ ← (A − sI)⁻ᴴψ and λ from [`inverse_step`], two solves a
/// sweep, until λ settles. The shift s (that of `lu` when given, else σ) stays while that
/// converges fast (λ within 1 % and each change below a tenth of the last, or — λ's change
/// below 10⁻¹⁰(1 + |λ|) or s within 10⁻⁸(1 + |λ|) of it — φ's change due to reach 10⁻¹⁰ within
/// [`SWEEPS_PER_LU`] sweeps: a good prediction costs one LU); otherwise s ← λ, a
/// Rayleigh-quotient step (one numeric LU, the symbolic analysis kept; cubic convergence
/// near the eigenpair). Returns ψ scaled to ψᴴφ = 1.
fn inverse_iteration(
    a: &Linear,
    u: f64,
    sigma: C64,
    (mut phi, mut psi): (Vec<C64>, Vec<C64>),
    mut lu: Option<ShiftedLu>,
) -> Result<Tracked> {
    let mut lambda = sigma;
    let mut converged = false;
    let mut last = f64::INFINITY;
    let mut last_moved = f64::INFINITY;
    let mut refactor = lu.is_none();
    let mut factorisations = 0;
    for _ in 0..24 {
        // Whether this sweep's shift is the current estimate (a Rayleigh-quotient step).
        let fresh = refactor;
        if refactor {
            if factorisations == 12 {
                break;
            }
            factorisations += 1;
            let shifted = if let Some(g) = lu.as_mut() {
                g.reshift(lambda)
            } else {
                a.shifted(lambda).map(|g| lu = Some(g))
            };
            match shifted {
                Ok(()) => {}
                // λ is an eigenvalue to working precision: the vectors are converged.
                Err(Error::InvalidArgument { .. }) => {
                    converged = true;
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        let f = lu.as_ref().expect("factorised above");
        let before = phi.clone();
        let next = match inverse_step(f, &mut phi, &mut psi) {
            Ok(l) => l,
            Err(_) => {
                converged = true;
                break;
            }
        };
        // Converged: the change of λ below 10⁻¹³|λ|, or Rayleigh-quotient steps stalled (no
        // longer halving) below 10⁻⁴|λ|, at the rounding level of a stiff model's solves;
        // and φ settled too (λ, a two-sided quotient, converges twice as fast as the
        // vectors on a fixed shift): its change below 10⁻¹⁰ or no longer halving. Or φ's
        // change below 10⁻¹⁰ with λ's below 10⁻¹⁰|λ|, at any shift.
        let change = (next - lambda).norm();
        let scale = 1.0 + next.norm();
        let moved = vector_change(&before, &phi);
        let settled = moved <= 1e-10 || moved >= 0.5 * last_moved;
        // A new factorisation at λ pays only while the shift is poor. Once λ's changes are
        // rounding (`floor`) or the shift is within 10⁻⁸(1 + |λ|) of λ (`near`: each sweep then
        // shrinks φ's error by |λ − s|/gap, as a Rayleigh-quotient step would), the shift
        // stays unless φ's change, falling at this sweep's rate, needs more than
        // SWEEPS_PER_LU further sweeps to reach 10⁻¹⁰; right after a factorisation at
        // such a shift it stays for the next sweep in any case.
        let floor = change <= 1e-10 * scale;
        let near = (next - f.sigma()).norm() <= 1e-8 * scale;
        converged = (floor && moved <= 1e-10)
            || settled
                && (change <= 1e-13 * scale
                    || (fresh && change <= 1e-4 * scale && change >= 0.5 * last));
        refactor = if fresh && near {
            false
        } else if floor || near {
            !(sweeps_to(1e-10, moved, last_moved) <= SWEEPS_PER_LU)
        } else {
            change > 0.1 * last || change > 1e-2 * scale
        };
        last = change;
        last_moved = moved;
        lambda = next;
        if converged {
            break;
        }
    }
    if !converged {
        return Err(Error::NotFound(format!(
            "inverse iteration at u = {u} did not converge from the shift {sigma:.6}"
        )));
    }
    let c = dot_h(&psi, &phi);
    if c.norm() <= DEFECTIVE_OVERLAP {
        return Err(Error::DefectiveMode {
            lambda: format!("{lambda:.6}"),
            overlap: c.norm(),
        });
    }
    let s = (C64::new(1.0, 0.0) / c).conj();
    psi.iter_mut().for_each(|x| *x *= s);
    Ok(Tracked {
        u,
        lambda,
        phi,
        psi,
    })
}

/// The mode `m` followed from its ū to `u` (Jacobian `a`) from the first-order prediction
/// λ + (dλ/dū)Δū, or `None` when it is lost: no convergence, a real eigenvalue, or an
/// eigenvector turned by more than 60°.
fn follow(
    a: &Linear,
    m: &Tracked,
    dlambda: C64,
    u: f64,
    opts: &ShiftInvertOptions,
) -> Result<Option<Tracked>> {
    let predicted = m.lambda + dlambda * (u - m.u);
    match inverse_iteration(a, u, predicted, (m.phi.clone(), m.psi.clone()), None) {
        Ok(t)
            if t.lambda.im > opts.real_tol * t.lambda.norm()
                && dot_h(&m.phi, &t.phi).norm() >= 0.5 * norm(&m.phi) * norm(&t.phi) =>
        {
            Ok(Some(t))
        }
        Ok(_) | Err(Error::NotFound(_)) | Err(Error::DefectiveMode { .. }) => Ok(None),
        Err(e) => Err(e),
    }
}

/// The eigenpairs of `e` (at ū = `u`) with Im λ > 0, as modes to follow.
fn complex_members(e: &Eigen, u: f64) -> Result<Vec<Tracked>> {
    (0..e.values.len())
        .filter(|&j| e.values[j].im > 0.0)
        .map(|j| {
            Ok(Tracked {
                u,
                lambda: e.values[j],
                phi: e.phi(j)?,
                psi: e.psi(j)?,
            })
        })
        .collect()
}

/// The complex modes (Im λ > 0) among the `k` eigenpairs nearest σ at ū.
fn complex_modes<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    k: usize,
    sigma: C64,
    opts: &ShiftInvertOptions,
) -> Result<Vec<Tracked>> {
    let e = nearest_linear(&linear(model, u)?, k, sigma, opts)?;
    let modes = complex_members(&e, u)?;
    if modes.is_empty() {
        return Err(Error::NotFound(format!(
            "no complex eigenvalue among the {k} nearest {sigma} at u = {u}"
        )));
    }
    Ok(modes)
}

/// Index of the mode with the largest real part.
fn leading(modes: &[Tracked]) -> usize {
    (0..modes.len())
        .max_by(|&x, &y| modes[x].lambda.re.total_cmp(&modes[y].lambda.re))
        .unwrap_or(0)
}

/// The flutter (Hopf) point nearest `u0` within `range` = (ū_lo, ū_hi), by Newton iteration
/// on the real part of the critical eigenvalue, without full decompositions.
///
/// At `u0` the `k` eigenpairs nearest the shift `sigma` (a guess of the critical eigenvalue
/// there, say iω) are computed once by [`nearest`]; its complex members (Im λ > 0) are
/// the candidate modes, and the critical one is the candidate with the largest real part.
/// Every step moves ū by Newton's ū − Re λ / Re(dλ/dū) ([`crate::linalg::eigen::eigenvalue_derivative`]) and
/// follows each candidate to the new ū by two-sided Rayleigh-quotient iteration from its
/// first-order prediction (a few sparse factorisations and solves per mode, the shift
/// updated to the current λ); candidates that become real or are lost are dropped, so
/// the critical mode may change from step to step, as in coalescence flutter.
///
/// Until Re λ has changed sign the steps march towards the crossing (up from a stable
/// `u0`, down from an unstable one), a Newton step when it points that way within a reach
/// that doubles on each success and shrinks when every candidate is lost, else the reach.
/// Once it has, only the critical mode is followed, and Newton steps outside the bracket
/// of the sign change are replaced by bisection. Returns [`Error::NotFound`] when no
/// candidate crosses inside `range` or the modes cannot be followed.
pub fn flutter_near_shift<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    range: (f64, f64),
    sigma: C64,
    k: usize,
    opts: &ShiftInvertOptions,
) -> Result<Flutter> {
    opts.validate()?;
    check_range(model, range)?;
    let (u_lo, u_hi) = range;
    let u0 = model.check_u(u0)?;
    if !(u_lo..=u_hi).contains(&u0) {
        return Err(Error::invalid(
            "u0",
            format!("must lie in the range [{u_lo}, {u_hi}], got {u0}"),
        ));
    }
    let modes = complex_modes(model, u0, k, sigma, opts)?;
    march(model, modes, None, range, opts)
}

/// `Ok` for a range (ū_lo, ū_hi) of valid parameters with ū_lo < ū_hi.
fn check_range<M: Residual + ?Sized>(model: &M, range: (f64, f64)) -> Result<()> {
    let (u_lo, u_hi) = range;
    if !(u_lo.is_finite() && u_hi.is_finite() && u_lo < u_hi) || model.check_u(u_lo).is_err() {
        return Err(Error::invalid(
            "range",
            format!("must be valid parameters with low < high, got ({u_lo}, {u_hi})"),
        ));
    }
    Ok(())
}

/// The first flutter point above ū_lo of the modes near given frequencies: as [`flutter_near_shift`]
/// from ū₀ = ū_lo, with as candidates the complex modes found by inverse iteration from the
/// shifts iω for ω in `frequencies`. The march upwards follows all of them, so the
/// crossing found is that of the largest real part among them, whichever mode that is.
pub fn flutter_near<M: Residual + ?Sized>(
    model: &M,
    range: (f64, f64),
    frequencies: &[f64],
    opts: &ShiftInvertOptions,
) -> Result<Flutter> {
    opts.validate()?;
    check_range(model, range)?;
    let linear_lo = linear(model, model.check_u(range.0)?)?;
    flutter_near_on(model, range, frequencies, linear_lo, opts)
}

/// [`flutter_near`] with the linear part at ū_lo already formed (as the search for the
/// frequencies formed it).
pub(crate) fn flutter_near_on<M: Residual + ?Sized>(
    model: &M,
    range: (f64, f64),
    frequencies: &[f64],
    linear_lo: Linear,
    opts: &ShiftInvertOptions,
) -> Result<Flutter> {
    opts.validate()?;
    check_range(model, range)?;
    let modes = modes_near(&linear_lo, model.check_u(range.0)?, frequencies, opts)?;
    if modes.is_empty() {
        return Err(Error::NotFound(format!(
            "no complex eigenvalue found near the frequencies {frequencies:?} at u = {}",
            range.0
        )));
    }
    march(model, modes, Some(linear_lo), range, opts)
}

/// Inverse iterations from the shifts iω/(A − iωI)⁻¹ applied four times to a fixed start
/// vector (and its adjoint to the left one), then two-sided Rayleigh-quotient iteration:
/// the eigenpair nearest each shift, when the nearest is well separated from the next (as
/// an aeroelastic model's low modes are from each other and from its lag eigenvalues, whose
/// near-repeated clusters defeat a Krylov method asked for all eigenvalues nearest a
/// shift). Returns the distinct complex modes found (Im λ > 0) of the linear part `a` at ū.
fn modes_near(
    a: &Linear,
    u: f64,
    frequencies: &[f64],
    opts: &ShiftInvertOptions,
) -> Result<Vec<Tracked>> {
    if let Some(w) = frequencies.iter().find(|w| !w.is_finite()) {
        return Err(Error::invalid(
            "frequencies",
            format!("must be finite, has {w}"),
        ));
    }
    a.analyse()?;
    let n = a.dim();
    // The shifts in parallel, each with its own factorisation; then the distinct modes in
    // the order of the frequencies.
    let converged: Vec<Option<Tracked>> = frequencies
        .par_iter()
        .map(|&w| {
            let f = shifted_off_eigenvalues(a, C64::new(0.0, w))?;
            let (mut phi, mut psi) = (start_vector(n), start_vector(n));
            let mut guess = f.sigma();
            for _ in 0..4 {
                guess = inverse_step(&f, &mut phi, &mut psi)?;
            }
            match inverse_iteration(a, u, guess, (phi, psi), Some(f)) {
                Ok(t) => Ok(Some(t)),
                Err(Error::NotFound(_)) | Err(Error::DefectiveMode { .. }) => Ok(None),
                Err(e) => Err(e),
            }
        })
        .collect::<Result<_>>()?;
    let mut found: Vec<Tracked> = Vec::new();
    for t in converged.into_iter().flatten() {
        let l = t.lambda;
        let new = found.iter().all(|m| !same_mode(m, &t));
        if l.im > opts.real_tol * l.norm() && new {
            found.push(t);
        }
    }
    Ok(found)
}

/// Whether two converged pairs are one mode: equal eigenvalues, or close ones (within
/// 1e-3 relative, where a large model's rounding can leave the same mode) whose vectors
/// are not biorthogonal: |ψ_aᴴφ_b| is at least half of |ψ_aᴴφ_a| relative to the norms
/// (distinct modes have ψ_aᴴφ_b = 0 up to the rounding defect).
fn same_mode(a: &Tracked, b: &Tracked) -> bool {
    let d = (a.lambda - b.lambda).norm();
    let scale = 1.0 + b.lambda.norm();
    if d <= 1e-8 * scale {
        return true;
    }
    if d > 1e-3 * scale {
        return false;
    }
    let dot = |x: &[C64], y: &[C64]| -> f64 {
        x.iter()
            .zip(y)
            .map(|(p, q)| p.conj() * q)
            .sum::<C64>()
            .norm()
    };
    let norm = |x: &[C64]| x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    let (na, nb) = (norm(&a.psi) * norm(&a.phi), norm(&a.psi) * norm(&b.phi));
    na > 0.0 && nb > 0.0 && dot(&a.psi, &b.phi) / nb >= 0.5 * dot(&a.psi, &a.phi) / na
}

/// The `k` complex eigenpairs (Im λ > 0) of largest real part among those inverse iteration
/// finds from the shifts iω, ω in `frequencies`; scaled and sorted as in
/// [`crate::linalg::eigen::decompose`]. The rightmost eigenvalues when they belong to modes near
/// those frequencies, as an aeroelastic model's low modes do below and near flutter.
pub fn rightmost_near<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    k: usize,
    frequencies: &[f64],
    opts: &ShiftInvertOptions,
) -> Result<Eigen> {
    opts.validate()?;
    let n = model.dim();
    check_count(k, n)?;
    let u = model.check_u(u)?;
    let modes = modes_near(&linear(model, u)?, u, frequencies, opts)?;
    if modes.len() < k {
        return Err(Error::NotFound(format!(
            "only {} complex modes found near the frequencies {frequencies:?}, fewer than k = {k}",
            modes.len()
        )));
    }
    let e = finish(
        n,
        modes
            .into_iter()
            .map(|m| (m.lambda, m.phi, m.psi))
            .collect(),
        opts,
    )?;
    let keep = &ties_by_frequency(&e.values)[..k];
    Ok(Eigen {
        values: keep.iter().map(|&j| e.values[j]).collect(),
        right: Mat::from_fn(n, k, |i, c| e.right[(i, keep[c])]),
        left: Mat::from_fn(n, k, |i, c| e.left[(i, keep[c])]),
        overlap: keep.iter().map(|&j| e.overlap[j]).collect(),
    })
}

/// The indices of `values` (sorted by decreasing real part) with each run of real parts
/// equal to within 10⁻⁹ of the largest |λ| ordered by frequency, lowest first: modes of
/// equal damping (a panel's structural modes, damped alike) are ranked by how near they
/// are to the low modes that flutter rather than by rounding.
fn ties_by_frequency(values: &[C64]) -> Vec<usize> {
    let tol = 1e-9 * values.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let mut order: Vec<usize> = Vec::with_capacity(values.len());
    let mut start = 0;
    while start < values.len() {
        let head = values[start].re;
        let mut end = start + 1;
        while end < values.len() && head - values[end].re <= tol {
            end += 1;
        }
        let mut run: Vec<usize> = (start..end).collect();
        run.sort_by(|&a, &b| values[a].im.total_cmp(&values[b].im));
        order.extend(run);
        start = end;
    }
    order
}

/// The flutter point nearest `u` within `range` from the eigenpairs `modes` at `u` (as
/// [`flutter_near_shift`], without the search for candidates): the march and Newton iteration on the
/// real part of the one of largest real part.
pub fn flutter_from<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    modes: &Eigen,
    range: (f64, f64),
    opts: &ShiftInvertOptions,
) -> Result<Flutter> {
    opts.validate()?;
    check_range(model, range)?;
    let tracked = complex_members(modes, u)?;
    if tracked.is_empty() {
        return Err(Error::NotFound(format!("no complex mode given at u = {u}")));
    }
    march(model, tracked, None, range, opts)
}

/// The last ū with Re λ < 0 and the last with Re λ ≥ 0 of the critical mode.
#[derive(Default)]
struct Bracket {
    neg: Option<f64>,
    pos: Option<f64>,
}

impl Bracket {
    fn record(&mut self, u: f64, re: f64) {
        if re < 0.0 {
            self.neg = Some(u);
        } else {
            self.pos = Some(u);
        }
    }

    /// The interval once both signs have been seen.
    fn interval(&self) -> Option<(f64, f64)> {
        match (self.neg, self.pos) {
            (Some(a), Some(b)) => Some((a.min(b), a.max(b))),
            _ => None,
        }
    }

    fn width(&self) -> f64 {
        self.interval().map_or(f64::INFINITY, |(a, b)| b - a)
    }
}

/// The bracketed iterate of smallest |Re λ|, and the steps since |Re λ| last fell tenfold.
/// Inside the bracket and below 10⁻⁶|λ|, Newton makes Re λ fall tenfold a step until it
/// reaches the rounding of the solves (about 10⁻¹⁰|λ| for the wing at N = 3000); three
/// steps without that end the iteration at the best iterate, rather than bisecting
/// rounding noise.
#[derive(Default)]
struct Stalls {
    best: Option<Flutter>,
    count: usize,
}

impl Stalls {
    /// Records the bracketed iterate λ at ū; the best iterate once the iteration stalls.
    fn record(&mut self, u: f64, l: C64) -> Option<Flutter> {
        let last = self
            .best
            .as_ref()
            .map_or(f64::INFINITY, |b| b.lambda.re.abs());
        let small = l.re.abs() <= 1e-6 * l.norm();
        self.count = if small && l.re.abs() > 0.1 * last {
            self.count + 1
        } else {
            0
        };
        if l.re.abs() < last {
            self.best = Some(Flutter {
                u,
                frequency: l.im,
                lambda: l,
            });
        }
        if self.count >= 3 {
            self.best
        } else {
            None
        }
    }
}

/// The next ū of the march from `u`, where Newton's step on Re λ gives `newton`: inside the
/// bracket Newton's, or the midpoint where Newton leaves it; before a bracket Newton's if it
/// moves on (`up`: towards larger ū) by less than `reach`, else `reach` on, within `range`.
fn next_u(
    u: f64,
    newton: f64,
    bracket: Option<(f64, f64)>,
    up: bool,
    reach: f64,
    (u_lo, u_hi): (f64, f64),
) -> f64 {
    match bracket {
        Some((a, b)) if newton.is_finite() && newton > a && newton < b => newton,
        Some((a, b)) => 0.5 * (a + b),
        None => {
            let far = if up {
                (u + reach).min(u_hi)
            } else {
                (u - reach).max(u_lo)
            };
            let ahead = if up { newton > u } else { newton < u };
            if newton.is_finite() && ahead && (newton - u).abs() < (far - u).abs() {
                newton
            } else {
                far
            }
        }
    }
}

/// The march and Newton iteration of [`flutter_near_shift`] from the candidate modes at one ū.
fn march<M: Residual + ?Sized>(
    model: &M,
    mut modes: Vec<Tracked>,
    mut previous: Option<Linear>,
    range: (f64, f64),
    opts: &ShiftInvertOptions,
) -> Result<Flutter> {
    let (u_lo, u_hi) = range;
    let mut c = leading(&modes);
    let up = modes[c].lambda.re < 0.0;
    let mut bracket = Bracket::default();
    bracket.record(modes[c].u, modes[c].lambda.re);
    let mut reach = 0.05 * (u_hi - u_lo);
    // `previous`: the last ū's linear part, whose analysis the next ū's factorisations reuse.
    let mut stalls = Stalls::default();
    for _ in 0..opts.max_newton {
        let u = modes[c].u;
        let derivs = mode_slopes(model, u, &modes)?;
        let newton = u - modes[c].lambda.re / derivs[c].re;
        let interval = bracket.interval();
        let mut next = next_u(u, newton, interval, up, reach, range);
        // Inside the bracket the critical mode alone, before it every mode.
        let followed: Vec<Tracked> = if interval.is_some() {
            follow_critical(
                model,
                &modes[c],
                derivs[c],
                &mut next,
                &mut previous,
                range,
                opts,
            )?
        } else {
            follow_each(model, &modes, &derivs, next, &mut previous, opts)?
        };
        if followed.is_empty() {
            if interval.is_none() && (next - u).abs() > 1e-6 * (u_hi - u_lo) {
                reach = 0.25 * (next - u).abs();
                continue;
            }
            return Err(Error::NotFound(format!(
                "the critical mode could not be followed from u = {u} to {next}"
            )));
        }
        modes = followed;
        c = leading(&modes);
        let l = modes[c].lambda;
        bracket.record(next, l.re);
        if interval.is_none() {
            reach *= 2.0;
            check_range_end(&bracket, up, next, range, l)?;
        }
        let width = bracket.width();
        if width.is_finite() {
            if let Some(best) = stalls.record(next, l) {
                return Ok(best);
            }
        }
        if let Some(flutter) = converged_flutter(u, next, l, width, opts)? {
            return Ok(flutter);
        }
    }
    Err(Error::NotFound(format!(
        "the flutter point did not converge in {} Newton steps",
        opts.max_newton
    )))
}

/// The linear part A(ū) at `u`, taking over the sparsity analysis of `previous` (the last
/// ū's, [`Linear::share_analysis`]) and analysed.
fn linear_at<M: Residual + ?Sized>(model: &M, u: f64, previous: Option<&Linear>) -> Result<Linear> {
    let a = linear(model, u)?;
    if let Some(p) = previous {
        a.share_analysis(p);
    }
    a.analyse()?;
    Ok(a)
}

/// The derivatives dλ/dū at `u` of the eigenvalues of `modes` from their right and left
/// eigenvectors (φ, ψ), one batch of residuals for all of them.
fn mode_slopes<M: Residual + ?Sized>(model: &M, u: f64, modes: &[Tracked]) -> Result<Vec<C64>> {
    let pairs: Vec<(&[C64], &[C64])> = modes
        .iter()
        .map(|m| (m.phi.as_slice(), m.psi.as_slice()))
        .collect();
    crate::linalg::eigen::eigenvalue_derivatives(model, u, &pairs)
}

/// A step of the march inside the bracket: the critical mode `mode` (dλ/dū = `slope`) alone
/// followed from its ū to `next`, the step halved towards ū (next ← ū + ½(next − ū)) while
/// the mode is lost (a long Newton or bisection step past a strongly curved branch), down
/// to 10⁻⁶ of the range. Returns the followed mode (empty if lost); `next` becomes the ū
/// last tried and `previous` the last linear part formed.
fn follow_critical<M: Residual + ?Sized>(
    model: &M,
    mode: &Tracked,
    slope: C64,
    next: &mut f64,
    previous: &mut Option<Linear>,
    (u_lo, u_hi): (f64, f64),
    opts: &ShiftInvertOptions,
) -> Result<Vec<Tracked>> {
    let u = mode.u;
    loop {
        let a = linear_at(model, *next, previous.as_ref())?;
        let f = follow(&a, mode, slope, *next, opts)?;
        *previous = Some(a);
        if f.is_some() || (*next - u).abs() <= 1e-6 * (u_hi - u_lo) {
            return Ok(f.into_iter().collect());
        }
        *next = u + 0.5 * (*next - u);
    }
}

/// Before a bracket, after the step to `next` with the critical eigenvalue `l` there: an
/// error once the march has reached the end of `range` it moves towards (ū_hi when `up`)
/// with Re λ still of one sign (no bracket yet).
fn check_range_end(
    bracket: &Bracket,
    up: bool,
    next: f64,
    (u_lo, u_hi): (f64, f64),
    l: C64,
) -> Result<()> {
    let at_end = if up { next >= u_hi } else { next <= u_lo };
    if at_end && bracket.interval().is_none() {
        return Err(Error::NotFound(format!(
            "no flutter point in [{u_lo}, {u_hi}]: the critical eigenvalue is {l:.6} at u = {next}"
        )));
    }
    Ok(())
}

/// A step of the march before a bracket: every mode of `modes` (dλ/dū in `slopes`)
/// followed to `next` in parallel with one linear part there, which becomes `previous`;
/// the modes not lost.
fn follow_each<M: Residual + ?Sized>(
    model: &M,
    modes: &[Tracked],
    slopes: &[C64],
    next: f64,
    previous: &mut Option<Linear>,
    opts: &ShiftInvertOptions,
) -> Result<Vec<Tracked>> {
    let a = linear_at(model, next, previous.as_ref())?;
    let v: Vec<Option<Tracked>> = modes
        .par_iter()
        .zip(slopes)
        .map(|(m, d)| follow(&a, m, *d, next, opts))
        .collect::<Result<_>>()?;
    *previous = Some(a);
    Ok(v.into_iter().flatten().collect())
}

/// The march's convergence test after the step from `u` to `next` with the critical
/// eigenvalue `l` there: converged when |next − u| ≤ `u_tol`·|next| or the bracket's
/// `width` ≤ `u_tol`·|next|; without a bracket (infinite width) only if |Re λ| ≤ 10⁻¹⁰|λ|,
/// else an error (a minimum of Re λ). `None` while not converged.
fn converged_flutter(
    u: f64,
    next: f64,
    l: C64,
    width: f64,
    opts: &ShiftInvertOptions,
) -> Result<Option<Flutter>> {
    if (next - u).abs() <= opts.u_tol * next.abs() || width <= opts.u_tol * next.abs() {
        // Newton may converge from one side: a zero of Re λ to rounding is a crossing.
        if width.is_infinite() && l.re.abs() > 1e-10 * l.norm() {
            return Err(Error::NotFound(format!(
                "Re λ has a minimum {:.3e} without crossing zero near u = {next}",
                l.re
            )));
        }
        return Ok(Some(Flutter {
            u: next,
            frequency: l.im,
            lambda: l,
        }));
    }
    Ok(None)
}

/// The modes of `start` (eigenpairs at `us[0]`, each with Im λ > 0) followed over `us`: one row of
/// eigenvalues per ū, one column per mode. Each step predicts λ + (dλ/dū)Δū from the
/// eigenvalue derivatives (one batch of residuals for all modes) and follows each mode by
/// two-sided Rayleigh-quotient iteration; a step that loses a mode (no
/// convergence, an eigenvector turned by more than 60°, the pair become real) is halved,
/// down to 1/2⁸ of its length. Cost per ū: one sparse analysis shared by all modes and a
/// few numeric LUs per mode — O(nnz(L + U)), no decomposition of the spectrum.
pub fn trace<M: Residual + ?Sized>(
    model: &M,
    us: &[f64],
    start: &Eigen,
    opts: &ShiftInvertOptions,
) -> Result<Vec<Vec<C64>>> {
    opts.validate()?;
    let Some(&u0) = us.first() else {
        return Ok(Vec::new());
    };
    let mut modes = complex_members(start, u0)?;
    if modes.len() != start.values.len() {
        return Err(Error::invalid(
            "start",
            "every mode to trace must be complex (Im λ > 0)",
        ));
    }
    let mut rows = vec![start.values.clone()];
    let mut previous: Option<Linear> = None;
    for (i, &u) in us.iter().enumerate().skip(1) {
        let u = model.check_u(u).map_err(|_| {
            Error::invalid(
                "us",
                format!("entry {i} must be a valid parameter, got {u}"),
            )
        })?;
        modes = follow_all(model, modes, u, &mut previous, TRACE_HALVINGS, opts)?;
        rows.push(modes.iter().map(|m| m.lambda).collect());
    }
    Ok(rows)
}

/// Halvings of a step of [`trace`] before a mode counts as lost.
pub const TRACE_HALVINGS: usize = 8;

/// Every mode of `modes` (all at one ū) followed to `u`, halving the step while one is lost.
fn follow_all<M: Residual + ?Sized>(
    model: &M,
    modes: Vec<Tracked>,
    u: f64,
    previous: &mut Option<Linear>,
    halvings: usize,
    opts: &ShiftInvertOptions,
) -> Result<Vec<Tracked>> {
    let from = modes.first().map_or(u, |m| m.u);
    let slopes = mode_slopes(model, from, &modes)?;
    let a = linear_at(model, u, previous.as_ref())?;
    let mut followed: Vec<Option<Tracked>> = modes
        .par_iter()
        .zip(slopes.par_iter())
        .map(|(m, &d)| follow(&a, m, d, u, opts))
        .collect::<Result<_>>()?;
    *previous = Some(a);
    // Two columns that reach one mode (two modes meeting, as at a coalescence flutter)
    // would trace it twice and lose the other: the later one counts as lost.
    let mut merged = None;
    for j in 1..followed.len() {
        let same = (0..j).find(|&i| match (&followed[i], &followed[j]) {
            (Some(a), Some(b)) => same_mode(a, b),
            _ => false,
        });
        if let Some(i) = same {
            followed[j] = None;
            merged.get_or_insert((i, j));
        }
    }
    if followed.iter().all(Option::is_some) {
        return Ok(followed.into_iter().flatten().collect());
    }
    let lost = followed.iter().position(Option::is_none).unwrap_or(0);
    if halvings == 0 {
        return Err(Error::NotFound(match merged {
            Some((i, j)) => format!(
                "the modes at λ = {:.6} and {:.6} (u = {from}) reach the same eigenvalue on \
                 the way to u = {u} (two modes meeting, as at a coalescence flutter): give \
                 `us` a finer spacing there, or trace them from beyond the meeting",
                modes[i].lambda, modes[j].lambda
            ),
            None => format!(
                "the mode at λ = {:.6} (u = {from}) was lost on the way to u = {u}: give `us` \
                 a finer spacing there (where two modes meet, as at a coalescence flutter, \
                 no spacing follows them through)",
                modes[lost].lambda
            ),
        }));
    }
    let mid = 0.5 * (from + u);
    let half = follow_all(model, modes, mid, previous, halvings - 1, opts)?;
    follow_all(model, half, u, previous, halvings - 1, opts)
}

#[cfg(test)]
mod tests {
    use super::{e_entries, sweeps_to, Shape};
    use faer::sparse::{SparseColMat, Triplet};
    use num_complex::Complex64 as C64;

    fn sparse(n: usize, entries: &[(usize, usize)]) -> SparseColMat<usize, f64> {
        let t: Vec<_> = entries
            .iter()
            .map(|&(i, j)| Triplet::new(i, j, 1.0))
            .collect();
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    /// A linear part with the model's store takes the kept analysis (the same shape, not a
    /// new one) when its pattern is the same, and a new one, which it keeps, when not; a
    /// busy store is passed by, never waited for.
    #[test]
    fn a_linear_part_takes_the_kept_analysis_of_its_pattern() {
        use super::{AnalysisCache, Linear};
        let cache = AnalysisCache::default();
        let a = || sparse(3, &[(0, 0), (1, 0), (1, 1), (2, 2)]);
        let first = Linear::matrix(a()).unwrap().with_cache(Some(cache.clone()));
        first.analyse().unwrap();
        let second = Linear::matrix(a()).unwrap().with_cache(Some(cache.clone()));
        second.analyse().unwrap();
        let (x, y) = (first.shape.get().unwrap(), second.shape.get().unwrap());
        assert!(std::sync::Arc::ptr_eq(x, y));
        let other = Linear::matrix(sparse(3, &[(0, 0), (1, 1), (2, 1), (2, 2)]))
            .unwrap()
            .with_cache(Some(cache.clone()));
        other.analyse().unwrap();
        let z = other.shape.get().unwrap();
        assert!(!std::sync::Arc::ptr_eq(x, z));
        assert!(std::sync::Arc::ptr_eq(
            &cache
                .fitting((*other.a).as_ref(), &e_entries(3, None))
                .unwrap(),
            z
        ));
        // A busy store (held, as a lock left held in a forked child would be) is passed by:
        // the analysis is made afresh, not kept, and the call returns.
        let held = cache.0.lock().unwrap();
        let busy = Linear::matrix(sparse(3, &[(0, 0), (1, 1), (2, 1), (2, 2)]))
            .unwrap()
            .with_cache(Some(cache.clone()));
        busy.analyse().unwrap();
        assert!(!std::sync::Arc::ptr_eq(z, busy.shape.get().unwrap()));
        assert!(cache.is_empty());
        drop(held);
        assert!(!cache.is_empty());
        let kept = cache
            .fitting((*other.a).as_ref(), &e_entries(3, None))
            .unwrap();
        assert!(std::sync::Arc::ptr_eq(&kept, z));
    }

    /// A matrix with room left in its columns (entries in storage that are not its values)
    /// factors as its compressed copy does: Â's values are read column by column.
    #[test]
    fn a_matrix_with_room_in_its_columns_factors_as_its_compressed_copy() {
        use super::ShiftedLu;
        use faer::sparse::SymbolicSparseColMat;
        // [[2, 1, 0], [1, 3, 0], [0, 0, 4]] with a free slot after each column, holding a
        // NaN that is no entry of the matrix (so neither read nor refused).
        let s = SymbolicSparseColMat::new_checked(
            3,
            3,
            vec![0, 3, 6, 8],
            Some(vec![2, 2, 1]),
            vec![0, 1, 0, 0, 1, 0, 2, 0],
        );
        let nan = f64::NAN;
        let roomy = SparseColMat::new(s, vec![2.0, 1.0, nan, 1.0, 3.0, nan, 4.0, nan]);
        let t = [
            (0, 0, 2.0),
            (1, 0, 1.0),
            (0, 1, 1.0),
            (1, 1, 3.0),
            (2, 2, 4.0),
        ];
        let t: Vec<_> = t.iter().map(|&(i, j, v)| Triplet::new(i, j, v)).collect();
        let tight = SparseColMat::try_new_from_triplets(3, 3, &t).unwrap();
        let sigma = C64::new(0.5, 0.25);
        let solve = |a: &SparseColMat<usize, f64>| {
            let mut x = vec![C64::new(1.0, 0.0), C64::new(-2.0, 0.5), C64::new(0.0, 1.0)];
            ShiftedLu::new(a.as_ref(), sigma)
                .unwrap()
                .solve(&mut x)
                .unwrap();
            x
        };
        assert_eq!(solve(&roomy), solve(&tight));
        // As E of a descriptor pair, the same: (Â − σE)⁻¹E x for Â = E = the matrix.
        let pencil = |e: &SparseColMat<usize, f64>| {
            let mut x = vec![C64::new(1.0, 0.0), C64::new(-2.0, 0.5), C64::new(0.0, 1.0)];
            super::Linear::descriptor(e.clone(), tight.clone())
                .unwrap()
                .shifted(sigma)
                .unwrap()
                .solve(&mut x)
                .unwrap();
            x
        };
        assert_eq!(pencil(&roomy), pencil(&tight));
    }

    /// A kept shape serves Â and E of the pattern it was made from, and refuses Â with
    /// fewer entries, an entry elsewhere or another size, and E's entries elsewhere.
    #[test]
    fn a_kept_shape_fits_only_the_pattern_it_was_made_from() {
        let a = sparse(3, &[(0, 0), (1, 0), (0, 1), (2, 2)]);
        let e = sparse(3, &[(0, 0), (1, 1), (2, 2)]);
        let ee = e_entries(3, Some(&std::sync::Arc::new(e)));
        let shape = Shape::new(a.as_ref(), &ee).unwrap();
        assert!(shape.fits(a.as_ref(), &ee));
        let identity = e_entries(3, None);
        assert!(
            shape.fits(a.as_ref(), &identity),
            "E = I: the same diagonal entries"
        );
        let part = sparse(3, &[(1, 0), (2, 2)]);
        assert!(!shape.fits(part.as_ref(), &ee));
        let other = sparse(3, &[(0, 0), (2, 0), (0, 1), (2, 2)]);
        assert!(!shape.fits(other.as_ref(), &ee));
        let bigger = sparse(4, &[(0, 0), (1, 0), (0, 1), (2, 2)]);
        assert!(!shape.fits(bigger.as_ref(), &e_entries(4, None)));
        let moved_e = vec![(0, 0), (2, 1), (2, 2)];
        assert!(!shape.fits(a.as_ref(), &moved_e));
    }

    /// A change falling tenfold a sweep from 10⁻⁶ needs four sweeps to reach 10⁻¹⁰ (by
    /// hand: 10⁻⁶·10⁻⁴ = 10⁻¹⁰); one already there needs none; one that no longer falls
    /// never gets there.
    #[test]
    fn sweeps_to_counts_the_sweeps_at_the_last_rate() {
        assert!((sweeps_to(1e-10, 1e-6, 1e-5) - 4.0).abs() < 1e-12);
        assert!((sweeps_to(1e-10, 1e-8, 1e-6) - 1.0).abs() < 1e-12);
        assert_eq!(sweeps_to(1e-10, 1e-11, 1e-9), 0.0);
        assert_eq!(sweeps_to(1e-10, 1e-8, 1e-8), f64::INFINITY);
        // The first sweep has no rate yet (the change before it is infinite): 0, the
        // shift kept for a second sweep, as a tenfold fall would keep it.
        assert_eq!(sweeps_to(1e-10, 1e-8, f64::INFINITY), 0.0);
    }
}
