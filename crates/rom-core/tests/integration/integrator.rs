//! Dormand–Prince RK45 on a linear system with a closed-form solution.
//!
//! ẏ = A y with A = [[σ, −ω, 0], [ω, σ, 0], [0, 0, −κ]] has the matrix exponential
//! e^{At} = blockdiag(e^{σt} R(ωt), e^{−κt}), R the rotation matrix.

use rom_core::integrate::ode::{OdeSystem, Options, Problem};

const SIGMA: f64 = -0.1;
const OMEGA: f64 = 2.0;
const KAPPA: f64 = 0.7;

struct Linear;
impl OdeSystem for Linear {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> rom_core::Result<()> {
        dy[0] = SIGMA * y[0] - OMEGA * y[1];
        dy[1] = OMEGA * y[0] + SIGMA * y[1];
        dy[2] = -KAPPA * y[2];
        Ok(())
    }
}

fn exact(t: f64, y0: &[f64; 3]) -> [f64; 3] {
    let (c, s) = ((OMEGA * t).cos(), (OMEGA * t).sin());
    let g = (SIGMA * t).exp();
    [
        g * (c * y0[0] - s * y0[1]),
        g * (s * y0[0] + c * y0[1]),
        (-KAPPA * t).exp() * y0[2],
    ]
}

fn error_with_fixed_step(h: f64) -> f64 {
    // Tolerances so loose that every step is accepted: the step is fixed at h.
    let o = Options {
        rtol: 1e6,
        atol: 1e6,
        first_step: Some(h),
        max_step: h,
        ..Options::default()
    };
    let y0 = [1.0, 0.0, 1.0];
    let tr = Problem::new(&Linear, &y0, 4.0).options(o).solve().unwrap();
    assert_eq!(tr.stats.rejected, 0);
    let y = tr.state(tr.t.len() - 1).unwrap();
    let e = exact(4.0, &y0);
    (0..3).map(|i| (y[i] - e[i]).abs()).fold(0.0, f64::max)
}

/// Halving a fixed step divides the global error by 2⁵.
#[test]
fn converges_at_fifth_order() {
    let hs = [0.2, 0.1, 0.05, 0.025];
    let errs: Vec<f64> = hs.iter().map(|&h| error_with_fixed_step(h)).collect();
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (4.7..5.4).contains(&order),
            "observed order {order}, errors {errs:?}"
        );
    }
}

/// Output at t_eval between steps (the continuous extension) matches e^{At} y₀ to the
/// tolerance, and requesting it costs no extra evaluations.
#[test]
fn dense_output_matches_exact_solution_between_steps() {
    let y0 = [0.3, -1.0, 2.0];
    let o = Options {
        rtol: 1e-10,
        atol: 1e-12,
        ..Options::default()
    };
    let t_eval: Vec<f64> = (0..=4985).map(|k| k as f64 * 0.002).collect();
    let dense = Problem::new(&Linear, &y0, 9.97)
        .t_eval(&t_eval)
        .options(o)
        .solve()
        .unwrap();
    let steps = Problem::new(&Linear, &y0, 9.97).options(o).solve().unwrap();
    assert_eq!(dense.stats, steps.stats);
    assert!(
        steps.t.len() < t_eval.len() / 4,
        "outputs lie between steps"
    );
    for (k, &t) in t_eval.iter().enumerate() {
        let e = exact(t, &y0);
        for i in 0..3 {
            let d = (dense.state(k).unwrap()[i] - e[i]).abs();
            assert!(d < 1e-8, "t={t} i={i} error {d}");
        }
    }
}

