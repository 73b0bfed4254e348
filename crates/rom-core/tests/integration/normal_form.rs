//! The Hopf normal form (`normal_form`): exact coefficients of the built-in normal-form
//! model, invariance under linear coordinate changes, the quadratic and quartic terms of
//! the formulas through a nonlinear change of coordinates, and the aerofoil's amplitude
//! prediction against long-time simulation of the full-order model.
//!
//! Run with `--nocapture` to see the measured numbers.

use crate::support::{aerofoil, BlackBox};

use rom_core::analysis::normal_form::{
    self, Criticality, FormsMethod, NormalForm, NormalFormOptions,
};
use rom_core::faer::Mat;
use rom_core::integrate::simulation::simulate;
use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen;
use rom_core::model::{Output, Residual};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{analysis::lco, Aerofoil, AerofoilParams, HopfNormalForm, Result, Theta};

fn fd() -> NormalFormOptions {
    NormalFormOptions {
        method: FormsMethod::FiniteDifference,
        ..Default::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn crel(a: C64, b: C64) -> f64 {
    (a - b).norm() / b.norm()
}

/// A deterministic pseudo-random generator (Knuth's MMIX linear congruential generator).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

// ---------------------------------------------------------------------------------------
// 1. The Hopf normal form ż = (μ + iω)Z + aZ|Z|² + bZ|Z|⁴ in Z = x + iy.
//
// Expected values: with q = e^{iχ}(1, −i)/√2 (unit norm), W = zq + z̄q̄ gives Z = √2 e^{iχ} z,
// so ż = (μ + iω)z + 2a z|z|² + 4b z|z|⁴: c₁ = 2a, c₂ = 4b exactly, l₁ = 2a/ω, l₂ = 4b/ω,
// dλ/dū = 1. The x-amplitude 2r|q_x| = √2 r solves b A⁴ + a A² + μ = 0 (the model's own
// `lco_radii`), and the fold of the quintic truncation is at μ = a²/(4b).
// ---------------------------------------------------------------------------------------

fn check_hopf_exact(nf: &NormalForm, hopf: &HopfNormalForm, tol: f64) {
    let (a, b, w) = (hopf.a, hopf.b, hopf.omega);
    assert!((nf.u - hopf.u_c).abs() < 1e-12);
    assert!(rel(nf.omega, w) < 1e-12);
    // Errors relative to the larger coefficient (b may be 0).
    let scale = (2.0 * a).abs().max((4.0 * b).abs());
    assert!((nf.c1 - 2.0 * a).norm() < tol * scale, "c1 = {}", nf.c1);
    assert!((nf.c2 - 4.0 * b).norm() < tol * scale, "c2 = {}", nf.c2);
    assert!((nf.l1 - 2.0 * a / w).abs() < tol * scale / w);
    assert!((nf.l2 - 4.0 * b / w).abs() < tol * scale / w);
    assert!(crel(nf.dlambda_du, C64::new(1.0, 0.0)) < 1e-8);
    for du in [-0.05, -0.01, 0.003, 0.02] {
        let u = hopf.u_c + du;
        let exact = hopf.lco_radii(u);
        let quintic = nf.amplitude(u, "x", 5).unwrap();
        // Finite differences leave c₂ ~ 1e-11 where b = 0: its extra root is far away.
        if b == 0.0 && quintic.len() > exact.len() {
            assert!(quintic[exact.len()..].iter().all(|&r| r > 1e3));
        } else {
            assert_eq!(exact.len(), quintic.len(), "u = {u}");
        }
        for (e, p) in exact.iter().zip(&quintic) {
            assert!(rel(*p, *e) < tol, "u = {u}: {p} vs {e}");
        }
        // The cubic truncation alone: A² = −μ/a.
        let cubic = nf.amplitude(u, "y", 3).unwrap();
        let a2 = -du / a;
        if a2 > 0.0 {
            assert_eq!(cubic.len(), 1);
            assert!(rel(cubic[0], a2.sqrt()) < tol);
        } else {
            assert!(cubic.is_empty());
        }
    }
    if a * b < 0.0 {
        let (uf, af) = nf.fold_amplitude("x").unwrap().unwrap();
        assert!((uf - (hopf.u_c + a * a / (4.0 * b))).abs() < tol * (a * a / (4.0 * b)).abs());
        // At the fold the two radii merge: A² = −a/(2b).
        assert!(rel(af, (-a / (2.0 * b)).sqrt()) < tol);
    } else if let Some((uf, _)) = nf.fold() {
        // Only the finite-difference residue c₂ ~ 1e-11 of b = 0 can put a fold, far away.
        assert!(
            b == 0.0 && !nf.analytic && (uf - hopf.u_c).abs() > 1e3,
            "fold at {uf}"
        );
    }
}

#[test]
fn hopf_model_coefficients_are_exact() {
    for (a, b) in [(-0.7, 0.0), (-0.7, 0.4), (0.5, -1.2), (0.3, 0.0)] {
        let hopf = HopfNormalForm::new(1.3, a, b, 2.0).unwrap();
        let analytic = normal_form::hopf(
            &hopf,
            2.0,
            &NormalFormOptions::default(),
            &Default::default(),
        )
        .unwrap();
        assert!(analytic.analytic);
        check_hopf_exact(&analytic, &hopf, 1e-12);
        let fdnf = normal_form::hopf(&BlackBox(&hopf), 2.0, &fd(), &Default::default()).unwrap();
        assert!(!fdnf.analytic && fdnf.residual_evals > 0);
        println!(
            "a={a} b={b}: analytic c1={:.12} c2={:.12}; fd c1={:.12} c2={:.12} ({} evals)",
            analytic.c1, analytic.c2, fdnf.c1, fdnf.c2, fdnf.residual_evals
        );
        // The residual is a polynomial of degree 5: the stencil is exact up to round-off.
        check_hopf_exact(&fdnf, &hopf, 1e-8);
        let expect = if a < 0.0 {
            Criticality::Supercritical
        } else {
            Criticality::Subcritical
        };
        assert_eq!(analytic.criticality, expect);
    }
}

#[test]
fn linear_model_is_degenerate_and_bad_arguments_are_rejected() {
    let hopf = HopfNormalForm::new(1.0, 0.0, 0.0, 0.5).unwrap();
    let nf = normal_form::hopf(
        &hopf,
        0.5,
        &NormalFormOptions::default(),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(nf.criticality, Criticality::Degenerate);
    assert!(nf.amplitude(0.6, "x", 3).unwrap().is_empty());
    assert!(nf.amplitude(0.6, "x", 4).is_err());
    assert!(nf.amplitude(0.6, "alpha", 3).is_err());
    // A Bautin point (a = 0): degenerate with analytic and with finite-difference forms;
    // the quintic truncation alone predicts A⁴ = −μ/b.
    let bautin = HopfNormalForm::new(1.0, 0.0, -2.0, 0.5).unwrap();
    for nf in [
        normal_form::hopf(
            &bautin,
            0.5,
            &NormalFormOptions::default(),
            &Default::default(),
        )
        .unwrap(),
        normal_form::hopf(&BlackBox(&bautin), 0.5, &fd(), &Default::default()).unwrap(),
    ] {
        assert_eq!(nf.criticality, Criticality::Degenerate, "c1 = {}", nf.c1);
        assert!(nf.amplitude(0.6, "x", 3).unwrap().is_empty());
        let a = nf.amplitude(0.6, "x", 5).unwrap();
        assert_eq!(a.len(), 1);
        assert!(rel(a[0], (0.1f64 / 2.0).powf(0.25)) < 1e-8);
        assert!(nf.fold().is_none());
    }
    // Not a Hopf point.
    assert!(normal_form::hopf(
        &hopf,
        0.7,
        &NormalFormOptions::default(),
        &Default::default()
    )
    .is_err());
    // No analytic forms to be had.
    let opts = NormalFormOptions {
        method: FormsMethod::Analytic,
        ..Default::default()
    };
    assert!(normal_form::hopf(&BlackBox(&hopf), 0.5, &opts, &Default::default()).is_err());
    let opts = NormalFormOptions {
        fd_step: Some(-1.0),
        ..fd()
    };
    assert!(normal_form::hopf(&hopf, 0.5, &opts, &Default::default()).is_err());
}

// ---------------------------------------------------------------------------------------
// 2. Invariance under a random linear change of coordinates W = T V.
// Expected: V̇ = T⁻¹R(TV) has q_V = T⁻¹q/σ for a complex σ, hence z_V = σz,
// c₁_V = c₁/|σ|², c₂_V = c₂/|σ|⁴, the same ω, dλ/dū and amplitudes of the same outputs.
// ---------------------------------------------------------------------------------------

struct Linear<'a, M: ?Sized> {
    inner: &'a M,
    t: Mat<f64>,
    tinv: Mat<f64>,
}

impl<'a, M: Residual + ?Sized> Linear<'a, M> {
    fn new(inner: &'a M, seed: u64) -> Self {
        let n = inner.dim();
        let mut g = Lcg(seed);
        let t = Mat::from_fn(n, n, |i, j| {
            0.4 * g.uniform() + if i == j { 1.0 + g.uniform().abs() } else { 0.0 }
        });
        let tinv = t.full_piv_lu().inverse();
        Linear { inner, t, tinv }
    }
    fn apply(m: &Mat<f64>, x: &[f64]) -> Vec<f64> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)] * x[j]).sum())
            .collect()
    }
    fn capply(m: &Mat<f64>, x: &[C64]) -> Vec<C64> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| x[j] * m[(i, j)]).sum())
            .collect()
    }
}

