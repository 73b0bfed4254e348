//! The aerofoil's analytic Jacobian against central finite differences of its residual.

use rom_core::integrate::simulation::Simulation;
use rom_core::model::Residual;
use rom_core::{Aerofoil, AerofoilParams, Theta};

fn fd_jacobian(af: &Aerofoil, w: &[f64], u: f64) -> Vec<Vec<f64>> {
    let n = af.dim();
    let h = 1e-6;
    let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
    (0..n)
        .map(|j| {
            let mut wp = w.to_vec();
            let mut wm = w.to_vec();
            wp[j] += h;
            wm[j] -= h;
            af.residual(&wp, Theta::at(u), &mut rp).unwrap();
            af.residual(&wm, Theta::at(u), &mut rm).unwrap();
            (0..n).map(|i| (rp[i] - rm[i]) / (2.0 * h)).collect()
        })
        .collect()
}

/// A linear aerofoil (β₃ = β₅ = 0) is linear in W, so the Jacobian at any state equals A(ū);
/// a nonlinear one has A(ū) as its Jacobian at the equilibrium.
#[test]
fn jacobian_matches_central_differences() {
    let states: [[f64; 10]; 3] = [
        [0.0; 10],
        [0.1, -0.2, 0.05, 0.3, 1.0, -0.5, 0.2, 0.1, 0.01, -0.02],
        [-1.0, 0.4, -0.3, 0.0, 3.0, 2.0, -1.0, 0.5, 0.3, 0.2],
    ];
    for a_h in [-0.5, -0.2, 0.0] {
        for beta in [(0.0, 0.0), (-3.0, 20.0)] {
            let af = Aerofoil::new(AerofoilParams {
                a_h,
                beta3: beta.0,
                beta5: beta.1,
                zeta_xi: 0.01,
                zeta_alpha: 0.02,
                ..Default::default()
            })
            .unwrap();
            for u in [2.0, 4.5, 6.2851, 8.0] {
                let a = rom_core::linalg::jacobian::jacobian(&af, u).unwrap();
                for w in &states {
                    if beta.0 != 0.0 && w.iter().any(|&x| x != 0.0) {
                        continue;
                    }
                    let fd = fd_jacobian(&af, w, u);
                    for i in 0..10 {
                        for j in 0..10 {
                            let d = (a[(i, j)] - fd[j][i]).abs();
                            assert!(
                                d < 1e-8 * (1.0 + a[(i, j)].abs()),
                                "a_h={a_h} u={u} A[{i},{j}]={} fd={}",
                                a[(i, j)],
                                fd[j][i]
                            );
                        }
                    }
                }
            }
        }
    }
}

/// ∂ʲA/∂ūʲ from `form(1, j, …)` against central differences of A(ū) in ū.
#[test]
fn velocity_derivatives_of_the_jacobian_match_differences() {
    use num_complex::Complex64 as C64;
    let af = Aerofoil::new(AerofoilParams {
        a_h: -0.2,
        zeta_xi: 0.01,
        zeta_alpha: 0.02,
        ..Default::default()
    })
    .unwrap();
    let u = 5.0;
    let h = 1e-3;
    let x: Vec<C64> = (0..10)
        .map(|i| C64::new(1.0 + i as f64, 0.5 * i as f64))
        .collect();
    let apply = |j: usize, u: f64| {
        let mut out = vec![C64::new(0.0, 0.0); 10];
        assert!(af.form(1, j, u, &[&x], &mut out));
        out
    };
    for j in 1..=3 {
        let (p, m) = (apply(j - 1, u + h), apply(j - 1, u - h));
        let exact = apply(j, u);
        for i in 0..10 {
            let fd = (p[i] - m[i]) / (2.0 * h);
            assert!(
                (fd - exact[i]).norm() < 1e-5 * (1.0 + exact[i].norm()),
                "j={j} i={i}"
            );
        }
    }
}

