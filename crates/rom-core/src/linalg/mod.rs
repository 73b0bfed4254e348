//! The linear algebra of the method: Jacobians, eigenpairs and their scaling.

pub mod eigen;
pub mod fd_jacobian;
pub mod jacobian;
pub mod shift_invert;
pub(crate) mod sparse;
