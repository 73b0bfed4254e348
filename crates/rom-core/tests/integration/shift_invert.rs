//! Shift-invert Krylov–Schur eigenpairs and the Newton flutter point against the dense
//! decomposition (`eigen::eigen`, faer's full real Schur form) and `eigen::dense_flutter`.

use crate::support::chain::Chain;
use rom_core::linalg::eigen::{self, select_modes, Eigen, ModeSelector};
use rom_core::linalg::shift_invert::{self, ShiftInvertOptions};
use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::{Aerofoil, AerofoilParams};

fn dot_h(a: &[C64], b: &[C64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

fn aerofoil() -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3: 3.0,
        ..Default::default()
    })
    .unwrap()
}

fn max_diff(a: &[C64], b: &[C64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

/// Every sparse eigenpair equals the dense one of the same eigenvalue: λ to `tol_l`
/// (relative to 1 + |λ|), φ and ψ to `tol_v` (same scaling convention, so no free factor),
/// and Ψᴴ Φ = I (½ on the diagonal for a real λ) on the computed set.
fn check_against_dense(s: &Eigen, d: &Eigen, tol_l: f64, tol_v: f64) {
    for j in 0..s.values.len() {
        let l = s.values[j];
        let i = (0..d.values.len())
            .min_by(|&a, &b| {
                (d.values[a] - l)
                    .norm()
                    .total_cmp(&(d.values[b] - l).norm())
            })
            .unwrap();
        let dl = (d.values[i] - l).norm();
        assert!(
            dl < tol_l * (1.0 + l.norm()),
            "λ = {l}: dense {} (|Δ| = {dl:e})",
            d.values[i]
        );
        assert_eq!(
            s.is_real(j).unwrap(),
            d.is_real(i).unwrap(),
            "λ = {l}: real/complex differ"
        );
        let (dp, dq) = (
            max_diff(&s.phi(j).unwrap(), &d.phi(i).unwrap()),
            max_diff(&s.psi(j).unwrap(), &d.psi(i).unwrap()),
        );
        let qn = d
            .psi(i)
            .unwrap()
            .iter()
            .map(|x| x.norm())
            .fold(0.0, f64::max);
        assert!(dp < tol_v, "λ = {l}: |Δφ| = {dp:e}");
        assert!(dq < tol_v * qn.max(1.0), "λ = {l}: |Δψ| = {dq:e}");
        if s.is_real(j).unwrap() {
            assert!(s
                .phi(j)
                .unwrap()
                .iter()
                .chain(&s.psi(j).unwrap())
                .all(|x| x.im == 0.0));
        }
        for k in 0..s.values.len() {
            let expected = match (j == k, s.is_real(j).unwrap()) {
                (false, _) => 0.0,
                (true, true) => 0.5,
                (true, false) => 1.0,
            };
            let p = dot_h(&s.psi(j).unwrap(), &s.phi(k).unwrap());
            assert!(
                (p - expected).norm() < 1e-10 * qn.max(1.0),
                "ψ{j}ᴴφ{k} = {p}"
            );
        }
    }
}

#[test]
fn aerofoil_matches_dense_near_a_complex_shift() {
    let af = aerofoil();
    let u = 5.0;
    let dense = eigen::eigen(&af, u).unwrap();
    // Expected values: the dense Schur decomposition of the same Jacobian.
    let s = shift_invert::nearest(
        &af,
        u,
        4,
        C64::new(0.0, 0.1),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    assert_eq!(s.values.len(), 4);
    assert_eq!((s.right.nrows(), s.right.ncols()), (10, 4));
    check_against_dense(&s, &dense, 1e-10, 1e-8);
    // The four are the dense eigenvalues nearest σ.
    let mut dist: Vec<f64> = dense
        .values
        .iter()
        .map(|l| (l - C64::new(0.0, 0.1)).norm())
        .collect();
    dist.sort_by(f64::total_cmp);
    for l in &s.values {
        assert!((l - C64::new(0.0, 0.1)).norm() <= dist[3] * (1.0 + 1e-12));
    }
    // Mode selection on the partial set picks what the dense set picks.
    let sel_s = select_modes(&s, &[ModeSelector::Critical]).unwrap();
    let sel_d = select_modes(&dense, &[ModeSelector::Critical]).unwrap();
    assert!((s.values[sel_s[0]] - dense.values[sel_d[0]]).norm() < 1e-10);
}

#[test]
fn aerofoil_matches_dense_with_real_modes() {
    // A real shift among the Wagner and Küssner lags: real eigenvalues with real vectors
    // and ψᴴφ = ½, and complex pairs with both members.
    let af = aerofoil();
    let dense = eigen::eigen(&af, 4.0).unwrap();
    let s = shift_invert::nearest(
        &af,
        4.0,
        6,
        C64::new(-0.05, 0.0),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    assert!((0..6).any(|j| s.is_real(j).unwrap()), "{:?}", s.values);
    check_against_dense(&s, &dense, 1e-10, 1e-8);
    let all = shift_invert::nearest(
        &af,
        4.0,
        10,
        C64::new(-0.05, 0.0),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    check_against_dense(&all, &dense, 1e-10, 1e-8);
}

#[test]
fn aerofoil_flutter_matches_dense() {
    let af = aerofoil();
    // Expected: the dense scan-and-Newton flutter point (6.285092… in the paper's units).
    let d = eigen::dense_flutter(&af, 1.0, 20.0).unwrap();
    let s = shift_invert::flutter_near_shift(
        &af,
        5.0,
        (1.0, 20.0),
        C64::new(0.0, 0.1),
        4,
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    assert!(
        (s.u - d.u).abs() < 1e-10 * d.u,
        "sparse {} dense {}",
        s.u,
        d.u
    );
    assert!(
        (s.lambda - d.lambda).norm() < 1e-10,
        "{} vs {}",
        s.lambda,
        d.lambda
    );
    assert!((s.u - 6.285092).abs() < 1e-6);
}

#[test]
fn chain_matches_dense_at_moderate_size() {
    let ch = Chain::new(490, 0.01);
    assert_eq!(ch.dim(), 500);
    let u = 5.5;
    // The sparse Jacobian equals the dense one, and the dense one the residual's own
    // finite-difference Jacobian (the test model is consistent).
    let sp = shift_invert::sparse_jacobian(&ch, u).unwrap();
    let de = rom_core::linalg::jacobian::jacobian(&ch, u).unwrap();
    struct NoJac<'a>(&'a Chain);
    impl Residual for NoJac<'_> {
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn residual(&self, w: &[f64], t: rom_core::Theta, o: &mut [f64]) -> rom_core::Result<()> {
            self.0.residual(w, t, o)
        }
    }
    let fd = rom_core::linalg::jacobian::jacobian(&NoJac(&ch), u).unwrap();
    let dsp = sp.to_dense();
    for i in 0..500 {
        for j in 0..500 {
            assert_eq!(dsp[(i, j)], de[(i, j)]);
            assert!((fd[(i, j)] - de[(i, j)]).abs() < 1e-7, "({i}, {j})");
        }
    }
    let dense = eigen::eigen(&ch, u).unwrap();
    let s = shift_invert::nearest(
        &ch,
        u,
        6,
        C64::new(0.0, 0.1),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    check_against_dense(&s, &dense, 1e-10, 1e-8);
    // Inside the chain's cluster of real eigenvalues (spacing ~1e-3 at −0.6): many
    // restarts, and real vectors throughout.
    let s = shift_invert::nearest(
        &ch,
        u,
        12,
        C64::new(-0.6, 0.0),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    assert!((0..12).all(|j| s.is_real(j).unwrap()));
    check_against_dense(&s, &dense, 1e-10, 1e-8);
    // The band search finds the dense critical mode without the full spectrum.
    let (e, j) =
        shift_invert::critical(&ch, u, (0.02, 0.3), 4, 3, &ShiftInvertOptions::default()).unwrap();
    let c = select_modes(&dense, &[ModeSelector::Critical]).unwrap()[0];
    assert!((e.values[j] - dense.values[c]).norm() < 1e-10);
}

#[test]
fn chain_flutter_is_a_zero_crossing_of_the_dense_spectrum() {
    let mut ch = Chain::new(490, 0.01);
    let f = shift_invert::flutter_near_shift(
        &ch,
        5.0,
        (1.0, 20.0),
        C64::new(0.0, 0.1),
        6,
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    // Expected: at ū_F the dense spectrum's critical eigenvalue is f.λ with Re λ = 0, and
    // its real part changes sign across ū_F.
    let crit = |u: f64| {
        let d = eigen::eigen(&ch, u).unwrap();
        d.values[select_modes(&d, &[ModeSelector::Critical]).unwrap()[0]]
    };
    let l = crit(f.u);
    assert!((l - f.lambda).norm() < 1e-10, "{l} vs {}", f.lambda);
    assert!(l.re.abs() < 1e-12, "Re λ = {:e}", l.re);
    assert!(crit(f.u * (1.0 - 1e-6)).re < 0.0 && crit(f.u * (1.0 + 1e-6)).re > 0.0);
    // The coupling moves the flutter point off the aerofoil's own.
    let af = eigen::dense_flutter(&aerofoil(), 1.0, 20.0).unwrap();
    assert!((f.u - af.u).abs() > 1e-8);
    // ∂A/∂ū·φ by a difference of two sparse Jacobians instead of the analytic form.
    ch.du_form = false;
    let g = shift_invert::flutter_near_shift(
        &ch,
        5.0,
        (1.0, 20.0),
        C64::new(0.0, 0.1),
        6,
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    assert!((g.u - f.u).abs() < 1e-10 * f.u, "{} vs {}", g.u, f.u);
}

#[test]
fn bad_arguments_are_errors() {
    let af = aerofoil();
    let o = ShiftInvertOptions::default();
    let name = |r: rom_core::Result<Eigen>| match r {
        Err(rom_core::Error::InvalidArgument { name, .. }) => name,
        other => panic!("expected an invalid argument, got {other:?}"),
    };
    assert_eq!(
        name(shift_invert::nearest(&af, 5.0, 0, C64::new(0.0, 0.1), &o)),
        "k"
    );
    assert_eq!(
        name(shift_invert::nearest(&af, 5.0, 11, C64::new(0.0, 0.1), &o)),
        "k"
    );
    assert_eq!(
        name(shift_invert::nearest(
            &af,
            5.0,
            2,
            C64::new(f64::NAN, 0.1),
            &o
        )),
        "sigma"
    );
    assert_eq!(
        name(shift_invert::nearest(&af, -1.0, 2, C64::new(0.0, 0.1), &o)),
        "u"
    );
    // A shift so far from the spectrum (|σ| = 1e12 against ‖A‖₁ ≈ 3.6) that the Ritz values
    // of (A − σI)⁻¹ no longer separate its eigenvalues: refused, not answered with pairs
    // whose backward error is 10⁻² (as before the check).
    assert_eq!(
        name(shift_invert::nearest(&af, 1.0, 3, C64::new(0.0, 1e12), &o)),
        "sigma"
    );
    let bad = ShiftInvertOptions { tol: 0.0, ..o };
    assert_eq!(
        name(shift_invert::nearest(&af, 5.0, 2, C64::new(0.0, 0.1), &bad)),
        "tol"
    );
    // σ exactly an eigenvalue (A − σI singular): the shift is moved off it, and that
    // eigenvalue comes back first (diag(0, −1): both are exact).
    let a = rom_core::faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(
        2,
        2,
        &[
            rom_core::faer::sparse::Triplet::new(0, 0, 0.0),
            rom_core::faer::sparse::Triplet::new(1, 1, -1.0),
        ],
    )
    .unwrap();
    for target in [0.0, -1.0] {
        let e = shift_invert::nearest_matrix(a.as_ref(), 1, C64::new(target, 0.0), &o).unwrap();
        assert!((e.values[0] - target).norm() < 1e-12, "{:?}", e.values);
    }
    // No crossing in the range, and a range that starts unstable.
    assert!(matches!(
        shift_invert::flutter_near_shift(&af, 2.0, (1.0, 3.0), C64::new(0.0, 0.3), 4, &o),
        Err(rom_core::Error::NotFound(_))
    ));
    assert!(matches!(
        shift_invert::flutter_near_shift(&af, 8.0, (7.0, 9.0), C64::new(0.0, 0.1), 4, &o),
        Err(rom_core::Error::NotFound(_))
    ));
}

fn goland(n_elements: usize) -> rom_core::Wing {
    rom_core::Wing::new(rom_core::WingParams {
        n_elements,
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn wing_descriptor_pencil_matches_the_dense_spectrum() {
    // Expected: the dense balanced decomposition of the Jacobian A = E⁻¹Â (model::jacobian).
    // The shift-invert path factors Â − σE of the descriptor pair without forming A.
    let w = goland(4);
    let u = 120.0;
    let d = eigen::eigen(&w, u).unwrap();
    let s = shift_invert::nearest(
        &w,
        u,
        6,
        C64::new(0.0, 70.0),
        &ShiftInvertOptions::default(),
    )
    .unwrap();
    for (j, l) in s.values.iter().enumerate() {
        let i = (0..d.values.len())
            .min_by(|&a, &b| {
                (d.values[a] - l)
                    .norm()
                    .total_cmp(&(d.values[b] - l).norm())
            })
            .unwrap();
        assert!(
            (d.values[i] - l).norm() < 1e-9 * l.norm(),
            "{l} vs {}",
            d.values[i]
        );
        if l.im == 0.0 {
            // The lag states' real eigenvalues near −U ε₁/b lie within 4·10⁻³ of each other:
            // their vectors are ill-conditioned for either solver; the values are checked.
            continue;
        }
        // Same scaling convention: the same right and (ψᴴφ = 1) left vectors.
        let phi = s.phi(j).unwrap();
        let dphi = d.phi(i).unwrap();
        assert!(max_diff(&phi, &dphi) < 1e-7, "right vector {j}");
        let psi = s.psi(j).unwrap();
        let dpsi = d.psi(i).unwrap();
        let scale = dpsi.iter().fold(0.0f64, |m, x| m.max(x.norm()));
        assert!(max_diff(&psi, &dpsi) < 1e-7 * scale, "left vector {j}");
    }
}

#[test]
fn wing_flutter_sparse_path_matches_the_dense_scan() {
    // Expected: the dense scan-and-Newton flutter point (eigen::dense_flutter, full decompositions)
    // on the same model; the sparse path (shift-invert over the wing's frequency band,
    // Newton on the critical eigenvalue) must find the same crossing to solver precision.
    for n in [4, 8] {
        let w = goland(n);
        let (lo, hi) = w.flutter_range();
        let d = eigen::dense_flutter(&w, lo, hi).unwrap();
        // Five shifts for three modes, as stability::rightmost uses; two shifts may find the
        // same mode (past flutter both lowest shifts are nearest the unstable one).
        let freqs = w.mode_frequencies(5).unwrap();
        let s = shift_invert::flutter_near(&w, (lo, hi), &freqs, &ShiftInvertOptions::default())
            .unwrap();
        assert!(
            (s.u - d.u).abs() < 1e-8 * d.u,
            "N = {n}: {} vs {}",
            s.u,
            d.u
        );
        assert!(
            (s.frequency - d.frequency).abs() < 1e-8 * d.frequency,
            "N = {n}: {} vs {}",
            s.frequency,
            d.frequency
        );
        // The dispatching entry point takes the dense path at N = 4 (n = 50) and the
        // sparse one at N = 8 (n = 98); both give the same point.
        let f = rom_core::stability::flutter(&w, None, None).unwrap();
        assert!(
            (f.u - d.u).abs() < 1e-8 * d.u
                && (f.frequency - d.frequency).abs() < 1e-8 * d.frequency
        );
    }
}

#[test]
fn the_slowest_oscillatory_modes_are_found_past_the_lag_cluster() {
    // Expected: the dense decomposition's eigenvalues with Im λ > 0.1|λ| of smallest modulus.
    // The wing seen without its in-vacuo frequencies (as a black box is): at 10 m/s its
    // 2·N lag eigenvalues lie within 2·10⁻⁴ of −0.4974, nearer 0 than any structural mode,
    // and the search for the oscillatory ones must not wait for that cluster to converge.
    struct Blind<'a>(&'a rom_core::Wing);
    impl Residual for Blind<'_> {
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn residual(&self, w: &[f64], t: rom_core::Theta, o: &mut [f64]) -> rom_core::Result<()> {
            self.0.residual(w, t, o)
        }
        fn linear_part(&self, u: f64) -> rom_core::Result<rom_core::model::LinearPart> {
            self.0.linear_part(u)
        }
        fn flutter_range(&self) -> (f64, f64) {
            self.0.flutter_range()
        }
    }
    let w = goland(30);
    let blind = Blind(&w);
    assert!(blind.mode_frequencies(3).is_none());
    let u = 10.0;
    let d = eigen::eigen(&w, u).unwrap();
    let lag = d
        .values
        .iter()
        .filter(|l| l.im == 0.0 && (l.re + 0.4975).abs() < 1e-3);
    assert!(lag.count() >= 60, "the lag cluster nearer 0 than any mode");
    let mut slow: Vec<C64> = d
        .values
        .iter()
        .copied()
        .filter(|l| l.im > shift_invert::OSCILLATORY * l.norm())
        .collect();
    slow.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    let f = rom_core::stability::frequencies(&blind, u, 3).unwrap();
    assert_eq!(f.len(), 3);
    for (a, b) in f.iter().zip(&slow) {
        assert!((a - b.im).abs() < 1e-6 * b.im, "{a} vs {b}");
    }
    // And the flutter point from them is the native wing's (which starts from its in-vacuo
    // frequencies), to the Newton iteration's precision.
    let (native, found) = (
        rom_core::stability::flutter(&w, None, None).unwrap(),
        rom_core::stability::flutter(&blind, None, None).unwrap(),
    );
    assert!(
        (found.u - native.u).abs() < 1e-9 * native.u,
        "{} vs {}",
        found.u,
        native.u
    );
    assert!((found.frequency - native.frequency).abs() < 1e-9 * native.frequency);
}

#[test]
fn rightmost_eigenvalues_match_the_dense_spectrum() {
    // Expected: the dense decomposition's complex eigenvalues nearest the shifts iω at the
    // wing's three lowest in-vacuo frequencies, in decreasing real part. (Not the rightmost
    // of the whole spectrum: at N = 8 a mode at 1807 rad/s has Re λ = −0.29 at 60 m/s,
    // right of every low mode; the sparse path looks at the low modes only.)
    let w = goland(8);
    // Five shifts for three modes, as stability::rightmost uses; two shifts may find the
    // same mode (past flutter both lowest shifts are nearest the unstable one).
    let freqs = w.mode_frequencies(5).unwrap();
    for u in [60.0, 150.0] {
        let d = eigen::eigen(&w, u).unwrap();
        let mut top: Vec<C64> = freqs
            .iter()
            .map(|&f| {
                let s = C64::new(0.0, f);
                d.values
                    .iter()
                    .copied()
                    .filter(|l| l.im > 0.0)
                    .min_by(|a, b| (a - s).norm().total_cmp(&(b - s).norm()))
                    .unwrap()
            })
            .collect();
        top.sort_by(|a, b| b.re.total_cmp(&a.re));
        top.dedup();
        let s = rom_core::stability::rightmost(&w, u, 3).unwrap();
        assert_eq!(s.values.len(), 3);
        for (a, b) in s.values.iter().zip(&top) {
            assert!(
                (a - b).norm() < 1e-8 * b.norm().max(1.0),
                "u = {u}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn traced_modes_of_the_sparse_path_stay_on_the_dense_branches() {
    // Expected: eigen::trace, full decompositions with branches matched by overlap. The
    // sparse path (n = 98) follows three modes by inverse iteration from their predicted
    // λ + (dλ/dū)Δū, through the flutter speed (about 137 m/s).
    let w = goland(8);
    let us: Vec<f64> = (0..11).map(|i| 60.0 + 10.0 * i as f64).collect();
    let few = rom_core::stability::trace(&w, &us, Some(3)).unwrap();
    let full = eigen::trace(&w, &us).unwrap();
    assert_eq!((few.len(), few[0].len()), (11, 3));
    for j in 0..3 {
        let l = few[0][j];
        let c = (0..full[0].len())
            .min_by(|&a, &b| (full[0][a] - l).norm().total_cmp(&(full[0][b] - l).norm()))
            .unwrap();
        for (i, (a, b)) in few.iter().zip(&full).enumerate() {
            assert!(
                (a[j] - b[c]).norm() < 1e-8 * b[c].norm(),
                "mode {j} at u = {}: {} vs {}",
                us[i],
                a[j],
                b[c]
            );
        }
    }
    // Tracing every mode of a large sparse model is refused at once, naming k.
    let big = goland(300);
    assert!(matches!(
        rom_core::stability::trace(&big, &[100.0, 110.0], None),
        Err(rom_core::Error::InvalidArgument { ref name, .. }) if name == "k"
    ));
}

#[test]
#[ignore = "timing of the large wing; run with --ignored --nocapture"]
fn wing_flutter_timing() {
    let sizes: Vec<usize> = std::env::var("WING_SIZES").map_or(vec![16, 64, 1000, 10000], |s| {
        s.split(',').map(|x| x.trim().parse().unwrap()).collect()
    });
    for n in [4usize, 8, 16] {
        let w = goland(n);
        let t = std::time::Instant::now();
        let d = eigen::dense_flutter(&w, 10.0, 400.0).unwrap();
        let td = t.elapsed();
        let t = std::time::Instant::now();
        let f = w.mode_frequencies(3).unwrap();
        shift_invert::flutter_near(&w, (10.0, 400.0), &f, &ShiftInvertOptions::default()).unwrap();
        println!(
            "N = {n}: dense {td:.2?} (u = {:.6}), sparse {:.2?}",
            d.u,
            t.elapsed()
        );
    }
    for n in sizes {
        let t = std::time::Instant::now();
        let w = goland(n);
        let f = rom_core::stability::flutter(&w, None, None).unwrap();
        println!(
            "N = {n}: u = {:.6} omega = {:.6} in {:.2?}",
            f.u,
            f.frequency,
            t.elapsed()
        );
    }
}

#[test]
fn a_shift_on_the_critical_eigenvalue_at_the_flutter_point_finds_it() {
    // Expected: the dense decomposition at U_F, where the critical eigenvalue is iω_F
    // itself. With σ = iω_F the shifted operator is singular to rounding: its one huge Ritz
    // value leaves the others converged only relative to it, so that they did not pair
    // with the left run's, or paired but failed the backward-error check even when refined
    // at their own shifts, and the search is repeated from a shift moved 10⁻⁷|σ| off (as
    // for an exactly singular A − σI); the critical eigenvalue is then exact to rounding.
    // (u, σ) as the wing report's root locus meets them: U_F and ω_F of N = 8 to rounding,
    // as recorded from an earlier search (the first failure) and as this search gives them
    // (the second, 7·10⁻¹² nearer the eigenvalue).
    let w = goland(8);
    let f = rom_core::stability::flutter(&w, None, None).unwrap();
    let recorded = (137.65261251640283, 69.40094178728752);
    assert!(
        (f.u - recorded.0).abs() < 1e-9 * recorded.0
            && (f.frequency - recorded.1).abs() < 1e-9 * recorded.1
    );
    let d = eigen::eigen(&w, f.u).unwrap();
    for (u, omega) in [recorded, (f.u, f.frequency)] {
        let sigma = C64::new(0.0, omega);
        let s = shift_invert::nearest(&w, u, 6, sigma, &ShiftInvertOptions::default())
            .unwrap_or_else(|e| panic!("σ = {sigma} at u = {u}: {e}"));
        // The others are lag eigenvalues near −6.2 and −6.85, 10⁻³ apart with condition
        // numbers up to 1500: refined at their own shifts they agree with the dense values
        // to ~1.5·10⁻⁷ relative, the accuracy either solver has for them (without that
        // refinement, at the shift next to iω_F, one was off by 1.7·10⁻⁵).
        for l in &s.values {
            let near = d
                .values
                .iter()
                .map(|x| (x - l).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                near < 1e-6 * l.norm(),
                "{l}: {near:e} from the dense spectrum"
            );
        }
        let critical = s
            .values
            .iter()
            .copied()
            .min_by(|a, b| (a - sigma).norm().total_cmp(&(b - sigma).norm()))
            .unwrap();
        assert!((critical - sigma).norm() < 1e-8 * omega, "{critical}");
    }
}

#[test]
fn a_cancelled_model_stops_the_flutter_search_and_the_trace() {
    // A set flag fails the next evaluation with Interrupted, which ends the whole analysis
    // (dense path for the aerofoil, shift-invert for the wing); a clear flag changes nothing.
    use rom_core::model::Cancel;
    use rom_core::model::Cancellable;
    let (af, w) = (aerofoil(), goland(8));
    let (set, clear) = (Cancel::stopped(), Cancel::new());
    let interrupted = |r: rom_core::Result<rom_core::linalg::eigen::Flutter>| {
        matches!(r, Err(ref e) if e.aborts()
            && matches!(e, rom_core::Error::Integration { failure: rom_core::Failure::Interrupted, .. }))
    };
    assert!(interrupted(rom_core::stability::flutter(
        &Cancellable::new(&af, &set),
        None,
        None
    )));
    assert!(interrupted(rom_core::stability::flutter(
        &Cancellable::new(&w, &set),
        None,
        None
    )));
    assert!(
        rom_core::stability::trace(&Cancellable::new(&w, &set), &[100.0, 110.0], Some(2)).is_err()
    );
    let free = rom_core::stability::flutter(&Cancellable::new(&w, &clear), None, None).unwrap();
    let plain = rom_core::stability::flutter(&w, None, None).unwrap();
    assert_eq!((free.u, free.frequency), (plain.u, plain.frequency));
}

/// A factorisation whose shift is moved (`reshift`, which refactorises into the storage of
/// the previous factors) solves the pencil at the new shift: y = (A − σI)⁻¹x =
/// (Â − σE)⁻¹Ex by its residual ‖(Â − σE)y − Ex‖, the adjoint z = (A − σI)⁻ᴴx by the
/// duality zᴴx = xᴴy, on the wing's descriptor pair after moving the shift there and back;
/// both are those of a fresh factorisation at σ (`Linear::shifted`) bit for bit, since the
/// values of Â − σE are assembled afresh at every shift rather than updated by its change.
#[test]
fn a_moved_shift_solves_the_pencil_at_the_new_shift() {
    let w = goland(20);
    let u = 120.0;
    let a = shift_invert::linear(&w, u).unwrap();
    let (e, ahat) = w.descriptor(u);
    let n = w.dim();
    let x: Vec<C64> = (0..n)
        .map(|i| C64::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()))
        .collect();
    // M v for a sparse real M.
    let times = |m: &rom_core::faer::sparse::SparseColMat<usize, f64>, v: &[C64]| {
        let mut out = vec![C64::new(0.0, 0.0); n];
        for j in 0..n {
            for (i, mij) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                out[i] += mij * v[j];
            }
        }
        out
    };
    let norm = |v: &[C64]| v.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
    let residuals = |f: &shift_invert::ShiftedLu, sigma: C64| {
        let (mut y, mut z) = (x.clone(), x.clone());
        f.solve(&mut y).unwrap();
        f.solve_adjoint(&mut z).unwrap();
        let (ay, ey, ex) = (times(&ahat, &y), times(&e, &y), times(&e, &x));
        let r1: Vec<C64> = (0..n).map(|i| ay[i] - sigma * ey[i] - ex[i]).collect();
        let dot = |a: &[C64], b: &[C64]| a.iter().zip(b).map(|(p, q)| p.conj() * q).sum::<C64>();
        let (zx, xy) = (dot(&z, &x), dot(&x, &y));
        (norm(&r1) / norm(&ex), (zx - xy).norm() / xy.norm(), y, z)
    };
    let (s1, s2) = (C64::new(-1.0, 70.0), C64::new(-0.5, 190.0));
    let mut moved = a.shifted(s1).unwrap();
    for sigma in [s2, s1, s2] {
        moved.reshift(sigma).unwrap();
        assert_eq!(moved.sigma(), sigma);
        let (r1, r2, y, z) = residuals(&moved, sigma);
        let (_, _, yf, zf) = residuals(&a.shifted(sigma).unwrap(), sigma);
        println!("σ = {sigma}: residuals {r1:.1e} / {r2:.1e}");
        assert!(
            r1 < 1e-10 && r2 < 1e-10,
            "σ = {sigma}: residuals {r1:e} / {r2:e}"
        );
        assert!(
            y == yf && z == zf,
            "σ = {sigma}: not the fresh factorisation's solves"
        );
    }
}
