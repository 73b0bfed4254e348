//! The a-posteriori check of a reduced model against its full-order model.

use crate::support::aerofoil;

use rom_core::analysis::orbit::{self, Family, ModelFamily, OrbitOptions, RomFamily};
use rom_core::analysis::rom_check::{self, CheckOptions};
use rom_core::linalg::eigen::{self, ModeSelector};
use rom_core::model::Control;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, Residual};

/// The full-order limit cycle's half peak-to-peak of state `i`: the full model's flow from
/// the reduced orbit lifted, settled over 400 periods, then refined by Newton shooting
/// (or, where that fails, the settled simulation's amplitude).
fn full_order_amplitude(model: &Aerofoil, rom: &Rom, u: f64, i: usize) -> (f64, &'static str) {
    let ctl = Control::default();
    let opts = CheckOptions::default();
    let ro = rom_check::limit_cycle(rom, u, &opts, &ctl).unwrap();
    let fam = RomFamily::new(rom);
    let w0 = rom.reconstruct(&fam.modal(&ro.y0)).unwrap();
    let full = ModelFamily::new(model);
    let sys = full.system(u).unwrap();
    let t_end = 400.0 * ro.period;
    let t: Vec<f64> = (0..=8000)
        .map(|k| t_end * (0.9 + 0.1 * k as f64 / 8000.0))
        .collect();
    let tr = rom_core::integrate::ode::Problem::new(&*sys, &w0, t_end)
        .t_eval(&t)
        .options(OrbitOptions::default().ode)
        .solve()
        .unwrap();
    let y_end = tr.state(t.len() - 1).unwrap().to_vec();
    match orbit::periodic_orbit(&full, u, &y_end, ro.period, &OrbitOptions::default(), &ctl) {
        Ok(o) => {
            let ode = OrbitOptions::default().ode;
            let amps = orbit::amplitudes(&full, u, &o.y0, o.period, 512, &ode, &ctl).unwrap();
            (amps[i], "orbit")
        }
        Err(_) => {
            let sig = tr.component(i).unwrap();
            let a = rom_core::analysis::lco::amplitude(&t, &[&sig], &Default::default()).unwrap();
            (a.values[0], a.status.name())
        }
    }
}

/// Expected: the true relative error of the reduced amplitude of α, from the full-order
/// limit cycle (Newton shooting on the full model); the check's corrections stop when the
/// amplitude has settled to 1 % of its error, so its estimate must lie within 3 % of it,
/// and rank the ROMs as their true errors do. Supercritical aerofoil (β₃ = 3) at 1.05 U_F:
/// the critical mode alone is 1.2 % low, the paper's three modes 0.1 % high.
#[test]
fn the_estimated_amplitude_error_matches_the_full_order_one() {
    let ctl = Control::default();
    let af = aerofoil(3.0, 0.0);
    let uf = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let u = 1.05 * uf;
    let c64 = rom_core::num_complex::Complex64::new;
    let sets = [
        vec![ModeSelector::Critical],
        vec![
            ModeSelector::Critical,
            ModeSelector::Near(c64(-0.0438, 0.0759)),
            ModeSelector::Near(c64(-0.1393, 0.0)),
        ],
    ];
    let mut found = Vec::new();
    for modes in &sets {
        let rom = Rom::build(&af, uf, modes, RomOptions::default()).unwrap();
        let mut eval =
            |w: &[f64], th: &[rom_core::Theta], out: &mut [f64]| af.residual_batch(w, th, out);
        let c = rom_check::check(
            &rom,
            &af,
            u,
            Some("alpha"),
            &CheckOptions::default(),
            &mut eval,
            &ctl,
        )
        .unwrap();
        let (truth, how) = full_order_amplitude(&af, &rom, u, 1);
        assert_eq!(how, "orbit");
        let true_error = (c.amplitude - truth) / truth;
        println!(
            "{} modes: true error {true_error:+.3e}, estimated {:+.3e}, defect {:.2e} (inside {:.2e}), {} evaluations",
            rom.m(), c.amplitude_error, c.defect, c.defect_inside, c.evaluations
        );
        assert!((c.amplitude_error / true_error - 1.0).abs() < 0.03);
        // R(W_r), two batches per correction, and R(0) for the equilibrium check.
        let samples = CheckOptions::default().samples;
        assert!(c.corrections >= 1);
        assert_eq!(c.evaluations, (2 * c.corrections + 1) * samples + 1);
        assert!(c.defect > c.defect_inside && c.defect > c.corrected_defect);
        found.push((true_error.abs(), c.amplitude_error.abs()));
    }
    assert!(found[1].0 < found[0].0 && found[1].1 < found[0].1);
}

