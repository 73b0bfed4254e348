//! The full-order model Ẇ = R(W, Θ) (Eq. 1) as a trait, and the forced system that the
//! integrator runs.
//!
//! Any model plugs into lcorom by implementing [`Residual`]. Only [`Residual::dim`] and
//! [`Residual::residual`] are required: the eigen-analysis falls back to a finite-difference
//! Jacobian and the reduced-order model to matrix-free finite-difference forms. A model that
//! knows its linear part (a dense or sparse Jacobian, a descriptor pair, or only the
//! sparsity pattern, from which lcorom differences a sparse Jacobian in a few batched
//! evaluations) says so in [`Residual::linear_part`]; one that knows its derivative forms
//! analytically overrides [`Residual::form`].

use crate::error::{finite_vector, Error, Result};
pub use crate::linalg::fd_jacobian::Pattern;
use crate::models::gust::Gust;
use faer::sparse::SparseColMat;
use faer::Mat;
use num_complex::Complex64 as C64;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The system parameters Θ = (ū, W_g): reduced velocity and gust velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theta {
    /// Reduced velocity ū = U/(b ω_α).
    pub u: f64,
    /// Gust velocity W_g (fraction of the free-stream speed).
    pub wg: f64,
}

impl Theta {
    /// Names of the parameters, in the order of the fields.
    pub const NAMES: [&'static str; 2] = ["u", "wg"];

    /// Θ at reduced velocity `u` without gust.
    pub fn at(u: f64) -> Self {
        Theta { u, wg: 0.0 }
    }
}

/// One decaying term of the initial-condition forcing,
/// b_a(τ) = Σ_k exp(−rate_k τ) · direction_k · (weights_k · W(0)).
///
/// Unsteady aerodynamics with an indicial (Wagner) formulation leave such terms in the
/// residual when the motion starts from a non-zero state (Eq. 41).
#[derive(Debug, Clone, PartialEq)]
pub struct DecayingForcing {
    /// Decay rate (1/time).
    pub rate: f64,
    /// Linear functional of the initial state.
    pub weights: Vec<f64>,
    /// Residual direction the forcing acts along.
    pub direction: Vec<f64>,
}

/// A named linear output of the state, y = Σ c_i W_i (for example a tip deflection or the
/// aerofoil's pitch): amplitudes and branches can be asked of it by name, and a reduced
/// model evaluates it as y = 2 Re(Σ_j (c·φ_j) z_j) without reconstructing W.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Name of the output.
    pub name: String,
    /// Sparse weights (state index, c_i).
    pub weights: Vec<(usize, f64)>,
}

impl Output {
    /// The output that is state `index` itself.
    pub fn state(name: impl Into<String>, index: usize) -> Self {
        Output {
            name: name.into(),
            weights: vec![(index, 1.0)],
        }
    }

    /// y = c·w.
    pub fn eval(&self, w: &[f64]) -> f64 {
        self.weights.iter().map(|&(i, c)| c * w[i]).sum()
    }
}

/// A full-order model Ẇ = R(W, Θ) + b_a(τ; W(0)) about the equilibrium W₀ = 0.
///
/// The state is expressed as an increment from the equilibrium, so `residual(0, Θ₀)` = 0.
/// Only [`Residual::dim`] and [`Residual::residual`] are required. A residual may fail
/// (a solver that does not converge, an exception in a user's code): the error reaches
/// the caller as [`Error::Residual`], with the evaluation it came from.
pub trait Residual: Sync {
    /// Number of states n.
    fn dim(&self) -> usize;

    /// Names of the states (for reports and plots).
    fn state_names(&self) -> Vec<String> {
        (0..self.dim()).map(|i| format!("w{i}")).collect()
    }

    /// A one-line description of the model and its parameters (recorded with a reduced
    /// model built from it).
    fn description(&self) -> String {
        format!("model with {} states", self.dim())
    }

    /// Name of the bifurcation parameter ū (with its unit where it has one).
    fn parameter_name(&self) -> String {
        "u".into()
    }

    /// Named linear outputs besides the states; none by default.
    fn outputs(&self) -> Vec<Output> {
        Vec::new()
    }

    /// Writes R(W, Θ) into `out` (length n).
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()>;

