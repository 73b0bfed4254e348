//! Timing of the shift-invert path on the aerofoil-plus-chain test model:
//! `cargo run --release --example sparse_scaling -- <m> [eigen|flutter|implicit]` (n = 10 + m).
//! Run under `/usr/bin/time -v` for the peak memory.

#[path = "../tests/integration/support/chain.rs"]
mod chain;

use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::shift_invert::{self, ShiftInvertOptions};
use rom_core::num_complex::Complex64 as C64;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(990);
    let what = args.get(2).map(String::as_str).unwrap_or("eigen");
    let ch = chain::Chain::new(m, 0.01);
    let n = m + chain::NA;
    let o = ShiftInvertOptions::default();
    let t = Instant::now();
    match what {
        "eigen" => {
            let e = shift_invert::nearest(&ch, 5.5, 6, C64::new(0.0, 0.1), &o).unwrap();
            println!(
                "n = {n}: k = 6 eigenpairs in {:.3} s",
                t.elapsed().as_secs_f64()
            );
            for l in &e.values {
                println!("  {l:.10}");
            }
        }
        "implicit" => {
            let mut w0 = vec![0.0; n];
            w0[1] = 5f64.to_radians();
            let t_eval: Vec<f64> = (0..=100).map(|k| k as f64).collect();
            let tr = rom_core::integrate::implicit::simulate(
                &ch,
                &Simulation::new(6.6, 100.0, &w0)
                    .t_eval(&t_eval)
                    .options(rom_core::Options {
                        rtol: 1e-8,
                        atol: 1e-10,
                        ..Default::default()
                    }),
            )
            .unwrap();
            println!(
                "n = {n}: BDF to t = 100 in {:.3} s, {:?}",
                t.elapsed().as_secs_f64(),
                tr.stats
            );
        }
        _ => {
            let f =
                shift_invert::flutter_near_shift(&ch, 5.0, (1.0, 20.0), C64::new(0.0, 0.1), 6, &o)
                    .unwrap();
            println!(
                "n = {n}: flutter u = {:.12}, λ = {:.3e} in {:.3} s",
                f.u,
                f.lambda,
                t.elapsed().as_secs_f64()
            );
        }
    }
}
