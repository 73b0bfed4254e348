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
//! Tₖ(d, …, d)/k! for k = 1..2L at once (Eq. 53 generalised to all orders;
//! the crate's stencil module, which the normal form's differences also use). The directions
//! are the principal lattice d_a = Σ (a_r/K) e_r, a ∈ ℕ^q, |a| = K, whose C(q+K−1, K)
//! members are unisolvent for homogeneous polynomials of degree K on the subspace, and
//! therefore (after multiplication by (Σ a_r/K)^{K−k} = 1) for every degree k ≤ K; each
//! order is recovered by least squares on the lattice — the polarisation identities in
//! their least-evaluation form. A stencil in ū over the same directions gives the
//! ū-derivatives. Evaluations: (1 + C(q+K−1, K)·2L) per ū point, with 1, 3 or 5 ū points.

use crate::error::{Error, Result};
use crate::model::{Residual, Theta};
use crate::rom::stencil::{stencil_weights, taylor_terms, Stencil};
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
pub(crate) fn binomial(a: usize, b: usize) -> usize {
    if b > a {
        return 0;
    }
    let b = b.min(a - b);
    (0..b).fold(1usize, |acc, i| acc * (a - i) / (i + 1))
}

/// The polarisation identity: a symmetric k-linear form from its diagonal,
/// T(x₁, …, x_k) = 1/(2ᵏ k!) Σ_{ε ∈ {±1}ᵏ} ε₁⋯ε_k T(s, …, s), s = Σ ε_i x_i,
/// given `diag(s)` = T(s, …, s). Exact for any symmetric form.
///
/// Equal arguments are grouped: for distinct x_g repeated m_g times the signs within a
/// group enter only through their sum m_g − 2j_g (j_g of them negative, C(m_g, j_g) ways,
/// sign (−1)^{j_g}), and a choice and its complement (every j_g → m_g − j_g) give −s with
/// the same contribution, so that Π(m_g + 1)/2 diagonal values (s = 0 left out) replace 2ᵏ:
/// 6 instead of 32 for T(q, q, q, q̄, q̄), 1 instead of 4 for T(q, q).
pub fn polarize(args: &[&[C64]], mut diag: impl FnMut(&[C64]) -> Vec<C64>) -> Vec<C64> {
    let k = args.len();
    let len = args.first().map_or(0, |a| a.len());
    // The distinct arguments and how often each occurs.
    let mut groups: Vec<(&[C64], usize)> = Vec::new();
    for a in args {
        match groups.iter_mut().find(|(x, _)| x == a) {
            Some(g) => g.1 += 1,
            None => groups.push((a, 1)),
        }
    }
    let mut s = vec![C64::new(0.0, 0.0); len];
    if k == 0 {
        return diag(&s);
    }
    let mut acc: Option<Vec<C64>> = None;
    let mut j = vec![0usize; groups.len()];
    loop {
        // (j_g) and its complement give the same term: take the one that is
        // lexicographically smaller, twice; a self-complementary choice has s = 0.
        let complement: Vec<usize> = j.iter().zip(&groups).map(|(&x, g)| g.1 - x).collect();
        if j < complement {
            let mut weight = 2.0;
            s.iter_mut().for_each(|x| *x = C64::new(0.0, 0.0));
            for (&jg, &(x, m)) in j.iter().zip(&groups) {
                weight *= binomial(m, jg) as f64 * if jg % 2 == 1 { -1.0 } else { 1.0 };
                let c = m as f64 - 2.0 * jg as f64;
                s.iter_mut().zip(x).for_each(|(si, xi)| *si += xi * c);
            }
            let v = diag(&s);
            let acc = acc.get_or_insert_with(|| vec![C64::new(0.0, 0.0); v.len()]);
            acc.iter_mut().zip(&v).for_each(|(a, b)| *a += b * weight);
        }
        // The next choice (j_g ∈ 0..=m_g, odometer order).
        let Some(g) = (0..j.len()).find(|&g| j[g] < groups[g].1) else {
            break;
        };
        j[g] += 1;
        j[..g].iter_mut().for_each(|x| *x = 0);
    }
    let scale = 1.0 / ((1u64 << k) as f64 * (1..=k).product::<usize>() as f64);
    acc.unwrap_or_default()
        .into_iter()
        .map(|x| x * scale)
        .collect()
}

/// A real linear map P applied to each residual as soon as it is evaluated, so that a
/// build keeps `len()` numbers per evaluation instead of n: the reduced-order model projects
/// onto the left eigenvectors (rows Re ψ_j, Im ψ_j, giving Ψᴴ R = P R with alternating
/// signs folded in by the caller); the identity keeps the full residual (a diagnostic that
/// costs n numbers per evaluation and per coefficient).
#[derive(Debug, Clone, PartialEq)]
pub enum Projection {
    /// P = I (n × n).
    Identity(usize),
    /// The rows of P, each of length n.
    Rows(Vec<Vec<f64>>),
}

impl Projection {
    /// Number of projected values per residual.
    pub fn len(&self) -> usize {
        match self {
            Projection::Identity(n) => *n,
            Projection::Rows(r) => r.len(),
        }
    }

    /// Whether the projection has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes P r into `out` (length `len()`).
    pub fn apply(&self, r: &[f64], out: &mut [f64]) {
        match self {
            Projection::Identity(_) => out.copy_from_slice(r),
            Projection::Rows(rows) => {
                for (o, row) in out.iter_mut().zip(rows) {
                    *o = row.iter().zip(r).map(|(a, b)| a * b).sum();
                }
            }
        }
    }

