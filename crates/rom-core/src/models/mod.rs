//! The built-in full-order models: each implements [`crate::Residual`].

pub mod aerofoil;
pub mod gust;
pub mod hopf;
#[cfg(feature = "wing")]
pub mod wing;
