//! Limit-cycle amplitudes of the three-mode ROM of the wing with a nonlinear root spring
//! against the full-order wing integrated by the implicit BDF method, just above flutter.
//!
//! Where the agreement comes from: the spring force k_θ(β₃θ₀³ + β₅θ₀⁵) is a polynomial of
//! degree 5 in the state and the rest of the wing is linear, so the ROM's Taylor forms up
//! to K = 5 are exact and its only approximation is the projection onto the three modes
//! (the critical one and its two nearest complex neighbours). Without quadratic terms the
//! first Lyapunov coefficient is the ψᴴ-projection of the cubic form on the critical mode
//! alone, which the ROM holds exactly; so the ROM's LCO amplitude a near onset agrees with
//! the full model's to leading order, with a relative error of O(a²) from the neglected
//! modes' response to the spring force (which the two extra modes reduce).
//!
//! Tolerance: at 1.02 U_F the tip-twist amplitudes are about 0.054 rad (supercritical) and
//! 0.25 rad (subcritical, on the large branch beyond the fold) and the ROM is 1.6–1.8 % low;
//! at 1.05 U_F (a 1.65× larger supercritical amplitude; N = 10, FD-built ROM in
//! examples/wing_scaling.rs: 0.0885 against 0.0930 rad) it was 4.8 % low, the O(a²) scaling
//! (1.8 % × 1.65² ≈ 4.9 %). 3 % allows for that error with margin; the integration errors
//! (BDF at rtol 10⁻⁷, RK45 at 10⁻⁸) and the amplitude extraction (settled to 10⁻³) are
//! far smaller.

use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::{self, ModeSelector};
use rom_core::model::{Output, Residual};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::Options;
use rom_core::{analysis::lco, integrate::implicit, Trajectory, Wing, WingParams};

/// Goland wing, N = 4, with a root torsion spring (3·10⁵ N·m/rad, about twice GJ/L) and
/// stiffness-proportional damping β = 10⁻⁴ s, which damps the high bending and torsion
/// modes (ζ = βω/2) so that BDF steps over them, and the flutter mode by 0.3 %.
fn wing(beta3: f64, beta5: f64) -> Wing {
    Wing::new(WingParams {
        n_elements: 4,
        root_stiffness: Some(3e5),
        beta3,
        beta5,
        damping_stiffness: 1e-4,
        ..Default::default()
    })
    .unwrap()
}

/// A rigid twist of the whole wing (root included), at rest.
fn twist(w: &Wing, theta: f64) -> Vec<f64> {
    let mut w0 = vec![0.0; w.dim()];
    for (i, name) in w.strain_names().iter().enumerate() {
        if name.starts_with("theta") {
            w0[i] = theta;
        }
    }
    w0
}

fn output_amplitude(tr: &Trajectory, out: &Output) -> lco::Amplitude {
    let y: Vec<f64> = (0..tr.t.len())
        .map(|k| {
            let s = tr.state(k).unwrap();
            out.weights.iter().map(|&(i, c)| c * s[i]).sum()
        })
        .collect();
    lco::amplitude(&tr.t, &[&y], &Default::default()).unwrap()
}

/// (ROM, full-order) tip-twist amplitudes at `ratio`·U_F from a rigid twist `theta0`.
fn amplitudes(beta3: f64, beta5: f64, ratio: f64, theta0: f64, t_end: f64) -> (f64, f64) {
    let w = wing(beta3, beta5);
    let f = eigen::dense_flutter(&w, 40.0, 200.0).unwrap();
    let e = eigen::eigen(&w, f.u).unwrap();
    // The two complex modes nearest the critical eigenvalue.
    let mut others: Vec<C64> = e
        .values
        .iter()
        .copied()
        .filter(|l| l.im > 0.0 && (*l - f.lambda).norm() > 1e-6 * f.lambda.norm())
        .collect();
    others.sort_by(|a, b| (*a - f.lambda).norm().total_cmp(&(*b - f.lambda).norm()));
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(others[0]),
        ModeSelector::Near(others[1]),
    ];
    let rom = Rom::build(&w, f.u, &modes, RomOptions::default()).unwrap();
    let u = ratio * f.u;
    let w0 = twist(&w, theta0);
    let t_eval: Vec<f64> = (0..=(t_end * 400.0) as usize)
        .map(|k| k as f64 / 400.0)
        .collect();
    let tip = w
        .outputs()
        .into_iter()
        .find(|o| o.name == "tip_twist")
        .unwrap();
    let (tr_rom, _) = rom
        .simulate(&Simulation::new(u, t_end, &w0).t_eval(&t_eval))
        .unwrap();
    let tr_full = implicit::simulate(
        &w,
        &Simulation::new(u, t_end, &w0)
            .t_eval(&t_eval)
            .options(Options {
                rtol: 1e-7,
                atol: 1e-10,
                ..Options::default()
            }),
    )
    .unwrap();
    let (a_rom, a_full) = (
        output_amplitude(&tr_rom, &tip),
        output_amplitude(&tr_full, &tip),
    );
    eprintln!(
        "β₃ = {beta3}, β₅ = {beta5}, U = {u:.4} m/s (U_F = {:.4}): tip twist ROM {:.6} ({:?}), full {:.6} ({:?}), {} BDF steps",
        f.u, a_rom.values[0], a_rom.status, a_full.values[0], a_full.status, tr_full.stats.accepted
    );
    assert_eq!(a_rom.status, lco::Status::Settled);
    assert_eq!(a_full.status, lco::Status::Settled);
    (a_rom.values[0], a_full.values[0])
}

#[test]
fn supercritical_lco_amplitude_matches_the_full_order_wing() {
    let (rom, full) = amplitudes(100.0, 0.0, 1.02, 0.02, 30.0);
    let rel = (rom - full).abs() / full;
    assert!(
        rel < 0.03,
        "ROM {rom}, full {full}: relative difference {rel}"
    );
}

#[test]
fn subcritical_lco_amplitude_matches_the_full_order_wing() {
    let (rom, full) = amplitudes(-100.0, 1e4, 1.02, 0.02, 30.0);
    let rel = (rom - full).abs() / full;
    assert!(
        rel < 0.03,
        "ROM {rom}, full {full}: relative difference {rel}"
    );
}
