//! The fold of cycles as a point of its own, against the exact fold of the Hopf normal
//! form with quintic terms.

use rom_core::analysis::fold::cycle_fold;
use rom_core::analysis::orbit::{Family, ModelFamily, OrbitOptions, Section};
use rom_core::HopfNormalForm;

/// ṙ = μr + ar³ + br⁵ (μ = ū − ū_c) has cycles where a r² + b r⁴ = −μ; with a > 0 > b the
/// branch turns back at r² = −a/(2b), ū = ū_c + a²/(4b), with period 2π/ω.
fn exact(h: &HopfNormalForm) -> (f64, f64, f64) {
    (
        h.u_c + h.a * h.a / (4.0 * h.b),
        (-h.a / (2.0 * h.b)).sqrt(),
        2.0 * std::f64::consts::PI / h.omega,
    )
}

#[test]
fn the_fold_of_the_quintic_normal_form_is_found_from_a_rough_guess() {
    for (omega, a, b) in [(1.0, 1.0, -1.0), (2.0, 0.5, -2.0), (1.5, 1.0, -0.5)] {
        let h = HopfNormalForm::new(omega, a, b, 1.0).unwrap();
        let (u_fold, r_fold, period) = exact(&h);
        let family = ModelFamily::new(&h);
        // A guess 10 % off in radius, ū and period, on a section through it normal to
        // the flow.
        let (r, u) = (1.1 * r_fold, u_fold + 0.1 * (1.0 - u_fold).abs().max(0.1));
        let point = vec![r, 0.0];
        let mut normal = vec![0.0; 2];
        family
            .system(u)
            .unwrap()
            .rhs(0.0, &point, &mut normal)
            .unwrap();
        let section = Section { point, normal };
        let guess = [r, 0.0, 0.9 * period, u];
        let fold = cycle_fold(
            &family,
            &guess,
            &section,
            &OrbitOptions::default(),
            &Default::default(),
        )
        .unwrap();
        let o = &fold.orbit;
        let radius = (o.y0[0] * o.y0[0] + o.y0[1] * o.y0[1]).sqrt();
        // Measured: ū, r and T within 3·10⁻¹⁰ in 55–64 shots.
        assert!((o.u - u_fold).abs() < 1e-8, "u {} against {u_fold}", o.u);
        assert!(
            (radius - r_fold).abs() < 1e-8,
            "r {radius} against {r_fold}"
        );
        assert!((o.period - period).abs() < 1e-8 * period, "T {}", o.period);
        // Both multipliers at 1: the trivial one and the fold's.
        for m in &o.floquet.multipliers {
            assert!((m - 1.0).norm() < 1e-5, "{:?}", o.floquet.multipliers);
        }
    }
}
