//! Nonlinear reduced-order modelling of limit-cycle oscillation by eigenmode projection,
//! after Gai & Timme, "Nonlinear reduced-order modelling for limit-cycle oscillation
//! analysis", Nonlinear Dynamics 84 (2016).
//!
//! The folders follow the method, and each imports only from those listed above it:
//!
//! * [`model`] (with [`error`]): the full-order model Ẇ = R(W, Θ) as the [`Residual`]
//!   trait, with its capabilities (linear part, Taylor forms, an [`model::Input`] such as a
//!   gust) and sparsity [`model::Pattern`]s;
//! * [`linalg`]: the linear part of any model and the equilibrium check
//!   ([`linalg::jacobian`]), coloured central differences of a pattern
//!   ([`linalg::fd_jacobian`]), dense eigenpairs with biorthonormal scaling and the choice of
//!   modes ([`linalg::eigen`]), and a few eigenpairs of a large sparse pencil by
//!   shift-invert Krylov–Schur ([`linalg::shift_invert`]);
//! * [`integrate`]: the Dormand–Prince integrator that serves every model
//!   ([`integrate::ode`], as an initial-value problem solved at once or stepped), BDF with
//!   sparse LU for stiff full-order models (`integrate::implicit`, feature `bdf`), and a
//!   model's response, described by the one [`Simulation`] of any run
//!   ([`integrate::simulation`]);
//! * [`stability`]: the flutter point and eigenvalue tracing by the path that suits the
//!   model's size;
//! * [`models`]: the built-in models, the pitch–plunge [`models::aerofoil`], the flexible
//!   Goland wing (`models::wing`, feature `wing`) and the [`models::hopf`] normal form,
//!   driven by a [`models::gust`];
//! * [`rom`]: the reduced-order model of Eq. (11): the Taylor forms B–E and their
//!   ū-derivatives ([`rom::tensor`], analytic or matrix-free), the one sparse polynomial that
//!   stores it ([`rom::poly`]) and its files (`rom::file`, feature `rom-file`);
//! * [`analysis`]: limit-cycle amplitudes and branches ([`analysis::lco`]), case grids
//!   ([`analysis::cases`]), the Hopf normal form ([`analysis::normal_form`]), periodic orbits
//!   with Floquet multipliers ([`analysis::orbit`]) and their branches through folds
//!   ([`analysis::continuation`]), flutter boundaries in two parameters
//!   ([`analysis::boundary`]), a ROM's estimate of its own error
//!   ([`analysis::rom_check`]), and the full model's own limit cycle from a ROM's by
//!   harmonic balance and matrix-free Newton–Krylov ([`analysis::harmonic_balance`]).
//!
//! ```
//! use rom_core::{linalg::eigen, analysis::lco, rom::{Rom, RomOptions}, stability, Aerofoil, AerofoilParams, Simulation};
//! let af = Aerofoil::new(AerofoilParams { beta3: 3.0, ..Default::default() })?;
//! let flutter = stability::flutter(&af, Some(1.0), Some(20.0))?;
//! assert!((flutter.u - 6.2851).abs() < 1e-4);
//! // Quintic in the modal coordinates, cubic in ū − ū₀, from the analytic forms.
//! let rom = Rom::build(&af, flutter.u, &[eigen::ModeSelector::Critical], RomOptions::default())?;
//! let mut w0 = vec![0.0; 10];
//! w0[1] = 5f64.to_radians();
//! let t: Vec<f64> = (0..=3000).map(|k| k as f64).collect();
//! let (tr, _z) = rom.simulate(&Simulation::new(6.599, 3000.0, &w0).t_eval(&t))?;
//! let pitch = tr.component(1)?;
//! let a = lco::amplitude(&tr.t, &[&pitch], &Default::default())?;
//! assert_eq!(a.status, lco::Status::Settled);
//! # Ok::<(), rom_core::Error>(())
//! ```

pub mod analysis;
pub mod error;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod models;
pub mod rom;
pub mod stability;

/// The dense linear-algebra crate of the public API (Jacobians are `faer::Mat`).
pub use faer;
pub use num_complex;

pub use error::{Error, Failure, Result};
pub use integrate::ode::{Options, Stats, Trajectory};
pub use integrate::simulation::{Integrator, Record, Simulation};
pub use model::{Residual, Theta};
pub use models::aerofoil::{Aerofoil, AerofoilParams, PitchDamping};
pub use models::gust::Gust;
pub use models::hopf::HopfNormalForm;
#[cfg(feature = "wing")]
pub use models::wing::{Wing, WingParams};

/// The README's Rust example, compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeExample;

/// The names a library user needs, in one import: `use rom_core::prelude::*;`. (The
/// [`analysis::lco::Simulator`] trait is left out: a [`Rom`](crate::rom::Rom) implements it
/// and [`Residual`] alike, and both name a `state_names` — the full-order states it records,
/// and its own real coordinates — so with both in scope `rom.state_names()` would be
/// ambiguous. Its functions take `&dyn Simulator` without the trait in scope.)
pub mod prelude {
    pub use crate::analysis::cases::{Case, CaseOptions};
    pub use crate::analysis::lco::{self, AmplitudeOptions, SweepOptions};
    pub use crate::analysis::orbit::{self, ModelFamily, RomFamily};
    pub use crate::analysis::{continuation, normal_form};
    pub use crate::error::{Error, Result};
    pub use crate::integrate::ode::{Options, Trajectory};
    pub use crate::integrate::simulation::{self, Integrator, Record, Simulation};
    pub use crate::linalg::eigen::{self, ModeSelector};
    pub use crate::model::{Cancel, Control, Output, Residual, Theta};
    pub use crate::models::aerofoil::{Aerofoil, AerofoilParams};
    pub use crate::models::gust::Gust;
    pub use crate::rom::tensor::FdOptions;
    pub use crate::rom::{Method, Modes, Rom, RomOptions};
    pub use crate::stability;
    pub use num_complex::Complex64;
}