    /// R at k points at once: `w` holds the states point-major (k·n), `theta` the k
    /// parameter values, `out` receives k·n values. A model that is cheaper called once per
    /// batch (vectorised, remote) overrides this; the default loops over
    /// [`Residual::residual`]. A failure names the point (its index within the batch).
    fn residual_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        let n = self.dim();
        for (i, th) in theta.iter().enumerate() {
            self.residual(&w[i * n..(i + 1) * n], *th, &mut out[i * n..(i + 1) * n])
                .map_err(|e| e.at_evaluation(i))?;
        }
        Ok(())
    }

    /// The Jacobian-vector product ∂R/∂W(W, Θ)·v at any state, into `out`. The default is
    /// a central difference with step h = √ε·(1 + ‖W‖∞)/‖v‖∞ (two residuals). The step
    /// that balances truncation O(h²|R'''|) against rounding O(ε|R|/h) is ε^(1/3) only where
    /// |R'''| ~ |R| on the scale 1 + ‖W‖∞; on the aerofoil's orbits, whose aerodynamic lag
    /// states are large, ε^(1/3) is the worse step (the shooting's trivial multiplier is
    /// off by 2e-6 instead of under 1e-6), so √ε stays.
    fn jvp(&self, w: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        let vn = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if vn == 0.0 {
            out.iter_mut().for_each(|o| *o = 0.0);
            return Ok(());
        }
        let wn = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let h = crate::linalg::fd_jacobian::CENTRAL_STEP * (1.0 + wn) / vn;
        let wp: Vec<f64> = w.iter().zip(v).map(|(a, b)| a + h * b).collect();
        let wm: Vec<f64> = w.iter().zip(v).map(|(a, b)| a - h * b).collect();
        let mut rm = vec![0.0; out.len()];
        self.residual(&wp, theta, out)?;
        self.residual(&wm, theta, &mut rm)?;
        out.iter_mut()
            .zip(&rm)
            .for_each(|(o, m)| *o = (*o - m) / (2.0 * h));
        Ok(())
    }

    /// Whether ū must be positive (a reduced velocity); a model whose parameter may take
    /// any finite value (a general bifurcation parameter) returns `false`.
    fn positive_u(&self) -> bool {
        true
    }

    /// Checks that `u` is a parameter value the model accepts.
    fn check_u(&self, u: f64) -> Result<f64> {
        check_u(self.positive_u(), u)
    }

    /// What the model knows of its linear part A(ū) = ∂R/∂W at the equilibrium (see
    /// [`LinearPart`]); an error if computing it failed. The default,
    /// [`LinearPart::Unknown`], leaves lcorom to difference the residual along every unit
    /// vector: n dense columns, refused above [`DENSE_FD_MAX_DIM`] states.
    fn linear_part(&self, _u: f64) -> Result<LinearPart> {
        Ok(LinearPart::Unknown)
    }

    /// The parameter interval searched for a flutter point when the caller gives none.
    /// The default (0.5, 20) suits reduced velocities ū = U/(bω_α) of the order of the
    /// aerofoil's; a model in other units overrides it.
    fn flutter_range(&self) -> (f64, f64) {
        (0.5, 20.0)
    }

    /// Up to `count` frequencies ω (Im λ) near which the modes that may become unstable lie
    /// (the lowest in-vacuo natural frequencies of an aeroelastic model), ascending, if the
    /// model knows them. The large-model paths start their inverse iterations at the shifts
    /// iω; without them they start from the slowest modes.
    fn mode_frequencies(&self, _count: usize) -> Option<Vec<f64>> {
        None
    }

    /// Analytic derivative forms at the equilibrium, if the model knows them:
    /// writes ∂ʲ/∂ūʲ DᵏR(W₀; ū)[x₁, …, x_k] into `out` and returns `true`.
    ///
    /// `k` = 0 is R(W₀) itself, `k` = 1 the Jacobian-vector product, `k` = 2..5 the
    /// symmetric multilinear forms B, C, D, E of Eq. (4); `j` ≤ 3 counts ū-derivatives.
    /// Arguments are complex, extended multilinearly.
    fn form(&self, _k: usize, _j: usize, _u: f64, _args: &[&[C64]], _out: &mut [C64]) -> bool {
        false
    }

    /// ∂R/∂W_g at the equilibrium (the gust input b_e per unit gust velocity), if known.
    fn gust_input(&self, _u: f64) -> Result<Option<Vec<f64>>> {
        Ok(None)
    }

    /// The initial-condition forcing b_a(τ) as decaying terms; none by default.
    fn initial_forcing(&self) -> Vec<DecayingForcing> {
        Vec::new()
    }
}

