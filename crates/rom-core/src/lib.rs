//! Nonlinear reduced-order modelling of limit-cycle oscillation by eigenmode projection,
//! after Gai & Timme, "Nonlinear reduced-order modelling for limit-cycle oscillation
//! analysis", Nonlinear Dynamics 84 (2016).
//!
//! The modules follow the method:
//!
//! * [`model`]: the full-order model Ẇ = R(W, Θ) as the [`Residual`] trait; built in are the
//!   pitch–plunge [`aerofoil`], the flexible [`wing`] and the [`hopf`] normal form, driven by a
//!   [`gust`];
//! * [`fd_jacobian`]: sparse Jacobians of models that can only be evaluated, by coloured
//!   central differences of a sparsity pattern;
//! * [`eigen`]: left and right eigenvectors, biorthonormal scaling, tracing, flutter point;
//! * [`shift_invert`]: a few eigenpairs of a large sparse Jacobian, and its flutter point;
//! * [`tensor`]: the Taylor forms B–E and their ū-derivatives, analytic or matrix-free;
//! * [`normal_form`]: the Hopf normal form at a flutter point, Lyapunov coefficients and
//!   the limit-cycle amplitude near onset;
//! * [`rom`]: the reduced-order model of Eq. (11), stored as one sparse [`poly`]nomial;
//! * [`ode`]: the Dormand–Prince integrator that serves every model, as an initial-value
//!   [`ode::Problem`] solved at once (with events) or stepped one step at a time;
//! * [`lco`]: limit-cycle amplitudes and branches;
//! * [`orbit`] and [`continuation`]: periodic orbits by shooting, Floquet multipliers, and
//!   their branches from a Hopf point through folds;
//! * [`implicit`]: a BDF integrator with sparse LU for stiff full-order models.
//!
//! ```
//! use rom_core::{eigen, lco, rom::{Method, Rom}, Aerofoil, AerofoilParams, Simulation};
//! let af = Aerofoil::new(AerofoilParams { beta3: 3.0, ..Default::default() })?;
//! let flutter = eigen::flutter(&af, 1.0, 20.0)?;
//! assert!((flutter.u - 6.2851).abs() < 1e-4);
//! let rom = Rom::build(&af, flutter.u, &[eigen::ModeSelector::Critical], 5, 3, Method::Analytic)?;
//! let mut w0 = vec![0.0; 10];
//! w0[1] = 5f64.to_radians();
//! let t: Vec<f64> = (0..=3000).map(|k| k as f64).collect();
//! let (tr, _z) = rom.simulate(&Simulation::new(6.599, 3000.0, &w0).t_eval(&t))?;
//! let pitch = tr.component(1)?;
//! let a = lco::amplitude(&tr.t, &[&pitch], &Default::default())?;
//! assert_eq!(a.status, lco::Status::Settled);
//! # Ok::<(), rom_core::Error>(())
//! ```

pub mod aerofoil;
pub mod boundary;
pub mod cases;
pub mod continuation;
pub mod eigen;
pub mod error;
pub mod fd_jacobian;
pub mod gust;
pub mod hopf;
#[cfg(feature = "bdf")]
pub mod implicit;
pub mod lco;
pub mod model;
pub mod normal_form;
pub mod ode;
pub mod orbit;
pub mod poly;
pub mod rom;
pub mod rom_check;
#[cfg(feature = "rom-file")]
pub mod rom_file;
pub mod shift_invert;
pub mod stability;
pub mod tensor;
#[cfg(feature = "wing")]
pub mod wing;

/// The dense linear-algebra crate of the public API (Jacobians are `faer::Mat`).
pub use faer;
pub use num_complex;

pub use aerofoil::{Aerofoil, AerofoilParams, PitchDamping};
pub use error::{Error, Failure, Result};
pub use gust::Gust;
pub use hopf::HopfNormalForm;
pub use model::{Record, Residual, Simulation, Theta};
pub use ode::{Options, Stats, Trajectory};
#[cfg(feature = "wing")]
pub use wing::{Wing, WingParams};

/// The README's Rust example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeExample;

/// The names a library user needs, in one import: `use rom_core::prelude::*;`.
pub mod prelude {
    pub use crate::aerofoil::{Aerofoil, AerofoilParams};
    pub use crate::cases::{Case, CaseOptions};
    pub use crate::eigen::{self, ModeSelector};
    pub use crate::error::{Error, Result};
    pub use crate::gust::Gust;
    pub use crate::lco::{self, AmplitudeOptions, Control, Simulator, SweepOptions};
    pub use crate::model::{Output, Record, Residual, Simulation, Theta};
    pub use crate::ode::{Options, Trajectory};
    pub use crate::rom::{Method, Modes, Rom};
    pub use crate::tensor::FdOptions;
}