use rom_core::faer::linalg::solvers::DenseSolveCore;

impl<M: Residual + ?Sized> Residual for Linear<'_, M> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn positive_u(&self) -> bool {
        self.inner.positive_u()
    }
    /// The original states, y_i = (TV)_i.
    fn outputs(&self) -> Vec<Output> {
        let n = self.dim();
        self.inner
            .state_names()
            .into_iter()
            .enumerate()
            .map(|(i, name)| Output {
                name,
                weights: (0..n).map(|j| (j, self.t[(i, j)])).collect(),
            })
            .collect()
    }
    fn residual(&self, v: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let w = Self::apply(&self.t, v);
        let mut r = vec![0.0; w.len()];
        self.inner.residual(&w, theta, &mut r)?;
        out.copy_from_slice(&Self::apply(&self.tinv, &r));
        Ok(())
    }
    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        let tx: Vec<Vec<C64>> = args.iter().map(|x| Self::capply(&self.t, x)).collect();
        let refs: Vec<&[C64]> = tx.iter().map(|x| x.as_slice()).collect();
        let mut r = vec![C64::new(0.0, 0.0); out.len()];
        if !self.inner.form(k, j, u, &refs, &mut r) {
            return false;
        }
        out.copy_from_slice(&Self::capply(&self.tinv, &r));
        true
    }
}