    /// out = |P| |r| (entrywise absolute values): the size of each projected value's
    /// round-off, ε |P| |r|, for independent relative errors ε of the entries of r.
    pub fn apply_abs(&self, r: &[f64], out: &mut [f64]) {
        match self {
            Projection::Identity(_) => {
                out.iter_mut().zip(r).for_each(|(o, x)| *o = x.abs());
            }
            Projection::Rows(rows) => {
                for (o, row) in out.iter_mut().zip(rows) {
                    *o = row.iter().zip(r).map(|(a, b)| (a * b).abs()).sum();
                }
            }
        }
    }
}

/// Taylor coefficients of a residual on a real subspace (see the module docs), each
/// projected by a [`Projection`] (of length n for the identity).
#[derive(Debug, Clone)]
pub struct TaylorCoefficients {
    /// Number of real basis vectors q.
    pub q: usize,
    /// Length of each coefficient vector (the projection's length; n for the identity).
    pub len: usize,
    /// Highest state order K.
    pub order: usize,
    /// Highest ū-derivative p.
    pub param_order: usize,
    /// `coef[j][k]`: for each sorted index of degree k (order of [`multi_indices`]), the
    /// vector P a^{(j)}_β, flattened (index-major).
    pub coef: Vec<Vec<Vec<f64>>>,
    /// Residual evaluations spent (0 for the analytic path).
    pub residual_evals: usize,
    /// The state step of a finite-difference computation, after any halvings of its
    /// step check (`None` for the analytic path).
    pub state_step: Option<f64>,
}

impl TaylorCoefficients {
    /// a^{(j)}_β for the `b`-th multi-index of degree k.
    pub fn get(&self, j: usize, k: usize, b: usize) -> &[f64] {
        &self.coef[j][k][b * self.len..(b + 1) * self.len]
    }

    /// ∂ʲ_ū Tₖ(s, …, s) at subspace coordinates `s` (complex, length q):
    /// k! Σ_β a_β s^β.
    pub fn diagonal(&self, j: usize, k: usize, s: &[C64]) -> Vec<C64> {
        let mut out = vec![C64::new(0.0, 0.0); self.len];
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

/// The most monomials of degree 1..=K in q variables a set of forms may have: each holds
/// a coefficient vector, and beyond this the count, not the model, sets the cost (q = 40
/// real directions, 20 complex modes, have 1.2·10⁶ at K = 5).
pub const MAX_MONOMIALS: usize = 10_000_000;

/// `Ok` when the monomials of degree 1..=`order` in `q` variables, Σ_k C(q + k − 1, k),
/// number at most [`MAX_MONOMIALS`]; an error naming `basis` otherwise.
pub(crate) fn check_monomials(q: usize, order: usize) -> Result<()> {
    // C(q + k − 1, k) = C(q + k − 2, k − 1)·(q + k − 1)/k, in u128 and saturated.
    let (mut c, mut total) = (1u128, 0u128);
    for k in 1..=order as u128 {
        c = c.saturating_mul(q as u128 + k - 1) / k;
        total = total.saturating_add(c);
    }
    if total > MAX_MONOMIALS as u128 {
        return Err(Error::invalid(
            "basis",
            format!(
                "{q} basis directions at order {order} make {total} monomials, more than \
                 {MAX_MONOMIALS}; use fewer modes or a lower order"
            ),
        ));
    }
    Ok(())
}

/// Checks a real basis: q ≥ 1 vectors of one length n, finite.
pub(crate) fn check_basis(basis: &[Vec<f64>], n: usize) -> Result<()> {
    if basis.is_empty() {
        return Err(Error::invalid("basis", "needs at least one vector"));
    }
    for (r, e) in basis.iter().enumerate() {
        crate::error::finite_vector(&format!("basis[{r}]"), e, n)?;
    }
    Ok(())
}

/// Taylor coefficients from the model's analytic forms ([`Residual::form`]), full length.
pub fn analytic<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    order: usize,
    param_order: usize,
) -> Result<TaylorCoefficients> {
    analytic_projected(
        model,
        basis,
        &Projection::Identity(model.dim()),
        u0,
        order,
        param_order,
    )
}

/// Whether the model gives analytic forms (its [`Residual::form`] answers the second-order
/// form at ū); an error only when two states do not fit in memory.
pub fn has_forms<M: Residual + ?Sized>(model: &M, u: f64) -> Result<bool> {
    let n = model.dim();
    let mut x = crate::error::try_with_capacity(n, "a state")?;
    x.resize(n, C64::new(0.0, 0.0));
    let mut out = crate::error::try_with_capacity(n, "a state")?;
    out.resize(n, C64::new(0.0, 0.0));
    Ok(model.form(2, 0, u, &[&x, &x], &mut out))
}

/// The error of an analytic build or normal form on a model without forms.
pub(crate) fn no_forms() -> Error {
    Error::invalid(
        "method",
        "\"analytic\" needs a model with analytic forms; use finite differences (\"fd\", or \"auto\" to choose)",
    )
}

/// Taylor coefficients from the model's analytic forms, each projected as it is computed
/// (memory O(len) per coefficient).
pub(crate) fn analytic_projected<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    projection: &Projection,
    u0: f64,
    order: usize,
    param_order: usize,
) -> Result<TaylorCoefficients> {
    check_orders(order, param_order)?;
    let n = model.dim();
    check_basis(basis, n)?;
    let q = basis.len();
    check_monomials(q, order)?;
    let cb: Vec<Vec<C64>> = basis
        .iter()
        .map(|e| e.iter().map(|&x| C64::new(x, 0.0)).collect())
        .collect();
    let mut out = vec![C64::new(0.0, 0.0); n];
    let mut re = vec![0.0; n];
    let mut proj = vec![0.0; projection.len()];
    let mut coef = vec![vec![Vec::new(); order + 1]; param_order + 1];
    for (j, cj) in coef.iter_mut().enumerate() {
        for (k, ck) in cj.iter_mut().enumerate() {
            for idx in multi_indices(q, k) {
                let args: Vec<&[C64]> = idx.iter().map(|&r| cb[r].as_slice()).collect();
                if !model.form(k, j, u0, &args, &mut out) {
                    return Err(no_forms());
                }
                let w = multiplicity_factorial(&idx);
                re.iter_mut().zip(&out).for_each(|(r, v)| *r = v.re / w);
                projection.apply(&re, &mut proj);
                ck.extend_from_slice(&proj);
            }
        }
    }
    Ok(TaylorCoefficients {
        q,
        len: projection.len(),
        order,
        param_order,
        coef,
        residual_evals: 0,
        state_step: None,
    })
}

