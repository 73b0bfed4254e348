//! `lcorom`: nonlinear reduced-order modelling of limit-cycle oscillation.
//!
//! This package re-exports [`rom_core`], where all numerics live; it exists to host the
//! workspace's integration tests and benchmarks.
pub use rom_core::*;
