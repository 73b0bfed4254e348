//! Eigenpairs, biorthonormal scaling, the flutter point and the modal round trip.

use num_complex::Complex64 as C64;
use rom_core::linalg::eigen::{decompose, dense_flutter, eigen, select_modes, ModeSelector};
use rom_core::{Aerofoil, AerofoilParams, Residual, Theta};

fn dot_h(a: &[C64], b: &[C64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// A deterministic pseudo-random non-symmetric matrix (a linear congruential generator).
fn random_matrix(n: usize, seed: u64) -> rom_core::faer::Mat<f64> {
    let mut s = seed;
    rom_core::faer::Mat::from_fn(n, n, |_, _| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    })
}

fn check_residuals(a: &rom_core::faer::Mat<f64>) -> (usize, usize) {
    let n = a.nrows();
    let e = decompose(a.as_ref()).unwrap();
    let (mut n_real, mut n_cplx) = (0, 0);
    for k in 0..n {
        let (phi, psi, l) = (e.phi(k).unwrap(), e.psi(k).unwrap(), e.values[k]);
        let mut r_right: f64 = 0.0;
        let mut r_left: f64 = 0.0;
        for i in 0..n {
            let aphi: C64 = (0..n).map(|j| phi[j] * a[(i, j)]).sum();
            // (Aᴴψ)_i = Σ_j A_ji ψ_j for real A.
            let ahpsi: C64 = (0..n).map(|j| psi[j] * a[(j, i)]).sum();
            r_right = r_right.max((aphi - l * phi[i]).norm());
            r_left = r_left.max((ahpsi - l.conj() * psi[i]).norm());
        }
        let psi_norm = psi.iter().map(|x| x.norm()).fold(0.0, f64::max);
        assert!(r_right < 1e-13, "mode {k}: |Aφ − λφ| = {r_right:e}");
        assert!(
            r_left < 1e-13 * psi_norm.max(1.0),
            "mode {k}: |Aᴴψ − λ̄ψ| = {r_left:e}"
        );
        if e.is_real(k).unwrap() {
            n_real += 1;
            assert!(phi.iter().chain(&psi).all(|x| x.im == 0.0));
        } else {
            n_cplx += 1;
        }
        for j in 0..n {
            let expected = if j != k {
                0.0
            } else if e.is_real(k).unwrap() {
                0.5
            } else {
                1.0
            };
            let d = dot_h(&psi, &e.phi(j).unwrap());
            assert!(
                (d - expected).norm() < 1e-12 * psi_norm.max(1.0),
                "ψ{k}ᴴφ{j} = {d}"
            );
            if !e.is_real(j).unwrap() {
                let conj: Vec<C64> = e.phi(j).unwrap().iter().map(|x| x.conj()).collect();
                let d = dot_h(&psi, &conj);
                // ψₖᴴφ̄ⱼ = 0 unless φ̄ⱼ is mode k itself (the conjugate member of a pair).
                if (e.values[j].conj() - e.values[k]).norm() > 1e-12 {
                    assert!(d.norm() < 1e-12 * psi_norm.max(1.0), "ψ{k}ᴴφ̄{j} = {d}");
                }
            }
        }
    }
    (n_real, n_cplx)
}

#[test]
fn random_nonsymmetric_matrices_have_biorthonormal_pairs() {
    let (mut any_real, mut any_cplx) = (false, false);
    for seed in 1..6 {
        let (r, c) = check_residuals(&random_matrix(9, seed));
        any_real |= r > 0;
        any_cplx |= c > 0;
    }
    assert!(any_real && any_cplx);
}

#[test]
fn aerofoil_pairs_are_biorthonormal() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    check_residuals(&rom_core::linalg::jacobian::jacobian(&af, 6.2851).unwrap());
}