/// Settings of the finite-difference path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdOptions {
    /// State step h along directions built from basis vectors of unit max-norm.
    pub state: f64,
    /// Parameter step, relative to [`param_scale`]: |ū₀| for a reduced velocity (which is
    /// positive), max(|ū₀|, 1) for a parameter that may take any value (also 0).
    pub param: f64,
    /// Also estimate the error of every term by a second pass with doubled steps
    /// (doubles the residual evaluations).
    pub estimate_error: bool,
    /// Terms of the reduced model whose every coefficient is within `drop_tolerance` times
    /// its round-off level are dropped as noise (0 keeps every term). The level is
    /// σ = ε (Σ_p w_p² (|P_i| |R_p|)²)^½ over the stencil weights w_p that make the
    /// coefficient from the evaluations R_p (independent errors of relative size ε): a
    /// coefficient within 10σ is indistinguishable from round-off at this step.
    pub drop_tolerance: f64,
    /// The step check: along each lattice direction the terms of orders 2..=K are also
    /// found with the step h/2 at ū₀ (2⌈L/2⌉ more evaluations per direction, L = ⌈K/2⌉:
    /// 10–100 % more than the build by K and the ū order, 13–67 % at K = 5), and where the
    /// two differ, beyond
    /// their round-off, by more than `step_tolerance` of the term (or, for a term smaller
    /// than `step_tolerance` times the largest nonlinear term or 10⁻⁸ times the linear
    /// one, of that bound; sizes taken at the amplitude of the first step, `state`), the
    /// residual is
    /// not near its Taylor polynomial over the stencil: the build is repeated with the
    /// step halved as often as the terms' O(h²) convergence says is needed, up to
    /// [`MAX_HALVINGS`] halvings in all ([`FdPlan::refined`]), and refused if the terms
    /// still differ.
    /// `f64::INFINITY` turns the check off.
    pub step_tolerance: f64,
}

/// Nonlinear terms smaller than this fraction of the linear one (at the amplitude of the
/// step) are negligible to the step check: their differences count against that bound.
const NEGLIGIBLE: f64 = 1e-8;

/// Halvings of the state step a finite-difference build may make to pass its step check
/// (from the default 0.2 down to 8·10⁻⁴).
pub const MAX_HALVINGS: u32 = 8;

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
    /// quintic terms its ε/h³ round-off is larger, about 2e-3. For a residual that is not
    /// polynomial, the stencils' truncation error is O(h²) relative to the next terms of
    /// the Taylor series: scale h to the states' physical range. The step is absolute, in
    /// state units, and the stencil reaches L·h along each direction: where that passes
    /// the radius of convergence of the residual's nonlinearity the forms are wrong, not
    /// merely inexact (the oscillator ẍ + x + 3x³/(1 + 10x²) = (μ − x²)ẋ, radius 0.32,
    /// built at K = 5 with this step, reach 0.6, has l₁ = +0.21 for the true −0.25; h =
    /// 0.0125 gives −0.2498). The step check (`step_tolerance`) finds such a step too large
    /// and halves it (the oscillator's l₁ is then −0.2499999, at h = 0.0016); a model whose
    /// states are not of order 0.1 is better given its own. The check bounds each term's
    /// error by the tolerance times its size, not the error of quantities that are small
    /// differences of terms: l₁ = Re c₁ / ω of a weak nonlinear damping beside a strong
    /// stiffening (|Re c₁| ≪ |c₁|), or the mixed terms of states of very different scales
    /// (each basis vector has unit max-norm), can be off by more; a smaller
    /// `step_tolerance` or a step of one's own then helps.
    fn default() -> Self {
        FdOptions {
            state: 0.2,
            param: 0.003,
            estimate_error: false,
            drop_tolerance: 10.0,
            step_tolerance: 1e-3,
        }
    }
}

/// Stencil half-width L for state order K: 2L ≥ K.
fn half_width(order: usize) -> usize {
    order.div_ceil(2)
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

/// One evaluation point of a finite-difference plan: W = Σ_r coords_r e_r at Θ = (u, wg).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalPoint {
    /// Coordinates in the basis (length q).
    pub coords: Vec<f64>,
    /// Parameter value ū.
    pub u: f64,
    /// Gust velocity.
    pub wg: f64,
}

/// The residual evaluations of a plan, projected: `values[p * len..(p + 1) * len]` = P R_p
/// and `scales[p * len..(p + 1) * len]` = |P| |R_p| (the scale of each projected value's
/// round-off), in the plan's point order.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluations {
    /// Projected residuals, point-major.
    pub values: Vec<f64>,
    /// |P| |R_p| of each evaluation, point-major.
    pub scales: Vec<f64>,
    /// Projected length.
    pub len: usize,
}

/// The result of assembling a plan's evaluations.
#[derive(Debug, Clone)]
pub struct FdForms {
    /// The projected Taylor coefficients.
    pub coefficients: TaylorCoefficients,
    /// `noise[j][k]`: the round-off level of each coefficient of block (j, k), laid out as
    /// the coefficients are: the standard deviation for independent errors of size
    /// ε |P| |R_p| in the projected evaluations.
    pub noise: Vec<Vec<Vec<f64>>>,
    /// P ∂R/∂W_g at the equilibrium (central difference in W_g), when the plan has it.
    pub gust_input: Option<Vec<f64>>,
}