/// Progress reporting and cancellation of a long computation (a sweep, a case grid, the
/// evaluations of a finite-difference build).
pub struct Control<'a> {
    /// Called with (items done, total) as items finish.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
    /// When set, the computation stops with [`crate::Failure::Interrupted`].
    pub cancel: &'a AtomicBool,
}

fn no_progress(_done: usize, _total: usize) {}

/// A cancel flag that is never set.
static NEVER: AtomicBool = AtomicBool::new(false);

impl Default for Control<'static> {
    /// No progress reporting and no cancellation.
    fn default() -> Self {
        Control {
            progress: &no_progress,
            cancel: &NEVER,
        }
    }
}

impl Control<'_> {
    /// `Err(Interrupted)` once the cancel flag is set.
    pub fn check(&self) -> Result<()> {
        if self.cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(Error::Integration {
                t: 0.0,
                failure: crate::error::Failure::Interrupted,
            });
        }
        Ok(())
    }
}

/// The descriptor pair (E, Â) of [`LinearPart::Descriptor`].
pub type SparseDescriptor = (SparseColMat<usize, f64>, SparseColMat<usize, f64>);

/// The linear part of a model at the equilibrium, A(ū) = ∂R/∂W(0, ū), as the model can
/// give it; every analysis takes the path its size and this allow (dense below a few
/// dozen states, sparse LU and shift-invert above).
#[derive(Debug, Clone)]
pub enum LinearPart {
    /// Nothing is known: lcorom differences the residual along each unit vector (dense,
    /// 2n evaluations; small models only).
    Unknown,
    /// A(ū) as a dense matrix.
    Dense(Mat<f64>),
    /// A(ū) as a sparse matrix.
    Sparse(SparseColMat<usize, f64>),
    /// Where A(ū) may have nonzeros: lcorom computes the values by coloured central
    /// differences of the residual (2 evaluations per colour, in batches).
    Pattern(Arc<Pattern>),
    /// The descriptor form E Ẇ = Â(ū) W of a model with a mass matrix, as the sparse pair
    /// (E, Â) with E invertible and A = E⁻¹Â. For models whose A is dense although E and Â
    /// are sparse (a structure): the large-model paths factor Â − σE and never form A.
    Descriptor(SparseColMat<usize, f64>, SparseColMat<usize, f64>),
}

impl LinearPart {
    /// Whether the linear part is sparse (a sparse matrix, a pattern or a descriptor
    /// pair), so that the large-model paths apply.
    pub fn is_sparse(&self) -> bool {
        matches!(
            self,
            LinearPart::Sparse(_) | LinearPart::Pattern(_) | LinearPart::Descriptor(..)
        )
    }
}

/// The constant mass matrix E of a model given in descriptor form E Ẇ = F(W, Θ), with
/// its sparse LU, so that the residual R = E⁻¹F can be evaluated for any number of points.
pub struct MassMatrix {
    e: SparseColMat<usize, f64>,
    lu: faer::sparse::linalg::solvers::Lu<usize, f64>,
}

impl MassMatrix {
    /// E, factorised; an error naming `mass` if it is not square or is singular.
    pub fn new(e: SparseColMat<usize, f64>) -> Result<MassMatrix> {
        use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
        if e.nrows() != e.ncols() {
            return Err(Error::invalid(
                "mass",
                format!("must be square, got {} × {}", e.nrows(), e.ncols()),
            ));
        }
        if e.val().iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("mass", "has non-finite entries"));
        }
        let symbolic = SymbolicLu::try_new(e.symbolic())
            .map_err(|err| Error::invalid("mass", format!("symbolic LU failed: {err:?}")))?;
        let lu = Lu::try_new_with_symbolic(symbolic, e.as_ref())
            .map_err(|_| Error::invalid("mass", "is singular"))?;
        let m = MassMatrix { e, lu };
        let mut probe = vec![1.0; m.dim()];
        m.solve(&mut probe)?;
        Ok(m)
    }

    /// The dimension n.
    pub fn dim(&self) -> usize {
        self.e.nrows()
    }

    /// E itself.
    pub fn matrix(&self) -> &SparseColMat<usize, f64> {
        &self.e
    }

    /// Overwrites the k·n values `x` (k points, point-major) with E⁻¹x; an error naming
    /// `mass` if the solve is not finite (a singular E).
    pub fn solve(&self, x: &mut [f64]) -> Result<()> {
        use faer::linalg::solvers::SolveCore;
        let n = self.dim();
        let k = x.len() / n.max(1);
        self.lu.solve_in_place_with_conj(
            faer::Conj::No,
            faer::MatMut::from_column_major_slice_mut(x, n, k),
        );
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("mass", "is singular"));
        }
        Ok(())
    }
}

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
            2 * n,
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
        crate::linalg::fd_jacobian::CENTRAL_STEP,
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

