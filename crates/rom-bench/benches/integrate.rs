//! Integration speed: the full-order aerofoil over 3000 time units (rtol 1e-8, atol 1e-10),
//! the two- and three-mode ROMs over the same run, and the same full-order run with the
//! `ode_solvers` crate's Dopri5 as a peer on the same right-hand side.

use criterion::{criterion_group, criterion_main, Criterion};
use ode_solvers::{Dopri5, OutputType, SVector, System};
use rom_core::integrate::simulation::simulate;
use rom_core::integrate::simulation::Simulation;
use rom_core::model::Residual;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Options, Theta};
use std::hint::black_box;

#[path = "common.rs"]
mod common;

const T_END: f64 = 3000.0;

/// The same residual (with the same initial-condition forcing) for ode_solvers.
struct Peer<'a> {
    sys: rom_core::integrate::simulation::FullOrder<'a, rom_core::Aerofoil>,
}

impl System<f64, SVector<f64, 10>> for Peer<'_> {
    fn system(&self, t: f64, y: &SVector<f64, 10>, dy: &mut SVector<f64, 10>) {
        use rom_core::integrate::ode::OdeSystem;
        self.sys
            .rhs(t, y.as_slice(), dy.as_mut_slice())
            .expect("the aerofoil residual does not fail");
    }
}

fn integrate(c: &mut Criterion) {
    let af = common::subcritical();
    let u_l = common::flutter_speed(&af);
    let u = 0.97 * u_l;
    let mut w0 = vec![0.0; 10];
    w0[1] = 13f64.to_radians();
    let opts = Options {
        rtol: 1e-8,
        atol: 1e-10,
        ..Options::default()
    };
    let mut g = c.benchmark_group("integrate");
    g.sample_size(20);

    let run = simulate(
        &af,
        &Simulation::new(u, T_END, &w0).t_eval(&[]).options(opts),
    )
    .unwrap();
    println!("full-order lcorom: {:?}", run.stats);
    g.bench_function("full_order/lcorom", |b| {
        b.iter(|| {
            simulate(
                &af,
                &Simulation::new(u, T_END, &w0).t_eval(&[]).options(opts),
            )
            .unwrap()
        })
    });
    // The peer below stores the state at every accepted step (ode_solvers' `Sparse` output
    // pushes each step): the equal-work comparison is lcorom with output at every step.
    g.bench_function("full_order/lcorom_every_step", |b| {
        b.iter(|| simulate(&af, &Simulation::new(u, T_END, &w0).options(opts)).unwrap())
    });

    let peer_run = |report: bool| {
        let sys = rom_core::integrate::simulation::FullOrder::new(&af, u, &w0, None).unwrap();
        let y0 = SVector::<f64, 10>::from_column_slice(&w0);
        let mut s = Dopri5::new(Peer { sys }, 0.0, T_END, T_END, y0, 1e-8, 1e-10);
        s.set_output(OutputType::Sparse);
        let st = s.integrate().unwrap();
        if report {
            println!(
                "full-order ode_solvers: nfev {}, accepted {}, rejected {}",
                st.num_eval, st.accepted_steps, st.rejected_steps
            );
        }
        black_box(st)
    };
    peer_run(true);
    g.bench_function("full_order/ode_solvers_dopri5", |b| {
        b.iter(|| peer_run(false))
    });

    for (name, modes) in [
        ("rom2", common::paper_modes(2)),
        ("rom3", common::three_mode()),
    ] {
        let rom = Rom::build(&af, u_l, &modes, RomOptions::default()).unwrap();
        let (tr, _) = rom
            .simulate(&Simulation::new(u, T_END, &w0).t_eval(&[]).options(opts))
            .unwrap();
        println!("{name}: {:?}, {} stored terms", tr.stats, rom.poly.len());
        g.bench_function(name, |b| {
            b.iter(|| {
                rom.simulate(&Simulation::new(u, T_END, &w0).t_eval(&[]).options(opts))
                    .unwrap()
            })
        });
    }
    // One residual evaluation of the full-order model, for scale.
    let mut out = [0.0; 10];
    g.bench_function("full_order/residual", |b| {
        b.iter(|| af.residual(black_box(&w0), Theta::at(u), &mut out))
    });
    g.finish();
}

criterion_group!(benches, integrate);
criterion_main!(benches);
