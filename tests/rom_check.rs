//! The a-posteriori check of a reduced model against its full-order model.

use lcorom::eigen::{self, ModeSelector};
use lcorom::orbit::{self, Family, ModelFamily, OrbitOptions, RomFamily};
use lcorom::rom::{Method, Rom};
use lcorom::rom_check::{self, CheckOptions};
use lcorom::{Aerofoil, AerofoilParams, Residual};
use std::sync::atomic::AtomicBool;

fn aerofoil(beta3: f64, beta5: f64) -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3,
        beta5,
        ..Default::default()
    })
    .unwrap()
}

/// The full-order limit cycle's half peak-to-peak of state `i`: the full model's flow from
/// the reduced orbit lifted, settled over 400 periods, then refined by Newton shooting
/// (or, where that fails, the settled simulation's amplitude).
fn full_order_amplitude(model: &Aerofoil, rom: &Rom, u: f64, i: usize) -> (f64, &'static str) {
    let cancel = AtomicBool::new(false);
    let opts = CheckOptions::default();
    let ro = rom_check::limit_cycle(rom, u, &opts, &cancel).unwrap();
    let fam = RomFamily::new(rom);
    let w0 = rom.reconstruct(&fam.modal(&ro.y0)).unwrap();
    let full = ModelFamily::new(model);
    let sys = full.system(u).unwrap();
    let t_end = 400.0 * ro.period;
    let t: Vec<f64> = (0..=8000).map(|k| t_end * (0.9 + 0.1 * k as f64 / 8000.0)).collect();
    let tr = lcorom::ode::Problem::new(&*sys, &w0, t_end)
        .t_eval(&t)
        .options(OrbitOptions::default().ode)
        .solve()
        .unwrap();
    let y_end = tr.state(t.len() - 1).unwrap().to_vec();
    match orbit::periodic_orbit(&full, u, &y_end, ro.period, &OrbitOptions::default(), &cancel) {
        Ok(o) => {
            let ode = OrbitOptions::default().ode;
            let amps = orbit::amplitudes(&full, u, &o.y0, o.period, 512, &ode, &cancel).unwrap();
            (amps[i], "orbit")
        }
        Err(_) => {
            let sig = tr.component(i).unwrap();
            let a = lcorom::lco::amplitude(&t, &[&sig], &Default::default()).unwrap();
            (a.values[0], a.status.name())
        }
    }
}

#[test]
fn explore() {
    let cancel = AtomicBool::new(false);
    for (b3, b5) in [(3.0, 0.0), (-3.0, 20.0)] {
        let af = aerofoil(b3, b5);
        let uf = eigen::flutter(&af, 1.0, 20.0).unwrap().u;
        let e = eigen::eigen(&af, uf).unwrap();
        let sets: Vec<(&str, Vec<ModeSelector>)> = vec![
            ("critical", vec![ModeSelector::Critical]),
            ("paper 3", vec![ModeSelector::Critical, ModeSelector::Near(lcorom::num_complex::Complex64::new(-0.0438, 0.0759)), ModeSelector::Near(lcorom::num_complex::Complex64::new(-0.1393, 0.0))]),
            ("critical+wagner", vec![ModeSelector::Critical, ModeSelector::Near(lcorom::num_complex::Complex64::new(-0.03178, 0.0))]),
        ];
        let _ = e;
        for (name, modes) in sets {
            let rom = Rom::build(&af, uf, &modes, 5, 3, Method::Analytic).unwrap();
            for ratio in [1.01, 1.05, 1.1, 1.2] {
                let u = uf * ratio;
                let mut eval = |w: &[f64], th: &[lcorom::Theta], out: &mut [f64]| af.residual_batch(w, th, out);
                let c = rom_check::check(&rom, &af, u, Some("alpha"), &CheckOptions::default(), &mut eval, &cancel);
                let c = match c { Ok(c) => c, Err(err) => { println!("{b3} {name} {ratio}: {err}"); continue; } };
                let (truth, how) = full_order_amplitude(&af, &rom, u, 1);
                println!(
                    "β3={b3} {name:16} u/uF={ratio} ({how}): A_rom={:.6} true={:.6} true err={:+.3e} est={:+.3e} defect={:.2e} in={:.2e} out={:.2e} evals={}",
                    c.amplitude, truth, (c.amplitude - truth) / truth, c.amplitude_error, c.defect, c.defect_inside, c.defect_outside, c.evaluations
                );
            }
        }
    }
}
