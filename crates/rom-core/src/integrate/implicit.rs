//! An implicit (BDF) integrator for stiff full-order models, by diffsol with faer's sparse
//! LU.
//!
//! The system is the same Ẇ = R(W, ū) + b_a(τ; W(0)) as [`crate::integrate::simulation::simulate`] runs
//! with the explicit Dormand–Prince method. diffsol's variable-order BDF method (orders 1
//! to 5) solves each step's implicit equations by Newton's method with the iteration
//! matrix I − hγJ, factorised by faer's sparse LU. The Jacobian J = ∂R/∂W is evaluated at
//! the current state, by Jacobian-vector products ([`Residual::jvp`]: the model's own, or
//! the default central difference) on a column colouring of its sparsity pattern: columns
//! that share no row are probed together, so a banded or block-sparse J costs a few
//! products, not n. The pattern is that of the model's sparse [`Residual::linear_part`]
//! at the equilibrium (a sparse Jacobian or a pattern; assumed to hold the structural
//! non-zeros at every state: where it does not, as for a nonlinearity that couples every
//! state away from equilibrium, Newton's method runs with the partial Jacobian and only
//! converges more slowly), or full for a model without one (small models). diffsol refreshes J only when Newton's convergence slows.
//!
//! A model with a descriptor form E Ẇ = Â W ([`LinearPart::Descriptor`]) is
//! integrated as E Ẇ = E R(W) with E as diffsol's mass matrix: the iteration matrix
//! E − hγEJ then has the pattern of Â ∪ E, sparse even where J's rows E⁻¹(·) are full (the
//! wing's velocity rows), so that each step costs O(n) at any size.

use crate::error::{finite_vector, non_negative, positive, Error, Failure, Result};
use crate::integrate::ode::{
    check_t_eval, step_events, End, Event, EventHit, OdeSystem, Stats, StepEvents, Trajectory,
};
use crate::integrate::simulation::{FullOrder, Simulation};
use crate::model::{Control, LinearPart, Residual, SpanProgress};
use diffsol::{
    FaerContext, FaerSparseLU, FaerSparseMat, FaerVec, JacobianColoring, LinearOp, Matrix,
    OdeBuilder, OdeEquations, OdeEquationsRef, OdeSolverMethod, OdeSolverStopReason, Op,
    ParameterisedOp, UnitCallable, Vector,
};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use std::cell::{Cell, RefCell};

type M = FaerSparseMat<f64>;
type V = FaerVec<f64>;

/// The full-order system as diffsol equations.
struct Equations<'m> {
    sys: &'m dyn OdeSystem,
    w0: Vec<f64>,
    sparsity: SymbolicSparseColMat<usize>,
    coloring: JacobianColoring<M>,
    /// The descriptor form E Ẇ = E R(W): E and diffsol's copy of it; the right-hand side
    /// and its Jacobian-vector products are then E R and E J, whose pattern is Â's.
    mass: Option<(SparseColMat<usize, f64>, M)>,
    /// Scratch for R(W) before the product with E.
    scratch: RefCell<Vec<f64>>,
    /// The first failure of the model, reported after the step that met it.
    error: RefCell<Option<Error>>,
    nfev: Cell<usize>,
    ctx: FaerContext,
}

impl Equations<'_> {
    /// y ← E y in the descriptor form (nothing otherwise).
    fn times_mass(&self, y: &mut [f64]) {
        if let Some((e, _)) = &self.mass {
            let mut x = self.scratch.borrow_mut();
            x.copy_from_slice(y);
            mass_product(e, &x, 0.0, y);
        }
    }

    fn fail(&self, e: Error, y: &mut [f64]) {
        // NaN makes diffsol reject the step; the error is reported after it.
        y.iter_mut().for_each(|v| *v = f64::NAN);
        self.error.borrow_mut().get_or_insert(e);
    }
}

macro_rules! op_types {
    () => {
        type T = f64;
        type V = V;
        type M = M;
        type C = FaerContext;
    };
}

impl Op for Equations<'_> {
    op_types!();
    fn context(&self) -> &FaerContext {
        &self.ctx
    }
    fn nstates(&self) -> usize {
        self.w0.len()
    }
    fn nout(&self) -> usize {
        self.w0.len()
    }
    fn nparams(&self) -> usize {
        0
    }
}

/// R(W, ū) + b_a(τ) and its Jacobian.
struct Rhs<'a, 'm>(&'a Equations<'m>);
/// W(0).
struct Init<'a, 'm>(&'a Equations<'m>);
/// E of the descriptor form.
struct Mass<'a, 'm>(&'a Equations<'m>);

