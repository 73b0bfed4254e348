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

use crate::error::{Error, Result};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::Mat;
use num_complex::Complex64 as C64;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::thread::ThreadId;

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

/// An exogenous input W_g(τ) that drives a model through Θ (a gust): its value at each
/// time and the times where it is not smooth (the integrator steps onto them).
pub trait Input: Sync {
    /// W_g(τ).
    fn value(&self, tau: f64) -> f64;
    /// The times where W_g or a derivative jumps, in increasing order.
    fn breakpoints(&self) -> Vec<f64>;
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
///
/// A model of one's own needs only those two; every analysis then works from evaluations:
///
/// ```
/// use rom_core::prelude::*;
///
/// /// ẋ = (u − 1)x − y − x(x² + y²), ẏ = x + (u − 1)y − y(x² + y²): a Hopf point at u = 1
/// /// with frequency 1.
/// struct Oscillator;
///
/// impl Residual for Oscillator {
///     fn dim(&self) -> usize {
///         2
///     }
///     fn residual(&self, w: &[f64], th: Theta, out: &mut [f64]) -> rom_core::Result<()> {
///         let (x, y, r2) = (w[0], w[1], w[0] * w[0] + w[1] * w[1]);
///         out[0] = (th.u - 1.0) * x - y - x * r2;
///         out[1] = x + (th.u - 1.0) * y - y * r2;
///         Ok(())
///     }
/// }
///
/// let hopf = stability::flutter(&Oscillator, Some(0.5), Some(2.0))?;
/// assert!((hopf.u - 1.0).abs() < 1e-8 && (hopf.frequency - 1.0).abs() < 1e-8);
/// // A cubic ROM on the critical pair, from residual evaluations alone.
/// let by_differences = RomOptions {
///     order: 3,
///     param_order: 1,
///     method: Method::FiniteDifference(FdOptions::default()),
/// };
/// let rom = Rom::build(&Oscillator, hopf.u, &[ModeSelector::Critical], by_differences)?;
/// assert_eq!((rom.m(), rom.n()), (1, 2));
/// # Ok::<(), rom_core::Error>(())
/// ```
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
        let h = difference_step(w) / vn;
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

