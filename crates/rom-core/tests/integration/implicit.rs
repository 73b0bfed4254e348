//! The BDF integrator with sparse LU against the Dormand–Prince RK45 on the same models.

use crate::support::chain::Chain;
use rom_core::faer::sparse::{SparseColMat, Triplet};
use rom_core::integrate::implicit;
use rom_core::integrate::ode::Options;
use rom_core::integrate::simulation::{self, Integrator, Simulation};
use rom_core::model::{Residual, Theta};
use rom_core::{Aerofoil, AerofoilParams, Error, Result};

fn rk45(
    m: &dyn Residual,
    u: f64,
    t_end: f64,
    w0: &[f64],
    t: &[f64],
    rtol: f64,
    atol: f64,
) -> rom_core::Trajectory {
    struct D<'a>(&'a dyn Residual);
    impl Residual for D<'_> {
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn residual(&self, w: &[f64], th: Theta, o: &mut [f64]) -> Result<()> {
            self.0.residual(w, th, o)
        }
        fn initial_forcing(&self) -> Vec<rom_core::model::DecayingForcing> {
            self.0.initial_forcing()
        }
    }
    let o = Options {
        rtol,
        atol,
        ..Default::default()
    };
    simulation::simulate(&D(m), &Simulation::new(u, t_end, w0).t_eval(t).options(o)).unwrap()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn aerofoil_lco_agrees_with_rk45() {
    // Above the flutter speed 6.2851 the hardening spring (β₃ = 3) gives a limit cycle;
    // the start at 5° pitch includes the Wagner initial-condition forcing.
    let af = Aerofoil::new(AerofoilParams {
        beta3: 3.0,
        ..Default::default()
    })
    .unwrap();
    let mut w0 = vec![0.0; 10];
    w0[1] = 5f64.to_radians();
    let t: Vec<f64> = (0..=300).map(|k| k as f64).collect();
    // Expected: the explicit RK45 at tight tolerance.
    let d = bdf_against_rk45(&af, &w0, &t);
    assert!(d < 1e-6, "max |W_bdf − W_rk45| = {d:e}");
}

/// max |W_bdf − W_rk45| at ū = 6.6 over the output times `t` (from 0): BDF at rtol 1e-9,
/// atol 1e-12 against RK45 at 1e-11, 1e-13; the output times are checked to be `t`.
fn bdf_against_rk45<M: Residual>(model: &M, w0: &[f64], t: &[f64]) -> f64 {
    let t_end = *t.last().unwrap();
    let r = rk45(model, 6.6, t_end, w0, t, 1e-11, 1e-13);
    let b = implicit::simulate(
        model,
        &Simulation::new(6.6, t_end, w0).t_eval(t).options(Options {
            rtol: 1e-9,
            atol: 1e-12,
            ..Options::default()
        }),
    )
    .unwrap();
    assert_eq!(b.t, t);
    max_abs_diff(&b.y, &r.y)
}

#[test]
fn sparse_nonlinear_model_agrees_with_rk45() {
    // The aerofoil coupled to a chain of 200 states: a sparse Jacobian, coloured.
    let ch = Chain::new(200, 0.01);
    let mut w0 = vec![0.0; ch.dim()];
    w0[1] = 5f64.to_radians();
    w0[10] = 0.1;
    let t: Vec<f64> = (0..=100).map(|k| k as f64).collect();
    let d = bdf_against_rk45(&ch, &w0, &t);
    assert!(d < 1e-6, "max |W_bdf − W_rk45| = {d:e}");
}

/// ẋ_i = −λ_i x_i + x_{i−1}, λ_i log-spaced over [1e-1, 1e5]: lower bidiagonal, so the
/// eigenvalues are exactly −λ_i.
struct Stiff {
    lambda: Vec<f64>,
}

impl Stiff {
    fn new(n: usize) -> Self {
        Stiff {
            lambda: (0..n)
                .map(|i| 10f64.powf(-1.0 + 6.0 * i as f64 / (n - 1) as f64))
                .collect(),
        }
    }
}

