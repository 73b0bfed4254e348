//! Nonlinear reduced-order modelling of limit-cycle oscillation by eigenmode projection,
//! after Gai & Timme, "Nonlinear reduced-order modelling for limit-cycle oscillation
//! analysis", Nonlinear Dynamics 84 (2016).
//!
//! The modules follow the method: a full-order [`model`] Ẇ = R(W, Θ) (the built-in
//! [`aerofoil`], driven by a [`gust`]) → [`ode`], the Dormand–Prince integrator that serves
//! every model.

pub mod aerofoil;
pub mod eigen;
pub mod error;
pub mod gust;
pub mod hopf;
pub mod lco;
pub mod model;
pub mod ode;
pub mod poly;
pub mod rom;
pub mod tensor;

/// The dense linear-algebra crate of the public API (Jacobians are `faer::Mat`).
pub use faer;
pub use num_complex;

pub use aerofoil::{Aerofoil, AerofoilParams};
pub use error::{Error, Failure, Result};
pub use gust::Gust;
pub use hopf::HopfNormalForm;
pub use model::{Residual, Theta};
pub use ode::{Options, Stats, Trajectory};
