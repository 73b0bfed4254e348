//! Periodic orbits and their continuation from the Hopf point: the Hopf normal form against
//! its exact branch, the aerofoil against long simulations, and a ROM against the full
//! model.
//!
//! Run with `--nocapture` to see the measured differences.

use crate::support::aerofoil;

use rom_core::analysis::continuation::{
    continue_orbits, BifurcationKind, ContinuationOptions, OrbitBranch,
};
use rom_core::analysis::lco::{self, Status};
use rom_core::analysis::orbit::{
    amplitudes, periodic_orbit, Family, ModelFamily, OrbitOptions, RomFamily,
};
use rom_core::integrate::simulation::simulate;
use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::{dense_flutter, ModeSelector};
use rom_core::model::Cancel;
use rom_core::model::Control;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, Error, HopfNormalForm, Options};
use std::f64::consts::PI;

/// The orbit of `family` at `u` on the branch's stable (or unstable) part, corrected at
/// exactly `u` from the branch points around it; returns its amplitudes.
fn orbit_at(family: &dyn Family, br: &OrbitBranch, u: f64, stable: bool) -> Vec<f64> {
    let p = &br.points;
    let k = (1..p.len())
        .find(|&k| {
            p[k].stable == stable
                && p[k - 1].stable == stable
                && (p[k - 1].u - u) * (p[k].u - u) <= 0.0
        })
        .unwrap_or_else(|| panic!("u = {u} not on the branch"));
    let f = (u - p[k - 1].u) / (p[k].u - p[k - 1].u);
    let lerp = |a: f64, b: f64| a + f * (b - a);
    let y0: Vec<f64> = p[k - 1]
        .y0
        .iter()
        .zip(&p[k].y0)
        .map(|(a, b)| lerp(*a, *b))
        .collect();
    let period = lerp(p[k - 1].period, p[k].period);
    let o = OrbitOptions::default();
    let orbit = periodic_orbit(family, u, &y0, period, &o, &Default::default()).unwrap();
    assert_eq!(orbit.floquet.stable, stable);
    amplitudes(
        family,
        u,
        &orbit.y0,
        orbit.period,
        256,
        &o.ode,
        &Default::default(),
    )
    .unwrap()
}

/// The settled half peak-to-peak of the pitch of a long simulation from α(0) = `alpha0`.
fn simulated_pitch(af: &Aerofoil, u: f64, alpha0: f64, t_end: f64) -> (f64, Status) {
    let mut w0 = vec![0.0; 10];
    w0[1] = alpha0;
    let steps = (t_end / 0.02) as usize;
    let t: Vec<f64> = (0..=steps)
        .map(|k| t_end * k as f64 / steps as f64)
        .collect();
    let o = Options {
        rtol: 1e-11,
        atol: 1e-13,
        ..Default::default()
    };
    let tr = simulate(af, &Simulation::new(u, t_end, &w0).t_eval(&t).options(o)).unwrap();
    let pitch = tr.component(1).unwrap();
    let a = lco::amplitude(&tr.t, &[&pitch], &Default::default()).unwrap();
    (a.values[0], a.status)
}

