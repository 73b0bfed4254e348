//! The aerofoil's analytic Jacobian against central finite differences of its residual.

use lcorom::model::Residual;
use lcorom::{Aerofoil, AerofoilParams, Theta};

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
                let a = af.jacobian(u).unwrap().unwrap();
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
