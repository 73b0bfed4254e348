//! The wing's analytic derivatives against finite differences of its residual, its
//! descriptor form and its in-vacuo limit against the eigen-analysis, and its argument
//! checks.

use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::{linalg::eigen, Error, Theta, Wing, WingParams};

fn wing(n_elements: usize, root: Option<f64>, beta3: f64, beta5: f64) -> Wing {
    Wing::new(WingParams {
        n_elements,
        root_stiffness: root,
        beta3,
        beta5,
        damping_mass: 0.3,
        damping_stiffness: 2e-4,
        ..Default::default()
    })
    .unwrap()
}

fn residual(w: &Wing, x: &[f64], u: f64, wg: f64) -> Vec<f64> {
    let mut out = vec![0.0; w.dim()];
    w.residual(x, Theta { u, wg }, &mut out).unwrap();
    out
}

/// A deterministic state with entries of order `scale`.
fn state(n: usize, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|i| scale * ((i as f64 * 0.7).sin() + 0.3 * (i as f64 * 1.3).cos()))
        .collect()
}

fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// max |f(i, j)| over the entries of an n × n matrix.
fn max_entry(n: usize, f: impl Fn(usize, usize) -> f64) -> f64 {
    max_abs(
        (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| f(i, j)),
    )
}

/// The residual vanishes at the equilibrium; the analytic Jacobian equals central
/// differences of the residual (exact up to rounding for this linear-in-W residual away
/// from the root spring's nonlinearity, which vanishes at W = 0); the sparse Jacobian equals
/// the dense one entry by entry.
#[test]
fn jacobian_matches_central_differences_and_sparse_equals_dense() {
    for root in [None, Some(2.0e5)] {
        let w = wing(3, root, if root.is_some() { 40.0 } else { 0.0 }, 0.0);
        let n = w.dim();
        let u = 120.0;
        assert!(residual(&w, &vec![0.0; n], u, 0.0)
            .iter()
            .all(|&x| x == 0.0));
        let a = w.jacobian(u);
        let zero = vec![0.0; n];
        let scale = max_entry(n, |i, j| a[(i, j)]);
        let h = 1e-6;
        let mut err = 0.0f64;
        for j in 0..n {
            let (mut wp, mut wm) = (zero.clone(), zero.clone());
            wp[j] = h;
            wm[j] = -h;
            let (rp, rm) = (residual(&w, &wp, u, 0.0), residual(&w, &wm, u, 0.0));
            for i in 0..n {
                err = err.max(((rp[i] - rm[i]) / (2.0 * h) - a[(i, j)]).abs());
            }
        }
        assert!(err < 1e-7 * scale, "Jacobian error {err} (scale {scale})");
        let s = w.sparse_jacobian(u).unwrap().to_dense();
        let diff = max_entry(n, |i, j| s[(i, j)] - a[(i, j)]);
        assert_eq!(diff, 0.0);
        // The generic dense path solves the descriptor pair, E⁻¹Â, by LU: the same to
        // the solve's rounding.
        let d = rom_core::linalg::jacobian::jacobian(&w, u).unwrap();
        let diff = max_entry(n, |i, j| d[(i, j)] - a[(i, j)]);
        assert!(
            diff < 1e-12 * scale,
            "E⁻¹Â differs by {diff} (scale {scale})"
        );
    }
}

/// E·A(U) = Â(U) for the descriptor pair (up to rounding of M·M⁻¹), with E carrying the
/// stiffness-proportional damping βK_q; at two speeds of one wing, the second from the
/// sparsity and terms kept from the first.
#[test]
fn descriptor_pair_reproduces_the_jacobian() {
    let w = wing(4, Some(3.0e5), 0.0, 0.0);
    let n = w.dim();
    for u in [90.0, 35.0] {
        let a = rom_core::linalg::jacobian::jacobian(&w, u).unwrap();
        let (e, ahat) = w.descriptor(u);
        let ea = e.to_dense() * &a;
        let ahat = ahat.to_dense();
        let scale = max_entry(n, |i, j| ahat[(i, j)]);
        let diff = max_entry(n, |i, j| ea[(i, j)] - ahat[(i, j)]);
        assert!(
            diff < 1e-10 * scale,
            "u = {u}: E·A − Â = {diff} (scale {scale})"
        );
    }
}