/// The matrix-free finite-difference build as plan → evaluate → assemble.
///
/// The plan lists the evaluation points (states as coordinates in the real basis, and
/// parameter values); the evaluations can be made anywhere, in any order, and in batches
/// ([`FdPlan::evaluate`] does it in parallel with rayon; [`evaluate_batch`] is the kernel a
/// remote worker runs), each projected as it arrives; [`FdPlan::assemble`] then solves for
/// the coefficients. The result depends only on the values, so it is bit-identical however
/// the evaluations were distributed.
#[derive(Debug, Clone, PartialEq)]
pub struct FdPlan {
    q: usize,
    order: usize,
    param_order: usize,
    l_max: usize,
    h: f64,
    hu: f64,
    u0: f64,
    p_half: usize,
    lattice: Vec<Vec<usize>>,
    gust: bool,
    check: bool,
    halvings: u32,
    /// The steps the plan was made with.
    pub steps: FdOptions,
}

/// Where a plan's step check failed: the terms of order `order` along the lattice
/// direction `direction` differ between the steps h and h/2 by `measure` of their size
/// (beyond round-off; see [`FdOptions::step_tolerance`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StepDisagreement {
    /// The lattice direction d = Σ_r a_r e_r / K, as the basis-vector indices r of its
    /// multi-index a (each repeated a_r times).
    pub direction: Vec<usize>,
    /// The order of the terms.
    pub order: usize,
    /// The step h.
    pub step: f64,
    /// The difference, relative to the terms' size.
    pub measure: f64,
}

impl StepDisagreement {
    /// The refusal of a build whose check still fails after `halvings` halvings of the
    /// step.
    pub fn error(&self, tolerance: f64, halvings: u32) -> Error {
        let k = self.direction.len();
        let mut parts: Vec<String> = Vec::new();
        for r in 0..=self.direction.iter().copied().max().unwrap_or(0) {
            match self.direction.iter().filter(|&&x| x == r).count() {
                0 => {}
                c if c == k => parts.push(format!("e{r}")),
                c => parts.push(format!("{c}e{r}/{k}")),
            }
        }
        Error::invalid(
            "FdOptions::state",
            format!(
                "the order-{} terms along {} (e_r: the real basis of the modes, Re and Im \
                 of each complex mode, of unit max-norm) differ by {:.2e} of their size \
                 between the steps {} and {} (tolerance {tolerance}{}): the residual is not \
                 near its Taylor polynomial over the stencil, which reaches {} times the \
                 step (a nonlinearity on a smaller scale, a non-smooth one, or round-off); \
                 give a step below the nonlinearity's scale, or a larger step tolerance",
                self.order,
                parts.join(" + "),
                self.measure,
                self.step,
                self.step / 2.0,
                if halvings > 0 {
                    format!(", after {halvings} halvings of the step")
                } else {
                    String::new()
                },
                k.div_ceil(2),
            ),
        )
    }
}

/// The scale of the parameter step at ū₀: |ū₀| for a model whose ū must be positive (a
/// reduced velocity, for which a relative step suits terms like 1/ū), otherwise
/// max(|ū₀|, 1), so that a build at ū₀ = 0 has an absolute step rather than one that
/// vanishes with ū₀ (whose ε/h_ūᵖ round-off would swamp the ū-derivatives).
pub(crate) fn param_scale<M: Residual + ?Sized>(model: &M, u0: f64) -> f64 {
    if model.positive_u() {
        u0.abs().max(1e-3)
    } else {
        u0.abs().max(1.0)
    }
}