    /// The Jacobian ∂R/∂W(W, Θ) at any state (along an orbit, say), n × n column-major
    /// (column j is J e_j), into `out`. The default is the central difference of
    /// [`Residual::jvp`]'s default along every unit vector, its 2n states in one
    /// [`Residual::residual_batch`] call ([`difference_jacobian_at`]): the same numbers as n
    /// calls of that jvp. A model that overrides `jvp` overrides this too (n calls of its
    /// own jvp, or its analytic Jacobian).
    fn jacobian_at(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        difference_jacobian_at(self, w, theta, out)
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
    /// vector: n dense columns, refused above [`crate::linalg::jacobian::DENSE_FD_MAX_DIM`] states.
    fn linear_part(&self, _u: f64) -> Result<LinearPart> {
        Ok(LinearPart::Unknown)
    }

    /// Where the large-model paths keep the sparsity analysis of this model's linear part
    /// between analyses ([`crate::linalg::shift_invert::AnalysisCache`]), if the model holds
    /// one; `None` by default (every analysis orders Â − σE afresh).
    fn analysis_cache(&self) -> Option<crate::linalg::shift_invert::AnalysisCache> {
        None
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

/// The central-difference step along a unit max-norm direction at the state `w`:
/// √ε(1 + ‖W‖∞) (the default [`Residual::jvp`] divides it by ‖v‖∞).
fn difference_step(w: &[f64]) -> f64 {
    CENTRAL_STEP * (1.0 + w.iter().fold(0.0f64, |m, x| m.max(x.abs())))
}

/// ∂R/∂W(W, Θ) by central differences along every unit vector with the step of the
/// default [`Residual::jvp`], h = √ε(1 + ‖W‖∞), the 2n perturbed states evaluated in one
/// [`Residual::residual_batch`] call; n × n column-major into `out`.
pub fn difference_jacobian_at<M: Residual + ?Sized>(
    model: &M,
    w: &[f64],
    theta: Theta,
    out: &mut [f64],
) -> Result<()> {
    let n = model.dim();
    let h = difference_step(w);
    let mut points = crate::error::try_zeros(2 * n * n, "the difference Jacobian")?;
    for (j, pair) in points.chunks_exact_mut(2 * n).enumerate() {
        let (p, m) = pair.split_at_mut(n);
        for i in 0..n {
            let e = if i == j { 1.0 } else { 0.0 };
            p[i] = w[i] + h * e;
            m[i] = w[i] - h * e;
        }
    }
    let mut r = crate::error::try_zeros(2 * n * n, "the difference Jacobian")?;
    model.residual_batch(&points, &vec![theta; 2 * n], &mut r)?;
    for (col, pair) in out.chunks_exact_mut(n).zip(r.chunks_exact(2 * n)) {
        let (rp, rm) = pair.split_at(n);
        for i in 0..n {
            col[i] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    Ok(())
}

/// A request to stop a long computation, which the computation checks between its steps
/// (one atomic load per check). Another thread sets it through a [`CancelHandle`]. The
/// thread that made it can also be asked to look at its own state from inside the work:
/// after [`CancelHandle::request_poll`], the next check on that thread runs the `poll`
/// given to [`Cancel::with_poll`], which says whether to stop. (A caller that keeps the work
/// on its own thread, such as Python's main thread, polls for signals this way.)
///
/// ```
/// use rom_core::model::Cancel;
/// let cancel = Cancel::new();
/// let handle = cancel.handle();
/// assert!(!cancel.is_set());
/// std::thread::spawn(move || handle.set()).join().unwrap();
/// assert!(cancel.is_set());
/// ```
pub struct Cancel<'a> {
    /// `None`: never set.
    state: Option<Arc<AtomicU8>>,
    poll: Option<(&'a (dyn Fn() -> bool + Sync), ThreadId)>,
}

/// Going on, stopped, or going on with a poll asked for.
const RUNNING: u8 = 0;
const STOPPED: u8 = 1;
const POLL: u8 = 2;

/// Sets a [`Cancel`] from any thread; cheap to clone and to keep.
#[derive(Clone)]
pub struct CancelHandle(Option<Arc<AtomicU8>>);

impl CancelHandle {
    /// Stops the computation at its next check.
    pub fn set(&self) {
        if let Some(s) = &self.0 {
            s.store(STOPPED, Ordering::Relaxed);
        }
    }

    /// Asks the thread that made the [`Cancel`] to run its poll at its next check (no
    /// effect once stopped, or without a poll).
    pub fn request_poll(&self) {
        if let Some(s) = &self.0 {
            let _ = s.compare_exchange(RUNNING, POLL, Ordering::Relaxed, Ordering::Relaxed);
        }
    }
}

impl Default for Cancel<'_> {
    fn default() -> Self {
        Cancel::new()
    }
}

impl Cancel<'static> {
    /// A request that is never set (the state of [`Control::default`]).
    pub const NEVER: Cancel<'static> = Cancel {
        state: None,
        poll: None,
    };

    /// A request already set: the computation stops at its first check.
    pub fn stopped() -> Self {
        let cancel = Cancel::new();
        cancel.set();
        cancel
    }
}

impl<'a> Cancel<'a> {
    /// Not set until [`Cancel::set`] or a handle sets it.
    pub fn new() -> Self {
        Cancel {
            state: Some(Arc::new(AtomicU8::new(RUNNING))),
            poll: None,
        }
    }

    /// As [`Cancel::new`]; after a [`CancelHandle::request_poll`], the next check made on
    /// this thread runs `poll`, and the computation stops if it returns `true`. Checks
    /// on other threads go on meanwhile.
    pub fn with_poll(poll: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Cancel {
            poll: Some((poll, std::thread::current().id())),
            ..Cancel::new()
        }
    }

    /// A handle that sets this request from another thread.
    pub fn handle(&self) -> CancelHandle {
        CancelHandle(self.state.clone())
    }

    /// Stops the computation at its next check.
    pub fn set(&self) {
        self.handle().set()
    }

    /// Whether the computation should stop now.
    #[inline]
    pub fn is_set(&self) -> bool {
        match &self.state {
            None => false,
            Some(s) => match s.load(Ordering::Relaxed) {
                RUNNING => false,
                STOPPED => true,
                _ => self.polled(s),
            },
        }
    }

    #[cold]
    fn polled(&self, s: &AtomicU8) -> bool {
        match self.poll {
            // Another thread leaves the poll to the owner.
            Some((_, owner)) if std::thread::current().id() != owner => return false,
            Some((poll, _)) if poll() => {
                s.store(STOPPED, Ordering::Relaxed);
                return true;
            }
            _ => {}
        }
        // Back to running unless it was set meanwhile.
        let _ = s.compare_exchange(POLL, RUNNING, Ordering::Relaxed, Ordering::Relaxed);
        s.load(Ordering::Relaxed) == STOPPED
    }
}

/// Progress reporting and cancellation of a long computation (a sweep, a case grid, the
/// evaluations of a finite-difference build, a time integration).
#[derive(Clone, Copy)]
pub struct Control<'a> {
    /// Called with (items done, total) as items finish.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
    /// When set, the computation stops with [`crate::Failure::Interrupted`].
    pub cancel: &'a Cancel<'a>,
}

fn no_progress(_done: usize, _total: usize) {}

impl Default for Control<'static> {
    /// No progress reporting and no cancellation.
    fn default() -> Self {
        Control {
            progress: &no_progress,
            cancel: &Cancel::NEVER,
        }
    }
}

