//! Bad input to the public API is an `Error::InvalidArgument` naming the Rust parameter (or,
//! where a function cannot fail, a documented harmless answer), never a panic. One test per
//! case that used to panic.

use rom_core::analysis::lco::{self, AmplitudeOptions};
use rom_core::integrate::ode::{OdeSystem, Options, Problem};
use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::{self, ModeSelector};
use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::poly::ReducedPoly;
use rom_core::{Aerofoil, AerofoilParams, Error, Gust, HopfNormalForm, Theta};
use std::collections::BTreeMap;

/// The error must be an invalid argument named `name`.
fn names<T: std::fmt::Debug>(r: rom_core::Result<T>, name: &str) {
    match r {
        Err(Error::InvalidArgument { name: n, .. }) => assert_eq!(n, name),
        other => panic!("expected an invalid `{name}`, got {other:?}"),
    }
}

fn aerofoil() -> Aerofoil {
    Aerofoil::new(AerofoilParams::default()).unwrap()
}

#[test]
fn amplitude_without_signals_or_with_signals_of_the_wrong_length() {
    let t: Vec<f64> = (0..100).map(|k| k as f64).collect();
    let o = AmplitudeOptions::default();
    names(lco::amplitude(&t, &[], &o), "signals");
    let short = vec![0.0; 99];
    names(lco::amplitude(&t, &[&t, &short], &o), "signals");
    names(lco::amplitude(&t[..2], &[&t[..2]], &o), "t");
}

#[test]
fn eigen_accessors_with_an_out_of_range_mode() {
    let e = eigen::eigen(&aerofoil(), 5.0).unwrap();
    names(e.phi(10), "k");
    names(e.psi(10), "k");
    names(e.is_real(usize::MAX), "k");
    names(e.check_mode(10), "k");
    assert!(e.phi(9).is_ok() && e.check_mode(0).is_ok());
}

#[test]
fn eigenvalue_derivative_with_a_bad_mode_or_a_foreign_decomposition() {
    let af = aerofoil();
    let e = eigen::eigen(&af, 5.0).unwrap();
    names(eigen::eigenvalue_derivative(&af, 5.0, &e, 10), "k");
    let hopf = HopfNormalForm::new(1.0, -1.0, 0.0, 1.0).unwrap();
    names(eigen::eigenvalue_derivative(&hopf, 5.0, &e, 0), "e");
    names(eigen::eigenvalue_derivative(&af, -1.0, &e, 0), "u");
}

#[test]
fn trajectory_component_and_state_out_of_range() {
    let af = aerofoil();
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.1;
    let tr =
        rom_core::integrate::simulation::simulate(&af, &Simulation::new(5.0, 1.0, &w0)).unwrap();
    // Component 10 of a 10-state trajectory used to return component 0 shifted by a row.
    names(tr.component(10), "i");
    names(tr.state(tr.t.len()), "k");
    assert_eq!(tr.component(1).unwrap()[0], 0.1);
    assert_eq!(tr.state(0).unwrap()[1], 0.1);
}

#[test]
fn residuals_with_states_of_the_wrong_length() {
    let af = aerofoil();
    let mut out = vec![0.0; 10];
    names(af.residual(&[0.0; 9], Theta::at(5.0), &mut out), "w");
    names(
        af.residual(&[0.0; 10], Theta::at(5.0), &mut out[..3]),
        "out",
    );
    let hopf = HopfNormalForm::new(1.0, -1.0, 0.0, 1.0).unwrap();
    names(hopf.residual(&[0.0; 1], Theta::at(1.0), &mut [0.0; 2]), "w");
    names(
        hopf.residual(&[0.0; 2], Theta::at(1.0), &mut [0.0; 3]),
        "out",
    );
}

#[test]
fn forms_with_arguments_of_the_wrong_number_or_length() {
    // `false` means "no analytic form for these arguments".
    let one = [C64::new(1.0, 0.0); 10];
    let mut out = [C64::new(0.0, 0.0); 10];
    let af = aerofoil();
    assert!(!af.form(1, 0, 5.0, &[], &mut out));
    assert!(!af.form(3, 0, 5.0, &[&one, &one], &mut out));
    assert!(!af.form(1, 0, 5.0, &[&one[..4]], &mut out));
    assert!(!af.form(1, 0, 5.0, &[&one], &mut out[..4]));
    assert!(af.form(1, 0, 5.0, &[&one], &mut out));
    let hopf = HopfNormalForm::new(1.0, -1.0, 0.0, 1.0).unwrap();
    let mut o2 = [C64::new(0.0, 0.0); 2];
    assert!(!hopf.form(5, 0, 1.0, &[&one[..2]; 4], &mut o2));
    assert!(!hopf.form(3, 0, 1.0, &[&one[..1]; 3], &mut o2));
    assert!(hopf.form(3, 0, 1.0, &[&one[..2]; 3], &mut o2));
}