impl Residual for Stiff {
    fn dim(&self) -> usize {
        self.lambda.len()
    }
    fn residual(&self, w: &[f64], _t: Theta, out: &mut [f64]) -> Result<()> {
        for i in 0..w.len() {
            out[i] = -self.lambda[i] * w[i] + if i > 0 { w[i - 1] } else { 0.0 };
        }
        Ok(())
    }
    fn linear_part(&self, _u: f64) -> Result<rom_core::model::LinearPart> {
        let n = self.dim();
        let mut t: Vec<_> = (0..n)
            .map(|i| Triplet::new(i, i, -self.lambda[i]))
            .collect();
        t.extend((1..n).map(|i| Triplet::new(i, i - 1, 1.0)));
        SparseColMat::try_new_from_triplets(n, n, &t)
            .map(rom_core::model::LinearPart::Sparse)
            .map_err(|e| rom_core::Error::residual(format!("{e:?}")))
    }
}

#[test]
fn stiff_system_takes_far_fewer_steps() {
    let s = Stiff::new(40);
    let w0 = vec![1.0; 40];
    let t = [1.0, 5.0, 20.0];
    let r = rk45(&s, 1.0, 20.0, &w0, &t, 1e-8, 1e-10);
    let b = implicit::simulate(
        &s,
        &Simulation::new(1.0, 20.0, &w0).t_eval(&t).options(Options {
            rtol: 1e-8,
            atol: 1e-10,
            ..Options::default()
        }),
    )
    .unwrap();
    let (nr, nb) = (
        r.stats.accepted + r.stats.rejected,
        b.stats.accepted + b.stats.rejected,
    );
    // RK45 is held near its stability limit h ≈ 3.3/1e5 for all of t ∈ [0, 20]: ~6e5
    // steps; BDF steps by accuracy alone.
    assert!(nr > 100 * nb, "RK45 {nr} steps, BDF {nb} steps");
    let d = max_abs_diff(&b.y, &r.y);
    assert!(d < 1e-5, "max |x_bdf − x_rk45| = {d:e}");
}

#[test]
fn bad_input_and_failing_residual_are_errors() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let w0 = vec![0.0; 10];
    let name = |r: Result<rom_core::Trajectory>| match r {
        Err(Error::InvalidArgument { name, .. }) => name,
        other => panic!("expected an invalid argument, got {other:?}"),
    };
    assert_eq!(
        name(implicit::simulate(
            &af,
            &Simulation::new(6.0, 10.0, &w0[..3]).options(Options {
                rtol: 1e-6,
                atol: 1e-9,
                ..Options::default()
            })
        )),
        "w0"
    );
    assert_eq!(
        name(implicit::simulate(
            &af,
            &Simulation::new(6.0, 10.0, &w0).options(Options {
                rtol: 0.0,
                atol: 1e-9,
                ..Options::default()
            })
        )),
        "rtol"
    );
    assert_eq!(
        name(implicit::simulate(
            &af,
            &Simulation::new(6.0, -1.0, &w0).options(Options {
                rtol: 1e-6,
                atol: 1e-9,
                ..Options::default()
            })
        )),
        "t_end"
    );
    assert_eq!(
        name(implicit::simulate(
            &af,
            &Simulation::new(-6.0, 10.0, &w0).options(Options {
                rtol: 1e-6,
                atol: 1e-9,
                ..Options::default()
            })
        )),
        "u"
    );
    assert_eq!(
        name(implicit::simulate(
            &af,
            &Simulation::new(6.0, 10.0, &w0)
                .t_eval(&[2.0, 1.0])
                .options(Options {
                    rtol: 1e-6,
                    atol: 1e-9,
                    ..Options::default()
                })
        )),
        "t_eval"
    );
    struct Failing;
    impl Residual for Failing {
        fn dim(&self) -> usize {
            2
        }
        fn residual(&self, w: &[f64], _t: Theta, out: &mut [f64]) -> Result<()> {
            if w[0] < 0.5 {
                return Err(Error::residual("out of range"));
            }
            out[0] = -w[0];
            out[1] = -w[1];
            Ok(())
        }
    }
    let r = implicit::simulate(
        &Failing,
        &Simulation::new(1.0, 10.0, &[1.0, 1.0]).options(Options {
            rtol: 1e-6,
            atol: 1e-9,
            ..Options::default()
        }),
    );
    assert!(matches!(r, Err(Error::Residual { .. })), "{r:?}");
    // An unstable linear system runs into the divergence guard.
    struct Growing;
    impl Residual for Growing {
        fn dim(&self) -> usize {
            1
        }
        fn residual(&self, w: &[f64], _t: Theta, out: &mut [f64]) -> Result<()> {
            out[0] = w[0];
            Ok(())
        }
    }
    let r = implicit::simulate(
        &Growing,
        &Simulation::new(1.0, 100.0, &[1.0]).options(Options {
            rtol: 1e-6,
            atol: 1e-9,
            ..Options::default()
        }),
    );
    assert!(
        matches!(
            r,
            Err(Error::Integration {
                failure: rom_core::Failure::Diverged { .. },
                ..
            })
        ),
        "{r:?}"
    );
}

