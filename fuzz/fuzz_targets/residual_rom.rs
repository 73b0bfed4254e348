//! Arbitrary bytes, read as f64 (finite or not), through the aerofoil constructor and
//! residual, and through a ROM's projection, reconstruction and reduced dynamics: nothing
//! may panic. Run: `cd fuzz && cargo fuzz run residual_rom -s none -- -max_total_time=60`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rom_core::linalg::eigen::ModeSelector;
use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams, Theta};
use std::sync::OnceLock;

fn rom() -> &'static Rom {
    static ROM: OnceLock<Rom> = OnceLock::new();
    ROM.get_or_init(|| {
        let af = Aerofoil::new(AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        })
        .unwrap();
        let modes = [
            ModeSelector::Critical,
            ModeSelector::Near(C64::new(-0.0438, 0.0759)),
            ModeSelector::Near(C64::new(-0.03178, 0.0)),
        ];
        Rom::build(&af, 6.2851, &modes, RomOptions::default()).unwrap()
    })
}

fuzz_target!(|data: &[u8]| {
    let v: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    if v.len() < 22 {
        return;
    }
    let p = AerofoilParams {
        omega_bar: v[0],
        mu: v[1],
        a_h: v[2],
        x_alpha: v[3],
        r_alpha: v[4],
        zeta_xi: v[5],
        zeta_alpha: v[6],
        beta3: v[7],
        beta5: v[8],
        pitch_damping: Default::default(),
    };
    let w = &v[10..20];
    let th = Theta {
        u: v[20],
        wg: v[21],
    };
    if let Ok(af) = Aerofoil::new(p) {
        let mut out = [0.0; 10];
        let _ = af.residual(w, th, &mut out);
        let _ = af.check_u(th.u);
    }
    let rom = rom();
    if let Ok(z) = rom.project(w) {
        let _ = rom.reconstruct(&z);
    }
    if let Ok(sys) = rom.system(th.u, w, None) {
        let z = [
            C64::new(v[10], v[11]),
            C64::new(v[12], v[13]),
            C64::new(v[14], 0.0),
        ];
        let mut dz = [C64::new(0.0, 0.0); 3];
        sys.zdot(v[9], &z, &mut dz);
    }
});
