//! The BDF integrator with sparse LU against the Dormand–Prince RK45 on the same models.

use crate::support::chain::Chain;
use rom_core::faer::sparse::{SparseColMat, Triplet};
use rom_core::integrate::implicit;
use rom_core::integrate::ode::Options;
use rom_core::integrate::simulation::{self, Simulation};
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