/// A long run takes more steps than diffsol's default limit of 5000 (which used to end it
/// early, reported as a step-size underflow): the harmonic oscillator ẋ = y, ẏ = −x over
/// 500 periods, whose exact solution x = cos t the end state must match.
#[test]
fn long_runs_are_not_cut_at_five_thousand_steps() {
    struct Oscillator;
    impl Residual for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn residual(&self, w: &[f64], _t: Theta, out: &mut [f64]) -> Result<()> {
            out[0] = w[1];
            out[1] = -w[0];
            Ok(())
        }
    }
    let t_end = 1000.0 * std::f64::consts::PI;
    let tr = implicit::simulate(
        &Oscillator,
        &Simulation::new(1.0, t_end, &[1.0, 0.0])
            .t_eval(&[t_end])
            .options(Options {
                rtol: 1e-8,
                atol: 1e-10,
                ..Options::default()
            }),
    )
    .unwrap();
    assert!(tr.stats.accepted > 5000, "{:?}", tr.stats);
    let end = tr.state(tr.t.len() - 1).unwrap();
    // Global error: the phase error accumulates over 500 periods (measured: x = 0.99995 after
    // 80,670 steps at rtol 1e-8); 1e-2 still fails a run that stops early or drifts.
    assert!(
        (end[0] - 1.0).abs() < 1e-2 && end[1].abs() < 1e-2,
        "{end:?}"
    );
}

/// The aerofoil below flutter (ū = 6.0) from rest, driven by `gust`: BDF at rtol 1e-9,
/// atol 1e-12 and the largest step `max_step`, against RK45 at 1e-11, 1e-13 on the same
/// equations; the BDF trajectory at every step and max |W_bdf − W_rk45| at t = 0, 1, …, 80.
fn gust_response(gust: &rom_core::Gust, max_step: f64) -> (rom_core::Trajectory, f64) {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let w0 = vec![0.0; 10];
    let t: Vec<f64> = (0..=80).map(f64::from).collect();
    let tight = Options {
        rtol: 1e-11,
        atol: 1e-13,
        ..Options::default()
    };
    let reference = Simulation::new(6.0, 80.0, &w0).gust(gust).options(tight);
    let r = simulation::simulate(&af, &reference.t_eval(&t)).unwrap();
    let bdf = Simulation::new(6.0, 80.0, &w0)
        .gust(gust)
        .integrator(Integrator::Bdf)
        .options(Options {
            rtol: 1e-9,
            atol: 1e-12,
            max_step,
            ..Options::default()
        });
    let b = simulation::simulate(&af, &bdf.t_eval(&t)).unwrap();
    assert_eq!(b.t, t);
    let steps = simulation::simulate(&af, &bdf).unwrap();
    (steps, max_abs_diff(&b.y, &r.y))
}

#[test]
fn gust_responses_agree_with_rk45_and_steps_end_on_the_breakpoints() {
    // The sharp-edged gust jumps at τ = 10: a BDF step across it would see the jump inside
    // one step's interpolant; the 1-cosine gust has kinks at τ = 10 and 30.
    let sharp = rom_core::Gust::sharp_edged(0.01, 10.0).unwrap();
    let cosine = rom_core::Gust::one_minus_cosine(0.05, 20.0, 10.0).unwrap();
    for (gust, breakpoints) in [(&sharp, vec![10.0]), (&cosine, vec![10.0, 30.0])] {
        let (steps, d) = gust_response(gust, f64::INFINITY);
        let peak = steps.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // The response is excited (max |W| ≈ 4–6, the aerodynamic states included) and
        // agrees to 1e-7 (measured: 4e-9 and 8e-9).
        assert!(peak > 1.0, "{gust:?}: peak {peak:e}");
        assert!(d < 1e-7, "{gust:?}: max |W_bdf − W_rk45| = {d:e}");
        for b in breakpoints {
            assert!(steps.t.contains(&b), "{gust:?}: no step ends at τ = {b}");
        }
    }
}