impl<'a> Control<'a> {
    /// Cancellation by `cancel`, without progress reporting.
    pub fn cancelled_by(cancel: &'a Cancel<'a>) -> Self {
        Control {
            progress: &no_progress,
            cancel,
        }
    }

    /// `Err(Interrupted)` once `cancel` is set.
    pub fn check(&self) -> Result<()> {
        self.check_at(0.0)
    }

    /// `Err(Interrupted)` at time `t` of an integration once `cancel` is set.
    #[inline]
    pub fn check_at(&self, t: f64) -> Result<()> {
        if self.cancel.is_set() {
            return Err(Error::Integration {
                t,
                failure: crate::error::Failure::Interrupted,
            });
        }
        Ok(())
    }
}

/// Progress through the time span [t₀, t_end] of an integration, reported to a
/// [`Control`] as (percent of the span done, 100), each percent once. A step that
/// completes none costs one comparison.
pub(crate) struct SpanProgress {
    t0: f64,
    span: f64,
    shown: usize,
    /// The time that completes the next percent.
    next: f64,
}

impl SpanProgress {
    /// Percent of the span count from the run's start.
    pub(crate) const TOTAL: usize = 100;

    /// The span from `t0` to `t_end`; nothing is reported yet.
    pub(crate) fn new(t0: f64, t_end: f64) -> Self {
        let span = t_end - t0;
        SpanProgress {
            t0,
            span,
            shown: 0,
            next: t0 + span / Self::TOTAL as f64,
        }
    }

    /// Reports reaching time `t`, if that completes another percent of the span.
    #[inline]
    pub(crate) fn reach(&mut self, ctl: &Control<'_>, t: f64) {
        if t >= self.next {
            self.report(ctl, t);
        }
    }

    #[cold]
    #[inline(never)]
    fn report(&mut self, ctl: &Control<'_>, t: f64) {
        let total = Self::TOTAL as f64;
        let done = if self.span > 0.0 {
            ((t - self.t0) / self.span * total)
                .floor()
                .clamp(0.0, total)
        } else {
            total
        };
        let done = done as usize;
        if done > self.shown {
            self.shown = done;
            (ctl.progress)(done, Self::TOTAL);
        }
        self.next = if done >= Self::TOTAL {
            f64::INFINITY
        } else {
            self.t0 + self.span * (done + 1) as f64 / total
        };
    }
}

