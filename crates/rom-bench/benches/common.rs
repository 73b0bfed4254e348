//! Shared set-up of the benchmarks: the paper's aerofoil and its mode sets.
#![allow(dead_code)]

use rom_core::linalg::eigen::ModeSelector;
use rom_core::num_complex::Complex64 as C64;
use rom_core::{Aerofoil, AerofoilParams};

/// The subcritical aerofoil of Sect. 4.3 (β₃ = −3, β₅ = 20).
pub fn subcritical() -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap()
}

/// The flutter speed ū_L.
pub fn flutter_speed(af: &Aerofoil) -> f64 {
    rom_core::linalg::eigen::dense_flutter(af, 1.0, 20.0)
        .unwrap()
        .u
}

/// The paper's modes in order: critical, second structural, gust, Wagner (paper Sect. 4).
pub fn paper_modes(m: usize) -> Vec<ModeSelector> {
    [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.1393, 0.0)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ][..m]
        .to_vec()
}

/// The three-mode ROM of Figs. 12–13: both structural modes and the Wagner mode.
pub fn three_mode() -> Vec<ModeSelector> {
    vec![
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ]
}

/// Four Hopf oscillators (frequencies 1, 2, 3, 4) coupled through a cubic term in the
/// total energy: a black-box model with four complex modes (n = 8), known only by its
/// residual.
pub struct HopfChain;

impl rom_core::Residual for HopfChain {
    fn dim(&self) -> usize {
        8
    }
    fn residual(&self, w: &[f64], th: rom_core::Theta, out: &mut [f64]) -> rom_core::Result<()> {
        let e: f64 = w.iter().map(|x| x * x).sum();
        for k in 0..4 {
            let (x, y) = (w[2 * k], w[2 * k + 1]);
            let omega = (k + 1) as f64;
            let s = th.u - 1.0 + 0.5 * e - 0.3 * e * e;
            out[2 * k] = s * x - omega * y + if k == 0 { th.wg } else { 0.0 };
            out[2 * k + 1] = s * y + omega * x;
        }
        Ok(())
    }
    fn check_u(&self, u: f64) -> rom_core::Result<f64> {
        rom_core::error::finite("u", u)
    }
}

/// The four complex modes of [`HopfChain`] at ū.
pub fn chain_modes(u: f64) -> Vec<ModeSelector> {
    (1..=4)
        .map(|k| ModeSelector::Near(C64::new(u - 1.0, k as f64)))
        .collect()
}