#[test]
fn bdf_steps_are_at_most_max_step() {
    let gust = rom_core::Gust::one_minus_cosine(0.05, 20.0, 10.0).unwrap();
    let (free, _) = gust_response(&gust, f64::INFINITY);
    let widest = free.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    // Without a bound the BDF steps grow beyond 0.5 on this smooth response …
    assert!(widest > 0.5, "widest step {widest}");
    // … and with max_step = 0.25 none is wider, with the same answer (measured: 5e-9).
    let (bounded, d) = gust_response(&gust, 0.25);
    let widest = bounded
        .t
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    assert!(widest <= 0.25 * (1.0 + 1e-12), "widest step {widest}");
    assert!(d < 1e-7, "max |W_bdf − W_rk45| = {d:e}");
}

#[test]
fn the_one_entry_point_runs_bdf_as_the_implicit_module_does_and_a_watch_stops_it() {
    let af = Aerofoil::new(AerofoilParams {
        beta3: 3.0,
        ..Default::default()
    })
    .unwrap();
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.05;
    let sim = Simulation::new(6.6, 50.0, &w0).options(Options {
        rtol: 1e-8,
        atol: 1e-11,
        ..Options::default()
    });
    // Bit for bit: `simulate` with Integrator::Bdf is the implicit module's run.
    let a = simulation::simulate(&af, &sim.integrator(Integrator::Bdf)).unwrap();
    let b = implicit::simulate(&af, &sim).unwrap();
    assert_eq!((&a.t, &a.y), (&b.t, &b.y));
    // A watch that asks to stop past τ = 20 ends the run at the first step beyond it,
    // keeping the steps so far: they are the uninterrupted run's.
    let mut calls = 0;
    let stopped =
        simulation::simulate_watched(&af, &sim.integrator(Integrator::Bdf), &mut |t, w| {
            calls += 1;
            assert_eq!(w.len(), 10);
            t > 20.0
        })
        .unwrap();
    assert_eq!(stopped.end, rom_core::integrate::ode::End::Stopped);
    let k = stopped.t.len();
    assert!(stopped.t[k - 1] > 20.0 && stopped.t[k - 2] <= 20.0);
    assert_eq!(calls, k - 1);
    assert_eq!(&stopped.t[..], &a.t[..k]);
    assert_eq!(&stopped.y[..], &a.y[..10 * k]);
}

#[test]
fn a_reduced_model_refuses_the_implicit_integrator() {
    use rom_core::rom::{Rom, RomOptions};
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let modes = [rom_core::linalg::eigen::ModeSelector::Critical];
    let rom = Rom::build(&af, 6.2851, &modes, RomOptions::default()).unwrap();
    let w0 = vec![0.0; 10];
    let r = rom.simulate(&Simulation::new(6.0, 1.0, &w0).integrator(Integrator::Bdf));
    assert!(
        matches!(&r, Err(Error::InvalidArgument { name, .. }) if name == "integrator"),
        "{r:?}"
    );
}

