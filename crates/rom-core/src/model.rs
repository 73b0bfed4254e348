//! The full-order model Ẇ = R(W, Θ) (Eq. 1) as a trait, and the forced system that the
//! integrator runs.
//!
//! Any model plugs into lcorom by implementing [`Residual`]. Only [`Residual::dim`] and
//! [`Residual::residual`] are required: the eigen-analysis falls back to a finite-difference
//! Jacobian and the reduced-order model to matrix-free finite-difference forms. A model that
//! knows its derivatives analytically overrides [`Residual::jacobian`] and [`Residual::form`].

use crate::error::{finite_vector, Error, Result};
use crate::gust::Gust;
use faer::sparse::SparseColMat;
use faer::Mat;
use num_complex::Complex64 as C64;
use std::sync::atomic::AtomicBool;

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
    /// a central difference with step h = √ε·(1 + ‖W‖∞)/‖v‖∞ (two residuals).
    fn jvp(&self, w: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        let vn = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if vn == 0.0 {
            out.iter_mut().for_each(|o| *o = 0.0);
            return Ok(());
        }
        let wn = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let h = 1.5e-8 * (1.0 + wn) / vn;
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

    /// The analytic Jacobian A(ū) = ∂R/∂W at the equilibrium, if the model knows it
    /// (`Ok(None)` otherwise; an error if computing it failed).
    fn jacobian(&self, _u: f64) -> Result<Option<Mat<f64>>> {
        Ok(None)
    }

    /// The Jacobian A(ū) at the equilibrium as a sparse matrix, if the model has one; used
    /// in preference to a dense one by the large-model paths (shift-invert eigen-analysis).
    fn sparse_jacobian(&self, _u: f64) -> Result<Option<SparseColMat<usize, f64>>> {
        Ok(None)
    }

    /// The linear part in descriptor form E Ẇ = Â(ū) W at the equilibrium, as the sparse
    /// pair (E, Â) with E invertible and A(ū) = E⁻¹Â(ū), if the model has one. For models
    /// whose Jacobian is dense although E and Â are sparse (a structure with a mass matrix):
    /// the large-model paths (shift-invert eigen-analysis, flutter) then factor Â − σE
    /// instead of forming A, and prefer it to [`Residual::sparse_jacobian`].
    fn sparse_descriptor(&self, _u: f64) -> Result<Option<SparseDescriptor>> {
        Ok(None)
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

/// The descriptor pair (E, Â) of [`Residual::sparse_descriptor`].
pub type SparseDescriptor = (SparseColMat<usize, f64>, SparseColMat<usize, f64>);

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

/// `Ok(u)` when `u` is finite, and positive if `positive` is set; errors name "u".
pub fn check_u(positive: bool, u: f64) -> Result<f64> {
    if positive {
        crate::error::positive("u", u)
    } else {
        crate::error::finite("u", u)
    }
}

/// The Jacobian A(ū) at the equilibrium: analytic when the model provides it, otherwise
/// column by column from [`Residual::jvp`] along the unit vectors (2n residuals by
/// default). Dense n × n: for small models.
pub fn jacobian<M: Residual + ?Sized>(model: &M, u: f64) -> Result<Mat<f64>> {
    if let Some(a) = model.jacobian(u)? {
        return Ok(a);
    }
    let n = model.dim();
    let w = vec![0.0; n];
    let mut e = vec![0.0; n];
    let mut col = vec![0.0; n];
    let mut a = Mat::zeros(n, n);
    for j in 0..n {
        e[j] = 1.0;
        model.jvp(&w, Theta::at(u), &e, &mut col)?;
        e[j] = 0.0;
        check_residual_finite(&col, n, 0)?;
        for i in 0..n {
            a[(i, j)] = col[i];
        }
    }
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

    fn rhs(&self, t: f64, w: &[f64], dw: &mut [f64]) -> Result<()> {
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        self.model.residual(w, Theta { u: self.u, wg }, dw)?;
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
    pub options: crate::ode::Options,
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
    pub fn apply(&self, tr: &mut crate::ode::Trajectory) {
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
            options: crate::ode::Options::default(),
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
    pub fn options(self, options: crate::ode::Options) -> Self {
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
    pub fn problem<'s, S: crate::ode::OdeSystem + ?Sized>(
        &self,
        system: &'s S,
        y0: &'s [f64],
    ) -> crate::ode::Problem<'s, S>
    where
        'a: 's,
    {
        crate::ode::Problem {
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
/// [`crate::implicit::simulate`] for stiff models). The trajectory holds what `sim.record`
/// names.
pub fn simulate<M: Residual + ?Sized>(
    model: &M,
    sim: &Simulation<'_>,
) -> Result<crate::ode::Trajectory> {
    simulate_watched(model, sim, &mut |_, _| false)
}

/// As [`simulate`], calling `watch(t, recorded)` after every step; the run ends there,
/// keeping what it has computed ([`crate::ode::End::Stopped`]), when it returns `true`.
pub fn simulate_watched<M: Residual + ?Sized>(
    model: &M,
    sim: &Simulation<'_>,
    watch: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<crate::ode::Trajectory> {
    let n = model.dim();
    sim.check_record(n)?;
    let sys = FullOrder::new(model, sim.u, sim.w0, sim.gust)?;
    let problem = sim.problem(&sys, sim.w0);
    match sim.record {
        Record::States => problem.solve_with(&mut [], watch),
        Record::Outputs(outs) => {
            let mut y = vec![0.0; outs.len()];
            let mut tr = problem.solve_with(&mut [], &mut |t, w| {
                for (yi, o) in y.iter_mut().zip(outs) {
                    *yi = o.eval(w);
                }
                watch(t, &y)
            })?;
            sim.record.apply(&mut tr);
            Ok(tr)
        }
    }
}