fn check_transformed(orig: &NormalForm, tr: &NormalForm, t: &Mat<f64>, names: &[String]) {
    // σ from the largest component of q_V.
    let tq = Linear::<Aerofoil>::capply(&t.full_piv_lu().inverse(), &orig.q);
    let i = (0..tq.len())
        .max_by(|&a, &b| tr.q[a].norm().total_cmp(&tr.q[b].norm()))
        .unwrap();
    let sigma = tq[i] / tr.q[i];
    let s2 = sigma.norm_sqr();
    println!(
        "analytic {} (step {:?}): |σ|² = {s2:.6}, c1 rel. error {:.2e}, c2 rel. error {:.2e}",
        tr.analytic,
        tr.fd_step,
        crel(tr.c1 * s2, orig.c1),
        crel(tr.c2 * s2 * s2, orig.c2)
    );
    // Analytic: round-off only; finite differences: the measured accuracy of the forms.
    let (t1, t2) = if tr.analytic {
        (1e-9, 1e-8)
    } else {
        (1e-8, 1e-5)
    };
    assert!(crel(tr.c1 * s2, orig.c1) < t1);
    assert!(crel(tr.c2 * s2 * s2, orig.c2) < t2);
    assert!(rel(tr.omega, orig.omega) < 1e-10);
    assert!(crel(tr.dlambda_du, orig.dlambda_du) < 1e-8);
    assert_eq!(tr.criticality, orig.criticality);
    // Scale-free: sign of l₁ and Re c₂ α₁/(Re c₁)², fold location.
    let sf = |nf: &NormalForm| nf.c2.re * nf.alpha1() / (nf.c1.re * nf.c1.re);
    assert!(rel(sf(tr), sf(orig)) < t2);
    for name in names {
        for order in [3, 5] {
            let u = orig.u * 1.01;
            let a = orig.amplitude(u, name, order).unwrap();
            let b = tr.amplitude(u, name, order).unwrap();
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(&b) {
                assert!(rel(*y, *x) < t2, "{name}: {y} vs {x}");
            }
        }
    }
}