#[test]
fn hopf_normal_form_branch_is_exact() {
    // ṙ = μr + ar³ + br⁵, φ̇ = ω with a = 1 > 0 > b = −1 (subcritical): the cycles have
    // a r² + b r⁴ = −μ, period 2π/ω, multipliers 1 and exp(T ∂ṙ/∂r) =
    // exp(T(μ + 3ar² + 5br⁴)); the fold is where dμ/dr² = 0: r² = −a/(2b), μ = a²/(4b).
    let (omega, a, b, u_c) = (1.3, 1.0, -1.0, 0.0);
    let hnf = HopfNormalForm::new(omega, a, b, u_c).unwrap();
    let br = continue_orbits(
        &ModelFamily::new(&hnf),
        -1.0,
        1.0,
        &ContinuationOptions::default(),
        &Control::default(),
    )
    .unwrap();
    assert!(br.points.len() > 20);
    assert!((br.hopf.u - u_c).abs() < 1e-12 && (br.hopf.omega - omega).abs() < 1e-12);
    let t_exact = 2.0 * PI / omega;
    let (mut e_r, mut e_t, mut e_mu) = (0.0f64, 0.0f64, 0.0f64);
    for p in &br.points {
        // On a circle x(t) = r cos(ωt + c): the half peak-to-peak of x is r.
        let r = p.amplitude[br.index("x").unwrap()];
        let mu = p.u - u_c;
        // The exact branch as ū(r), against the computed ū (absolute: ū is O(1) here).
        e_r = e_r.max((u_c - a * r * r - b * r.powi(4) - p.u).abs());
        e_t = e_t.max((p.period - t_exact).abs() / t_exact);
        let exact = (t_exact * (mu + 3.0 * a * r * r + 5.0 * b * r.powi(4))).exp();
        assert_eq!(p.multipliers.len(), 2);
        e_mu = e_mu.max((p.multipliers[0] - 1.0).norm());
        e_mu = e_mu.max((p.multipliers[1] - exact).norm() / exact.max(1.0));
        assert_eq!(p.stable, exact < 1.0);
    }
    println!("normal form: error of u(r) {e_r:.2e}, period {e_t:.2e}, multipliers {e_mu:.2e}");
    assert!(e_r < 1e-7 && e_t < 1e-7 && e_mu < 1e-6);
    // The branch ends on the bound u_max = 1 at r² = (1 + √5)/2.
    let last = br.points.last().unwrap();
    assert_eq!(last.u, 1.0);
    let r_end = ((1.0 + 5f64.sqrt()) / 2.0).sqrt();
    assert!((last.amplitude[0] - r_end).abs() < 1e-6);

    let folds: Vec<_> = br.folds().collect();
    assert_eq!(folds.len(), 1, "{:?}", br.bifurcations);
    assert_eq!(br.bifurcations.len(), 1);
    let f = folds[0];
    let (u_f, r_f) = (u_c + a * a / (4.0 * b), (-a / (2.0 * b)).sqrt());
    println!(
        "fold: u = {:.10} (exact {u_f}), r = {:.10} (exact {r_f:.10})",
        f.point.u, f.point.amplitude[0]
    );
    assert!(f.located);
    assert!((f.point.u - u_f).abs() < 1e-6);
    assert!((f.point.amplitude[0] - r_f).abs() < 1e-4);
    // At the fold the radial multiplier is 1 as well.
    assert!((f.point.multipliers[1] - 1.0).norm() < 1e-4);
}

#[test]
fn subcritical_aerofoil_branch_matches_long_simulations() {
    let af = aerofoil(-3.0, 20.0);
    let ul = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let fam = ModelFamily::new(&af);
    let br = continue_orbits(
        &fam,
        0.8 * ul,
        1.2 * ul,
        &ContinuationOptions::default(),
        &Control::default(),
    )
    .unwrap();
    let alpha = br.index("alpha").unwrap();
    // Direction: subcritical, so the cycles born at ū_L exist below it and are unstable
    // until the fold, stable after it.
    for p in &br.points[..3] {
        println!(
            "u/u_L - 1 = {:.3e}, du/ds = {:.3e}, stable {}",
            p.u / ul - 1.0,
            p.du_ds,
            p.stable
        );
    }
    assert!(br.points[1..4].iter().all(|p| p.u < ul));
    assert!(br.points[..4].iter().all(|p| p.du_ds < 0.0 && !p.stable));
    let folds: Vec<_> = br.folds().collect();
    assert_eq!(folds.len(), 1);
    let fold = folds[0];
    assert!(fold.located);
    let k = fold.after;
    assert!(br.points[..k].iter().all(|p| !p.stable));
    assert!(br.points[k..].iter().all(|p| p.stable));
    assert!(br.points[k..].iter().all(|p| p.du_ds > 0.0));
    assert_eq!(br.points.last().unwrap().u, 1.2 * ul);
    let u_f = fold.point.u;
    println!(
        "fold at u/u_L = {:.6}, pitch {:.4} deg",
        u_f / ul,
        fold.point.amplitude[alpha].to_degrees()
    );

    // Stable orbits against the settled end of t = 3000 simulations from α(0) = 25°.
    for f in [0.97, 1.05, 1.15] {
        let amp = orbit_at(&fam, &br, f * ul, true)[alpha];
        let (sim, status) = simulated_pitch(&af, f * ul, 25f64.to_radians(), 3000.0);
        println!("u/u_L = {f}: orbit {amp:.8} rad, simulation {sim:.8} rad ({status:?})");
        assert_eq!(status, Status::Settled);
        assert!((amp - sim).abs() < 1e-5);
    }
    // The fold separates decay from the large LCO: just above it a simulation from the
    // orbit's amplitude settles on the large cycle, just below it the response decays.
    let a0 = 25f64.to_radians();
    let (above, s_above) = simulated_pitch(&af, u_f + 0.003 * ul, a0, 3000.0);
    let (below, s_below) = simulated_pitch(&af, u_f - 0.003 * ul, a0, 3000.0);
    println!("u_f ± 0.003 u_L: {above:.5} ({s_above:?}) / {below:.3e} ({s_below:?})");
    assert!(above > fold.point.amplitude[alpha] && s_above == Status::Settled);
    assert_eq!(s_below, Status::Decayed);
}