/// Paper Sect. 4.1: ū_L ≈ 6.285 (Lee et al. 1999: 6.2851); Sect. 4.2: at flutter the
/// spectrum holds the Küssner rates −0.1393 and −1.802, the Wagner-mode eigenvalue
/// −0.03178, and the Wagner time constants −0.0455 and −0.3 exactly.
#[test]
fn flutter_point_and_spectrum_match_the_paper() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let f = dense_flutter(&af, 1.0, 20.0).unwrap();
    assert!((f.u - 6.2851).abs() < 5e-5, "u_L = {}", f.u);
    assert!(f.lambda.re.abs() < 1e-12);
    // The reference implementation (python/tests/reference.py) gives 0.084044.
    assert!((f.frequency - 0.08404).abs() < 5e-5, "ω = {}", f.frequency);
    let e = eigen(&af, f.u).unwrap();
    let has = |x: f64, tol: f64| {
        e.values
            .iter()
            .any(|l| l.im == 0.0 && (l.re - x).abs() < tol)
    };
    for (x, tol) in [
        (-0.1393, 1e-12),
        (-1.802, 1e-12),
        (-0.0455, 1e-12),
        (-0.3, 1e-12),
    ] {
        assert!(has(x, tol), "missing {x} in {:?}", e.values);
    }
    assert!(
        has(-0.03178, 5e-6),
        "missing the Wagner mode in {:?}",
        e.values
    );
    assert_eq!(e.values.iter().filter(|l| l.im > 0.0).count(), 2);
}

/// At a_h = −1/2 the circulatory moment terms vanish; at a_h = −0.2 they do not, and the
/// flutter speed is 4.5396 (the reference numpy model of python/tests/reference.py gives
/// 4.539593).
#[test]
fn flutter_speed_off_mid_chord_elastic_axis() {
    let af = Aerofoil::new(AerofoilParams {
        a_h: -0.2,
        ..Default::default()
    })
    .unwrap();
    let f = dense_flutter(&af, 1.0, 20.0).unwrap();
    assert!((f.u - 4.5396).abs() < 5e-5, "u_L = {}", f.u);
}

fn round_trip_pitch(af: &Aerofoil, u: f64, selectors: &[ModeSelector]) -> f64 {
    let e = eigen(af, u).unwrap();
    let modes = select_modes(&e, selectors).unwrap();
    let mut w0 = [C64::new(0.0, 0.0); 10];
    w0[1] = C64::new(5f64.to_radians(), 0.0);
    let mut alpha = 0.0;
    for &k in &modes {
        let z = dot_h(&e.psi(k).unwrap(), &w0);
        // w = φz + φ̄z̄ = 2 Re(φz).
        alpha += 2.0 * (e.phi(k).unwrap()[1] * z).re;
    }
    alpha.to_degrees()
}

/// Paper Sect. 4.2: projecting 5° of pitch on the critical mode and back gives about 3°;
/// the two structural modes recover much more of it.
#[test]
fn projection_round_trip_loses_pitch_with_the_critical_mode_only() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let u = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let one = round_trip_pitch(&af, u, &[ModeSelector::Critical]);
    let two = round_trip_pitch(
        &af,
        u,
        &[
            ModeSelector::Critical,
            ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ],
    );
    assert!((2.5..3.5).contains(&one), "critical mode alone: {one}°");
    assert!(
        (two - 5.0).abs() < 0.5 * (one - 5.0).abs(),
        "two modes: {two}°"
    );
}

#[test]
fn mode_selection_errors_name_the_problem() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let e = eigen(&af, 6.2851).unwrap();
    let err = select_modes(
        &e,
        &[
            ModeSelector::Critical,
            ModeSelector::Near(C64::new(0.0, 0.084)),
        ],
    )
    .unwrap_err();
    assert!(err.to_string().contains("twice"), "{err}");
    let err = select_modes(&e, &[ModeSelector::Near(C64::new(5.0, 0.0))]).unwrap_err();
    assert!(err.to_string().contains("matches no eigenvalue"), "{err}");
    assert!(select_modes(&e, &[]).is_err());
}