/// ∂ʲA/∂Uʲ·x of `form(1, j, ..)` against central differences in U of A(U)·x (exact up to
/// rounding: A is quadratic in U, so the third derivative is zero).
#[test]
fn parameter_derivatives_match_differences_in_u() {
    let w = wing(3, Some(2.0e5), 0.0, 0.0);
    let n = w.dim();
    let x: Vec<C64> = state(n, 1.0)
        .iter()
        .zip(state(n, 0.5).iter().rev())
        .map(|(&r, &i)| C64::new(r, i))
        .collect();
    let ax = |j: usize, u: f64| {
        let mut out = vec![C64::new(0.0, 0.0); n];
        assert!(w.form(1, j, u, &[&x], &mut out));
        out
    };
    let u = 110.0;
    let h = 1.0;
    for j in 1..=3 {
        let (p, m) = (ax(j - 1, u + h), ax(j - 1, u - h));
        let d = ax(j, u);
        let scale = max_abs(p.iter().map(|c| c.norm())).max(1.0);
        let err = max_abs((0..n).map(|i| ((p[i] - m[i]) / (2.0 * h) - d[i]).norm()));
        assert!(err < 1e-9 * scale, "j = {j}: error {err} (scale {scale})");
    }
    // form(1, 0) is the Jacobian-vector product.
    let a = rom_core::linalg::jacobian::jacobian(&w, u).unwrap();
    let d = ax(0, u);
    let err =
        max_abs((0..n).map(|i| ((0..n).map(|k| x[k] * a[(i, k)]).sum::<C64>() - d[i]).norm()));
    assert!(err < 1e-9 * max_abs(d.iter().map(|c| c.norm())));
}

/// The cubic and quintic forms of the root spring against central finite differences of
/// the residual along a direction x: with β₅ = 0 the residual is a cubic polynomial of W,
/// so D³R[x, x, x] = (R(2hx) − 2R(hx) + 2R(−hx) − R(−2hx))/(2h³) exactly (up to rounding);
/// with β₃ = 0 it is quintic and D⁵R[x, …, x] = (R(3hx) − 4R(2hx) + 5R(hx) − 5R(−hx)
/// + 4R(−2hx) − R(−3hx))/(2h⁵). Multilinearity checks mixed arguments.
#[test]
fn spring_forms_match_finite_differences() {
    for (k, beta3, beta5) in [(3usize, 40.0, 0.0), (5, 0.0, 900.0)] {
        let w = wing(3, Some(2.0e5), beta3, beta5);
        let n = w.dim();
        let u = 100.0;
        let x = state(n, 1.0);
        let h = 0.5;
        let r = |t: f64| residual(&w, &x.iter().map(|v| t * v).collect::<Vec<_>>(), u, 0.0);
        let stencil: &[(f64, f64)] = if k == 3 {
            &[(2.0, 1.0), (1.0, -2.0), (-1.0, 2.0), (-2.0, -1.0)]
        } else {
            &[
                (3.0, 1.0),
                (2.0, -4.0),
                (1.0, 5.0),
                (-1.0, -5.0),
                (-2.0, 4.0),
                (-3.0, -1.0),
            ]
        };
        let mut f = vec![0.0; n];
        for &(t, c) in stencil {
            for (fi, ri) in f.iter_mut().zip(r(t * h)) {
                *fi += c * ri / (2.0 * h.powi(k as i32));
            }
        }
        let xc: Vec<C64> = x.iter().map(|&v| C64::new(v, 0.0)).collect();
        let args: Vec<&[C64]> = vec![&xc; k];
        let mut out = vec![C64::new(0.0, 0.0); n];
        assert!(w.form(k, 0, u, &args, &mut out));
        let scale = max_abs(out.iter().map(|c| c.norm()));
        assert!(scale > 0.0);
        let err = max_abs((0..n).map(|i| out[i].re - f[i]));
        assert!(err < 1e-9 * scale, "k = {k}: error {err} (scale {scale})");
        // Mixed arguments: the form is symmetric and multilinear, so with x₁ = x, x₂ = 2x,
        // x₃ = −x (…) the value is the product of the factors times D^k[x, …, x].
        let factors = [1.0, 2.0, -1.0, 0.5, 3.0];
        let xs: Vec<Vec<C64>> = factors[..k]
            .iter()
            .map(|&s| xc.iter().map(|v| v * s).collect())
            .collect();
        let args: Vec<&[C64]> = xs.iter().map(|v| v.as_slice()).collect();
        let mut mixed = vec![C64::new(0.0, 0.0); n];
        w.form(k, 0, u, &args, &mut mixed);
        let prod: f64 = factors[..k].iter().product();
        let err = max_abs((0..n).map(|i| (mixed[i] - out[i] * prod).norm()));
        assert!(err < 1e-12 * scale * prod.abs());
        // The spring does not depend on U.
        w.form(k, 1, u, &args, &mut mixed);
        assert!(mixed.iter().all(|c| c.norm() == 0.0));
    }
}

