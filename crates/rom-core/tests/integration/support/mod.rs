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

/// A model with its analytic derivatives hidden: every form comes from finite differences.
pub struct BlackBox<'a, M: ?Sized>(pub &'a M);

impl<M: rom_core::model::Residual + ?Sized> rom_core::model::Residual for BlackBox<'_, M> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    fn positive_u(&self) -> bool {
        self.0.positive_u()
    }
    fn residual(&self, w: &[f64], theta: rom_core::Theta, out: &mut [f64]) -> rom_core::Result<()> {
        self.0.residual(w, theta, out)
    }
}
