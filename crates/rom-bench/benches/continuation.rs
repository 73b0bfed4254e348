//! Limit-cycle branches by continuation against a transient sweep: the whole subcritical
//! branch of the full-order aerofoil (Hopf point → fold → stable branch up to 1.2 ū_L) and
//! of the three-mode ROM, and `lco::stable_branch` (t = 3000 from α(0) = 25°) at the same
//! ū points. Also prints the branch's fold and amplitudes at 0.95, 0.99 and 1.05 ū_L.

use criterion::{criterion_group, criterion_main, Criterion};
use rom_core::analysis::continuation::{continue_orbits, ContinuationOptions, OrbitBranch};
use rom_core::analysis::lco::{stable_branch, Control, FullOrderSim, SweepOptions};
use rom_core::analysis::orbit::{
    amplitudes, periodic_orbit, Family, ModelFamily, OrbitOptions, RomFamily,
};
use rom_core::rom::{Rom, RomOptions};
use std::time::{Duration, Instant};

#[path = "common.rs"]
mod common;

/// Options giving ≥ 40 orbits on the full-order branch.
fn options() -> ContinuationOptions {
    ContinuationOptions {
        ds_max: 0.08,
        ..Default::default()
    }
}

/// The pitch amplitude (deg) at `u` on the (un)stable part of `br`, corrected at exactly `u`.
fn pitch_at(fam: &dyn Family, br: &OrbitBranch, u: f64, stable: bool) -> f64 {
    let p = &br.points;
    let k = (1..p.len())
        .find(|&k| {
            p[k].stable == stable
                && p[k - 1].stable == stable
                && (p[k - 1].u - u) * (p[k].u - u) <= 0.0
        })
        .expect("u on the branch");
    let f = (u - p[k - 1].u) / (p[k].u - p[k - 1].u);
    let y0: Vec<f64> = p[k - 1]
        .y0
        .iter()
        .zip(&p[k].y0)
        .map(|(a, b)| a + f * (b - a))
        .collect();
    let period = p[k - 1].period + f * (p[k].period - p[k - 1].period);
    let o = OrbitOptions::default();
    let orb = periodic_orbit(fam, u, &y0, period, &o, &Default::default()).unwrap();
    let a = amplitudes(
        fam,
        u,
        &orb.y0,
        orb.period,
        256,
        &o.ode,
        &Default::default(),
    )
    .unwrap();
    a[br.index("alpha").unwrap()].to_degrees()
}

fn report(name: &str, fam: &dyn Family, ul: f64) -> OrbitBranch {
    let t = Instant::now();
    let br = continue_orbits(fam, 0.8 * ul, 1.2 * ul, &options(), &Control::default()).unwrap();
    let dt = t.elapsed();
    let f = br.folds().next().expect("a fold");
    let alpha = br.index("alpha").unwrap();
    println!(
        "{name}: {} orbits in {dt:.2?} ({:.2?} per orbit, {} shots, {} corrections); fold at \
         u/u_L = {:.6}, pitch {:.4} deg; pitch at 0.95 / 0.99 (unstable): {:.4} / {:.4} deg, \
         at 1.05 (stable): {:.4} deg",
        br.points.len(),
        dt / br.points.len() as u32,
        br.shots,
        br.corrections,
        f.point.u / ul,
        f.point.amplitude[alpha].to_degrees(),
        pitch_at(fam, &br, 0.95 * ul, false),
        pitch_at(fam, &br, 0.99 * ul, false),
        pitch_at(fam, &br, 1.05 * ul, true),
    );
    br
}

fn continuation(c: &mut Criterion) {
    let af = common::subcritical();
    let ul = common::flutter_speed(&af);
    let rom = Rom::build(&af, ul, &common::three_mode(), RomOptions::default()).unwrap();
    let (fom, red) = (ModelFamily::new(&af), RomFamily::new(&rom));
    let br = report("full order", &fom, ul);
    report("three-mode ROM", &red, ul);

    let mut g = c.benchmark_group("continuation");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("full_order_branch", |b| {
        b.iter(|| {
            continue_orbits(&fom, 0.8 * ul, 1.2 * ul, &options(), &Control::default()).unwrap()
        })
    });
    g.bench_function("rom3_branch", |b| {
        b.iter(|| {
            continue_orbits(&red, 0.8 * ul, 1.2 * ul, &options(), &Control::default()).unwrap()
        })
    });
    // The transient alternative at the same ū points (stable amplitudes only).
    let us: Vec<f64> = br.points.iter().map(|p| p.u).collect();
    let mut w0 = vec![0.0; 10];
    w0[1] = 25f64.to_radians();
    let ctl = Control::default();
    g.bench_function("transient_sweep_same_points", |b| {
        b.iter(|| {
            stable_branch(
                &FullOrderSim(&af),
                &us,
                &w0,
                &[rom_core::model::Output::state("alpha", 1)],
                &SweepOptions::default(),
                &ctl,
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, continuation);
criterion_main!(benches);
