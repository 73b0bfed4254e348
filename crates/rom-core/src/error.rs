//! Typed errors of every fallible operation in the crate.

/// Why an integration stopped before reaching its end time.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// A state component or a right-hand side became NaN or infinite.
    NonFinite,
    /// The largest state component exceeded the divergence guard.
    Diverged { norm: f64, guard: f64 },
    /// The adaptive step fell below the floating-point resolution of `t`.
    StepUnderflow { h: f64 },
    /// More steps were needed than allowed.
    StepLimit { steps: usize },
    /// The caller asked to stop (for example on a keyboard interrupt).
    Interrupted,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NonFinite => write!(f, "the state became non-finite"),
            Failure::Diverged { norm, guard } => write!(
                f,
                "the response diverged: max |W| = {norm:.3e} exceeds the guard {guard:.3e}"
            ),
            Failure::StepUnderflow { h } => write!(f, "the step size underflowed (h = {h:.3e})"),
            Failure::StepLimit { steps } => write!(f, "the step limit of {steps} was reached"),
            Failure::Interrupted => write!(f, "interrupted"),
        }
    }
}

/// Errors of lcorom.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An argument is outside its allowed range; `name` is the argument's name.
    #[error("{name}: {reason}")]
    InvalidArgument { name: String, reason: String },
    /// Time integration failed at time `t`.
    #[error("integration failed at t = {t:.6}: {failure}")]
    Integration { t: f64, failure: Failure },
    /// A selected mode cannot be scaled biorthonormally: its left and right eigenvectors are
    /// (numerically) orthogonal, as for a defective or repeated eigenvalue.
    #[error(
        "eigenvalue {lambda} is defective or repeated: |ψᴴφ| = {overlap:.3e} relative to |ψ||φ|"
    )]
    DefectiveMode { lambda: String, overlap: f64 },
    /// The dense eigensolver did not converge.
    #[error("the eigen-decomposition did not converge")]
    EigenFailed,
    /// A root search (e.g. for the flutter speed) found no sign change or did not converge.
    #[error("{0}")]
    NotFound(String),
}

impl Error {
    /// An [`Error::InvalidArgument`] naming the argument.
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// `Ok(x)` when `x` is finite, else an [`Error::InvalidArgument`] naming it.
pub fn finite(name: &str, x: f64) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::invalid(name, format!("must be finite, got {x}")))
    }
}

/// `Ok(x)` when `x` is finite and strictly positive.
pub fn positive(name: &str, x: f64) -> Result<f64> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(Error::invalid(
            name,
            format!("must be positive and finite, got {x}"),
        ))
    }
}

/// `Ok(x)` when `x` is finite and not negative.
pub fn non_negative(name: &str, x: f64) -> Result<f64> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(Error::invalid(
            name,
            format!("must be non-negative and finite, got {x}"),
        ))
    }
}

/// `Ok(())` when `v` has length `n` and only finite entries.
pub fn finite_vector(name: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::invalid(
            name,
            format!("must have length {n}, got {}", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(
            name,
            format!("must be finite, entry {i} is {}", v[i]),
        ));
    }
    Ok(())
}