/// R(W, Θ), checked: a non-finite entry is an [`Error::Residual`] naming the entry.
pub fn residual_checked<M: Residual + ?Sized>(
    model: &M,
    w: &[f64],
    theta: Theta,
    out: &mut [f64],
) -> Result<()> {
    model.residual(w, theta, out)?;
    check_residual_finite(out, model.dim(), 0)
}

/// `Ok` when the k·n residual values are finite; otherwise an [`Error::Residual`] naming
/// the first non-finite entry and its point (`offset` + its index in the batch).
pub fn check_residual_finite(out: &[f64], n: usize, offset: usize) -> Result<()> {
    match out.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::residual(format!(
            "the residual returned {} in entry {}",
            out[i],
            i % n.max(1)
        ))
        .at_evaluation(offset + i / n.max(1))),
    }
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
            let (v, h) = (unit_probe(n), crate::linalg::fd_jacobian::CENTRAL_STEP);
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

/// The smallest positive parameter accepted: a speed-like ū enters models as 1/ū², which
/// overflows below about 10⁻¹⁵⁴.
pub const MIN_POSITIVE_U: f64 = 1e-150;

/// `Ok(u)` when `u` is finite, and at least [`MIN_POSITIVE_U`] if `positive` is set;
/// errors name "u".
pub fn check_u(positive: bool, u: f64) -> Result<f64> {
    if positive {
        let u = crate::error::positive("u", u)?;
        if u < MIN_POSITIVE_U {
            return Err(Error::invalid(
                "u",
                format!("must be at least {MIN_POSITIVE_U:e} (1/u² overflows below), got {u:e}"),
            ));
        }
        Ok(u)
    } else {
        crate::error::finite("u", u)
    }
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

/// The gust input ∂R/∂W_g at the equilibrium: analytic when known, otherwise by a central
/// difference in W_g (exact for an input that enters linearly).
pub fn gust_input<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Vec<f64>> {
    if let Some(b) = model.gust_input(u)? {
        return Ok(b);
    }
    let n = model.dim();
    let w = vec![0.0; n];
    let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
    residual_checked(model, &w, Theta { u, wg: 1.0 }, &mut rp)?;
    residual_checked(model, &w, Theta { u, wg: -1.0 }, &mut rm)?;
    Ok(rp.iter().zip(&rm).map(|(p, m)| 0.5 * (p - m)).collect())
}

/// The decaying initial-condition forcing evaluated for a given W(0):
/// pairs (rate, direction · (weights · W(0))).
pub fn initial_forcing_for<M: Residual + ?Sized>(model: &M, w0: &[f64]) -> Vec<(f64, Vec<f64>)> {
    model
        .initial_forcing()
        .into_iter()
        .filter_map(|f| {
            let c: f64 = f.weights.iter().zip(w0).map(|(a, b)| a * b).sum();
            (c != 0.0).then(|| (f.rate, f.direction.iter().map(|d| d * c).collect()))
        })
        .collect()
}

/// A decaying forcing term is dropped once exp(−rate·τ) < 1e-16 (rate·τ > 36.84): it has
/// then fallen below double-precision resolution of its own initial size.
pub const FORCING_CUTOFF: f64 = 36.84;

/// The full-order system Ẇ = R(W, (ū, W_g(τ))) + b_a(τ; W(0)) as an ODE right-hand side.
pub struct FullOrder<'a, M: Residual + ?Sized> {
    model: &'a M,
    u: f64,
    gust: Option<&'a Gust>,
    forcing: Vec<(f64, Vec<f64>)>,
    /// The first non-finite residual at a finite state, described: the cause of a run
    /// that then fails on a non-finite state or a collapsed step (a stage state may also
    /// overflow on its way to a rejected step, which the step control absorbs).
    non_finite: std::sync::Mutex<Option<String>>,
}

impl<'a, M: Residual + ?Sized> FullOrder<'a, M> {
    /// A run's error, blamed on the residual where the run failed on a non-finite state or
    /// a collapsed step after the residual had returned a non-finite value at a finite
    /// state.
    pub fn blame(&self, e: Error) -> Error {
        use crate::error::Failure;
        match &e {
            Error::Integration {
                failure: Failure::NonFinite | Failure::StepUnderflow { .. },
                ..
            } => match self
                .non_finite
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .take()
            {
                Some(what) => Error::residual(what),
                None => e,
            },
            _ => e,
        }
    }