/// The gust input equals a central difference of the residual in W_g.
#[test]
fn gust_input_matches_difference_in_wg() {
    let w = wing(3, None, 0.0, 0.0);
    let n = w.dim();
    let x = state(n, 1e-3);
    let (p, m) = (residual(&w, &x, 80.0, 2.0), residual(&w, &x, 80.0, -2.0));
    let b = w.gust_input(80.0).unwrap().unwrap();
    let err = max_abs((0..n).map(|i| (p[i] - m[i]) / 4.0 - b[i]));
    assert!(err < 1e-9 * max_abs(b.iter().copied()));
    assert!(w.initial_forcing().is_empty());
}

/// In vacuo (ρ = 0, no damping) the eigenvalues of A(U) are ±iω with ω the natural
/// frequencies of K x = ω² M x (two independent computations: the first-order system's
/// non-symmetric eigen-analysis and the generalized symmetric problem).
#[test]
fn in_vacuo_eigenvalues_are_the_natural_frequencies() {
    let w = Wing::new(WingParams {
        n_elements: 4,
        rho: 0.0,
        ..Default::default()
    })
    .unwrap();
    let omega = w.natural_frequencies(4).unwrap();
    let e = eigen::eigen(&w, 100.0).unwrap();
    let mut im: Vec<f64> = e
        .values
        .iter()
        .filter(|l| l.im > 1.0)
        .map(|l| {
            assert!(l.re.abs() < 1e-8 * l.im);
            l.im
        })
        .collect();
    im.sort_by(f64::total_cmp);
    for (a, b) in omega.iter().zip(&im) {
        assert!((a - b).abs() < 1e-9 * a, "{a} vs {b}");
    }
}

/// Outputs: the tip twist and the root twist are states; the tip deflection is the
/// curvatures integrated from the root, checked on the nodal DOFs of a known deflection.
#[test]
fn outputs_are_the_tip_and_root_dofs() {
    let w = wing(5, Some(1e5), 0.0, 0.0);
    let names = w.state_names();
    let outs = w.outputs();
    let by = |n: &str| outs.iter().find(|o| o.name == n).unwrap();
    assert_eq!(names[by("tip_twist").weights[0].0], "theta5");
    assert_eq!(names[by("root_pitch").weights[0].0], "theta0");
    // w(y) = y²(3L − y)/6 (tip load on a cantilever, cubic: exact in the Hermite
    // elements) with w(L) = L³/3; the twist θ(y) = y/L is not part of the deflection.
    let l = w.params.semi_span;
    let dofs: Vec<f64> = w
        .dof_names()
        .iter()
        .map(|d| {
            let node = |p: &str| d[p.len()..].parse::<f64>().unwrap() * l / 5.0;
            if d.starts_with("slope") {
                let y = node("slope");
                y * (2.0 * l - y) / 2.0
            } else if d.starts_with('w') {
                let y = node("w");
                y * y * (3.0 * l - y) / 6.0
            } else {
                node("theta") / l
            }
        })
        .collect();
    let mut state = vec![0.0; w.dim()];
    let q = w.strains(&dofs).unwrap();
    state[..q.len()].copy_from_slice(&q);
    let tip = by("tip_bending").eval(&state);
    assert!((tip - l.powi(3) / 3.0).abs() < 1e-12 * l.powi(3), "{tip}");
    assert_eq!(state[by("tip_twist").weights[0].0], 1.0);
    // The curvature w″ = L − y at both ends of each element.
    for (name, k) in w.strain_names().iter().zip(&q) {
        if let Some(i) = name
            .strip_prefix("kappa")
            .and_then(|r| r.strip_suffix("_in"))
        {
            let y0 = (i.parse::<f64>().unwrap() - 1.0) * l / 5.0;
            assert!((k - (l - y0)).abs() < 1e-12 * l, "{name} = {k}");
        }
    }
    let back = w.displacements(&q).unwrap();
    let err = max_abs(back.iter().zip(&dofs).map(|(a, b)| a - b));
    assert!(err < 1e-12 * l.powi(3), "round trip differs by {err}");
    assert!(w.strains(&[0.0; 3]).is_err() && w.displacements(&[]).is_err());
    assert_eq!(w.parameter_name(), "U [m/s]");
    assert_eq!(wing(5, None, 0.0, 0.0).outputs().len(), 2);
}