#[test]
fn unchecked_gust_variants_evaluate_without_panicking() {
    let empty = Gust::Tabulated {
        t: vec![],
        w: vec![],
    };
    assert_eq!(empty.value(1.0), 0.0);
    let ragged = Gust::Tabulated {
        t: vec![0.0, 1.0, 2.0],
        w: vec![0.0, 2.0],
    };
    assert_eq!(ragged.value(0.5), 1.0);
    assert_eq!(ragged.value(5.0), 2.0);
    let unsorted = Gust::Tabulated {
        t: vec![0.0, 5.0, 5.0, 5.0, 3.0],
        w: vec![1.0; 5],
    };
    for tau in [-1.0, 0.5, 2.0, 4.0, 10.0] {
        assert!(unsorted.value(tau).is_finite());
    }
    let flat = Gust::OneMinusCosine {
        w0: 1.0,
        length: 0.0,
        t0: 0.0,
    };
    assert_eq!(flat.value(0.0), 0.0);
}

#[test]
fn reduced_polynomial_rejects_malformed_terms_and_short_coordinates() {
    let c = |m: usize| vec![vec![C64::new(1.0, 0.0); m]];
    let mut too_high = BTreeMap::new();
    too_high.insert(vec![0u8; 6], c(1));
    names(ReducedPoly::from_terms(1, 0, too_high), "terms");
    let mut ragged = BTreeMap::new();
    ragged.insert(vec![0u8, 1], c(2));
    names(ReducedPoly::from_terms(3, 0, ragged), "terms");
    let mut short_series = BTreeMap::new();
    short_series.insert(vec![0u8], c(1));
    names(ReducedPoly::from_terms(1, 2, short_series), "terms");
    names(ReducedPoly::from_terms(17, 0, BTreeMap::new()), "m");

    let mut ok = BTreeMap::new();
    ok.insert(vec![0u8, 3], c(2));
    let p = ReducedPoly::from_terms(2, 0, ok).unwrap();
    assert_eq!(p.vars(), 4);
    names(p.monomial(1), "t");
    names(p.coefficient(0, 1), "t");
    names(p.coefficient(1, 0), "j");
    let mut out = [C64::new(0.0, 0.0); 2];
    names(p.at(0.0).eval_add(&[1.0; 3], &mut out), "x");
    // x = (2, ·, ·, 3): the monomial x₀x₃ = 6.
    p.at(0.0).eval_add(&[2.0, 0.0, 0.0, 3.0], &mut out).unwrap();
    assert_eq!(out[0], C64::new(6.0, 0.0));
}

#[test]
fn mode_selection_errors_name_the_rust_parameter() {
    let e = eigen::eigen(&aerofoil(), 5.0).unwrap();
    names(eigen::select_modes(&e, &[]), "modes");
    names(
        eigen::select_modes(&e, &[ModeSelector::Near(C64::new(f64::NAN, 0.0))]),
        "modes",
    );
}

#[test]
fn integrator_rejects_bad_lengths_and_ranges() {
    struct Two;
    impl OdeSystem for Two {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> rom_core::Result<()> {
            dy.copy_from_slice(y);
            Ok(())
        }
    }
    let o = Options::default();
    names(Problem::new(&Two, &[1.0], 1.0).options(o).solve(), "y0");
    names(
        Problem::new(&Two, &[1.0, 0.0], -1.0).options(o).solve(),
        "t_end - t0",
    );
    names(
        Problem::new(&Two, &[1.0, 0.0], 1.0)
            .t_eval(&[2.0])
            .options(o)
            .solve(),
        "t_eval",
    );
    names(
        Problem::new(&Two, &[1.0, 0.0], 1.0)
            .t_eval(&[f64::NAN])
            .options(o)
            .solve(),
        "t_eval",
    );
    let bad = Options {
        max_step: f64::NAN,
        ..o
    };
    names(
        Problem::new(&Two, &[1.0, 0.0], 1.0).options(bad).solve(),
        "max_step",
    );
}

#[test]
fn decompose_of_an_empty_or_non_square_matrix() {
    let empty = rom_core::faer::Mat::<f64>::zeros(0, 0);
    let e = eigen::decompose(empty.as_ref()).unwrap();
    assert!(e.values.is_empty());
    names(e.phi(0), "k");
    let rect = rom_core::faer::Mat::<f64>::zeros(2, 3);
    names(eigen::decompose(rect.as_ref()), "a");
}
