pub mod chain;

/// The paper's aerofoil with the spring coefficients β₃, β₅.
#[allow(dead_code)]
pub fn aerofoil(beta3: f64, beta5: f64) -> rom_core::Aerofoil {
    rom_core::Aerofoil::new(rom_core::AerofoilParams {
        beta3,
        beta5,
        ..Default::default()
    })
    .unwrap()
}
