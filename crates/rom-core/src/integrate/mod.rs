//! Time integration of any model or ROM.

#[cfg(feature = "bdf")]
pub mod implicit;
pub mod ode;
pub mod simulation;
