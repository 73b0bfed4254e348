//! Randomised robustness: arbitrary finite and non-finite inputs through the residual, the
//! reduced dynamics, projection and the public constructors never panic, and invalid ones
//! are errors. (A bounded, deterministic stand-in for coverage-guided fuzzing.)

use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::ModeSelector;
use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams, Gust, Options, Theta};

/// Deterministic generator of awkward floats: ordinary values, huge, tiny, ±0, ±∞, NaN.
struct Awkward(u64);

impl Awkward {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let r = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        match (self.0 >> 60) as u8 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 0.0,
            4 => 1e300 * (r - 0.5),
            5 => 1e-300 * r,
            _ => 4.0 * (r - 0.5),
        }
    }
}

#[test]
fn residual_and_reduced_dynamics_accept_any_input_without_panicking() {
    let af = Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap();
    let rom = Rom::build(
        &af,
        6.2851,
        &[
            ModeSelector::Critical,
            ModeSelector::Near(C64::new(-0.03178, 0.0)),
        ],
        RomOptions::default(),
    )
    .unwrap();
    let mut g = Awkward(7);
    let mut out = [0.0; 10];
    for _ in 0..20_000 {
        let w: Vec<f64> = (0..10).map(|_| g.next()).collect();
        let th = Theta {
            u: g.next(),
            wg: g.next(),
        };
        af.residual(&w, th, &mut out).unwrap();
        let all_finite = w.iter().all(|x| x.is_finite()) && th.u.is_finite() && th.wg.is_finite();
        if all_finite && th.u.abs() > 1e-3 && w.iter().all(|x| x.abs() < 1e3) {
            assert!(
                out.iter().all(|x| x.is_finite()),
                "finite input, non-finite residual"
            );
        }
        match rom.project(&w) {
            Ok(z) => {
                assert!(w.iter().all(|x| x.is_finite()));
                let back = rom.reconstruct(&z);
                assert!(back.is_ok() || z.iter().any(|c| !c.re.is_finite() || !c.im.is_finite()));
            }
            Err(_) => assert!(w.iter().any(|x| !x.is_finite())),
        }
        match rom.system(th.u, &w, None) {
            Ok(sys) => {
                let z: Vec<C64> = (0..2).map(|_| C64::new(g.next(), g.next())).collect();
                let mut dz = [C64::new(0.0, 0.0); 2];
                sys.zdot(g.next(), &z, &mut dz);
            }
            Err(_) => assert!(!all_finite || th.u < rom_core::model::MIN_POSITIVE_U),
        }
    }
}

#[test]
fn constructors_and_integration_reject_bad_input_without_panicking() {
    let mut g = Awkward(11);
    for _ in 0..3_000 {
        let p = AerofoilParams {
            omega_bar: g.next(),
            mu: g.next(),
            a_h: g.next(),
            x_alpha: g.next(),
            r_alpha: g.next(),
            zeta_xi: g.next(),
            zeta_alpha: g.next(),
            beta3: g.next(),
            beta5: g.next(),
            pitch_damping: Default::default(),
        };
        let _ = Aerofoil::new(p);
        let _ = Gust::one_minus_cosine(g.next(), g.next(), g.next());
        let _ = Gust::tabulated(vec![g.next(), g.next()], vec![g.next(), g.next()]);
    }
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    for _ in 0..300 {
        let w0: Vec<f64> = (0..10).map(|_| 1e-3 * g.next()).collect();
        let opts = Options {
            rtol: g.next().abs(),
            atol: g.next().abs(),
            max_steps: 5_000,
            ..Options::default()
        };
        let r = rom_core::integrate::simulation::simulate(
            &af,
            &Simulation::new(g.next(), 50.0 * g.next().abs().min(10.0), &w0).options(opts),
        );
        if let Ok(tr) = r {
            assert!(
                tr.y.iter().all(|x| x.is_finite()),
                "an answer is never non-finite"
            );
        }
    }
}