#[test]
fn coefficients_are_invariant_under_linear_changes_of_coordinates() {
    for params in [
        AerofoilParams {
            beta3: 3.0,
            ..Default::default()
        },
        AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        },
    ] {
        let af = Aerofoil::new(params).unwrap();
        let u = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
        let orig =
            normal_form::hopf(&af, u, &NormalFormOptions::default(), &Default::default()).unwrap();
        let lin = Linear::new(&af, 11);
        let names = af.state_names();
        // Analytic forms, transformed exactly.
        let tr =
            normal_form::hopf(&lin, u, &NormalFormOptions::default(), &Default::default()).unwrap();
        assert!(tr.analytic);
        check_transformed(&orig, &tr, &lin.t, &names[..2]);
        // Finite differences of the transformed residual.
        let tr_fd = normal_form::hopf(&lin, u, &fd(), &Default::default()).unwrap();
        check_transformed(&orig, &tr_fd, &lin.t, &names[..2]);
    }
}

// ---------------------------------------------------------------------------------------
// 3. The quadratic and quartic terms: the Hopf normal form N(V) (coefficients a, b) in
// coordinates W with V = W + Q(W) + K(W), Q quadratic and K cubic, so that
// Ẇ = (I + DQ(W) + DK(W))⁻¹ N(W + Q(W) + K(W)) has non-zero B, C, D, E.
// Expected: the linear part is unchanged (same q, p, dλ/dū = 1), c₁ = 2a is invariant
// under near-identity changes, and so is Re c₂ = 4b (a resonant cubic generator changes
// Im c₂ only); hence l₁ = 2a/ω, l₂ = 4b/ω and the same fold.
// ---------------------------------------------------------------------------------------

struct Warped {
    nf: HopfNormalForm,
    /// Q(W)_i = Σ q[i][k] m_k, m = (x², xy, y²); K(W)_i = Σ c[i][k] n_k, n = (x³, x²y, xy², y³).
    q: [[f64; 3]; 2],
    c: [[f64; 4]; 2],
}

impl Residual for Warped {
    fn dim(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "y".into()]
    }
    fn positive_u(&self) -> bool {
        false
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let (x, y) = (w[0], w[1]);
        let m = [x * x, x * y, y * y];
        let dm = [[2.0 * x, 0.0], [y, x], [0.0, 2.0 * y]];
        let nn = [x * x * x, x * x * y, x * y * y, y * y * y];
        let dn = [
            [3.0 * x * x, 0.0],
            [2.0 * x * y, x * x],
            [y * y, 2.0 * x * y],
            [0.0, 3.0 * y * y],
        ];
        let mut v = [x, y];
        let mut jac = [[1.0, 0.0], [0.0, 1.0]];
        for i in 0..2 {
            for k in 0..3 {
                v[i] += self.q[i][k] * m[k];
                for l in 0..2 {
                    jac[i][l] += self.q[i][k] * dm[k][l];
                }
            }
            for k in 0..4 {
                v[i] += self.c[i][k] * nn[k];
                for l in 0..2 {
                    jac[i][l] += self.c[i][k] * dn[k][l];
                }
            }
        }
        let mut f = [0.0; 2];
        self.nf.residual(&v, theta, &mut f)?;
        let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
        out[0] = (jac[1][1] * f[0] - jac[0][1] * f[1]) / det;
        out[1] = (-jac[1][0] * f[0] + jac[0][0] * f[1]) / det;
        Ok(())
    }
}