    /// The system at reduced velocity `u`, started from `w0`, with an optional gust.
    pub fn new(model: &'a M, u: f64, w0: &[f64], gust: Option<&'a Gust>) -> Result<Self> {
        model.check_u(u)?;
        finite_vector("w0", w0, model.dim())?;
        Ok(FullOrder {
            model,
            u,
            gust,
            forcing: initial_forcing_for(model, w0),
            non_finite: std::sync::Mutex::new(None),
        })
    }
}

impl<M: Residual + ?Sized> crate::integrate::ode::OdeSystem for FullOrder<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }

    /// A non-finite residual at a finite state is recorded ([`FullOrder::blame`]).
    fn rhs(&self, t: f64, w: &[f64], dw: &mut [f64]) -> Result<()> {
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        self.model
            .residual(w, Theta { u: self.u, wg }, dw)
            .map_err(|e| e.at_time(t))?;
        if let Some(i) = dw.iter().position(|x| !x.is_finite()) {
            if w.iter().all(|x| x.is_finite()) {
                let mut slot = self.non_finite.lock().unwrap_or_else(|e| e.into_inner());
                slot.get_or_insert_with(|| {
                    format!(
                        "the residual returned {} in entry {i} at t = {t} (u = {}) from a \
                         finite state (max |W| = {:.3e})",
                        dw[i],
                        self.u,
                        w.iter().fold(0.0f64, |m, x| m.max(x.abs()))
                    )
                });
            }
        }
        for (rate, dir) in &self.forcing {
            let x = rate * t;
            if x < FORCING_CUTOFF {
                let e = (-x).exp();
                for (d, b) in dw.iter_mut().zip(dir) {
                    *d += e * b;
                }
            }
        }
        Ok(())
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.gust.map_or_else(Vec::new, |g| g.breakpoints())
    }

    fn jvp(&self, t: f64, w: &[f64], v: &[f64], out: &mut [f64]) -> Result<()> {
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        self.model.jvp(w, Theta { u: self.u, wg }, v, out)
    }
}

/// One response to compute, of a full-order model or of a reduced-order model of it: the
/// system at parameter `u` from W(0) = `w0` (with the initial-condition forcing b_a that
/// W(0) implies), driven by an optional gust, to `t_end`; what to record and how to
/// integrate.
///
/// ```
/// use rom_core::{model::{self, Simulation}, Aerofoil, AerofoilParams};
/// let af = Aerofoil::new(AerofoilParams::default())?;
/// let mut w0 = vec![0.0; 10];
/// w0[1] = 0.05;
/// let t: Vec<f64> = (0..=100).map(|k| k as f64).collect();
/// let tr = model::simulate(&af, &Simulation::new(5.0, 100.0, &w0).t_eval(&t))?;
/// assert_eq!(tr.t.len(), 101);
/// # Ok::<(), rom_core::Error>(())
/// ```
#[derive(Clone, Copy)]
pub struct Simulation<'a> {
    /// The bifurcation parameter (reduced velocity ū for the aerofoil).
    pub u: f64,
    /// Final time.
    pub t_end: f64,
    /// Initial full-order state W(0).
    pub w0: &'a [f64],
    /// The gust W_g(τ), if any.
    pub gust: Option<&'a Gust>,
    /// Output times (sorted, within [0, t_end]); `None`: 0 and every accepted step.
    pub t_eval: Option<&'a [f64]>,
    /// What the trajectory holds.
    pub record: Record<'a>,
    /// Integration tolerances and limits.
    pub options: crate::integrate::ode::Options,
    /// When the flag is set, the run ends with [`crate::Failure::Interrupted`].
    pub cancel: Option<&'a AtomicBool>,
}

/// What a simulated trajectory holds at every output time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record<'a> {
    /// The full-order state (reconstructed by a reduced-order model: O(n·m) per time).
    States,
    /// Only these linear outputs y = c·W (O(m) each per time for a reduced-order model).
    Outputs(&'a [Output]),
}

impl Record<'_> {
    /// Replaces the full-order states of `tr` by what this record names.
    pub fn apply(&self, tr: &mut crate::integrate::ode::Trajectory) {
        if let Record::Outputs(outs) = self {
            let mut y = Vec::with_capacity(tr.t.len() * outs.len());
            for w in tr.y.chunks_exact(tr.n.max(1)) {
                self.push(w, &mut y);
            }
            tr.y = y;
            tr.n = outs.len();
        }
    }

    /// Appends what this record names of the state `w` to `y` (recording as the
    /// integration goes keeps memory at O(n) for outputs).
    pub fn push(&self, w: &[f64], y: &mut Vec<f64>) {
        match self {
            Record::States => y.extend_from_slice(w),
            Record::Outputs(outs) => y.extend(outs.iter().map(|o| o.eval(w))),
        }
    }
}