/// Expected: a reduced model on every mode of the aerofoil is the full model in other
/// coordinates (its polynomial is exact at K = 5, p = 3 in ū about the build point itself),
/// so its defect is round-off; after the one correction every check makes (which only
/// moves it to the floor of the spectral rate) its estimated error is negligible.
#[test]
fn a_reduced_model_on_every_mode_checks_as_exact() {
    let ctl = Control::default();
    let af = aerofoil(3.0, 0.0);
    let uf = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let e = eigen::eigen(&af, uf).unwrap();
    let all: Vec<ModeSelector> = e
        .values
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&l| ModeSelector::Near(l))
        .collect();
    let rom = Rom::build(&af, uf * 1.05, &all, RomOptions::default()).unwrap();
    let mut eval =
        |w: &[f64], th: &[rom_core::Theta], out: &mut [f64]| af.residual_batch(w, th, out);
    let c = rom_check::check(
        &rom,
        &af,
        uf * 1.05,
        None,
        &CheckOptions::default(),
        &mut eval,
        &ctl,
    )
    .unwrap();
    assert!(c.defect < 1e-8, "{c:?}");
    assert_eq!(c.corrections, 1);
    assert!(c.amplitude_error.abs() < 1e-8, "{c:?}");
}

/// Expected: errors name what is wrong: a model of another size, and a speed at which the
/// reduced model has no limit cycle (below flutter its response decays).
#[test]
fn check_errors_name_the_problem() {
    let ctl = Control::default();
    let af = aerofoil(3.0, 0.0);
    let uf = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let rom = Rom::build(&af, uf, &[ModeSelector::Critical], RomOptions::default()).unwrap();
    let mut eval =
        |w: &[f64], th: &[rom_core::Theta], out: &mut [f64]| af.residual_batch(w, th, out);
    let opts = CheckOptions::default();
    match rom_check::check(&rom, &af, 0.9 * uf, None, &opts, &mut eval, &ctl) {
        Err(rom_core::Error::NotFound(m)) => assert!(m.contains("no stable limit cycle"), "{m}"),
        other => panic!("{other:?}"),
    }
    let other = rom_core::HopfNormalForm::new(1.0, -1.0, 0.0, 1.0).unwrap();
    match rom_check::check(&rom, &other, uf, None, &opts, &mut eval, &ctl) {
        Err(rom_core::Error::InvalidArgument { name, .. }) => assert_eq!(name, "model"),
        other => panic!("{other:?}"),
    }
}

/// Expected: of the critical pair with one more of the aerofoil's modes, the paper's
/// choice, the second structural mode (≈ −0.0438 + 0.0759i at U_L), checks best judged by
/// the pitch (its true amplitude error at 1.05 U_F is 0.1 % against 1.2 % for the
/// critical mode alone, from the test above), and the greedy choice of two modes picks
/// it. Judged by the default, the state of largest amplitude (the lag state w1), that
/// set's estimate is its true w1 error (−1.39 %, against the full model's orbit by
/// Newton shooting; a single first-order correction had said +0.23 %) to 3 %.
#[test]
fn mode_ranking_picks_the_second_structural_mode() {
    let ctl = Control::default();
    let af = aerofoil(3.0, 0.0);
    let uf = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let by_default = rom_check::RankOptions::default();
    let u = 1.05 * uf;
    let ranked = rom_check::rank_modes(&af, uf, &[], &[u], &by_default, &ctl).unwrap();
    let second = rom_core::num_complex::Complex64::new(-0.0438, 0.0759);
    let paper = ranked
        .iter()
        .find(|r| r.eigenvalues.iter().any(|l| (l - second).norm() < 1e-3))
        .unwrap();
    assert!(paper.failure.is_none(), "{:?}", paper.failure);
    let c = &paper.checks[0];
    let selectors = [ModeSelector::Critical, ModeSelector::Near(second)];
    let rom = Rom::build(&af, uf, &selectors, RomOptions::default()).unwrap();
    let w1 = rom.state_names.iter().position(|s| s == "w1").unwrap();
    let (truth, how) = full_order_amplitude(&af, &rom, u, w1);
    assert_eq!((c.state.as_str(), how), ("w1", "orbit"));
    let true_error = (c.amplitude - truth) / truth;
    assert!((-0.015..-0.013).contains(&true_error), "{true_error}");
    assert!((c.amplitude_error / true_error - 1.0).abs() < 0.03, "{c:?}");
    let opts = rom_check::RankOptions {
        state: Some("alpha".into()),
        ..Default::default()
    };
    let ranked = rom_check::rank_modes(&af, uf, &[], &[1.05 * uf], &opts, &ctl).unwrap();
    for r in &ranked {
        println!(
            "{:?}: {:+.3e} {:?}",
            r.eigenvalues, r.amplitude_error, r.failure
        );
    }
    assert_eq!(ranked[0].eigenvalues.len(), 2);
    assert!((ranked[0].eigenvalues[1] - second).norm() < 1e-3);
    let (chosen, _) = rom_check::choose_modes(&af, uf, 2, &[1.05 * uf], &opts, &ctl).unwrap();
    assert_eq!(chosen, ranked[0].eigenvalues);
}