#[test]
fn nonlinear_change_of_coordinates_keeps_lyapunov_coefficients() {
    for (a, b) in [(0.4, -0.7), (-0.5, 0.3)] {
        let hopf = HopfNormalForm::new(1.3, a, b, 0.0).unwrap();
        let warped = Warped {
            nf: hopf,
            q: [[0.6, -0.9, 0.4], [-0.5, 0.7, 1.1]],
            c: [[0.3, -0.6, 0.5, 0.2], [-0.4, 0.25, -0.7, 0.6]],
        };
        // The change really produces quadratic terms: the even part of R along e₁,
        // (R(εe₁) + R(−εe₁))/2 ≈ B(e₁, e₁)ε²/2.
        let even = |eps: f64| {
            let (mut rp, mut rm) = ([0.0; 2], [0.0; 2]);
            warped
                .residual(&[eps, 0.0], Theta::at(0.0), &mut rp)
                .unwrap();
            warped
                .residual(&[-eps, 0.0], Theta::at(0.0), &mut rm)
                .unwrap();
            (0.5 * (rp[0] + rm[0]) / (eps * eps)).abs()
        };
        assert!(even(1e-3) > 0.05);
        let nf = normal_form::hopf(
            &warped,
            0.0,
            &NormalFormOptions::default(),
            &Default::default(),
        )
        .unwrap();
        assert!(!nf.analytic);
        println!(
            "a={a} b={b}: c1 = {:.10} (exact {}), c2 = {:.10} (Re exact {}), {} evals, step {:?}, error estimate {:?}",
            nf.c1,
            2.0 * a,
            nf.c2,
            4.0 * b,
            nf.residual_evals,
            nf.fd_step,
            nf.fd_error
        );
        // Finite-difference truncation O(h⁸) on E and round-off (see MODEL_STEPS).
        assert!(crel(nf.c1, C64::new(2.0 * a, 0.0)) < 1e-9);
        assert!(rel(nf.c2.re, 4.0 * b) < 1e-6);
        assert!(rel(nf.l1, 2.0 * a / 1.3) < 1e-9);
        assert!(rel(nf.l2, 4.0 * b / 1.3) < 1e-6);
        assert!(crel(nf.dlambda_du, C64::new(1.0, 0.0)) < 1e-6);
        if a > 0.0 {
            let (uf, _) = nf.fold().unwrap();
            assert!(rel(uf, a * a / (4.0 * b)) < 1e-6);
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. The aerofoil.
// ---------------------------------------------------------------------------------------

/// Expected: analytic and finite-difference forms give the same coefficients (the residual
/// is a polynomial of degree 5, so only round-off separates them); with B = D = 0,
/// c₁ = ½pᴴC(q,q,q̄) is linear in β₃ and c₂ = β₃²X + β₅Y, so c₁ flips sign with β₃ and
/// c₂(−3, 20) − c₂(3, 0) = c₂(0, 20).
#[test]
fn aerofoil_coefficients_analytic_and_fd_agree() {
    let (sup, sub, quintic) = (
        aerofoil(3.0, 0.0),
        aerofoil(-3.0, 20.0),
        aerofoil(0.0, 20.0),
    );
    let u = eigen::dense_flutter(&sup, 1.0, 20.0).unwrap().u;
    let nf = |m: &Aerofoil| {
        normal_form::hopf(m, u, &NormalFormOptions::default(), &Default::default()).unwrap()
    };
    let (a, b, c) = (nf(&sup), nf(&sub), nf(&quintic));
    for (m, exact) in [(&sup, &a), (&sub, &b)] {
        let f = normal_form::hopf(&BlackBox(m), u, &fd(), &Default::default()).unwrap();
        println!(
            "fd step {:?}: c1 rel. error {:.2e}, c2 rel. error {:.2e}, dλ/dū rel. error {:.2e}, \
             estimate {:?}, {} evals",
            f.fd_step,
            crel(f.c1, exact.c1),
            crel(f.c2, exact.c2),
            crel(f.dlambda_du, exact.dlambda_du),
            f.fd_error,
            f.residual_evals
        );
        assert!(crel(f.c1, exact.c1) < 1e-9);
        assert!(crel(f.c2, exact.c2) < 1e-6);
        assert!(crel(f.dlambda_du, exact.dlambda_du) < 1e-7);
        assert_eq!(f.criticality, exact.criticality);
    }
    assert_eq!(a.criticality, Criticality::Supercritical);
    assert_eq!(b.criticality, Criticality::Subcritical);
    assert!(a.alpha1() > 0.0);
    assert!(crel(b.c1, -a.c1) < 1e-12);
    assert!(crel(b.c2 - a.c2, c.c2) < 1e-10);
    assert_eq!(c.criticality, Criticality::Degenerate);
    // The quintic truncation of the subcritical case has a fold below the flutter speed.
    let (uf, af) = b.fold_amplitude("alpha").unwrap().unwrap();
    println!(
        "supercritical: c1 = {:.6e}, c2 = {:.6e}, l1 = {:.6e}, l2 = {:.6e}",
        a.c1, a.c2, a.l1, a.l2
    );
    println!(
        "subcritical: c1 = {:.6e}, c2 = {:.6e}, l1 = {:.6e}, l2 = {:.6e}, fold u/u_L = {:.6}, \
         alpha = {:.5} rad",
        b.c1,
        b.c2,
        b.l1,
        b.l2,
        uf / u,
        af
    );
    println!(
        "u_L = {u:.10}, omega = {:.10}, dλ/dū = {:.6e}",
        a.omega, a.dlambda_du
    );
    assert!(uf < u && af > 0.0);
}

/// Expected: a ROM on every mode is the full-order polynomial system in other coordinates,
/// and its normal form is reported in the model's normalisation (‖W(q)‖ = 1), so its c₁,
/// c₂, l₁, gains and amplitude predictions equal the full model's. A ROM on the critical
/// mode alone keeps c₁ (B = 0, so c₁ involves only C on the critical mode) but not c₂,
/// which needs h₂₁ in the other modes' directions (a Galerkin projection does not slave
/// them).
#[test]
fn rom_normal_form_matches_the_full_order_model() {
    let af = aerofoil(-3.0, 20.0);
    let u = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let full =
        normal_form::hopf(&af, u, &NormalFormOptions::default(), &Default::default()).unwrap();
    let e = eigen::eigen(&af, u).unwrap();
    let all: Vec<eigen::ModeSelector> = e
        .values
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&l| eigen::ModeSelector::Near(l))
        .collect();
    for (modes, whole) in [(all, true), (vec![eigen::ModeSelector::Critical], false)] {
        let rom = Rom::build(&af, u, &modes, RomOptions::default()).unwrap();
        let nr = normal_form::hopf_rom(&rom, u, &NormalFormOptions::default(), &Default::default())
            .unwrap();
        println!(
            "ROM on {} modes: c1 rel. error {:.2e}, c2 rel. error {:.2e}, dλ/dū rel. error {:.2e}",
            rom.m(),
            crel(nr.c1, full.c1),
            crel(nr.c2, full.c2),
            crel(nr.dlambda_du, full.dlambda_du)
        );
        assert!(crel(nr.c1, full.c1) < 1e-9);
        assert!(rel(nr.l1, full.l1) < 1e-9);
        assert!(rel(nr.gain("alpha").unwrap(), full.gain("alpha").unwrap()) < 1e-9);
        assert!(crel(nr.dlambda_du, full.dlambda_du) < 1e-9);
        if whole {
            assert!(crel(nr.c2, full.c2) < 1e-8);
            assert!(rel(nr.l2, full.l2) < 1e-8);
        } else {
            assert!(crel(nr.c2, full.c2) > 0.1);
        }
        let (a, b) = (
            full.amplitude(1.01 * u, "xi", 3).unwrap(),
            nr.amplitude(1.01 * u, "xi", 3).unwrap(),
        );
        assert_eq!(a.len(), b.len());
        assert!(a.iter().zip(&b).all(|(x, y)| rel(*y, *x) < 1e-8));
    }
}

/// Expected: the settled half peak-to-peak of α from long-time integration of the
/// full-order model; the cubic prediction's relative error must shrink like O(ū − ū_L),
/// i.e. by about 4 for each fourfold step of ū/ū_L − 1.
#[test]
fn aerofoil_cubic_amplitude_converges_to_simulation() {
    let af = aerofoil(3.0, 0.0);
    let ul = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let nf =
        normal_form::hopf(&af, ul, &NormalFormOptions::default(), &Default::default()).unwrap();
    let period = 2.0 * std::f64::consts::PI / nf.omega;
    let mut errors = Vec::new();
    for ratio in [1.001, 1.004, 1.016] {
        let u = ul * ratio;
        let pred = nf.amplitude(u, "alpha", 3).unwrap();
        assert_eq!(pred.len(), 1);
        // Start on the prediction: the remaining error decays like exp(−2α₁μt).
        let t_end = 12.0 / (nf.alpha1() * (u - ul));
        let t_eval: Vec<f64> = (0..=(6.0 * period / 0.1) as usize)
            .map(|i| t_end - 6.0 * period + i as f64 * 0.1)
            .collect();
        let mut w0 = vec![0.0; 10];
        w0[1] = pred[0];
        let opts = rom_core::Options {
            rtol: 1e-10,
            atol: 1e-12,
            max_steps: 10_000_000,
            ..Default::default()
        };
        let tr = simulate(
            &af,
            &Simulation::new(u, t_end, &w0).t_eval(&t_eval).options(opts),
        )
        .unwrap();
        let amp = lco::amplitude(
            &tr.t,
            &[&tr.component(1).unwrap()],
            &lco::AmplitudeOptions {
                tail: 1.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(amp.status, lco::Status::Settled);
        let err = (pred[0] - amp.values[0]).abs() / amp.values[0];
        let quintic = nf.amplitude(u, "alpha", 5).unwrap()[0];
        println!(
            "u/u_L = {ratio}: simulated {:.6e}, cubic {:.6e} (error {err:.3e}), quintic {:.6e} \
             (error {:.3e})",
            amp.values[0],
            pred[0],
            quintic,
            (quintic - amp.values[0]).abs() / amp.values[0]
        );
        errors.push(err);
    }
    assert!(errors[0] < 1e-3);
    for w in errors.windows(2) {
        let ratio = w[1] / w[0];
        assert!((3.0..5.0).contains(&ratio), "error ratio {ratio}");
    }
}

// ---------------------------------------------------------------------------------------
// A residual defined only near its equilibrium (|x|, |y| ≤ 0.1): the candidate steps whose
// stencils (reaching 6h) leave that domain fail, and the step search falls back to the
// steps that work. Expected: ẍ + x = (u − x²)ẋ, l₁ = −1/4 with q of unit 2-norm.
// ---------------------------------------------------------------------------------------

struct Bounded;

impl Residual for Bounded {
    fn dim(&self) -> usize {
        2
    }
    fn positive_u(&self) -> bool {
        false
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let (x, y) = (w[0], w[1]);
        if x.abs() > 0.1 || y.abs() > 0.1 {
            return Err(rom_core::Error::residual("outside the domain"));
        }
        out[0] = y;
        out[1] = -x + (theta.u - x * x) * y;
        Ok(())
    }
}

#[test]
fn steps_whose_stencils_leave_the_residual_s_domain_are_passed_over() {
    let nf = normal_form::hopf(&Bounded, 0.0, &fd(), &Default::default()).unwrap();
    assert!((nf.l1 + 0.25).abs() < 1e-6, "l1 {}", nf.l1);
    // Only the two smallest steps keep 6h·(1/√2 + …) inside the domain.
    assert!(nf.fd_step.is_some_and(|h| h <= 0.01), "{:?}", nf.fd_step);
}