/// A Jordan block has one eigenvector whose left and right vectors are orthogonal; it is
/// reported only when selected.
#[test]
fn defective_mode_is_an_error_only_when_selected() {
    let a = rom_core::faer::Mat::from_fn(3, 3, |i, j| match (i, j) {
        (0, 0) | (1, 1) => -1.0,
        (0, 1) => 1.0,
        (2, 2) => -0.5,
        _ => 0.0,
    });
    let e = decompose(a.as_ref()).unwrap();
    let k_ok = e
        .values
        .iter()
        .position(|l| (l.re + 0.5).abs() < 1e-12)
        .unwrap();
    assert!(e.check_mode(k_ok).is_ok());
    let k_bad = e
        .values
        .iter()
        .position(|l| (l.re + 1.0).abs() < 1e-6)
        .unwrap();
    let err = e.check_mode(k_bad).unwrap_err();
    assert!(err.to_string().contains("defective"), "{err}");
}

/// dλ/dū = ψᴴ(∂A/∂ū)φ/ψᴴφ against a central difference of the eigenvalue itself,
/// (λ(ū + h) − λ(ū − h))/2h with h = 10⁻⁵ (error O(h²) ≈ 10⁻¹⁰ times λ'''), each eigenvalue
/// at ū ± h matched as the nearest one. Aerofoil (analytic ∂A/∂ū) at several ū and a_h,
/// and the Hopf normal form, whose λ = ū − ū_c ± iω has dλ/dū = 1 exactly.
#[test]
fn eigenvalue_derivative_matches_a_difference_of_eigenvalues() {
    use rom_core::linalg::eigen::eigenvalue_derivative;
    let h = 1e-5;
    for a_h in [-0.5, -0.2] {
        let af = Aerofoil::new(AerofoilParams {
            a_h,
            zeta_xi: 0.01,
            zeta_alpha: 0.02,
            ..Default::default()
        })
        .unwrap();
        for u in [3.0, 6.2851, 8.0] {
            let e = eigen(&af, u).unwrap();
            let (ep, em) = (eigen(&af, u + h).unwrap(), eigen(&af, u - h).unwrap());
            let nearest = |s: &rom_core::linalg::eigen::Eigen, l: C64| {
                s.values
                    .iter()
                    .copied()
                    .min_by(|a, b| (a - l).norm().total_cmp(&(b - l).norm()))
                    .unwrap()
            };
            for k in 0..e.values.len() {
                let l = e.values[k];
                let fd = (nearest(&ep, l) - nearest(&em, l)) / (2.0 * h);
                let d = eigenvalue_derivative(&af, u, &e, k).unwrap();
                assert!(
                    (d - fd).norm() < 1e-6 * (1.0 + fd.norm()),
                    "a_h = {a_h}, u = {u}, λ = {l}: dλ/dū = {d}, difference {fd}"
                );
            }
        }
    }
    let hopf = rom_core::HopfNormalForm::new(0.7, -1.0, 0.5, 1.0).unwrap();
    let e = eigen(&hopf, 1.3).unwrap();
    for k in 0..2 {
        let d = eigenvalue_derivative(&hopf, 1.3, &e, k).unwrap();
        assert!((d - C64::new(1.0, 0.0)).norm() < 1e-12, "{d}");
    }
}