macro_rules! sub_op {
    ($name:ident) => {
        impl Op for $name<'_, '_> {
            op_types!();
            fn context(&self) -> &FaerContext {
                &self.0.ctx
            }
            fn nstates(&self) -> usize {
                self.0.w0.len()
            }
            fn nout(&self) -> usize {
                self.0.w0.len()
            }
            fn nparams(&self) -> usize {
                0
            }
        }
    };
}
sub_op!(Rhs);
sub_op!(Init);
sub_op!(Mass);

/// y = E x + βy.
fn mass_product(e: &SparseColMat<usize, f64>, x: &[f64], beta: f64, y: &mut [f64]) {
    if beta == 0.0 {
        y.iter_mut().for_each(|v| *v = 0.0);
    } else {
        y.iter_mut().for_each(|v| *v *= beta);
    }
    let (s, val) = (e.symbolic(), e.val());
    for (j, xj) in x.iter().enumerate() {
        for p in s.col_range(j) {
            y[s.row_idx()[p]] += val[p] * xj;
        }
    }
}

impl LinearOp for Mass<'_, '_> {
    fn gemv_inplace(&self, x: &V, _t: f64, beta: f64, y: &mut V) {
        let (e, _) = self
            .0
            .mass
            .as_ref()
            .expect("a mass operator only with a descriptor");
        y.for_each_batch_host([x], |y, [x], _| mass_product(e, x, beta, y));
    }

    fn matrix_inplace(&self, _t: f64, y: &mut M) {
        let (_, m) = self
            .0
            .mass
            .as_ref()
            .expect("a mass operator only with a descriptor");
        y.copy_from(m);
    }

    fn sparsity(&self) -> Option<SymbolicSparseColMat<usize>> {
        self.0
            .mass
            .as_ref()
            .map(|(e, _)| e.symbolic().to_owned().expect("valid pattern"))
    }
}

impl diffsol::NonLinearOp for Rhs<'_, '_> {
    fn call_inplace(&self, x: &V, t: f64, y: &mut V) {
        let e = self.0;
        e.nfev.set(e.nfev.get() + 1);
        y.for_each_batch_host([x], |y, [x], _| match e.sys.rhs(t, x, y) {
            Ok(()) => e.times_mass(y),
            Err(err) => e.fail(err, y),
        });
    }
}

impl diffsol::NonLinearOpJacobian for Rhs<'_, '_> {
    fn jac_mul_inplace(&self, x: &V, t: f64, v: &V, y: &mut V) {
        let e = self.0;
        y.for_each_batch_host([x, v], |y, [x, v], _| match e.sys.jvp(t, x, v, y) {
            Ok(()) => e.times_mass(y),
            Err(err) => e.fail(err, y),
        });
    }

    fn jacobian_inplace(&self, x: &V, t: f64, y: &mut M) {
        self.0.coloring.jacobian_inplace(self, x, t, y);
    }

    fn jacobian_sparsity(&self) -> Option<SymbolicSparseColMat<usize>> {
        Some(self.0.sparsity.clone())
    }
}

impl diffsol::ConstantOp for Init<'_, '_> {
    fn call_inplace(&self, _t: f64, y: &mut V) {
        let w0 = &self.0.w0;
        y.for_each_batch_host([], |y, [], _| y.copy_from_slice(w0));
    }
}

impl<'a, 'm> OdeEquationsRef<'a> for Equations<'m> {
    type Mass = Mass<'a, 'm>;
    type Rhs = Rhs<'a, 'm>;
    type Root = ParameterisedOp<'a, UnitCallable<M>>;
    type Init = Init<'a, 'm>;
    type Out = ParameterisedOp<'a, UnitCallable<M>>;
    type Reset = ParameterisedOp<'a, UnitCallable<M>>;
}

impl<'m> OdeEquations for Equations<'m> {
    fn rhs(&self) -> Rhs<'_, 'm> {
        Rhs(self)
    }
    fn mass(&self) -> Option<Mass<'_, 'm>> {
        self.mass.as_ref().map(|_| Mass(self))
    }
    fn init(&self) -> Init<'_, 'm> {
        Init(self)
    }
    fn set_params(&mut self, _p: &V) {}
    fn get_params(&self, _p: &mut V) {}
}