#[test]
fn supercritical_aerofoil_branch_matches_long_simulations() {
    let af = aerofoil(3.0, 0.0);
    let ul = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let fam = ModelFamily::new(&af);
    let opts = ContinuationOptions {
        ds_max: 0.1,
        ..Default::default()
    };
    let br = continue_orbits(&fam, 0.8 * ul, 1.2 * ul, &opts, &Control::default()).unwrap();
    let alpha = br.index("alpha").unwrap();
    // Supercritical: stable cycles above ū_L, no fold.
    assert!(br
        .points
        .iter()
        .all(|p| p.stable && p.u >= ul && p.du_ds > 0.0));
    assert!(br.bifurcations.is_empty());
    for f in [1.05, 1.15] {
        let amp = orbit_at(&fam, &br, f * ul, true)[alpha];
        let (sim, status) = simulated_pitch(&af, f * ul, 5f64.to_radians(), 3000.0);
        println!("u/u_L = {f}: orbit {amp:.8} rad, simulation {sim:.8} rad ({status:?})");
        assert_eq!(status, Status::Settled);
        assert!((amp - sim).abs() < 1e-5);
    }
}

#[test]
fn reduced_model_branch_follows_the_full_order_branch() {
    // The three-mode ROM (critical, second structural, Wagner) built at ū_L against the
    // full model's branch: the paper's claim is that such a ROM reproduces the LCO branch.
    let af = aerofoil(-3.0, 20.0);
    let ul = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ];
    let rom = Rom::build(&af, ul, &modes, RomOptions::default()).unwrap();
    let opts = ContinuationOptions {
        ds_max: 0.1,
        ..Default::default()
    };
    let (fom, rf) = (ModelFamily::new(&af), RomFamily::new(&rom));
    assert_eq!(rf.dim(), 5);
    let full = continue_orbits(&fom, 0.9 * ul, 1.1 * ul, &opts, &Control::default()).unwrap();
    let red = continue_orbits(&rf, 0.9 * ul, 1.1 * ul, &opts, &Control::default()).unwrap();
    assert!((red.hopf.u - full.hopf.u).abs() < 1e-6 * ul);
    let alpha = full.index("alpha").unwrap();
    assert_eq!(red.index("alpha").unwrap(), alpha);
    let (ff, rf_) = (full.folds().next().unwrap(), red.folds().next().unwrap());
    println!(
        "fold u/u_L: full {:.6} rom {:.6}; pitch {:.4} / {:.4} deg",
        ff.point.u / ul,
        rf_.point.u / ul,
        ff.point.amplitude[alpha].to_degrees(),
        rf_.point.amplitude[alpha].to_degrees()
    );
    assert!((ff.point.u - rf_.point.u).abs() < 0.01 * ul);
    assert!((ff.point.amplitude[alpha] / rf_.point.amplitude[alpha] - 1.0).abs() < 0.03);
    for (f, stable) in [(0.96, false), (0.99, false), (0.96, true), (1.05, true)] {
        let a = orbit_at(&fom, &full, f * ul, stable)[alpha];
        let b = orbit_at(&rf, &red, f * ul, stable)[alpha];
        println!("u/u_L = {f} stable {stable}: full {a:.6} rom {b:.6}");
        assert!((a / b - 1.0).abs() < 0.03);
    }
}

#[test]
fn bad_arguments_and_missing_hopf_points_are_errors() {
    let af = aerofoil(3.0, 0.0);
    let fam = ModelFamily::new(&af);
    let o = ContinuationOptions::default();
    let bad = |o: ContinuationOptions, name: &str| match continue_orbits(
        &fam,
        5.0,
        7.0,
        &o,
        &Control::default(),
    ) {
        Err(Error::InvalidArgument { name: n, .. }) => assert_eq!(n, name),
        r => panic!("expected an invalid {name}, got {r:?}"),
    };
    bad(ContinuationOptions { ds: 1.0, ..o }, "ds");
    bad(ContinuationOptions { epsilon: -1.0, ..o }, "epsilon");
    bad(ContinuationOptions { max_points: 1, ..o }, "max_points");
    bad(ContinuationOptions { samples: 2, ..o }, "samples");
    assert!(matches!(
        continue_orbits(&fam, 7.0, 5.0, &o, &Control::default()),
        Err(Error::InvalidArgument { .. })
    ));
    // The flutter speed is 6.285: no Hopf point below 6.
    assert!(matches!(
        continue_orbits(&fam, 2.0, 6.0, &o, &Control::default()),
        Err(Error::NotFound(_))
    ));
    // A cancel flag that is set ends the continuation with an interrupt.
    let set = Cancel::stopped();
    let r = continue_orbits(
        &fam,
        5.0,
        7.0,
        &o,
        &Control {
            progress: &|_, _| {},
            cancel: &set,
        },
    );
    assert!(matches!(
        r,
        Err(Error::Integration {
            failure: rom_core::Failure::Interrupted,
            ..
        })
    ));
    let _ = BifurcationKind::Fold.name();
}