impl<'a> Simulation<'a> {
    /// The response at `u` from `w0` to `t_end`: no gust, output at every step, the full
    /// state recorded, default tolerances.
    pub fn new(u: f64, t_end: f64, w0: &'a [f64]) -> Self {
        Simulation {
            u,
            t_end,
            w0,
            gust: None,
            t_eval: None,
            record: Record::States,
            options: crate::integrate::ode::Options::default(),
            cancel: None,
        }
    }
    /// Driven by `gust`.
    pub fn gust(self, gust: &'a Gust) -> Self {
        Simulation {
            gust: Some(gust),
            ..self
        }
    }
    /// Output at `t_eval` only.
    pub fn t_eval(self, t_eval: &'a [f64]) -> Self {
        Simulation {
            t_eval: Some(t_eval),
            ..self
        }
    }
    /// Records `record`.
    pub fn record(self, record: Record<'a>) -> Self {
        Simulation { record, ..self }
    }
    /// Integrates with `options`.
    pub fn options(self, options: crate::integrate::ode::Options) -> Self {
        Simulation { options, ..self }
    }
    /// Ends with [`crate::Failure::Interrupted`] once `flag` is set.
    pub fn cancel(self, flag: &'a AtomicBool) -> Self {
        Simulation {
            cancel: Some(flag),
            ..self
        }
    }

    /// The number of recorded values per time for a model with `n` states.
    pub fn recorded_len(&self, n: usize) -> usize {
        match self.record {
            Record::States => n,
            Record::Outputs(o) => o.len(),
        }
    }

    /// Checks the recorded outputs' indices against the state length `n`.
    pub fn check_record(&self, n: usize) -> Result<()> {
        if let Record::Outputs(outs) = self.record {
            for o in outs {
                if let Some(&(i, _)) = o.weights.iter().find(|(i, _)| *i >= n) {
                    return Err(Error::invalid(
                        "record",
                        format!(
                            "output {:?} weights state {i}, beyond the {n} states",
                            o.name
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The integration problem for the state `y0` of `system`, with this run's end, output
    /// times, options and cancel flag.
    pub fn problem<'s, S: crate::integrate::ode::OdeSystem + ?Sized>(
        &self,
        system: &'s S,
        y0: &'s [f64],
    ) -> crate::integrate::ode::Problem<'s, S>
    where
        'a: 's,
    {
        crate::integrate::ode::Problem {
            system,
            t0: 0.0,
            y0,
            t_end: self.t_end,
            t_eval: self.t_eval,
            options: self.options,
            cancel: self.cancel,
        }
    }
}

/// Integrates the full-order model as `sim` asks (explicit Dormand–Prince; see
/// [`crate::integrate::implicit::simulate`] for stiff models). The trajectory holds what `sim.record`
/// names.
pub fn simulate<M: Residual + ?Sized>(
    model: &M,
    sim: &Simulation<'_>,
) -> Result<crate::integrate::ode::Trajectory> {
    simulate_watched(model, sim, &mut |_, _| false)
}

/// As [`simulate`], calling `watch(t, recorded)` after every step; the run ends there,
/// keeping what it has computed ([`crate::integrate::ode::End::Stopped`]), when it returns `true`.
pub fn simulate_watched<M: Residual + ?Sized>(
    model: &M,
    sim: &Simulation<'_>,
    watch: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<crate::integrate::ode::Trajectory> {
    let n = model.dim();
    sim.check_record(n)?;
    let sys = FullOrder::new(model, sim.u, sim.w0, sim.gust)?;
    let problem = sim.problem(&sys, sim.w0);
    let run = match sim.record {
        Record::States => problem.solve_with(&mut [], watch),
        Record::Outputs(outs) => {
            let mut y = vec![0.0; outs.len()];
            problem
                .solve_with(&mut [], &mut |t, w| {
                    for (yi, o) in y.iter_mut().zip(outs) {
                        *yi = o.eval(w);
                    }
                    watch(t, &y)
                })
                .map(|mut tr| {
                    sim.record.apply(&mut tr);
                    tr
                })
        }
    };
    run.map_err(|e| sys.blame(e))
}
