//! A model's response: the full-order system Ẇ = R(W, (ū, W_g(τ))) + b_a(τ; W(0)) as an
//! initial-value problem ([`FullOrder`]), and the one description of a run of a model or a
//! reduced-order model ([`Simulation`]): parameter, start, input, output times, what is
//! recorded, tolerances, progress and cancellation.

use crate::error::{finite_vector, Error, Result};
use crate::model::{initial_forcing_for, Cancel, Control, Input, Output, Residual, Theta};

/// A decaying forcing term is dropped once exp(−rate·τ) < 1e-16 (rate·τ > 36.84): it has
/// then fallen below double-precision resolution of its own initial size.
pub const FORCING_CUTOFF: f64 = 36.84;

/// The full-order system Ẇ = R(W, (ū, W_g(τ))) + b_a(τ; W(0)) as an ODE right-hand side.
pub struct FullOrder<'a, M: Residual + ?Sized> {
    model: &'a M,
    u: f64,
    gust: Option<&'a dyn Input>,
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

    /// The parameter ū of the system.
    pub fn parameter(&self) -> f64 {
        self.u
    }

    /// Adds the initial-condition forcing b_a(t) to `dw`.
    fn add_forcing(&self, t: f64, dw: &mut [f64]) {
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

    /// f(t, w) into `f` and the central difference (f(ū + h) − f(ū − h))/(2h) of the same
    /// state into `du`, the three evaluations in one [`Residual::residual_batch`] call.
    pub fn rhs_and_parameter_difference(
        &self,
        t: f64,
        w: &[f64],
        h: f64,
        f: &mut [f64],
        du: &mut [f64],
    ) -> Result<()> {
        let n = w.len();
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        let mut points = crate::error::try_with_capacity(3 * n, "the parameter difference")?;
        (0..3).for_each(|_| points.extend_from_slice(w));
        let thetas = [self.u, self.u + h, self.u - h].map(|u| Theta { u, wg });
        let mut r = crate::error::try_zeros(3 * n, "the parameter difference")?;
        self.model
            .residual_batch(&points, &thetas, &mut r)
            .map_err(|e| e.at_time(t))?;
        f.copy_from_slice(&r[..n]);
        self.add_forcing(t, f);
        for (d, (p, m)) in du.iter_mut().zip(r[n..2 * n].iter().zip(&r[2 * n..])) {
            *d = (p - m) / (2.0 * h);
        }
        Ok(())
    }

    /// ∂f/∂W at (t, w), n × n column-major ([`Residual::jacobian_at`]; the initial-condition
    /// forcing does not depend on the state).
    pub fn jacobian(&self, t: f64, w: &[f64], out: &mut [f64]) -> Result<()> {
        let wg = self.gust.map_or(0.0, |g| g.value(t));
        self.model
            .jacobian_at(w, Theta { u: self.u, wg }, out)
            .map_err(|e| e.at_time(t))
    }

    /// The system at reduced velocity `u`, started from `w0`, with an optional gust.
    pub fn new(model: &'a M, u: f64, w0: &[f64], gust: Option<&'a dyn Input>) -> Result<Self> {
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
        self.add_forcing(t, dw);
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
/// use rom_core::{integrate::simulation::{self, Simulation}, Aerofoil, AerofoilParams};
/// let af = Aerofoil::new(AerofoilParams::default())?;
/// let mut w0 = vec![0.0; 10];
/// w0[1] = 0.05;
/// let t: Vec<f64> = (0..=100).map(|k| k as f64).collect();
/// let tr = simulation::simulate(&af, &Simulation::new(5.0, 100.0, &w0).t_eval(&t))?;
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
    pub gust: Option<&'a dyn Input>,
    /// Output times (sorted, within [0, t_end]); `None`: 0 and every accepted step.
    pub t_eval: Option<&'a [f64]>,
    /// What the trajectory holds.
    pub record: Record<'a>,
    /// Integration tolerances and limits.
    pub options: crate::integrate::ode::Options,
    /// Progress through [0, t_end] and cancellation (see [`Simulation::control`]).
    pub control: Control<'a>,
    /// The time integrator of a full-order run.
    pub integrator: Integrator,
    /// Events g(t, W) of the full-order state W (a reduced model's reconstruction), located
    /// on the way with either integrator: their zeros are the trajectory's `events` (with
    /// W there), and a terminal one ends the run ([`crate::integrate::ode::End::Event`]).
    pub events: &'a [crate::integrate::ode::Event<'a>],
}