/// A model whose evaluations stop once a cancel flag is set: every residual, product,
/// Jacobian and linear part first checks the flag and then fails with
/// [`crate::Failure::Interrupted`], so that any analysis of the model (a flutter search,
/// eigenvalue tracing) ends at its next evaluation without a flag of its own.
pub struct Cancellable<'a, M: ?Sized> {
    model: &'a M,
    cancel: &'a Cancel<'a>,
}

impl<'a, M: Residual + ?Sized> Cancellable<'a, M> {
    /// `model`, stopping once `cancel` is set.
    pub fn new(model: &'a M, cancel: &'a Cancel<'a>) -> Self {
        Cancellable { model, cancel }
    }

    fn check(&self) -> Result<()> {
        Control::cancelled_by(self.cancel).check()
    }
}

impl<M: Residual + ?Sized> Residual for Cancellable<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }
    fn description(&self) -> String {
        self.model.description()
    }
    fn parameter_name(&self) -> String {
        self.model.parameter_name()
    }
    fn outputs(&self) -> Vec<Output> {
        self.model.outputs()
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.check()?;
        self.model.residual(w, theta, out)
    }
    fn residual_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        self.check()?;
        self.model.residual_batch(w, theta, out)
    }
    fn jvp(&self, w: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        self.check()?;
        self.model.jvp(w, theta, v, out)
    }
    fn jacobian_at(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.check()?;
        self.model.jacobian_at(w, theta, out)
    }
    fn positive_u(&self) -> bool {
        self.model.positive_u()
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
    fn linear_part(&self, u: f64) -> Result<LinearPart> {
        self.check()?;
        self.model.linear_part(u)
    }
    fn analysis_cache(&self) -> Option<crate::linalg::shift_invert::AnalysisCache> {
        self.model.analysis_cache()
    }
    fn flutter_range(&self) -> (f64, f64) {
        self.model.flutter_range()
    }
    fn mode_frequencies(&self, count: usize) -> Option<Vec<f64>> {
        self.model.mode_frequencies(count)
    }
    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        self.model.form(k, j, u, args, out)
    }
    fn gust_input(&self, u: f64) -> Result<Option<Vec<f64>>> {
        self.model.gust_input(u)
    }
    fn initial_forcing(&self) -> Vec<DecayingForcing> {
        self.model.initial_forcing()
    }
}

/// The descriptor pair (E, Â) of [`LinearPart::Descriptor`].
pub type SparseDescriptor = (SparseColMat<usize, f64>, SparseColMat<usize, f64>);

/// The linear part of a model at the equilibrium, A(ū) = ∂R/∂W(0, ū), as the model can
/// give it; every analysis takes the path its size and this allow (dense below a few
/// dozen states, sparse LU and shift-invert above).
#[derive(Debug, Clone)]
#[non_exhaustive]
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

/// The step of the central difference at an equilibrium: √ε. There R(±h e) = ±hAe + O(h³)
/// and the rounding of the residual is relative to hAe, so the difference quotient
/// carries O(ε|A|) whatever h, and a small step only shrinks the truncation error O(h²)
/// (also that of a nonlinearity coupling all the m columns of a colour, O(m h²)); √ε
/// keeps the residual's own offset from exact equilibrium, O(ε), at O(ε/h) = O(√ε).
pub const CENTRAL_STEP: f64 = 1.4901161193847656e-8;

/// Where the Jacobian of an n-state model may have nonzeros, with a column colouring.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    pub(crate) n: usize,
    /// Column pointers (n + 1) and sorted row indices, as a CSC structure.
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) rows: Vec<usize>,
    /// The colour of each column, and the number of colours.
    pub(crate) colour: Vec<usize>,
    pub(crate) colours: usize,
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
}

/// The constant mass matrix E of a model given in descriptor form E Ẇ = F(W, Θ), with
/// its sparse LU, so that the residual R = E⁻¹F can be evaluated for any number of points.
pub struct MassMatrix {
    e: SparseColMat<usize, f64>,
    lu: crate::linalg::sparse::Lu,
}