impl FdPlan {
    /// The plan for q basis vectors at ū₀, with the two W_g = ±1 points of the gust input
    /// when `gust` is set; the ū step is `steps.param`·`u_scale` (see [`param_scale`]) and
    /// `check_u` validates every parameter value of the stencil.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        q: usize,
        u0: f64,
        u_scale: f64,
        order: usize,
        param_order: usize,
        steps: FdOptions,
        gust: bool,
        check_u: &dyn Fn(f64) -> Result<f64>,
    ) -> Result<FdPlan> {
        check_orders(order, param_order)?;
        crate::error::positive("FdOptions::state", steps.state)?;
        crate::error::positive("FdOptions::param", steps.param)?;
        crate::error::non_negative("FdOptions::drop_tolerance", steps.drop_tolerance)?;
        if !(steps.step_tolerance > 0.0) {
            return Err(Error::invalid(
                "FdOptions::step_tolerance",
                format!(
                    "must be positive (infinite for no check), got {}",
                    steps.step_tolerance
                ),
            ));
        }
        if q == 0 {
            return Err(Error::invalid("basis", "needs at least one vector"));
        }
        check_monomials(q, order)?;
        let (p_half, _) = param_weights(param_order);
        let hu = steps.param * u_scale;
        let plan = FdPlan {
            q,
            order,
            param_order,
            l_max: half_width(order),
            h: steps.state,
            hu,
            u0,
            p_half,
            lattice: multi_indices(q, order),
            gust,
            check: order >= 2 && steps.step_tolerance.is_finite(),
            halvings: 0,
            steps,
        };
        for pt in 0..plan.u_points() {
            let u = plan.u_at(pt);
            check_u(u).map_err(|_| {
                Error::invalid(
                    "FdOptions::param",
                    format!("the ū stencil reaches u = {u}, outside the model's domain"),
                )
            })?;
        }
        Ok(plan)
    }

    fn u_points(&self) -> usize {
        2 * self.p_half + 1
    }

    fn u_at(&self, pt: usize) -> f64 {
        self.u0 + (pt as f64 - self.p_half as f64) * self.hu
    }

    fn per_u_point(&self) -> usize {
        1 + self.lattice.len() * 2 * self.l_max
    }

    /// Evaluations at odd multiples of h/2 per lattice direction for the step check.
    fn per_check_direction(&self) -> usize {
        if self.check {
            2 * self.l_max.div_ceil(2)
        } else {
            0
        }
    }

    /// The index of the first step-check point.
    fn first_check(&self) -> usize {
        self.u_points() * self.per_u_point() + if self.gust { 2 } else { 0 }
    }

    /// Number of residual evaluations: (1 + C(q+K−1, K)·2L) per ū point, plus 2 for the
    /// gust input and 2⌈L/2⌉ per lattice direction for the step check.
    pub fn len(&self) -> usize {
        self.first_check() + self.lattice.len() * self.per_check_direction()
    }

    /// The same plan with the step check off (for a second pass that only compares).
    pub fn unchecked(mut self) -> FdPlan {
        self.check = false;
        self
    }

    /// Whether the plan has no points (never: it always has the base point).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of basis vectors q.
    pub fn q(&self) -> usize {
        self.q
    }

    /// The state order K.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The ū order.
    pub fn param_order(&self) -> usize {
        self.param_order
    }

    /// The `i`-th evaluation point. Order: for each ū point, the base state, then for each
    /// lattice direction d and l = 1..L the states +l h d and −l h d; then the gust points;
    /// last, for each lattice direction d and odd l ≤ L, the states ±l (h/2) d at ū₀.
    pub fn point(&self, i: usize) -> Result<EvalPoint> {
        if i >= self.len() {
            return Err(Error::invalid(
                "i",
                format!("the plan has {} points, got index {i}", self.len()),
            ));
        }
        let mut coords = vec![0.0; self.q];
        let stencil = self.u_points() * self.per_u_point();
        if i >= self.first_check() {
            let c = i - self.first_check();
            let (di, rest) = (
                c / self.per_check_direction(),
                c % self.per_check_direction(),
            );
            let sign = if rest % 2 == 0 { 1.0 } else { -1.0 };
            let s = sign * (2 * (rest / 2) + 1) as f64 * self.h / (2.0 * self.order as f64);
            for &b in &self.lattice[di] {
                coords[b] += s;
            }
            return Ok(EvalPoint {
                coords,
                u: self.u0,
                wg: 0.0,
            });
        }
        if i >= stencil {
            let wg = if i == stencil { 1.0 } else { -1.0 };
            return Ok(EvalPoint {
                coords,
                u: self.u0,
                wg,
            });
        }
        let (pt, off) = (i / self.per_u_point(), i % self.per_u_point());
        if off > 0 {
            let r = off - 1;
            let (di, rest) = (r / (2 * self.l_max), r % (2 * self.l_max));
            let (l, sign) = (rest / 2 + 1, if rest % 2 == 0 { 1.0 } else { -1.0 });
            let s = sign * l as f64 * self.h / self.order as f64;
            for &b in &self.lattice[di] {
                coords[b] += s;
            }
        }
        Ok(EvalPoint {
            coords,
            u: self.u_at(pt),
            wg: 0.0,
        })
    }

    /// Evaluates every point of the plan on `model`, in parallel batches of `batch_size`
    /// points (rayon), projecting each residual as it arrives, with the points done reported
    /// through `ctl` after each batch and no batch started once it is cancelled. The first
    /// failing point (in plan order) is reported, with its index.
    pub fn evaluate<M: Residual + ?Sized>(
        &self,
        model: &M,
        basis: &[Vec<f64>],
        projection: &Projection,
        batch_size: usize,
        ctl: &crate::model::Control<'_>,
    ) -> Result<Evaluations> {
        use rayon::prelude::*;
        check_basis(basis, model.dim())?;
        if basis.len() != self.q {
            return Err(Error::invalid(
                "basis",
                format!("the plan has {} basis vectors, got {}", self.q, basis.len()),
            ));
        }
        let total = self.len();
        let bs = batch_size.max(1);
        let len = projection.len();
        let mut values = crate::error::try_zeros(total * len, "the projected evaluations")?;
        let mut scales = crate::error::try_zeros(total * len, "the evaluations' round-off scales")?;
        let done = std::sync::atomic::AtomicUsize::new(0);
        let results: Vec<Result<()>> = values
            .par_chunks_mut(bs * len.max(1))
            .zip(scales.par_chunks_mut(bs * len.max(1)))
            .enumerate()
            .map(|(c, (vals, sc))| {
                ctl.check()?;
                let first = c * bs;
                let k = sc.len() / len.max(1);
                let points: Vec<EvalPoint> = (first..first + k)
                    .map(|i| self.point(i))
                    .collect::<Result<_>>()?;
                evaluate_batch(model, basis, projection, &points, vals, sc)
                    .map_err(|e| e.at_evaluation(first))?;
                let d = done.fetch_add(k, std::sync::atomic::Ordering::Relaxed) + k;
                (ctl.progress)(d, total);
                Ok(())
            })
            .collect();
        results.into_iter().collect::<Result<Vec<()>>>()?;
        Ok(Evaluations {
            values,
            scales,
            len,
        })
    }

    /// Solves the evaluations for the Taylor coefficients (and the gust input), with their
    /// round-off bounds. `evals` must hold every point of the plan.
    pub fn assemble(&self, evals: &Evaluations) -> Result<FdForms> {
        let total = self.len();
        let len = evals.len;
        self.check_evaluations(evals)?;
        if let Some(i) = evals.values.iter().position(|x| !x.is_finite()) {
            return Err(Error::residual(format!(
                "the projected residual is {} (entry {})",
                evals.values[i],
                i % len.max(1)
            ))
            .at_evaluation(i / len.max(1)));
        }
        let eps = f64::EPSILON;
        let value = |p: usize| &evals.values[p * len..(p + 1) * len];
        let variance: Vec<f64> = evals.scales.iter().map(|s| (eps * s).powi(2)).collect();
        let coef = self.solve(len, &|p| value(p), false)?;
        let noise = self
            .solve(len, &|p| &variance[p * len..(p + 1) * len], true)
            .map(|c| {
                c.into_iter()
                    .map(|cj| {
                        cj.into_iter()
                            .map(|ck| ck.iter().map(|v| v.sqrt()).collect())
                            .collect()
                    })
                    .collect()
            })?;
        let gust_input = self.gust.then(|| {
            let base = self.u_points() * self.per_u_point();
            value(base)
                .iter()
                .zip(value(base + 1))
                .map(|(p, m)| 0.5 * (p - m))
                .collect()
        });
        Ok(FdForms {
            coefficients: TaylorCoefficients {
                q: self.q,
                len,
                order: self.order,
                param_order: self.param_order,
                coef,
                residual_evals: total,
                state_step: Some(self.h),
            },
            noise,
            gust_input,
        })
    }

    /// The step check of the evaluations `evals` of this plan (see
    /// [`FdOptions::step_tolerance`]): the worst disagreement beyond the tolerance between
    /// the terms of orders 2..=K along a lattice direction found with the steps h and h/2,
    /// or `None`. A difference within the terms' round-off level (10σ for independent
    /// errors of size ε |P| |R| in the projected evaluations) counts as agreement: the
    /// check finds the terms to the tolerance or to their round-off, whichever is larger.
    pub fn step_check(&self, evals: &Evaluations) -> Result<Option<StepDisagreement>> {
        self.check_evaluations(evals)?;
        if !self.check {
            return Ok(None);
        }
        let (len, order, h) = (evals.len, self.order, self.h);
        let value = |p: usize| &evals.values[p * len..(p + 1) * len];
        let var: Vec<f64> = evals
            .scales
            .iter()
            .map(|s| (f64::EPSILON * s).powi(2))
            .collect();
        let variance = |p: usize| &var[p * len..(p + 1) * len];
        let base = self.p_half * self.per_u_point();
        let at = |di: usize, l: usize| {
            let p = base + 1 + (di * self.l_max + (l - 1)) * 2;
            (p, p + 1)
        };
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let sw = stencil_weights(self.l_max);
        // Sizes at the amplitude h₀ of the step first asked for.
        let h0 = h * 2f64.powi(self.halvings as i32);
        let mut linear = 0.0f64;
        // Per lattice direction and order k = 2..=K: (difference, round-off level, size).
        let mut terms = Vec::with_capacity(self.lattice.len());
        for di in 0..self.lattice.len() {
            let full: Vec<_> = (1..=self.l_max).map(|l| at(di, l)).collect();
            // On the half step, even multiples of h/2 are points of the full stencil.
            let half: Vec<_> = (1..=self.l_max)
                .map(|l| match l % 2 {
                    0 => at(di, l / 2),
                    _ => {
                        let c = self.first_check() + di * self.per_check_direction() + l / 2 * 2;
                        (c, c + 1)
                    }
                })
                .collect();
            let full = Stencil {
                base,
                pairs: &full,
                h,
            };
            let half = Stencil {
                base,
                pairs: &half,
                h: h / 2.0,
            };
            let g1 = taylor_terms(order, len, &value, &full, &sw, false);
            let g2 = taylor_terms(order, len, &value, &half, &sw, false);
            let s1 = taylor_terms(order, len, &variance, &full, &sw, true);
            let s2 = taylor_terms(order, len, &variance, &half, &sw, true);
            linear = linear.max(norm(&g1[0]) * h0);
            let per_order: Vec<(f64, f64, f64)> = (2..=order)
                .map(|k| {
                    let a = h0.powi(k as i32);
                    // The largest difference beyond each entry's round-off level, and
                    // the largest level.
                    let (mut diff, mut noise) = (0.0f64, 0.0f64);
                    for i in 0..len {
                        let level = 10.0 * (s1[k - 1][i].sqrt() + s2[k - 1][i].sqrt());
                        let d = (g1[k - 1][i] - g2[k - 1][i]).abs();
                        diff = diff.max((d - level).max(0.0));
                        noise = noise.max(level);
                    }
                    let size = norm(&g1[k - 1]).max(norm(&g2[k - 1]));
                    (diff * a, noise * a, size * a)
                })
                .collect();
            terms.push(per_order);
        }
        let tol = self.steps.step_tolerance;
        let largest = terms.iter().flatten().fold(0.0f64, |m, t| m.max(t.2));
        // Terms below both bounds are measured against them: negligible beside the
        // largest nonlinear term, or beside the linear one.
        let floor = (tol * largest).max(NEGLIGIBLE * linear);
        let mut worst: Option<StepDisagreement> = None;
        for (di, per_order) in terms.iter().enumerate() {
            for (k, &(excess, _, size)) in (2..).zip(per_order) {
                let scale = size.max(floor);
                let measure = match (excess > 0.0, scale > 0.0) {
                    (false, _) => 0.0,
                    (true, true) => excess / scale,
                    (true, false) => f64::INFINITY,
                };
                if measure > tol && worst.as_ref().is_none_or(|w| measure > w.measure) {
                    worst = Some(StepDisagreement {
                        direction: self.lattice[di].clone(),
                        order: k,
                        step: h,
                        measure,
                    });
                }
            }
        }
        Ok(worst)
    }

    /// The plan to evaluate instead of this one where its step check fails, or `None`
    /// where it passes: the same with the state step halved j times, j (1 to 4) from the
    /// O(h²) convergence of the worst terms (the difference d falls as h², so
    /// h·0.8·√(tol/d) meets the tolerance); refused after [`MAX_HALVINGS`] halvings in
    /// all.
    pub fn refined(&self, evals: &Evaluations) -> Result<Option<FdPlan>> {
        let Some(d) = self.step_check(evals)? else {
            return Ok(None);
        };
        if self.halvings >= MAX_HALVINGS {
            return Err(d.error(self.steps.step_tolerance, self.halvings));
        }
        let factor = 0.8 * (self.steps.step_tolerance / d.measure).sqrt();
        let wanted = if factor > 0.0 {
            (1.0 / factor).log2().ceil()
        } else {
            4.0
        };
        let j = (wanted.clamp(1.0, 4.0) as u32).min(MAX_HALVINGS - self.halvings);
        let mut next = self.clone();
        let shrink = 2f64.powi(j as i32);
        next.h /= shrink;
        next.steps.state /= shrink;
        next.halvings += j;
        Ok(Some(next))
    }

    /// Times this plan's state step has been halved from the one asked for.
    pub fn halvings(&self) -> u32 {
        self.halvings
    }

    fn check_evaluations(&self, evals: &Evaluations) -> Result<()> {
        let (total, len) = (self.len(), evals.len);
        if evals.values.len() != total * len || evals.scales.len() != total * len {
            return Err(Error::invalid(
                "evals",
                format!(
                    "must hold {total} evaluations of length {len} and their scales, got {} \
                     values and {} scales",
                    evals.values.len(),
                    evals.scales.len()
                ),
            ));
        }
        Ok(())
    }

    /// The linear map from evaluations to coefficients, applied to `vals(p)` (length
    /// `len`); with `squares`, every weight is replaced by its square and the values are
    /// taken to be variances, so that the result is the variance of each coefficient for
    /// independent errors of the evaluations.
    fn solve<'a>(
        &self,
        len: usize,
        vals: &dyn Fn(usize) -> &'a [f64],
        squares: bool,
    ) -> Result<Vec<Vec<Vec<f64>>>> {
        let f = |x: f64| if squares { x * x } else { x };
        let q = self.q;
        let order = self.order;
        let l_max = self.l_max;
        let (_, pw) = param_weights(self.param_order);
        let npts = self.u_points();
        let ndir = self.lattice.len();
        let idx = |pt: usize, di: usize, l: usize, minus: bool| {
            pt * self.per_u_point() + 1 + (di * l_max + (l - 1)) * 2 + minus as usize
        };
        // g[pt][dir][k-1]: directional terms at each ū point.
        let sw = stencil_weights(l_max);
        let mut g = vec![vec![vec![vec![0.0; len]; order]; ndir]; npts];
        for (pt, gp) in g.iter_mut().enumerate() {
            for (di, gd) in gp.iter_mut().enumerate() {
                let pairs: Vec<_> = (1..=l_max)
                    .map(|l| (idx(pt, di, l, false), idx(pt, di, l, true)))
                    .collect();
                let line = Stencil {
                    base: pt * self.per_u_point(),
                    pairs: &pairs,
                    h: self.h,
                };
                *gd = taylor_terms(order, len, vals, &line, &sw, squares);
            }
        }
        // Lattice points in basis coordinates, (a_r/K).
        let coords: Vec<Vec<f64>> = self
            .lattice
            .iter()
            .map(|idx| {
                let mut c = vec![0.0; q];
                idx.iter().for_each(|&r| c[r] += 1.0 / order as f64);
                c
            })
            .collect();
        // The j-th ū-derivative of a quantity sampled at the ū points.
        let hu = self.hu;
        let combine = |j: usize, v: &dyn Fn(usize) -> f64| -> f64 {
            (0..npts).map(|pt| f(pw[j][pt]) * v(pt)).sum::<f64>() / f(hu.powi(j as i32))
        };
        let np = self.param_order + 1;
        let mut coef = vec![vec![Vec::new(); order + 1]; np];
        for (j, cj) in coef.iter_mut().enumerate() {
            cj[0] = (0..len)
                .map(|i| combine(j, &|pt| vals(pt * self.per_u_point())[i]))
                .collect();
        }
        // Least squares per order on the lattice: rows are directions, columns monomials;
        // the pseudo-inverse V⁺ is formed once per order.
        for k in 1..=order {
            let monos = multi_indices(q, k);
            let v = Mat::from_fn(ndir, monos.len(), |a, b| {
                monos[b].iter().map(|&r| coords[a][r]).product::<f64>()
            });
            let pinv = v.qr().solve_lstsq(Mat::<f64>::identity(ndir, ndir));
            for (j, cj) in coef.iter_mut().enumerate() {
                let rhs: Vec<Vec<f64>> = (0..ndir)
                    .map(|a| {
                        (0..len)
                            .map(|i| combine(j, &|pt| g[pt][a][k - 1][i]))
                            .collect()
                    })
                    .collect();
                let mut flat = vec![0.0; monos.len() * len];
                for b in 0..monos.len() {
                    let out = &mut flat[b * len..(b + 1) * len];
                    for (a, ra) in rhs.iter().enumerate() {
                        let w = f(pinv[(b, a)]);
                        out.iter_mut().zip(ra).for_each(|(o, x)| *o += w * x);
                    }
                }
                cj[k] = flat;
            }
        }
        Ok(coef)
    }
}