/// The strain form's elastic loads are the nodal stiffness: K_q S = K_s, so that
/// A(U) is the nodal model's in the strain coordinates q = S d. Checked by applying the
/// residual to strains of nodal displacements d: M v̇ = −K_s d (in vacuo, at rest).
#[test]
fn strain_form_loads_equal_the_nodal_stiffness() {
    let w = Wing::new(WingParams {
        n_elements: 6,
        rho: 0.0,
        root_stiffness: Some(3e5),
        ..Default::default()
    })
    .unwrap();
    let nq = w.n_dofs();
    let d = state(nq, 1e-3);
    let mut x = vec![0.0; w.dim()];
    x[..nq].copy_from_slice(&w.strains(&d).unwrap());
    let r = residual(&w, &x, 0.0, 0.0);
    // M v̇ against −K_s d with M = M_s in vacuo.
    let (ms, ks) = (w.structural_mass(), w.structural_stiffness());
    let mut err = 0.0f64;
    let mut scale = 0.0f64;
    for i in 0..nq {
        let lhs: f64 = (0..nq).map(|j| ms[(i, j)] * r[nq + j]).sum();
        let rhs: f64 = -(0..nq).map(|j| ks[(i, j)] * d[j]).sum::<f64>();
        err = err.max((lhs - rhs).abs());
        scale = scale.max(rhs.abs());
    }
    assert!(err < 1e-9 * scale, "M v̇ + K_s d = {err} (scale {scale})");
}

/// Every invalid parameter is rejected with its name.
#[test]
fn rejects_invalid_parameters() {
    let d = WingParams::default();
    let cases: Vec<(&str, WingParams)> = vec![
        ("n_elements", WingParams { n_elements: 0, ..d }),
        (
            "semi_span",
            WingParams {
                semi_span: -1.0,
                ..d
            },
        ),
        (
            "chord",
            WingParams {
                chord: f64::NAN,
                ..d
            },
        ),
        (
            "elastic_axis",
            WingParams {
                elastic_axis: 1.2,
                ..d
            },
        ),
        (
            "centre_of_gravity",
            WingParams {
                centre_of_gravity: -0.1,
                ..d
            },
        ),
        ("mass", WingParams { mass: 0.0, ..d }),
        ("inertia", WingParams { inertia: 0.1, ..d }),
        (
            "ei",
            WingParams {
                ei: f64::INFINITY,
                ..d
            },
        ),
        ("gj", WingParams { gj: -1.0, ..d }),
        ("rho", WingParams { rho: -1.0, ..d }),
        (
            "root_stiffness",
            WingParams {
                root_stiffness: Some(0.0),
                ..d
            },
        ),
        ("beta3", WingParams { beta3: 1.0, ..d }),
        (
            "beta5",
            WingParams {
                root_stiffness: Some(1e5),
                beta5: f64::NAN,
                ..d
            },
        ),
        (
            "damping_mass",
            WingParams {
                damping_mass: -0.1,
                ..d
            },
        ),
        (
            "damping_stiffness",
            WingParams {
                damping_stiffness: f64::NAN,
                ..d
            },
        ),
    ];
    for (name, p) in cases {
        match Wing::new(p) {
            Err(Error::InvalidArgument { name: got, .. }) => assert_eq!(got, name),
            other => panic!("{name}: expected an invalid-argument error, got {other:?}"),
        }
    }
    let w = wing(2, None, 0.0, 0.0);
    assert!(w.natural_frequencies(0).is_err());
    assert!(w.natural_frequencies(w.n_dofs() + 1).is_err());
}

