//! A reduced model is a model: the `Residual` of a ROM in its real coordinates, checked
//! against the ROM's own eigenvalues, finite differences of its residual, and the full-order
//! model's flutter point.

use rom_core::analysis::lco::Simulator;
use rom_core::linalg::eigen::{self, ModeSelector};
use rom_core::model::{Residual, Theta};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams};

fn aerofoil() -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3: 3.0,
        ..AerofoilParams::default()
    })
    .unwrap()
}

/// The critical pair and the real lag mode near −0.0455.
fn rom_with_a_real_mode(af: &Aerofoil, u0: f64) -> Rom {
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0455, 0.0)),
    ];
    Rom::build(
        af,
        u0,
        &modes,
        RomOptions {
            order: 3,
            param_order: 2,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn a_rom_is_a_model_in_its_real_coordinates() {
    let af = aerofoil();
    let u0 = 6.0;
    let rom = rom_with_a_real_mode(&af, u0);
    assert_eq!(rom.real, vec![false, true]);
    // One coordinate per real mode, two per complex one.
    assert_eq!(rom.dim(), 3);
    assert_eq!(Residual::state_names(&rom), ["Re z0", "Re z1", "Im z0"]);
    // At ū₀ the linear part is Λ exactly: its eigenvalues are the modes' (and conjugates).
    let e = eigen::eigen(&rom, u0).unwrap();
    let mut expected = vec![
        rom.eigenvalues[0],
        rom.eigenvalues[0].conj(),
        rom.eigenvalues[1],
    ];
    let mut found = e.values.clone();
    let key = |a: &C64, b: &C64| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im));
    expected.sort_by(key);
    found.sort_by(key);
    for (a, b) in found.iter().zip(&expected) {
        assert!((a - b).norm() < 1e-12, "{a} vs {b}");
    }
    // The exact Jacobian away from 0 and ū₀ equals the central difference of the residual
    // (step 1e-5: truncation ~1e-10 on this cubic, rounding ~1e-11).
    let s = [0.03, -0.02, 0.05];
    let th = Theta::at(6.1);
    let mut jac = vec![0.0; 9];
    rom.jacobian_at(&s, th, &mut jac).unwrap();
    let h = 1e-5;
    for c in 0..3 {
        let (mut sp, mut sm) = (s, s);
        sp[c] += h;
        sm[c] -= h;
        let (mut rp, mut rm) = ([0.0; 3], [0.0; 3]);
        rom.residual(&sp, th, &mut rp).unwrap();
        rom.residual(&sm, th, &mut rm).unwrap();
        for r in 0..3 {
            let fd = (rp[r] - rm[r]) / (2.0 * h);
            assert!(
                (jac[c * 3 + r] - fd).abs() < 1e-8,
                "({r}, {c}): {} vs {fd}",
                jac[c * 3 + r]
            );
        }
        // The product agrees with the Jacobian's column.
        let mut v = [0.0; 3];
        v[c] = 1.0;
        let mut jv = [0.0; 3];
        rom.jvp(&s, th, &v, &mut jv).unwrap();
        for r in 0..3 {
            assert!((jv[r] - jac[c * 3 + r]).abs() < 1e-14);
        }
    }
    // A gust enters through Θ as Ψᴴb_e·W_g.
    let b = rom.gust_input(6.1).unwrap().unwrap();
    let (mut r0, mut r1) = ([0.0; 3], [0.0; 3]);
    rom.residual(&s, th, &mut r0).unwrap();
    rom.residual(&s, Theta { u: 6.1, wg: 0.01 }, &mut r1)
        .unwrap();
    for k in 0..3 {
        assert!((r1[k] - r0[k] - 0.01 * b[k]).abs() < 1e-15);
    }
    assert!(b.iter().any(|x| *x != 0.0));
}

#[test]
fn a_rom_built_at_the_flutter_point_finds_it_as_a_model() {
    // Expected: the full-order flutter speed ū_F (dense scan and Newton on the aerofoil). A
    // ROM built at ū_F has Re λ = 0 there exactly, so the flutter search on the ROM as a
    // model (within its default range ū₀ ± 10 %) must return ū_F to Newton's precision.
    let af = aerofoil();
    let uf = rom_core::stability::flutter(&af, None, None).unwrap();
    let rom = rom_with_a_real_mode(&af, uf.u);
    let f = rom_core::stability::flutter(&rom, None, None).unwrap();
    assert!((f.u - uf.u).abs() < 1e-9 * uf.u, "{} vs {}", f.u, uf.u);
    assert!((f.frequency - uf.frequency).abs() < 1e-9 * uf.frequency);
}

#[test]
fn a_rom_with_a_real_mode_decays_below_flutter() {
    // Expected: below ū_F every mode of the ROM decays (Re λ < 0 for the critical pair and
    // the lag mode), so the growth rate of its linearisation is the largest Re λ of its
    // modes, negative. A real mode's frozen Im z is no state, so it adds no zero eigenvalue.
    let af = aerofoil();
    let rom = rom_with_a_real_mode(&af, 6.0);
    let rate = Simulator::growth_rate(&rom, 6.0).unwrap();
    let expected = rom
        .eigenvalues
        .iter()
        .fold(f64::NEG_INFINITY, |m, l| m.max(l.re));
    assert!(expected < 0.0);
    assert!((rate - expected).abs() < 1e-12, "{rate} vs {expected}");
}
