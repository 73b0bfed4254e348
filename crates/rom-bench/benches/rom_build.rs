//! Cost of building the ROM analytically and by matrix-free finite differences.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rom_core::rom::tensor::FdOptions;
use rom_core::rom::{Method, Rom, RomOptions};
use std::time::Duration;

#[path = "common.rs"]
mod common;

fn rom_build(c: &mut Criterion) {
    let af = common::subcritical();
    let u0 = common::flutter_speed(&af);
    let mut g = c.benchmark_group("rom_build");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(300));
    for m in 1..=4 {
        for order in [3, 5] {
            for p in [0, 3] {
                let modes = common::paper_modes(m);
                for (name, method) in [
                    ("analytic", Method::Analytic),
                    ("fd", Method::FiniteDifference(FdOptions::default())),
                ] {
                    let opts = RomOptions {
                        order,
                        param_order: p,
                        method,
                    };
                    let rom = Rom::build(&af, u0, &modes, opts).unwrap();
                    let id = format!("{name}/m{m}/K{order}/p{p}");
                    println!(
                        "{id}: residual evaluations {}, stored terms {}",
                        rom.residual_evals,
                        rom.poly.len()
                    );
                    g.bench_function(BenchmarkId::from_parameter(&id), |b| {
                        b.iter(|| Rom::build(&af, u0, &modes, opts).unwrap())
                    });
                }
            }
        }
    }
    // The paper's three-mode ROM (q = 5) and a four-complex-mode ROM (q = 8), K = 5, p = 3.
    let fd = RomOptions {
        method: Method::FiniteDifference(FdOptions::default()),
        ..Default::default()
    };
    let three = common::three_mode();
    let rom = Rom::build(&af, u0, &three, fd).unwrap();
    println!(
        "fd/three_mode/K5/p3: residual evaluations {}",
        rom.residual_evals
    );
    g.bench_function("fd/three_mode/K5/p3", |b| {
        b.iter(|| Rom::build(&af, u0, &three, fd).unwrap())
    });
    let chain = common::HopfChain;
    let modes = common::chain_modes(1.0);
    let rom = Rom::build(&chain, 1.0, &modes, fd).unwrap();
    println!(
        "fd/four_complex/K5/p3: residual evaluations {}",
        rom.residual_evals
    );
    g.bench_function("fd/four_complex/K5/p3", |b| {
        b.iter(|| Rom::build(&chain, 1.0, &modes, fd).unwrap())
    });
    g.finish();
}

criterion_group!(benches, rom_build);
criterion_main!(benches);