/// A badly scaled matrix keeps its eigenvalues: A = S M S⁻¹ with S = diag(10^{2k}),
/// k = 0..7, M a full, well-scaled 8 × 8 matrix. Expected: the eigenvalues of M itself (a
/// well-conditioned decomposition); A has the same spectrum exactly, but its entries span
/// 28 decades, so without balancing its eigenvalues carry errors of order ε‖A‖ ≈ 1e-2.
#[test]
fn badly_scaled_matrix_keeps_its_eigenvalues() {
    let n = 8;
    let mut seed = 0x2545F4914F6CDD1Du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let m = rom_core::faer::Mat::from_fn(n, n, |_, _| next());
    let scale = |k: usize| 10f64.powi(2 * k as i32);
    let a = rom_core::faer::Mat::from_fn(n, n, |i, j| scale(i) * m[(i, j)] / scale(j));
    let want = decompose(m.as_ref()).unwrap();
    let got = decompose(a.as_ref()).unwrap();
    for (g, w) in got.values.iter().zip(&want.values) {
        assert!((g - w).norm() < 1e-10 * w.norm().max(1.0), "{g} vs {w}");
    }
    // The eigenvectors are those of A: A φ = λ φ, row by row relative to that row's scale.
    for k in 0..n {
        let (phi, lam) = (got.phi(k).unwrap(), got.values[k]);
        for i in 0..n {
            let row: f64 = (0..n).map(|j| (a[(i, j)] * phi[j]).norm()).sum();
            let r: C64 = (0..n).map(|j| phi[j] * a[(i, j)]).sum::<C64>() - lam * phi[i];
            assert!(
                r.norm() <= 1e-10 * row.max(1e-300),
                "mode {k}, row {i}: {r}"
            );
        }
    }
}

/// Two real eigenvalues 0.2 ± √(1 − u) that merge at u = 1 into the pair 0.2 ± i√(u − 1),
/// born unstable, beside the stable oscillator −0.1 ± i: the largest real part among
/// complex pairs jumps from −0.1 to 0.2 at u = 1 without crossing zero.
struct Merging;

impl Residual for Merging {
    fn dim(&self) -> usize {
        4
    }
    fn residual(&self, w: &[f64], t: Theta, out: &mut [f64]) -> rom_core::Result<()> {
        out[0] = 0.2 * w[0] + w[1];
        out[1] = -(t.u - 1.0) * w[0] + 0.2 * w[1];
        out[2] = -0.1 * w[2] - w[3];
        out[3] = w[2] - 0.1 * w[3];
        Ok(())
    }
}

#[test]
fn real_eigenvalues_merging_into_an_unstable_pair_are_no_flutter_point() {
    for r in [
        dense_flutter(&Merging, 0.5, 2.0),
        rom_core::stability::flutter(&Merging, Some(0.5), Some(2.0)),
    ] {
        match r {
            Err(rom_core::Error::NotFound(msg)) => assert!(msg.contains("no Hopf point"), "{msg}"),
            other => panic!("expected no Hopf point, got {other:?}"),
        }
    }
}

/// An oscillator about W = 0 with the residual `offset` at W = 0 and a linear part the
/// model may state (dense) or leave to differences.
struct Offset {
    offset: f64,
    dense: bool,
}

impl Residual for Offset {
    fn dim(&self) -> usize {
        2
    }
    fn residual(&self, w: &[f64], t: Theta, out: &mut [f64]) -> rom_core::Result<()> {
        out[0] = (t.u - 1.0) * w[0] - w[1] + self.offset;
        out[1] = w[0] + (t.u - 1.0) * w[1];
        Ok(())
    }
    fn linear_part(&self, u: f64) -> rom_core::Result<rom_core::model::LinearPart> {
        Ok(if self.dense {
            rom_core::model::LinearPart::Dense(rom_core::faer::Mat::from_fn(2, 2, |i, j| {
                [[u - 1.0, -1.0], [1.0, u - 1.0]][i][j]
            }))
        } else {
            rom_core::model::LinearPart::Unknown
        })
    }
}