/// W = Σ_r c_r e_r into `w` (the state of an evaluation point), in a fixed order.
pub fn combine(basis: &[Vec<f64>], coords: &[f64], w: &mut [f64]) {
    w.iter_mut().for_each(|x| *x = 0.0);
    for (e, &c) in basis.iter().zip(coords) {
        if c != 0.0 {
            w.iter_mut().zip(e).for_each(|(x, y)| *x += c * y);
        }
    }
}

/// The evaluation kernel: R at each point (one [`Residual::residual_batch`] call), checked
/// for finite values, projected into `values` (k × len) with |P| |R| into `scales` (k ×
/// len).
/// Errors name the point's index within the batch.
pub fn evaluate_batch<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    projection: &Projection,
    points: &[EvalPoint],
    values: &mut [f64],
    scales: &mut [f64],
) -> Result<()> {
    let n = model.dim();
    let k = points.len();
    let len = projection.len();
    if values.len() != k * len || scales.len() != k * len {
        return Err(Error::invalid(
            "values",
            format!("must have room for {k} × {len} values and as many scales"),
        ));
    }
    let mut w = vec![0.0; k * n];
    let thetas: Vec<Theta> = points
        .iter()
        .zip(w.chunks_exact_mut(n.max(1)))
        .map(|(p, wp)| {
            combine(basis, &p.coords, wp);
            Theta { u: p.u, wg: p.wg }
        })
        .collect();
    let mut r = vec![0.0; k * n];
    model.residual_batch(&w, &thetas, &mut r)?;
    crate::model::check_residual_finite(&r, n, 0)?;
    for (p, rp) in r.chunks_exact(n.max(1)).enumerate() {
        projection.apply(rp, &mut values[p * len..(p + 1) * len]);
        projection.apply_abs(rp, &mut scales[p * len..(p + 1) * len]);
    }
    Ok(())
}

