//! A model of one's own: a two-state oscillator with a cubic damping term, written out by
//! hand with only `dim` and `residual`, taken through the whole chain — Hopf point, a
//! finite-difference ROM, and the limit-cycle amplitude from a simulation against the
//! analytic radius.
//!
//! ẋ = (u − 1) x − ω y − c x (x² + y²),  ẏ = ω x + (u − 1) y − c y (x² + y²)
//!
//! In polar form ṙ = (u − 1) r − c r³: the equilibrium loses stability at u = 1 (eigenvalues
//! u − 1 ± iω) and for u > 1 a stable limit cycle of radius r* = √((u − 1)/c) exists, so
//! the half peak-to-peak amplitude of x on the cycle is r*.
//!
//! Run with `cargo run --release --example custom_model`.

use rom_core::integrate::simulation::Simulation;
use rom_core::prelude::*;

/// The oscillator; `u` is the bifurcation parameter.
struct Oscillator {
    omega: f64,
    c: f64,
}

impl Residual for Oscillator {
    fn dim(&self) -> usize {
        2
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let (x, y) = (w[0], w[1]);
        let mu = theta.u - 1.0;
        let r2 = x * x + y * y;
        out[0] = mu * x - self.omega * y - self.c * x * r2;
        out[1] = self.omega * x + mu * y - self.c * y * r2;
        Ok(())
    }
}

fn main() -> Result<()> {
    let model = Oscillator { omega: 0.5, c: 2.0 };

    // The Hopf point: where the least-damped pair crosses the imaginary axis.
    let hopf = stability::flutter(&model, Some(0.5), Some(2.0))?;
    println!("Hopf point u = {:.8} (exact 1)", hopf.u);
    assert!((hopf.u - 1.0).abs() < 1e-8);

    // A cubic ROM on the critical pair from residual evaluations only. The critical pair
    // spans the whole state and the residual is cubic in w and linear in u, so the
    // finite-difference forms are exact up to round-off.
    let rom = Rom::build(
        &model,
        hopf.u,
        &[ModeSelector::Critical],
        RomOptions {
            order: 3,
            param_order: 1,
            method: Method::FiniteDifference(FdOptions::default()),
        },
    )?;

    // The response from a small disturbance at u = 1.1 grows onto the limit cycle.
    let u = 1.1;
    let t_end = 400.0;
    let t: Vec<f64> = (0..=4000).map(|k| k as f64 * t_end / 4000.0).collect();
    let (tr, _z) = rom.simulate(&Simulation::new(u, t_end, &[0.01, 0.0]).t_eval(&t))?;
    let x = tr.component(0)?;
    let a = lco::amplitude(&tr.t, &[&x], &Default::default())?;
    let exact = ((u - 1.0) / model.c).sqrt();
    println!(
        "LCO amplitude at u = {u}: ROM {:.6}, analytic {:.6} ({:?})",
        a.values[0], exact, a.status
    );
    assert_eq!(a.status, lco::Status::Settled);
    assert!((a.values[0] - exact).abs() < 1e-3 * exact);
    Ok(())
}

// `cargo test` runs the example (it is declared with `test = true`).
#[test]
fn example_runs() {
    main().unwrap();
}
