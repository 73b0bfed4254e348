//! Flutter boundaries in two parameters (`boundary::flutter_boundary`) against the
//! one-parameter flutter search run independently at each p of the curve: the dense scan
//! of full decompositions (`eigen::dense_flutter`).

use rom_core::analysis::boundary::{flutter_boundary, BoundaryOptions, SharedModel};
use rom_core::model::Control;
use rom_core::{linalg::eigen, Aerofoil, AerofoilParams, Error, Wing, WingParams};
use std::sync::Arc;

fn check_against_the_dense_search(
    family: &(dyn Fn(f64) -> rom_core::Result<SharedModel> + Sync),
    range: (f64, f64),
) -> usize {
    let fb = flutter_boundary(
        family,
        range,
        &BoundaryOptions::default(),
        &Control::default(),
    )
    .unwrap();
    assert_eq!(fb.end, "reached p_max");
    assert_eq!(fb.points.last().unwrap().p, range.1);
    for q in &fb.points {
        let m = family(q.p).unwrap();
        let (lo, hi) = m.flutter_range();
        let d = eigen::dense_flutter(&*m, lo, hi).unwrap();
        assert!(
            (q.u - d.u).abs() < 1e-8 * d.u,
            "p = {}: {} vs {}",
            q.p,
            q.u,
            d.u
        );
        assert!((q.lambda.im - d.frequency).abs() < 1e-8 * d.frequency);
    }
    fb.points.len()
}

#[test]
fn the_aerofoils_boundary_in_a_h_is_its_flutter_speed_at_each_a_h() {
    let family = |a_h: f64| -> rom_core::Result<SharedModel> {
        let m = Aerofoil::new(AerofoilParams {
            a_h,
            beta3: 3.0,
            ..Default::default()
        })?;
        Ok(Arc::new(m))
    };
    assert!(check_against_the_dense_search(&family, (-0.6, -0.2)) >= 5);
}

#[test]
fn the_wings_boundary_in_air_density_on_the_sparse_path_matches_the_dense_search() {
    // N = 8 (98 states): the curve follows its mode by shift-invert inverse iteration;
    // the reference decomposes the whole spectrum. Air density from 10 km (ISA) to sea level.
    let family = |rho: f64| -> rom_core::Result<SharedModel> {
        let m = Wing::new(WingParams {
            n_elements: 8,
            rho,
            ..Default::default()
        })?;
        Ok(Arc::new(m))
    };
    assert!(check_against_the_dense_search(&family, (0.4135, 1.225)) >= 5);
}

#[test]
fn bad_ranges_and_steps_are_errors() {
    let family = |a_h: f64| -> rom_core::Result<SharedModel> {
        Ok(Arc::new(Aerofoil::new(AerofoilParams {
            a_h,
            ..Default::default()
        })?))
    };
    let ctl = Control::default();
    for range in [(-0.2, -0.6), (f64::NAN, 0.0), (0.0, f64::INFINITY)] {
        assert!(matches!(
            flutter_boundary(&family, range, &BoundaryOptions::default(), &ctl),
            Err(Error::InvalidArgument { ref name, .. }) if name == "p_range"
        ));
    }
    let opts = BoundaryOptions {
        step: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        flutter_boundary(&family, (-0.6, -0.2), &opts, &ctl),
        Err(Error::InvalidArgument { ref name, .. }) if name == "step"
    ));
}