/// The step sequence does not depend on the output times, so the value at an output time
/// is the same floating-point number whether it is requested alone, with many others in
/// the same step, or at a step's end (where it equals the step's own state). The full grid
/// (300,003 values) is long enough to be filled in parallel after the run; the picks are
/// written during it.
#[test]
fn dense_output_values_do_not_depend_on_the_other_output_times() {
    let y0 = [0.3, -1.0, 2.0];
    let o = Options::default();
    let all: Vec<f64> = (0..=100_000).map(|k| k as f64 * 1e-4).collect();
    let full = Problem::new(&Linear, &y0, 10.0)
        .t_eval(&all)
        .options(o)
        .solve()
        .unwrap();
    assert_eq!(full.y.len(), all.len() * 3);
    for pick in [
        vec![7usize],
        vec![1, 2, 3, 4000, 99_999],
        (0..100_001).step_by(97).collect(),
    ] {
        let te: Vec<f64> = pick.iter().map(|&k| all[k]).collect();
        let some = Problem::new(&Linear, &y0, 10.0)
            .t_eval(&te)
            .options(o)
            .solve()
            .unwrap();
        assert_eq!(some.t, te);
        for (j, &k) in pick.iter().enumerate() {
            for i in 0..3 {
                assert_eq!(
                    some.state(j).unwrap()[i].to_bits(),
                    full.state(k).unwrap()[i].to_bits(),
                    "t = {}",
                    all[k]
                );
            }
        }
    }
    // At t_end the continuous extension (x = 1) reproduces the step's end state.
    let steps = Problem::new(&Linear, &y0, 10.0).options(o).solve().unwrap();
    let last = full.state(all.len() - 1).unwrap();
    let end = steps.state(steps.t.len() - 1).unwrap();
    for i in 0..3 {
        assert!((last[i] - end[i]).abs() <= 1e-15 * (1.0 + end[i].abs()));
    }
}

/// A blow-up ẏ = y² is reported as an error, not as non-finite output.
#[test]
fn finite_time_blow_up_is_an_error() {
    struct Blow;
    impl OdeSystem for Blow {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> rom_core::Result<()> {
            dy[0] = y[0] * y[0];
            Ok(())
        }
    }
    let r = Problem::new(&Blow, &[1.0], 2.0).solve();
    match r {
        Err(rom_core::Error::Integration { t, .. }) => assert!(t < 1.0 && t > 0.99),
        other => panic!("expected an integration error, got {other:?}"),
    }
}

/// The step limit: a run that needs more attempted steps than `max_steps` fails with
/// `StepLimit` (this run needs hundreds of steps at rtol 1e-10).
#[test]
fn step_limit_is_an_integration_error() {
    let o = Options {
        rtol: 1e-10,
        atol: 1e-12,
        max_steps: 20,
        ..Options::default()
    };
    match Problem::new(&Linear, &[1.0, 0.0, 1.0], 10.0)
        .options(o)
        .solve()
    {
        Err(rom_core::Error::Integration {
            failure: rom_core::Failure::StepLimit { steps: 20 },
            t,
        }) => assert!(t > 0.0 && t < 10.0),
        other => panic!("expected the step limit, got {other:?}"),
    }
}

/// Step-size underflow: a right-hand side that jumps by 10³⁰ at t = 0.5 (not declared as
/// a breakpoint) makes every step across the jump fail the error test until the step is
/// below the resolution of t, 10 ulp(0.5) ≈ 10⁻¹⁵ (the error of a step h across the jump
/// is ≈ 10³⁰·h/40 ≫ tolerance for any representable h).
#[test]
fn step_size_underflow_is_an_integration_error() {
    struct Jump;
    impl OdeSystem for Jump {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, t: f64, _y: &[f64], dy: &mut [f64]) -> rom_core::Result<()> {
            dy[0] = if t < 0.5 { 0.0 } else { 1e30 };
            Ok(())
        }
    }
    match Problem::new(&Jump, &[0.0], 1.0).solve() {
        Err(rom_core::Error::Integration {
            failure: rom_core::Failure::StepUnderflow { h },
            t,
        }) => {
            assert!((t - 0.5).abs() < 1e-12, "t = {t}");
            assert!(h < 1e-14, "h = {h}");
        }
        other => panic!("expected a step-size underflow, got {other:?}"),
    }
}