/// The aerofoil in vacuo: μ = 10¹² makes every aerodynamic term O(10⁻¹²) and x_α = 0
/// decouples plunge from pitch, leaving α̈ + 2ζ_α(1/ū)α̇ + α/ū² = 0 and
/// ξ̈ + 2ζ_ξ(ω̄/ū)ξ̇ + (ω̄/ū)²ξ = 0 (module docs of `aerofoil`).
fn in_vacuo(zeta_xi: f64, zeta_alpha: f64, pd: rom_core::PitchDamping) -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        mu: 1e12,
        x_alpha: 0.0,
        r_alpha: 0.5,
        zeta_xi,
        zeta_alpha,
        pitch_damping: pd,
        ..Default::default()
    })
    .unwrap()
}

/// Expected: a damped oscillator with natural frequency ω and damping ratio ζ has the
/// eigenvalues −ζω ± iω√(1 − ζ²). The derived pitch damping gives ζ = ζ_α; the printed
/// Eq. (14) gives ζ_α/r_α.
#[test]
fn structural_damping_ratios_in_vacuo_are_the_requested_ones() {
    use num_complex::Complex64 as C64;
    use rom_core::PitchDamping;
    let (zx, za, u) = (0.03, 0.05, 4.0);
    let omega_bar = AerofoilParams::default().omega_bar;
    for (pd, ratio) in [
        (PitchDamping::Derived, za),
        (PitchDamping::AsPrinted, za / 0.5),
    ] {
        let af = in_vacuo(zx, za, pd);
        let e = rom_core::linalg::eigen::eigen(&af, u).unwrap();
        for (zeta, w) in [(ratio, 1.0 / u), (zx, omega_bar / u)] {
            let want = C64::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
            let got = e
                .values
                .iter()
                .copied()
                .min_by(|a, b| (a - want).norm().total_cmp(&(b - want).norm()))
                .unwrap();
            assert!(
                (got - want).norm() < 1e-9,
                "{pd:?}: eigenvalue {got} should be {want}"
            );
        }
    }
}

/// A free oscillation from α(0) (or ξ(0)) follows the exact damped solution
/// x(τ) = x₀e^{−ζωτ}(cos ω_dτ + ζ/√(1−ζ²) sin ω_dτ), ω_d = ω√(1−ζ²), and its logarithmic
/// decrement over one period is 2πζ/√(1−ζ²).
#[test]
fn free_oscillation_in_vacuo_decays_with_the_requested_damping_ratio() {
    let (zx, za, u) = (0.02, 0.04, 3.0);
    let omega_bar = AerofoilParams::default().omega_bar;
    let af = in_vacuo(zx, za, rom_core::PitchDamping::Derived);
    for (state, zeta, w) in [(1usize, za, 1.0 / u), (0, zx, omega_bar / u)] {
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let period = 2.0 * std::f64::consts::PI / wd;
        let t: Vec<f64> = (0..=300).map(|k| period * k as f64 / 100.0).collect();
        let mut w0 = vec![0.0; 10];
        w0[state] = 0.1;
        let opts = rom_core::Options::default();
        let tr = rom_core::integrate::simulation::simulate(
            &af,
            &Simulation::new(u, t[300], &w0).t_eval(&t).options(opts),
        )
        .unwrap();
        let x = tr.component(state).unwrap();
        for (k, &tk) in t.iter().enumerate() {
            let exact = 0.1
                * (-zeta * w * tk).exp()
                * ((wd * tk).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * tk).sin());
            assert!(
                (x[k] - exact).abs() < 1e-7,
                "state {state} at t = {tk}: {} vs {exact}",
                x[k]
            );
        }
        // Log decrement over one period: t[100] = T exactly, where the phase repeats.
        let d = (x[0] / x[100]).ln();
        let want = 2.0 * std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt();
        assert!(
            (d - want).abs() < 1e-6,
            "state {state}: log decrement {d} vs {want}"
        );
    }
}