/// The (row, column) entries of a sparse matrix, checked to be n × n.
fn entries(a: &SparseColMat<usize, f64>, n: usize, what: &str) -> Result<Vec<(usize, usize)>> {
    if a.nrows() != n || a.ncols() != n {
        return Err(Error::residual(format!(
            "{what} returned a {} × {} matrix for a model of dimension {n}",
            a.nrows(),
            a.ncols()
        )));
    }
    let s = a.symbolic();
    Ok((0..n)
        .flat_map(|j| s.col_range(j).map(move |p| (s.row_idx()[p], j)))
        .collect())
}

/// The structural pattern of the Jacobian of the right-hand side diffsol sees, with the
/// diagonal (the iteration matrix E − hγJ has it): Â ∪ E of the descriptor form, else the
/// model's sparse Jacobian, else full.
fn pattern<S: Residual + ?Sized>(
    model: &S,
    u: f64,
    descriptor: Option<&crate::model::SparseDescriptor>,
) -> Result<Vec<(usize, usize)>> {
    let n = model.dim();
    let mut nz = match descriptor {
        Some((e, a)) => {
            let mut nz = entries(a, n, "the descriptor matrix Â")?;
            nz.extend(entries(e, n, "the mass matrix E")?);
            nz
        }
        None => match model.linear_part(u)? {
            LinearPart::Sparse(a) => entries(&a, n, "the sparse Jacobian")?,
            LinearPart::Pattern(p) => p.entries(),
            _ => return Ok((0..n).flat_map(|j| (0..n).map(move |i| (i, j))).collect()),
        },
    };
    nz.extend((0..n).map(|i| (i, i)));
    nz.sort_unstable_by_key(|&(i, j)| (j, i));
    nz.dedup();
    Ok(nz)
}

/// The diffsol problem of the full-order system `sys` from `w0`: the Jacobian's pattern
/// (of the descriptor pair when the model has one, which then becomes the mass matrix), its
/// colouring, and the tolerances of `opts`.
fn equations<'m, S: Residual + ?Sized>(
    model: &S,
    sys: &'m FullOrder<'m, S>,
    u: f64,
    w0: &[f64],
    opts: &crate::integrate::ode::Options,
) -> Result<diffsol::OdeSolverProblem<Equations<'m>>> {
    let n = model.dim();
    let descriptor = match crate::linalg::jacobian::resolved_linear_part(model, u)? {
        LinearPart::Descriptor(e, a) => Some((e, a)),
        _ => None,
    };
    let nz = pattern(model, u, descriptor.as_ref())?;
    let ctx = FaerContext::default();
    let mass = match descriptor {
        Some((e, _)) => {
            // `entries` lists E's (row, column) in the order of its values.
            let idx = entries(&e, n, "the mass matrix E")?;
            let m = M::try_from_triplets(n, n, idx, e.val().to_vec(), ctx)
                .map_err(|err| Error::residual(format!("the mass matrix E: {err}")))?;
            Some((e, m))
        }
        None => None,
    };
    let sparsity = <SymbolicSparseColMat<usize> as diffsol::matrix::sparsity::MatrixSparsity<
        M,
    >>::try_from_indices(n, n, nz.clone())
    .map_err(|e| Error::residual(format!("sparsity pattern: {e}")))?;
    let coloring = JacobianColoring::new(&sparsity, &nz, ctx);
    let eqn = Equations {
        sys,
        w0: w0.to_vec(),
        sparsity,
        coloring,
        mass,
        scratch: RefCell::new(vec![0.0; n]),
        error: RefCell::new(None),
        nfev: Cell::new(0),
        ctx,
    };
    OdeBuilder::<M>::new()
        .rtol(opts.rtol)
        .atol([opts.atol])
        .build_from_eqn(eqn)
        .map_err(|e| Error::invalid("rtol", format!("{e}")))
}

/// Integrates the full-order model as `sim` asks with the BDF method, at the tolerances,
/// largest step, step limit and divergence guard of `sim.options` (`first_step` does not
/// apply: diffsol chooses the first step), returning what `sim.record` names at
/// `sim.t_eval` or at every step. Steps end on the gust's breakpoints, and the method
/// restarts there from first order with the derivative of the right limit, as the
/// explicit integrator does. `stats.accepted` counts steps, `stats.rejected` the
/// error-test and Newton failures, `stats.nfev` right-hand sides (the Jacobian-vector
/// products of the Jacobian evaluations not included).
///
/// Fails with [`Error::Integration`] when the state leaves the divergence guard, becomes
/// non-finite or the step size collapses, and with the model's [`Error::Residual`] when
/// its residual fails.
pub fn simulate<S: Residual + ?Sized>(model: &S, sim: &Simulation<'_>) -> Result<Trajectory> {
    simulate_watched(model, sim, &mut |_, _| false)
}