/// Expected: the full model's own limit cycle, found by harmonic balance from a reduced
/// model's, equals the one Newton shooting finds on the full model (an independent
/// method: single shooting with RK45 and the variational equations, to 1e-11) — the
/// period to 1e-8 and the pitch amplitude to 1e-6 — for the supercritical aerofoil at 1.05 U_F from the
/// critical-pair ROM (1.2 % off in amplitude) and the subcritical one at 1.05 U_F from the
/// paper's three modes (5.3 % off); the start is refused naming `samples` when N is odd,
/// and options without a Krylov space naming `opts`.
#[test]
fn harmonic_balance_from_a_rom_finds_the_full_models_limit_cycle() {
    use rom_core::analysis::harmonic_balance::{self, BalanceOptions};
    let ctl = Control::default();
    let c64 = rom_core::num_complex::Complex64::new;
    for (af, samples, modes) in [
        (aerofoil(3.0, 0.0), 64, vec![ModeSelector::Critical]),
        (
            aerofoil(-3.0, 20.0),
            128,
            vec![
                ModeSelector::Critical,
                ModeSelector::Near(c64(-0.0438, 0.0759)),
                ModeSelector::Near(c64(-0.1393, 0.0)),
            ],
        ),
    ] {
        let uf = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
        let u = 1.05 * uf;
        let rom = Rom::build(&af, uf, &modes, RomOptions::default()).unwrap();
        let (w0, period) =
            rom_check::lifted_cycle(&rom, u, samples, &CheckOptions::default(), &ctl).unwrap();
        let mut eval =
            |w: &[f64], th: &[rom_core::Theta], out: &mut [f64]| af.residual_batch(w, th, out);
        let opts = BalanceOptions::default();
        let hb =
            harmonic_balance::periodic_orbit(&af, u, &w0, period, &opts, &mut eval, &ctl).unwrap();
        let n = af.dim();
        let full = ModelFamily::new(&af);
        // Shooting to 1e-11, integrated to 1e-12.
        let tight = OrbitOptions {
            ode: rom_core::integrate::ode::Options {
                rtol: 1e-12,
                atol: 1e-14,
                ..OrbitOptions::default().ode
            },
            tol: 1e-11,
            max_iter: 20,
        };
        let shot = orbit::periodic_orbit(&full, u, &hb.w[..n], hb.period, &tight, &ctl).unwrap();
        let ode = tight.ode;
        let amps = orbit::amplitudes(&full, u, &shot.y0, shot.period, 8192, &ode, &ctl).unwrap();
        let balanced = hb.amplitudes();
        println!(
            "HB: {} Newton, {} Krylov, {} evaluations; period {} vs {}; amplitude {} vs {}",
            hb.newton_steps,
            hb.krylov_iterations,
            hb.evaluations,
            hb.period,
            shot.period,
            balanced[1],
            amps[1]
        );
        assert!(hb.residual <= opts.tol);
        assert!(((hb.period - shot.period) / shot.period).abs() < 1e-8);
        assert!(((balanced[1] - amps[1]) / amps[1]).abs() < 1e-6);
        let odd = &w0[..(samples - 1) * n];
        match harmonic_balance::periodic_orbit(&af, u, odd, period, &opts, &mut eval, &ctl) {
            Err(rom_core::Error::InvalidArgument { name, .. }) => assert_eq!(name, "samples"),
            other => panic!("{other:?}"),
        }
        // GMRES(0) would never iterate.
        let none = BalanceOptions { restart: 0, ..opts };
        match harmonic_balance::periodic_orbit(&af, u, &w0, period, &none, &mut eval, &ctl) {
            Err(rom_core::Error::InvalidArgument { name, .. }) => assert_eq!(name, "opts"),
            other => panic!("{other:?}"),
        }
    }
}