/// Expected: the residual of a unit state of signs ±1 is at most |u − 1| + 1 (= 1.2 at
/// u = 1.2, 1 at the crossing), so an offset of 1e-3 is 1e-3 of the residual's scale and
/// far above the allowed 1e-8: refused by eigen, flutter and the equilibrium check
/// itself, whether A is given or differenced; the exact equilibrium passes and flutters
/// at u = 1 with frequency 1.
#[test]
fn an_equilibrium_offset_is_refused_and_an_exact_one_passes() {
    for dense in [false, true] {
        let bad = Offset {
            offset: 1e-3,
            dense,
        };
        let refused = |r: rom_core::Result<()>| match r {
            Err(rom_core::Error::InvalidArgument { name, reason }) => {
                assert_eq!(name, "model");
                assert!(reason.contains("not an equilibrium at u = 1.2"), "{reason}");
            }
            other => panic!("expected the offset to be refused, got {other:?}"),
        };
        refused(eigen(&bad, 1.2).map(|_| ()));
        refused(rom_core::linalg::jacobian::check_equilibrium(
            &bad, 1.2, None,
        ));
        assert!(dense_flutter(&bad, 0.5, 2.0).is_err());
        let good = Offset { offset: 0.0, dense };
        let f = dense_flutter(&good, 0.5, 2.0).unwrap();
        assert!((f.u - 1.0).abs() < 1e-10 && (f.frequency - 1.0).abs() < 1e-10);
    }
}

/// The derivative of an eigenvalue in a second parameter from the family's members at
/// p ± δ. Expected: the aerofoil's critical eigenvalue differenced in its mass ratio μ by
/// full decompositions at μ ± 10⁻⁵ (an independent computation: eigenvalues, not
/// eigenvectors and residuals), and, exactly, dλ/dω = i and dλ/du_c = −1 of the Hopf normal
/// form λ = (u − u_c) + iω.
#[test]
fn parameter_derivative_of_an_eigenvalue_matches_differenced_eigenvalues() {
    use rom_core::linalg::eigen::parameter_derivative;
    let member = |mu: f64| {
        Aerofoil::new(AerofoilParams {
            mu,
            ..Default::default()
        })
        .unwrap()
    };
    let (mu, u, delta) = (100.0, 5.0, 1e-2);
    let base = eigen(&member(mu), u).unwrap();
    let k = select_modes(&base, &[ModeSelector::Critical]).unwrap()[0];
    let (phi, psi) = (base.phi(k).unwrap(), base.psi(k).unwrap());
    let got = parameter_derivative(
        &member(mu + delta),
        &member(mu - delta),
        delta,
        u,
        &phi,
        &psi,
    )
    .unwrap();
    let lam = |m: f64| {
        let e = eigen(&member(m), u).unwrap();
        *e.values
            .iter()
            .min_by(|a, b| {
                (*a - base.values[k])
                    .norm()
                    .total_cmp(&(*b - base.values[k]).norm())
            })
            .unwrap()
    };
    let h = 1e-5 * mu;
    let want = (lam(mu + h) - lam(mu - h)) / (2.0 * h);
    println!("dλ/dμ = {got:.10e}, differenced eigenvalues {want:.10e}");
    assert!((got - want).norm() < 1e-6 * want.norm());
    // The normal form: exact derivatives.
    let hopf = |omega: f64, uc: f64| rom_core::HopfNormalForm::new(omega, -1.0, 0.0, uc).unwrap();
    let e = eigen(&hopf(0.7, 1.0), 1.2).unwrap();
    let k = (0..2).find(|&k| e.values[k].im > 0.0).unwrap();
    let (phi, psi) = (e.phi(k).unwrap(), e.psi(k).unwrap());
    let d_omega = parameter_derivative(&hopf(0.71, 1.0), &hopf(0.69, 1.0), 0.01, 1.2, &phi, &psi);
    let d_uc = parameter_derivative(&hopf(0.7, 1.01), &hopf(0.7, 0.99), 0.01, 1.2, &phi, &psi);
    assert!((d_omega.unwrap() - C64::new(0.0, 1.0)).norm() < 1e-9);
    assert!((d_uc.unwrap() - C64::new(-1.0, 0.0)).norm() < 1e-9);
}
