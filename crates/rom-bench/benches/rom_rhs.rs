//! One evaluation of the reduced dynamics versus its number of stored terms.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use std::hint::black_box;

#[path = "common.rs"]
mod common;

fn rom_rhs(c: &mut Criterion) {
    let af = common::subcritical();
    let u0 = common::flutter_speed(&af);
    let mut g = c.benchmark_group("rom_rhs");
    for m in 1..=4 {
        let rom = Rom::build(&af, u0, &common::paper_modes(m), RomOptions::default()).unwrap();
        let w0: Vec<f64> = (0..10).map(|i| 0.01 * (i as f64 + 1.0)).collect();
        let sys = rom.system(0.97 * u0, &w0, None).unwrap();
        let z: Vec<C64> = (0..m)
            .map(|j| C64::new(0.1 * j as f64 + 0.05, 0.02))
            .collect();
        let mut out = vec![C64::new(0.0, 0.0); m];
        // Multiply–adds: one real product per extra variable of a monomial, one
        // complex-by-real multiply–add (2 flops) per output.
        let madds: usize = (0..rom.poly.len())
            .map(|t| rom.poly.monomial(t).unwrap().len().saturating_sub(1) + 2 * m)
            .sum();
        println!(
            "m={m}: {} stored terms, {madds} multiply-adds per evaluation",
            rom.poly.len()
        );
        g.bench_function(BenchmarkId::new("terms", rom.poly.len()), |b| {
            b.iter(|| sys.zdot(1.0, black_box(&z), &mut out))
        });
    }
    g.finish();
}

criterion_group!(benches, rom_rhs);
criterion_main!(benches);