#[test]
fn modes_of_a_large_wing_are_checked_on_its_descriptor_pair() {
    // Expected: the critical eigenpair from shift-invert on the pencil (Â, E), whose pencil
    // residual ‖Âφ − λEφ‖ is at rounding level. The explicit A = E⁻¹Â is only as good as
    // a solve with E: a difference of the residual along φ misses λφ by 7.6e-7 of
    // ‖Aφ‖ + |λ|‖φ‖ at N = 3000, 4.0e-6 at N = 5000 (n = 60006, this test) and 3.4e-5 at
    // N = 10⁴, more than the eigenpair check allows: the check must use the pair.
    use rom_core::linalg::shift_invert::apply;
    let w = Wing::new(WingParams {
        n_elements: 5000,
        ..Default::default()
    })
    .unwrap();
    let u = 137.33;
    let e = rom_core::stability::rightmost(&w, u, 1).unwrap();
    let (lambda, phi) = (e.values[0], e.phi(0).unwrap());
    let n = w.dim();
    let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let rom_core::model::LinearPart::Descriptor(ee, a_hat) = w.linear_part(u).unwrap() else {
        panic!("the wing gives its descriptor pair");
    };
    let (mut aphi, mut ephi) = (vec![C64::new(0.0, 0.0); n], vec![C64::new(0.0, 0.0); n]);
    apply(a_hat.as_ref(), &phi, &mut aphi);
    apply(ee.as_ref(), &phi, &mut ephi);
    let r: Vec<C64> = aphi
        .iter()
        .zip(&ephi)
        .map(|(a, b)| a - lambda * b)
        .collect();
    assert!(norm(&r) < 1e-9 * (norm(&aphi) + lambda.norm() * norm(&ephi)));
    // The explicit residual's central difference along Re φ and Im φ.
    let h = 1e-6;
    let mut fd = vec![C64::new(0.0, 0.0); n];
    for im in [false, true] {
        let d: Vec<f64> = phi.iter().map(|z| if im { z.im } else { z.re }).collect();
        let s = h / d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
        let wp: Vec<f64> = d.iter().map(|x| s * x).collect();
        let wm: Vec<f64> = d.iter().map(|x| -s * x).collect();
        w.residual(&wp, Theta::at(u), &mut rp).unwrap();
        w.residual(&wm, Theta::at(u), &mut rm).unwrap();
        for (f, (p, m)) in fd.iter_mut().zip(rp.iter().zip(&rm)) {
            let x = (p - m) / (2.0 * s);
            *f += if im {
                C64::new(0.0, x)
            } else {
                C64::new(x, 0.0)
            };
        }
    }
    let rfd: Vec<C64> = fd.iter().zip(&phi).map(|(a, p)| a - lambda * p).collect();
    let tol = rom_core::rom::EIGENPAIR_TOL;
    assert!(norm(&rfd) > tol * (norm(&fd) + lambda.norm() * norm(&phi)));
    // The check accepts the pair, and still refuses a wrong eigenvalue.
    let modes = |l: C64| {
        rom_core::rom::Modes::new(vec![l], vec![phi.clone()], vec![e.psi(0).unwrap()]).unwrap()
    };
    modes(lambda).check_eigenpairs(&w, u).unwrap();
    assert!(matches!(
        modes(lambda * 1.001).check_eigenpairs(&w, u),
        Err(Error::InvalidArgument { ref name, .. }) if name == "eigenvalues"
    ));
}

/// The wing keeps the sparsity analysis of Â − σE from its first shift-invert analysis
/// (the pattern is the same at every U) and its later analyses use it: the eigenpairs of
/// a wing that has analysed before are the same numbers as a fresh wing's, which orders
/// the pencil itself (COLAMD is deterministic), and so is its flutter point.
#[test]
fn a_kept_sparsity_analysis_gives_the_same_eigenpairs_and_flutter_point() {
    use rom_core::linalg::shift_invert::{self, ShiftInvertOptions};
    let o = ShiftInvertOptions::default();
    let sigma = C64::new(0.0, 70.0);
    let used = wing(40, None, 0.0, 0.0);
    let cache = used.analysis_cache().expect("the wing keeps its analysis");
    assert!(cache.is_empty());
    shift_invert::nearest(&used, 90.0, 4, sigma, &o).unwrap();
    assert!(!cache.is_empty());
    let again = shift_invert::nearest(&used, 120.0, 4, sigma, &o).unwrap();
    let fresh = shift_invert::nearest(&wing(40, None, 0.0, 0.0), 120.0, 4, sigma, &o).unwrap();
    assert_eq!(again.values, fresh.values);
    let range = (60.0, 200.0);
    let at = |w: &Wing| shift_invert::flutter_near(w, range, &[48.0, 96.0], &o).unwrap();
    assert_eq!(at(&used), at(&wing(40, None, 0.0, 0.0)));
}