/// Default points per batch: large enough to amortise a call, small enough that a batch of
/// states stays near 2 MB (k·n ≤ 2.5·10⁵): a batch's states and residuals, and whatever
/// a vectorised model allocates per batch, are live at once in every thread.
pub fn default_batch_size(n: usize) -> usize {
    (250_000 / n.max(1)).clamp(1, 256)
}

/// Full-length Taylor coefficients by matrix-free central finite differences of the
/// residual only (plan, evaluate in parallel, assemble with the identity projection).
pub fn finite_difference<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    order: usize,
    param_order: usize,
    steps: FdOptions,
) -> Result<TaylorCoefficients> {
    let scale = param_scale(model, u0);
    let plan = FdPlan::new(
        basis.len(),
        u0,
        scale,
        order,
        param_order,
        steps,
        false,
        &|u| model.check_u(u),
    )?;
    let proj = Projection::Identity(model.dim());
    let mut plan = plan;
    let mut spent = 0;
    loop {
        let evals = plan.evaluate(
            model,
            basis,
            &proj,
            default_batch_size(model.dim()),
            &Default::default(),
        )?;
        spent += plan.len();
        match plan.refined(&evals)? {
            Some(next) => plan = next,
            None => {
                let mut tc = plan.assemble(&evals)?.coefficients;
                tc.residual_evals = spent;
                return Ok(tc);
            }
        }
    }
}