/// The checks of a run's arguments on a model of `n` states.
fn check_simulation(sim: &Simulation<'_>, n: usize) -> Result<()> {
    sim.options.validate()?;
    positive("t_end", sim.t_end)?;
    finite_vector("w0", sim.w0, n)?;
    sim.check_record(n)?;
    if let Some(te) = sim.t_eval {
        check_t_eval(te, 0.0, sim.t_end)?;
        non_negative("t_eval", te.first().copied().unwrap_or(0.0))?;
    }
    Ok(())
}

/// Where steps must end: the input's breakpoints inside (0, t_end), then t_end.
fn stop_times(breakpoints: Vec<f64>, t_end: f64) -> Vec<f64> {
    let mut stops: Vec<f64> = breakpoints
        .into_iter()
        .filter(|&b| b > 0.0 && b < t_end)
        .collect();
    stops.sort_by(f64::total_cmp);
    stops.dedup();
    stops.push(t_end);
    stops
}

/// The run's output so far: the recorded states at the `t_eval` times (interpolated within
/// each step) or after every step.
struct Recorder<'s, 'a> {
    sim: &'s Simulation<'a>,
    ts: Vec<f64>,
    ys: Vec<f64>,
    /// The next `t_eval` index to fill.
    next: usize,
}

impl<'s, 'a> Recorder<'s, 'a> {
    /// The output at t = 0 (and at any `t_eval` times before it).
    fn new(sim: &'s Simulation<'a>) -> Self {
        let mut r = Recorder {
            sim,
            ts: Vec::new(),
            ys: Vec::new(),
            next: 0,
        };
        match sim.t_eval {
            Some(te) => {
                while r.next < te.len() && te[r.next] <= 0.0 {
                    r.ts.push(te[r.next]);
                    sim.record.push(sim.w0, &mut r.ys);
                    r.next += 1;
                }
            }
            None => {
                r.ts.push(0.0);
                sim.record.push(sim.w0, &mut r.ys);
            }
        }
        r
    }

    /// The output of a step that ended at (t, y); `interpolate(τ)` is the state at τ within it.
    fn step(
        &mut self,
        t: f64,
        y: &[f64],
        mut interpolate: impl FnMut(f64) -> Result<Vec<f64>>,
    ) -> Result<()> {
        match self.sim.t_eval {
            Some(te) => {
                while self.next < te.len() && te[self.next] <= t {
                    let w = interpolate(te[self.next])?;
                    self.ts.push(te[self.next]);
                    self.sim.record.push(&w, &mut self.ys);
                    self.next += 1;
                }
            }
            None => {
                self.ts.push(t);
                self.sim.record.push(y, &mut self.ys);
            }
        }
        Ok(())
    }

    fn finish(self, n: usize, stats: Stats, events: Vec<EventHit>, end: End) -> Trajectory {
        Trajectory {
            t: self.ts,
            y: self.ys,
            n: self.sim.recorded_len(n),
            stats,
            events,
            end,
        }
    }
}

/// A step's end state is finite and within the divergence guard.
fn check_state(t: f64, y: &[f64], guard: f64) -> Result<()> {
    let fail = |f: Failure| Error::Integration { t, failure: f };
    if !y.iter().all(|v| v.is_finite()) {
        return Err(fail(Failure::NonFinite));
    }
    let big = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if big > guard {
        return Err(fail(Failure::Diverged { norm: big, guard }));
    }
    Ok(())
}