impl MassMatrix {
    /// E, factorised; an error naming `mass` if it is not square or is singular.
    pub fn new(e: SparseColMat<usize, f64>) -> Result<MassMatrix> {
        if e.nrows() != e.ncols() {
            return Err(Error::invalid(
                "mass",
                format!("must be square, got {} × {}", e.nrows(), e.ncols()),
            ));
        }
        if e.val().iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("mass", "has non-finite entries"));
        }
        let lu = crate::linalg::sparse::Lu::new(e.as_ref(), "mass")?;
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
        self.solve_in_place(x, false)
    }

    /// Overwrites the k·n values `x` (k points, point-major) with E⁻ᵀx (E is real, so
    /// this serves the real and imaginary parts of E⁻ᴴ alike).
    pub fn solve_transpose(&self, x: &mut [f64]) -> Result<()> {
        self.solve_in_place(x, true)
    }

    fn solve_in_place(&self, x: &mut [f64], transpose: bool) -> Result<()> {
        let n = self.dim();
        let k = x.len() / n.max(1);
        self.lu.solve_in_place(
            faer::MatMut::from_column_major_slice_mut(x, n, k),
            transpose,
            "mass",
        )?;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("mass", "is singular"));
        }
        Ok(())
    }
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

/// The smallest positive parameter accepted: a speed-like ū enters models as 1/ū², which
/// overflows below about 10⁻¹⁵⁴.
pub const MIN_POSITIVE_U: f64 = 1e-150;

/// `Ok(u)` when `u` is finite, and at least [`MIN_POSITIVE_U`] if `positive` is set;
/// errors name "u".
pub fn check_u(positive: bool, u: f64) -> Result<f64> {
    if positive {
        let u = crate::error::positive("u", u).map_err(|e| match e {
            Error::InvalidArgument { name, reason } => Error::invalid(
                name,
                format!(
                    "{reason} (the model declares its parameter positive, as a speed is; a \
                     model whose parameter may take any value declares it so)"
                ),
            ),
            e => e,
        })?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected: a poll asked for runs at the next check on the thread that made the
    /// request, and only there; it stops the work when it says so, and the request goes
    /// back to running otherwise; a set request stays set; [`Cancel::NEVER`] is never set.
    #[test]
    fn a_cancel_request_polls_on_its_own_thread_only() {
        let polls = std::sync::atomic::AtomicUsize::new(0);
        let stop = std::sync::atomic::AtomicBool::new(false);
        let poll = || {
            polls.fetch_add(1, Ordering::Relaxed);
            stop.load(Ordering::Relaxed)
        };
        let cancel = Cancel::with_poll(&poll);
        let handle = cancel.handle();
        assert!(!cancel.is_set());
        assert_eq!(polls.load(Ordering::Relaxed), 0);
        handle.request_poll();
        // Another thread's check goes on without polling, and leaves the request.
        std::thread::scope(|s| s.spawn(|| assert!(!cancel.is_set())).join().unwrap());
        assert_eq!(polls.load(Ordering::Relaxed), 0);
        assert!(!cancel.is_set());
        assert_eq!(polls.load(Ordering::Relaxed), 1);
        assert!(!cancel.is_set());
        assert_eq!(polls.load(Ordering::Relaxed), 1);
        stop.store(true, Ordering::Relaxed);
        handle.request_poll();
        assert!(cancel.is_set());
        assert_eq!(polls.load(Ordering::Relaxed), 2);
        handle.request_poll();
        assert!(cancel.is_set());
        assert_eq!(polls.load(Ordering::Relaxed), 2);

        let plain = Cancel::new();
        plain.handle().request_poll();
        assert!(!plain.is_set());
        let stopped = Cancel::stopped();
        stopped.handle().request_poll();
        assert!(stopped.is_set());
        std::thread::scope(|s| s.spawn(|| plain.handle().set()).join().unwrap());
        assert!(plain.is_set());
        assert!(Control::cancelled_by(&plain).check().is_err());

        Cancel::NEVER.set();
        Cancel::NEVER.handle().request_poll();
        assert!(!Cancel::NEVER.is_set());
        assert!(Control::default().check().is_ok());
    }
}