/// Estimated error of each block of finite-difference coefficients, `err[j][k]` =
/// max |a(h) − a(2h)| over the block's entries, from a second pass with doubled steps
/// (the state step doubled from the one `first` ended with)
/// (for the O(h²) truncation of the stencils this is about three times the error at h;
/// where round-off dominates it is an upper bound). Returns the estimate and the
/// evaluations spent.
pub fn finite_difference_error<M: Residual + ?Sized>(
    model: &M,
    basis: &[Vec<f64>],
    u0: f64,
    steps: FdOptions,
    first: &TaylorCoefficients,
) -> Result<(Vec<Vec<f64>>, usize)> {
    let steps = FdOptions {
        state: first.state_step.unwrap_or(steps.state),
        ..steps
    };
    let second = finite_difference(
        model,
        basis,
        u0,
        first.order,
        first.param_order,
        doubled(steps),
    )?;
    Ok((block_differences(first, &second), second.residual_evals))
}

/// The steps of the error-estimating second pass.
pub fn doubled(steps: FdOptions) -> FdOptions {
    FdOptions {
        state: 2.0 * steps.state,
        param: 2.0 * steps.param,
        estimate_error: false,
        step_tolerance: f64::INFINITY,
        ..steps
    }
}

/// `d[j][k]` = max |a − b| over the entries of block (j, k).
pub fn block_differences(a: &TaylorCoefficients, b: &TaylorCoefficients) -> Vec<Vec<f64>> {
    a.coef
        .iter()
        .zip(&b.coef)
        .map(|(cj, dj)| {
            cj.iter()
                .zip(dj)
                .map(|(x, y)| {
                    x.iter()
                        .zip(y)
                        .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
                })
                .collect()
        })
        .collect()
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
    fn the_monomial_bound_counts_as_the_multi_indices_do() {
        // Σ_k C(q + k − 1, k) over k = 1..=K, against the multi-indices themselves and
        // the closed form C(q + K, K) − 1; 200 directions at K = 5 (2.9·10⁹) are refused
        // before a multi-index is made, 40 (1.3·10⁶) pass.
        let total = |q: usize, order: usize| (1..=order).map(|k| multi_indices(q, k).len()).sum();
        for (q, order) in [(1, 5), (3, 3), (6, 5)] {
            let t: usize = total(q, order);
            assert_eq!(t, binomial(q + order, order) - 1);
            assert!(check_monomials(q, order).is_ok());
        }
        assert_eq!(binomial(45, 5) - 1, 1_221_758);
        assert!(check_monomials(40, 5).is_ok());
        let e = check_monomials(200, 5).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidArgument { name, .. } if name == "basis")
                && e.to_string().contains(&format!("{}", binomial(205, 5) - 1)),
            "{e}"
        );
    }
}