/// The time integrator of a full-order run ([`simulate`]); a reduced model's run is always
/// explicit (its dynamics are not stiff).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// The explicit Dormand–Prince 5(4) pair with its continuous extension (RK45).
    #[default]
    Rk45,
    /// diffsol's variable-order BDF with sparse LU, for stiff models such as a finely
    /// discretised wing ([`crate::integrate::implicit`]; the `bdf` feature).
    Bdf,
}

/// What a simulated trajectory holds at every output time.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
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
            control: Control::default(),
            integrator: Integrator::Rk45,
            events: &[],
        }
    }
    /// Driven by `gust`.
    pub fn gust(self, gust: &'a dyn Input) -> Self {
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
    pub fn cancel(self, flag: &'a Cancel<'a>) -> Self {
        self.control(Control {
            cancel: flag,
            ..self.control
        })
    }
    /// Reports progress to `control` as (percent of [0, t_end] done, 100), after the
    /// steps that complete another percent, with either integrator, and ends with
    /// [`crate::Failure::Interrupted`] once its flag is set.
    pub fn control(self, control: Control<'a>) -> Self {
        Simulation { control, ..self }
    }
    /// Integrates a full-order run with `integrator`.
    pub fn integrator(self, integrator: Integrator) -> Self {
        Simulation { integrator, ..self }
    }
    /// Whether the integration of `n` states keeps to the calling thread: by RK45, with
    /// less output than is filled in parallel (BDF's linear algebra and a long output's
    /// fill use rayon's pool). The built-in models' evaluations keep to it too; a model's
    /// own evaluations are its own.
    pub fn is_sequential(&self, n: usize) -> bool {
        self.integrator == Integrator::Rk45
            && !crate::integrate::ode::fills_in_parallel(self.t_eval.map_or(0, <[f64]>::len), n)
    }
    /// Locates the zeros of `events` on the way.
    pub fn events(self, events: &'a [crate::integrate::ode::Event<'a>]) -> Self {
        Simulation { events, ..self }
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
    /// times, options, progress and cancellation.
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
            control: self.control,
        }
    }
}

/// Integrates the full-order model as `sim` asks, with `sim.integrator`. The trajectory
/// holds what `sim.record` names.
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
    match sim.integrator {
        Integrator::Rk45 => explicit(model, sim, watch),
        #[cfg(feature = "bdf")]
        Integrator::Bdf => crate::integrate::implicit::simulate_watched(model, sim, watch),
        #[cfg(not(feature = "bdf"))]
        Integrator::Bdf => Err(Error::invalid(
            "integrator",
            "BDF needs rom-core's `bdf` feature",
        )),
    }
}

/// The run by the explicit Dormand–Prince method.
fn explicit<M: Residual + ?Sized>(
    model: &M,
    sim: &Simulation<'_>,
    watch: &mut dyn FnMut(f64, &[f64]) -> bool,
) -> Result<crate::integrate::ode::Trajectory> {
    let n = model.dim();
    sim.check_record(n)?;
    let sys = FullOrder::new(model, sim.u, sim.w0, sim.gust)?;
    let problem = sim.problem(&sys, sim.w0);
    let run = match sim.record {
        Record::States => problem.solve_with(sim.events, watch),
        Record::Outputs(outs) => {
            let mut y = vec![0.0; outs.len()];
            problem
                .solve_with(sim.events, &mut |t, w| {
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