#[test]
fn events_are_located_through_a_simulation_by_either_integrator_and_on_a_reduced_model() {
    use rom_core::integrate::ode::{Direction, End, Event};
    // The linear aerofoil below flutter (ū = 6 < 6.2851) from a pitch disturbance: α = W[1]
    // oscillates (period about 75) and decays. Rising zeros of α.
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.05;
    let tight = Options {
        rtol: 1e-10,
        atol: 1e-13,
        ..Options::default()
    };
    let alpha = |_: f64, w: &[f64]| w[1];
    let rising = [Event::new(&alpha, Direction::Rising)];
    let sim = Simulation::new(6.0, 600.0, &w0).options(tight);
    let rk = simulation::simulate(&af, &sim.events(&rising)).unwrap();
    assert!(rk.events.len() >= 5, "{}", rk.events.len());
    // Expected: α vanishes at each located time, as a run without events computes it
    // there by its dense output, and rises (α slightly later is positive).
    for h in &rk.events {
        assert_eq!((h.event, h.y.len()), (0, 10));
        assert!(h.y[1].abs() < 1e-12, "{}", h.y[1]);
        let at = [h.t, h.t + 1e-3];
        let check = simulation::simulate(&af, &sim.t_eval(&at)).unwrap();
        assert!(check.y[1].abs() < 1e-9, "{}", check.y[1]);
        assert!(check.y[10 + 1] > 0.0);
    }
    // BDF on the same equations finds the same zeros: α from the RK45 run's dense output
    // vanishes at BDF's times to 1e-10 (measured up to 3e-11). Their times differ by up to
    // 2e-5 late in the run, as α's slope decays with the oscillation.
    let bdf_opts = Options {
        rtol: 1e-10,
        atol: 1e-12,
        ..Options::default()
    };
    let bdf = sim.options(bdf_opts).integrator(Integrator::Bdf);
    let b = simulation::simulate(&af, &bdf.events(&rising)).unwrap();
    assert_eq!(b.events.len(), rk.events.len());
    let at: Vec<f64> = b.events.iter().map(|h| h.t).collect();
    let check = simulation::simulate(&af, &sim.t_eval(&at)).unwrap();
    for (k, h) in b.events.iter().enumerate() {
        assert!(h.y[1].abs() < 1e-12, "{}", h.y[1]);
        assert!(check.y[10 * k + 1].abs() < 1e-10, "{}", check.y[10 * k + 1]);
    }
    // A terminal event ends either run at the first zero, with the state there last.
    let first = [Event::new(&alpha, Direction::Rising).terminal()];
    for s in [sim, bdf] {
        let tr = simulation::simulate(&af, &s.events(&first)).unwrap();
        assert_eq!((tr.end, tr.events.len()), (End::Event(0), 1));
        let t_last = *tr.t.last().unwrap();
        assert!((t_last - rk.events[0].t).abs() < 1e-7, "{t_last}");
        assert_eq!(t_last, tr.events[0].t);
        assert!(tr.state(tr.t.len() - 1).unwrap()[1].abs() < 1e-9);
    }
    // A reduced model: the events see its reconstructed full-order state, and the hits
    // hold that state.
    let rom = critical_rom(&af);
    let (tr, _) = rom.simulate(&sim.events(&rising)).unwrap();
    assert!(tr.events.len() >= 5);
    for h in &tr.events {
        assert_eq!(h.y.len(), 10);
        assert!(h.y[1].abs() < 1e-12, "{}", h.y[1]);
        let (check, _) = rom.simulate(&sim.t_eval(&[h.t])).unwrap();
        assert!(check.y[1].abs() < 1e-9, "{}", check.y[1]);
    }
}

/// The reduced model of `af` on its critical pair at the paper's flutter speed.
fn critical_rom(af: &Aerofoil) -> rom_core::rom::Rom {
    let modes = [rom_core::linalg::eigen::ModeSelector::Critical];
    rom_core::rom::Rom::build(af, 6.2851, &modes, Default::default()).unwrap()
}

#[test]
fn progress_goes_through_the_time_span_once_with_either_integrator_and_on_a_reduced_model() {
    use rom_core::model::Cancel;
    use rom_core::model::Control;
    use std::sync::Mutex;
    let af = crate::support::aerofoil(3.0, 0.0);
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.05;
    let rom = critical_rom(&af);
    let t_end = 200.0;
    let sim = Simulation::new(6.6, t_end, &w0);
    type Run<'a> = &'a dyn Fn(&Simulation<'_>) -> Result<rom_core::Trajectory>;
    let cases: [(&str, Run<'_>); 3] = [
        ("RK45", &|s| simulation::simulate(&af, s)),
        ("BDF", &|s| {
            simulation::simulate(&af, &s.integrator(Integrator::Bdf))
        }),
        ("ROM", &|s| rom.simulate(s).map(|(tr, _)| tr)),
    ];
    for (name, run) in cases {
        let seen = Mutex::new(Vec::new());
        let never = Cancel::new();
        let report = |d: usize, t: usize| seen.lock().unwrap().push((d, t));
        let ctl = Control {
            progress: &report,
            cancel: &never,
        };
        let tr = run(&sim.control(ctl)).unwrap();
        let seen = seen.into_inner().unwrap();
        // Thousandths of [0, t_end], increasing, each reported once, ending at the whole
        // span; the number of reports is at most the number of steps.
        assert!(seen.iter().all(|&(_, t)| t == 100), "{name}");
        assert!(seen.windows(2).all(|w| w[0].0 < w[1].0), "{name}");
        assert_eq!(seen.last(), Some(&(100, 100)), "{name}");
        assert!(
            seen.len() > 10 && seen.len() < tr.t.len(),
            "{name}: {}",
            seen.len()
        );
        // The run is the one without progress, bit for bit.
        let plain = run(&sim).unwrap();
        assert_eq!((&plain.t, &plain.y), (&tr.t, &tr.y), "{name}");
        // The control's flag cancels it, as `cancel` does.
        let set = Cancel::stopped();
        let r = run(&sim.control(Control::cancelled_by(&set)));
        assert!(
            matches!(
                r,
                Err(Error::Integration {
                    failure: rom_core::Failure::Interrupted,
                    ..
                })
            ),
            "{name}"
        );
    }
}