/// As [`simulate`], calling `watch(t, recorded)` after every step; the run ends there,
/// keeping what it has computed ([`End::Stopped`]), when it returns `true`.
pub fn simulate_watched<S: Residual + ?Sized>(
    model: &S,
    sim: &Simulation<'_>,
    watch: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<Trajectory> {
    let n = model.dim();
    let (u, t_end, w0) = (sim.u, sim.t_end, sim.w0);
    let opts = &sim.options;
    check_simulation(sim, n)?;
    // A start beyond the guard fails as its first step would, before any evaluation.
    check_state(0.0, w0, opts.divergence_guard)?;
    let sys = FullOrder::new(model, u, w0, sim.gust)?;
    // A failure on a non-finite state after the residual returned non-finite values at a
    // finite state is the residual's (see `FullOrder::blame`).
    let mut run = || -> Result<Trajectory> {
        let mut problem = equations(model, &sys, u, w0, opts)?;
        // diffsol stops at 5000 steps by default; the limit here is the options' max_steps.
        problem.ode_options.max_number_timesteps = opts.max_steps + 1;
        let eqn = &problem.eqn;
        let mut solver = bdf_solver(&problem)?;
        let stops = stop_times(sys.breakpoints(), t_end);
        let mut next_stop = 0;
        solver
            .set_stop_time(stops[0])
            .map_err(|e| Error::invalid("t_end", format!("{e}")))?;
        let mut out = Recorder::new(sim);
        let mut recorded = Vec::with_capacity(sim.recorded_len(n));
        let mut right_limit = vec![0.0; n];
        let mut g_prev = Event::initial_values(sim.events, 0.0, w0)?;
        let (mut t_prev, mut hits) = (0.0, Vec::new());
        let mut progress = SpanProgress::new(0.0, t_end);
        loop {
            let (reason, t, y) = bdf_step(&mut solver, eqn, opts.divergence_guard)?;
            let interpolate = |tau: f64| state_at(&solver, t, tau);
            // Events on BDF's interpolant of the step; a terminal one ends the run there.
            let stop = bdf_step_events(
                sim.events,
                &mut g_prev,
                (t_prev, t),
                &y,
                &interpolate,
                &mut hits,
            )?;
            t_prev = t;
            match &stop {
                Some((_, tc, yc)) => out.step(*tc, yc, interpolate)?,
                None => out.step(t, &y, interpolate)?,
            }
            let st = solver.get_statistics();
            let stats = bdf_stats(st, eqn);
            if let Some((i, _, _)) = stop {
                return Ok(out.finish(n, stats, hits, End::Event(i)));
            }
            let reached = matches!(reason, OdeSolverStopReason::TstopReached);
            let at_stop = reached && t == stops[next_stop];
            let done = (at_stop && next_stop + 1 == stops.len()) || t >= t_end;
            progress.reach(&sim.control, t);
            if let Some(end) = watched_end(done, t, &y, sim, &mut recorded, watch) {
                return Ok(out.finish(n, stats, hits, end));
            }
            check_limits(t, st.number_of_steps, opts.max_steps, &sim.control)?;
            if at_stop {
                restart_at_breakpoint(&mut solver, &sys, t, &y, &mut right_limit)?;
                next_stop += 1;
            }
            set_next_stop_time(&mut solver, t, stops[next_stop], opts.max_step, reached)?;
        }
    };
    run().map_err(|e| sys.blame(e))
}

/// diffsol's BDF solver of the full-order system.
type Solver<'p, 'm> = diffsol::Bdf<'p, Equations<'m>, FaerSparseLU<f64>>;

/// The BDF solver of `problem`, set up at t = 0; a failure there is the model's first, else
/// a non-finite state at t = 0.
fn bdf_solver<'p, 'm>(
    problem: &'p diffsol::OdeSolverProblem<Equations<'m>>,
) -> Result<Solver<'p, 'm>> {
    let eqn = &problem.eqn;
    let fail = |t: f64, f: Failure| Error::Integration { t, failure: f };
    problem.bdf::<FaerSparseLU<f64>>().map_err(|_| {
        eqn.error
            .borrow_mut()
            .take()
            .unwrap_or(fail(0.0, Failure::NonFinite))
    })
}

/// One BDF step and its failures: the model's (the first met during the step), else the
/// solver's — a step-size collapse at a finite state, a non-finite state otherwise — then
/// an end state that is non-finite or beyond the divergence `guard`. Returns why the step
/// stopped, its end time t and its state there.
fn bdf_step(
    solver: &mut Solver<'_, '_>,
    eqn: &Equations<'_>,
    guard: f64,
) -> Result<(OdeSolverStopReason<f64>, f64, Vec<f64>)> {
    let fail = |t: f64, f: Failure| Error::Integration { t, failure: f };
    let step = solver.step();
    if let Some(e) = eqn.error.borrow_mut().take() {
        return Err(e);
    }
    let state = solver.state();
    let (t, h) = (state.t, state.h);
    let reason = step.map_err(|_| {
        let y = state.y.clone_as_vec();
        if y.iter().all(|v| v.is_finite()) {
            fail(t, Failure::StepUnderflow { h })
        } else {
            fail(t, Failure::NonFinite)
        }
    })?;
    let y = state.y.clone_as_vec();
    check_state(t, &y, guard)?;
    Ok((reason, t, y))
}

/// The state at `tau` on BDF's interpolant of the last step, which ended at `t`; a failure
/// there is a non-finite state at t.
fn state_at(solver: &Solver<'_, '_>, t: f64, tau: f64) -> Result<Vec<f64>> {
    solver
        .interpolate(tau)
        .map(|w| w.clone_as_vec())
        .map_err(|_| Error::Integration {
            t,
            failure: Failure::NonFinite,
        })
}

/// The events' zeros in the step (t_prev, t] that ended at `y`, located on the step's
/// interpolant ([`step_events`]) and appended to `hits`. Returns the terminal event among
/// them: its index, time and state (that of its located zero, else `y`).
fn bdf_step_events(
    events: &[Event<'_>],
    g_prev: &mut [f64],
    (t_prev, t): (f64, f64),
    y: &[f64],
    interpolate: &dyn Fn(f64) -> Result<Vec<f64>>,
    hits: &mut Vec<EventHit>,
) -> Result<Option<(usize, f64, Vec<f64>)>> {
    let StepEvents {
        hits: found,
        terminal,
    } = step_events(events, g_prev, (t_prev, t), y, &mut |tau, w| {
        w.copy_from_slice(&interpolate(tau)?);
        Ok(())
    })?;
    let stop = terminal.map(|(i, tc)| {
        let at = found.iter().rfind(|h| h.event == i && h.t == tc);
        (i, tc, at.map_or_else(|| y.to_vec(), |h| h.y.clone()))
    });
    hits.extend(found);
    Ok(stop)
}

/// The run's counters: right-hand sides `eqn` counted, the solver's steps, and its
/// error-test and Newton failures as rejected steps.
fn bdf_stats(st: &diffsol::ode_solver::OdeSolverStatistics, eqn: &Equations<'_>) -> Stats {
    Stats {
        nfev: eqn.nfev.get(),
        accepted: st.number_of_steps,
        rejected: st.number_of_error_test_failures + st.number_of_nonlinear_solver_fails,
    }
}

/// How the run ends after its step to (t, y), if it does: [`End::Completed`] when it is
/// `done`, else [`End::Stopped`] when `watch(t, recorded)` asks, `recorded` being what
/// `sim.record` names of y.
fn watched_end(
    done: bool,
    t: f64,
    y: &[f64],
    sim: &Simulation<'_>,
    recorded: &mut Vec<f64>,
    watch: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Option<End> {
    recorded.clear();
    sim.record.push(y, recorded);
    let stopped = !done && watch(t, recorded);
    if done || stopped {
        let end = if done { End::Completed } else { End::Stopped };
        return Some(end);
    }
    None
}

/// Fails at t when the run has taken `max_steps` steps or its cancel flag is set.
fn check_limits(t: f64, steps: usize, max_steps: usize, control: &Control<'_>) -> Result<()> {
    if steps >= max_steps {
        return Err(Error::Integration {
            t,
            failure: Failure::StepLimit { steps: max_steps },
        });
    }
    control.check_at(t)
}

/// A breakpoint at (t, y): the input may jump, so the method restarts from first order with
/// the right limit's derivative f(t⁺, y) (`right_limit`, scratch) as the state's ẏ
/// (diffsol re-initialises a modified state).
fn restart_at_breakpoint(
    solver: &mut Solver<'_, '_>,
    sys: &impl OdeSystem,
    t: f64,
    y: &[f64],
    right_limit: &mut [f64],
) -> Result<()> {
    sys.rhs(t, y, right_limit)?;
    let dy = solver.state_mut().dy;
    dy.for_each_batch_host([], |d, [], _| d.copy_from_slice(right_limit));
    Ok(())
}

/// Sets where the next step from t ends: at the cap t + `max_step` when that comes before
/// the next `stop` (breakpoint or t_end) and the step diffsol proposes would pass it; else at
/// `stop`, set again once the last stop time was `reached` (diffsol then unsets it). A stop
/// closer than the proposed step shortens that step to land on it.
fn set_next_stop_time(
    solver: &mut Solver<'_, '_>,
    t: f64,
    stop: f64,
    max_step: f64,
    reached: bool,
) -> Result<()> {
    let cap = t + max_step;
    let proposed = solver.state().h;
    if cap < stop && t + proposed > cap {
        solver
            .set_stop_time(cap)
            .map_err(|e| Error::invalid("max_step", format!("{e}")))?;
    } else if reached {
        solver
            .set_stop_time(stop)
            .map_err(|e| Error::invalid("t_end", format!("{e}")))?;
    }
    Ok(())
}