/// A Hopf oscillator (x₁, y₁) with cycles r₁² = μ = ū (ω = 1, T = 2π) driving a transverse
/// pair w = (x₂, y₂) that stays zero on the cycle:
///
/// * `twist = false`: ẇ = ((−d + c r₁²) I + ω₂ J) w, so the transverse multipliers are
///   exp(T(−d + cμ) ± iω₂T): a Neimark–Sacker point at μ = d/c;
/// * `twist = true`: ẇ = (−d I + c [[x₁, y₁], [y₁, −x₁]] + ½J) w. In the frame rotating by
///   half the oscillator's phase, w' = R(−θ/2) w, this is ẇ' = diag(−d + c r₁, −d − c r₁) w',
///   and one period turns the frame by π, so the multipliers are −exp(T(−d ± c√μ)): a
///   period doubling at μ = (d/c)².
///
/// The radial multiplier is exp(−2μT) in both.
struct Transverse {
    twist: bool,
    d: f64,
    c: f64,
}

impl rom_core::Residual for Transverse {
    fn dim(&self) -> usize {
        4
    }
    fn positive_u(&self) -> bool {
        false
    }
    fn residual(&self, w: &[f64], th: rom_core::Theta, out: &mut [f64]) -> rom_core::Result<()> {
        let (x1, y1, x2, y2) = (w[0], w[1], w[2], w[3]);
        let r2 = x1 * x1 + y1 * y1;
        let s = th.u - r2;
        out[0] = s * x1 - y1;
        out[1] = s * y1 + x1;
        if self.twist {
            let (a, b) = (self.c * x1, self.c * y1);
            out[2] = -self.d * x2 + a * x2 + b * y2 - 0.5 * y2;
            out[3] = -self.d * y2 + b * x2 - a * y2 + 0.5 * x2;
        } else {
            let (g, w2) = (-self.d + self.c * r2, 2f64.sqrt());
            out[2] = g * x2 - w2 * y2;
            out[3] = g * y2 + w2 * x2;
        }
        Ok(())
    }
}

#[test]
fn period_doubling_and_neimark_sacker_points_are_located() {
    let t = 2.0 * PI;
    for (twist, kind, mu_exact) in [
        (
            true,
            BifurcationKind::PeriodDoubling,
            (0.2f64 / 1.0).powi(2),
        ),
        (false, BifurcationKind::NeimarkSacker, 0.2 / 1.0),
    ] {
        let m = Transverse {
            twist,
            d: 0.2,
            c: 1.0,
        };
        let br = continue_orbits(
            &ModelFamily::new(&m),
            -0.5,
            0.5,
            &Default::default(),
            &Control::default(),
        )
        .unwrap();
        assert_eq!(br.bifurcations.len(), 1, "{:?}", br.bifurcations);
        let b = &br.bifurcations[0];
        assert_eq!(b.kind, kind);
        assert!(b.located);
        println!(
            "{kind:?}: u = {:.10} (exact {mu_exact}), multipliers {:?}",
            b.point.u, b.point.multipliers
        );
        assert!((b.point.u - mu_exact).abs() < 1e-6);
        // The stability changes there, and the crossing multipliers lie on the unit circle.
        let k = b.after;
        assert!(br.points[..k].iter().all(|p| p.stable));
        assert!(br.points[k..].iter().all(|p| !p.stable));
        let crossing = &b.point.multipliers[1..];
        assert!(crossing.iter().any(|z| (z.norm() - 1.0).abs() < 1e-6));
        // Exact multipliers along the branch: 1, exp(−2μT) and the transverse ones.
        for p in &br.points {
            let mu = p.u;
            let mut exact = vec![C64::new((-2.0 * mu * t).exp(), 0.0)];
            if twist {
                for s in [1.0, -1.0] {
                    exact.push(C64::new(-(t * (-0.2 + s * mu.max(0.0).sqrt())).exp(), 0.0));
                }
            } else {
                let g = (t * (-0.2 + mu)).exp();
                let ph = 2f64.sqrt() * t;
                exact.push(C64::from_polar(g, ph));
                exact.push(C64::from_polar(g, -ph));
            }
            assert!((p.multipliers[0] - 1.0).norm() < 1e-6);
            for e in exact {
                let d = p.multipliers[1..]
                    .iter()
                    .map(|z| (z - e).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d < 1e-6 * e.norm().max(1.0),
                    "u = {mu}: {e} not among {:?}",
                    p.multipliers
                );
            }
        }
    }
}
