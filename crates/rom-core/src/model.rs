//! The full-order model Ẇ = R(W, Θ) (Eq. 1) as a trait, and the forced system that the
//! integrator runs.
//!
//! Any model plugs into lcorom by implementing [`Residual`]. Only [`Residual::dim`] and
//! [`Residual::residual`] are required: the eigen-analysis falls back to a finite-difference
//! Jacobian and the reduced-order model to matrix-free finite-difference forms. A model that
//! knows its derivatives analytically overrides [`Residual::jacobian`] and [`Residual::form`].

use crate::error::{finite_vector, Result};
use crate::gust::Gust;
use faer::Mat;
use num_complex::Complex64 as C64;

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

/// A full-order model Ẇ = R(W, Θ) + b_a(τ; W(0)) about the equilibrium W₀ = 0.
///
/// The state is expressed as an increment from the equilibrium, so `residual(0, Θ₀)` = 0.
pub trait Residual: Sync {
    /// Number of states n.
    fn dim(&self) -> usize;

    /// Names of the states (for reports and plots).
    fn state_names(&self) -> Vec<String> {
        (0..self.dim()).map(|i| format!("w{i}")).collect()
    }

    /// Names of the parameters Θ.
    fn parameter_names(&self) -> [&'static str; 2] {
        Theta::NAMES
    }

    /// Writes R(W, Θ) into `out` (length n). Must not allocate.
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]);

    /// Whether ū must be positive (a reduced velocity); a model whose parameter may take
    /// any finite value (a general bifurcation parameter) returns `false`.
    fn positive_u(&self) -> bool {
        true
    }

    /// Checks that `u` is a parameter value the model accepts.
    fn check_u(&self, u: f64) -> Result<f64> {
        check_u(self.positive_u(), u)
    }

    /// The analytic Jacobian A(ū) = ∂R/∂W at the equilibrium, if the model knows it.
    fn jacobian(&self, _u: f64) -> Option<Mat<f64>> {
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
    fn gust_input(&self, _u: f64) -> Option<Vec<f64>> {
        None
    }

    /// The initial-condition forcing b_a(τ) as decaying terms; none by default.
    fn initial_forcing(&self) -> Vec<DecayingForcing> {
        Vec::new()
    }
}

/// `Ok(u)` when `u` is finite, and positive if `positive` is set; errors name "u".
pub fn check_u(positive: bool, u: f64) -> Result<f64> {
    if positive {
        crate::error::positive("u", u)
    } else {
        crate::error::finite("u", u)
    }
}

/// The Jacobian A(ū) at the equilibrium: analytic when the model provides it, otherwise by
/// second-order central differences of the residual (2n evaluations).
pub fn jacobian<M: Residual + ?Sized>(model: &M, u: f64) -> Mat<f64> {
    if let Some(a) = model.jacobian(u) {
        return a;
    }
    let n = model.dim();
    let h = 1e-6;
    let mut a = Mat::zeros(n, n);
    let (mut w, mut rp, mut rm) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        w[j] = h;
        model.residual(&w, Theta::at(u), &mut rp);
        w[j] = -h;
        model.residual(&w, Theta::at(u), &mut rm);
        w[j] = 0.0;
        for i in 0..n {
            a[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    a
}

/// The gust input ∂R/∂W_g at the equilibrium: analytic when known, otherwise by a central
/// difference in W_g (exact for an input that enters linearly).
pub fn gust_input<M: Residual + ?Sized>(model: &M, u: f64) -> Vec<f64> {
    if let Some(b) = model.gust_input(u) {
        return b;
    }
    let n = model.dim();
    let w = vec![0.0; n];
    let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
    model.residual(&w, Theta { u, wg: 1.0 }, &mut rp);
    model.residual(&w, Theta { u, wg: -1.0 }, &mut rm);
    rp.iter().zip(&rm).map(|(p, m)| 0.5 * (p - m)).collect()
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
}

impl<'a, M: Residual + ?Sized> FullOrder<'a, M> {
    /// The system at reduced velocity `u`, started from `w0`, with an optional gust.
    pub fn new(model: &'a M, u: f64, w0: &[f64], gust: Option<&'a Gust>) -> Result<Self> {
        model.check_u(u)?;
        finite_vector("w0", w0, model.dim())?;
        Ok(FullOrder {
            model,
            u,
            gust,
            forcing: initial_forcing_for(model, w0),
        })
    }
}

impl<M: Residual + ?Sized> crate::ode::OdeSystem for FullOrder<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }

    fn rhs(&self, t: f64, w: &[f64], dw: &mut [f64]) {
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        self.model.residual(w, Theta { u: self.u, wg }, dw);
        for (rate, dir) in &self.forcing {
            let x = rate * t;
            if x < FORCING_CUTOFF {
                let e = (-x).exp();
                for (d, b) in dw.iter_mut().zip(dir) {
                    *d += e * b;
                }
            }
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.gust.map_or_else(Vec::new, |g| g.breakpoints())
    }
}

/// Integrates the full-order model from `w0` at reduced velocity `u` to `t_end`.
pub fn simulate<M: Residual + ?Sized>(
    model: &M,
    u: f64,
    t_end: f64,
    w0: &[f64],
    gust: Option<&Gust>,
    t_eval: Option<&[f64]>,
    opts: &crate::ode::Options,
    stop: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<crate::ode::Trajectory> {
    let sys = FullOrder::new(model, u, w0, gust)?;
    crate::ode::integrate_with(&sys, 0.0, w0, t_end, t_eval, opts, stop)
}
