//! Typed errors of every fallible operation in the crate.

/// Why an integration stopped before reaching its end time.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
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

/// The cause of a failed residual evaluation: a message, or the model's own error value
/// (for example an exception raised in a user's Python function), kept so that a caller
/// can recover it by downcasting.
#[derive(Debug, Clone)]
pub struct ModelError {
    /// The model's error value.
    pub cause: std::sync::Arc<dyn std::error::Error + Send + Sync>,
    /// The model asks that this error end the whole computation, not only the run it arose
    /// in (an interrupt or exit raised in a user's callback): batches of independent runs
    /// pass it on instead of recording it as one run's failure ([`Error::aborts`]).
    pub aborts: bool,
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.cause.fmt(f)
    }
}

impl PartialEq for ModelError {
    fn eq(&self, other: &Self) -> bool {
        self.aborts == other.aborts
            && (std::sync::Arc::ptr_eq(&self.cause, &other.cause)
                || self.to_string() == other.to_string())
    }
}

#[derive(Debug)]
struct Message(String);

impl std::fmt::Display for Message {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Message {}

/// Errors of lcorom.
///
/// [`std::error::Error::source`] gives the operating system's [`std::io::Error`] of an
/// [`Error::Io`] and the model's own error value of an [`Error::Residual`], each also in
/// the message.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum Error {
    /// An argument is outside its allowed range; `name` is the argument's name.
    InvalidArgument { name: String, reason: String },
    /// Time integration failed at time `t`.
    Integration { t: f64, failure: Failure },
    /// A selected mode cannot be scaled biorthonormally: its left and right eigenvectors are
    /// (numerically) orthogonal, as for a defective or repeated eigenvalue.
    DefectiveMode { lambda: String, overlap: f64 },
    /// The dense eigensolver did not converge.
    EigenFailed,
    /// A root search (e.g. for the flutter speed) found no sign change or did not converge.
    NotFound(String),
    /// A file could not be read or written: the operating system's error.
    Io {
        path: String,
        source: std::sync::Arc<std::io::Error>,
    },
    /// A file is not a valid lcorom file: damaged, foreign, or of a newer format version.
    File { path: String, reason: String },
    /// The model's residual failed or returned non-finite values; `evaluation` is the index
    /// of the evaluation (within the batch or build that asked for it) and `t` the time of
    /// the run that asked for it, where known.
    Residual {
        evaluation: Option<usize>,
        t: Option<f64>,
        cause: ModelError,
    },
    /// Memory for `what` (`bytes` bytes) could not be allocated.
    OutOfMemory { what: String, bytes: usize },
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::InvalidArgument { name, reason } => write!(f, "{name}: {reason}"),
            Error::Integration { t, failure } => {
                write!(f, "integration failed at t = {t:.6}: {failure}")
            }
            Error::DefectiveMode { lambda, overlap } => write!(
                f,
                "eigenvalue {lambda} is defective or repeated: \
                 |ψᴴφ| = {overlap:.3e} relative to |ψ||φ|"
            ),
            Error::EigenFailed => write!(f, "the eigen-decomposition did not converge"),
            Error::NotFound(message) => f.write_str(message),
            Error::Io { path, source } => write!(f, "{path}: {source}"),
            Error::File { path, reason } => write!(f, "{path}: {reason}"),
            Error::Residual {
                evaluation,
                t,
                cause,
            } => {
                write!(f, "the residual failed")?;
                if let Some(i) = evaluation {
                    write!(f, " at evaluation {i}")?;
                }
                if let Some(t) = t {
                    write!(f, " at t = {t}")?;
                }
                write!(f, ": {cause}")
            }
            Error::OutOfMemory { what, bytes } => {
                write!(f, "out of memory: {what} needs {bytes} bytes")
            }
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(&**source),
            Error::Residual { cause, .. } => Some(&*cause.cause),
            _ => None,
        }
    }
}

/// Two errors are equal when they are the same variant with equal fields; two
/// [`Error::Io`] compare the path, the [`std::io::ErrorKind`] and the message.
impl PartialEq for Error {
    fn eq(&self, other: &Self) -> bool {
        use Error::*;
        match (self, other) {
            (InvalidArgument { name, reason }, InvalidArgument { name: n, reason: r }) => {
                name == n && reason == r
            }
            (Integration { t, failure }, Integration { t: s, failure: g }) => {
                t == s && failure == g
            }
            (
                DefectiveMode { lambda, overlap },
                DefectiveMode {
                    lambda: l,
                    overlap: o,
                },
            ) => lambda == l && overlap == o,
            (EigenFailed, EigenFailed) => true,
            (NotFound(a), NotFound(b)) => a == b,
            (Io { path, source }, Io { path: p, source: s }) => {
                path == p && source.kind() == s.kind() && source.to_string() == s.to_string()
            }
            (File { path, reason }, File { path: p, reason: r }) => path == p && reason == r,
            (
                Residual {
                    evaluation,
                    t,
                    cause,
                },
                Residual {
                    evaluation: e,
                    t: s,
                    cause: c,
                },
            ) => evaluation == e && t == s && cause == c,
            (OutOfMemory { what, bytes }, OutOfMemory { what: w, bytes: b }) => {
                what == w && bytes == b
            }
            _ => false,
        }
    }
}

/// A vector of `len` zeros, or [`Error::OutOfMemory`] naming `what` when the allocation
/// fails (a size a user controls must not abort the process).
pub(crate) fn try_zeros(len: usize, what: &str) -> Result<Vec<f64>> {
    let mut v = try_with_capacity(len, what)?;
    v.resize(len, 0.0);
    Ok(v)
}

/// The k + 1 equally spaced times from `from` to `to` (k ≥ 1), with room for one more,
/// or [`Error::OutOfMemory`] naming `what` when they do not fit (k from a long span over a
/// short interval). A long grid is written in blocks, between which `ctl`'s cancellation
/// is honoured: writing the first gigabytes of a fresh block of memory takes seconds.
pub(crate) fn try_grid(
    from: f64,
    to: f64,
    k: usize,
    what: &str,
    ctl: &crate::model::Control<'_>,
) -> Result<Vec<f64>> {
    const BLOCK: usize = 1 << 20;
    let mut t = try_with_capacity(k.saturating_add(2), what)?;
    for start in (0..=k).step_by(BLOCK) {
        ctl.check()?;
        let end = k.min(start + BLOCK - 1);
        t.extend((start..=end).map(|j| from + (to - from) * j as f64 / k as f64));
    }
    Ok(t)
}

/// An empty vector with room for `len` elements, or [`Error::OutOfMemory`] naming `what`.
pub(crate) fn try_with_capacity<T>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| Error::OutOfMemory {
        what: what.into(),
        bytes: len.saturating_mul(std::mem::size_of::<T>()),
    })?;
    Ok(v)
}

/// Room of at least this many bytes is asked for in huge pages by [`try_output_capacity`]
/// (numpy's threshold for its own arrays).
#[cfg(target_os = "linux")]
const HUGE_PAGE_OUTPUT: usize = 4 << 20;

/// [`try_with_capacity`] for a long output written once after its allocation: on Linux,
/// room of [`HUGE_PAGE_OUTPUT`] bytes or more is marked for transparent huge pages
/// (`madvise(MADV_HUGEPAGE)`, as numpy does for its large arrays), so that its first writes
/// take one page fault per 2 MiB instead of per 4 KiB: 48 MB of fresh output is written in
/// 3–5 ms instead of 14–30 ms. A hint only: where the kernel declines it, nothing changes.
pub(crate) fn try_output_capacity<T>(len: usize, what: &str) -> Result<Vec<T>> {
    #[cfg_attr(not(target_os = "linux"), allow(unused_mut))]
    let mut v: Vec<T> = try_with_capacity(len, what)?;
    #[cfg(target_os = "linux")]
    advise_huge_pages(&mut v);
    Ok(v)
}

/// Marks the whole pages inside `v`'s allocation for transparent huge pages, from
/// [`HUGE_PAGE_OUTPUT`] bytes up.
#[cfg(target_os = "linux")]
fn advise_huge_pages<T>(v: &mut Vec<T>) {
    let bytes = v.capacity().saturating_mul(std::mem::size_of::<T>());
    // SAFETY: sysconf reads a constant of the system.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    let Ok(page) = usize::try_from(page) else {
        return;
    };
    if bytes < HUGE_PAGE_OUTPUT || page == 0 {
        return;
    }
    let at = v.as_mut_ptr() as usize;
    let (start, end) = (at.div_ceil(page) * page, (at + bytes) / page * page);
    if end > start {
        // SAFETY: [start, end) is whole pages inside the vector's own allocation, and
        // MADV_HUGEPAGE changes how they are backed, never their contents; its failure
        // (an old kernel, huge pages disabled) leaves the memory as it was.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

impl Error {
    /// This error, an [`Error::InvalidArgument`] renamed to the argument `name` it concerns
    /// where the caller knows it better (any other error as it is).
    pub fn renamed(self, name: &str) -> Self {
        match self {
            Error::InvalidArgument { reason, .. } => Error::invalid(name, reason),
            e => e,
        }
    }

    /// An [`Error::Io`] on `path` from the operating system's error.
    pub fn io(path: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source: std::sync::Arc::new(source),
        }
    }

    /// An [`Error::InvalidArgument`] naming the argument.
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }

    /// An [`Error::Residual`] with a message.
    pub fn residual(message: impl Into<String>) -> Self {
        Error::Residual {
            evaluation: None,
            t: None,
            cause: ModelError {
                cause: std::sync::Arc::new(Message(message.into())),
                aborts: false,
            },
        }
    }

    /// An [`Error::Residual`] carrying the model's own error value.
    pub fn from_model(cause: impl std::error::Error + Send + Sync + 'static) -> Self {
        Error::Residual {
            evaluation: None,
            t: None,
            cause: ModelError {
                cause: std::sync::Arc::new(cause),
                aborts: false,
            },
        }
    }

    /// An [`Error::Residual`] carrying the model's own error value that ends the whole
    /// computation ([`ModelError::aborts`]).
    pub fn aborting(cause: impl std::error::Error + Send + Sync + 'static) -> Self {
        Error::Residual {
            evaluation: None,
            t: None,
            cause: ModelError {
                cause: std::sync::Arc::new(cause),
                aborts: true,
            },
        }
    }

    /// Whether the error ends a whole computation rather than one of its runs: a
    /// cancellation ([`Failure::Interrupted`]) or a model error that aborts. Batches of
    /// independent runs (case grids, mode rankings) record other failures per run.
    pub fn aborts(&self) -> bool {
        match self {
            Error::Integration {
                failure: Failure::Interrupted,
                ..
            } => true,
            Error::Residual { cause, .. } => cause.aborts,
            _ => false,
        }
    }

    /// Sets the time of a residual error (the run's t when the residual failed); other
    /// errors pass unchanged.
    pub fn at_time(self, time: f64) -> Self {
        match self {
            Error::Residual {
                evaluation, cause, ..
            } => Error::Residual {
                evaluation,
                t: Some(time),
                cause,
            },
            e => e,
        }
    }

    /// Shifts the evaluation index of a residual error by `offset` (a batch's place in a
    /// larger set of evaluations), or sets it when unknown; other errors pass unchanged.
    pub fn at_evaluation(self, offset: usize) -> Self {
        match self {
            Error::Residual {
                evaluation,
                t,
                cause,
            } => Error::Residual {
                evaluation: Some(evaluation.map_or(offset, |i| i + offset)),
                t,
                cause,
            },
            e => e,
        }
    }
}

/// Result with the crate's [`Error`] by default.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `Ok(x)` when `x` is finite, else an [`Error::InvalidArgument`] naming it.
pub fn finite(name: &str, x: f64) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::invalid(name, format!("must be finite, got {x}")))
    }
}

/// `Ok(x)` when `x` is finite and strictly positive.
pub(crate) fn positive(name: &str, x: f64) -> Result<f64> {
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
pub(crate) fn non_negative(name: &str, x: f64) -> Result<f64> {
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
pub(crate) fn finite_vector(name: &str, v: &[f64], n: usize) -> Result<()> {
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

/// `w` and `out` as arrays of the model's length, or an error naming the one that is not.
#[inline]
pub(crate) fn states<'a, const M: usize>(
    w: &'a [f64],
    out: &'a mut [f64],
) -> Result<(&'a [f64; M], &'a mut [f64; M])> {
    let len = |name: &str, l: usize| Error::invalid(name, format!("must have length {M}, got {l}"));
    let (lw, lo) = (w.len(), out.len());
    Ok((
        w.try_into().map_err(|_| len("w", lw))?,
        out.try_into().map_err(|_| len("out", lo))?,
    ))
}

/// Whether `args` holds `k` vectors of length `n` and `out` has length `n`.
#[inline]
pub(crate) fn form_shapes(
    n: usize,
    k: usize,
    args: &[&[num_complex::Complex64]],
    out: &[num_complex::Complex64],
) -> bool {
    args.len() == k && out.len() == n && args.iter().all(|a| a.len() == n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    /// Expected: the grid's points are from + (to − from)·j/k for j = 0..=k across the
    /// blocks it is written in (k spans three of them), with room for one more; a set
    /// cancel flag stops the writing with `Interrupted` instead.
    #[test]
    fn a_long_grid_is_written_in_blocks_and_stops_when_cancelled() {
        let k = 2_500_001;
        let t = try_grid(1.0, 3.0, k, "grid", &Default::default()).unwrap();
        assert_eq!(t.len(), k + 1);
        assert!(t.capacity() > k + 1);
        for j in [0, 1, (1 << 20) - 1, 1 << 20, (1 << 21) + 7, k] {
            assert_eq!(t[j], 1.0 + 2.0 * j as f64 / k as f64);
        }
        let flag = crate::model::Cancel::stopped();
        let e = try_grid(
            1.0,
            3.0,
            k,
            "grid",
            &crate::model::Control::cancelled_by(&flag),
        );
        assert!(matches!(
            e,
            Err(Error::Integration {
                failure: Failure::Interrupted,
                ..
            })
        ));
    }

    #[derive(Debug)]
    struct Mine(u32);

    impl std::fmt::Display for Mine {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "mine {}", self.0)
        }
    }

    impl std::error::Error for Mine {}

    /// `source()` gives back the model's own error value as itself and the operating
    /// system's error with its kind; an error of lcorom's own has none.
    #[test]
    fn sources_are_the_models_error_and_the_operating_systems() {
        let e = Error::from_model(Mine(7)).at_time(1.5);
        let mine = e.source().and_then(|s| s.downcast_ref::<Mine>());
        assert_eq!(mine.map(|m| m.0), Some(7));
        assert_eq!(e.to_string(), "the residual failed at t = 1.5: mine 7");

        let path = "/nonexistent/lcorom";
        let e = Error::io(path, std::fs::File::open(path).unwrap_err());
        let os = e.source().and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(os.map(|s| s.kind()), Some(std::io::ErrorKind::NotFound));
        assert!(e.to_string().starts_with(path), "{e}");
        assert_eq!(e.clone(), e);
        let elsewhere = Error::io("/elsewhere", std::fs::File::open(path).unwrap_err());
        assert_ne!(e, elsewhere);

        assert!(Error::invalid("x", "must be positive").source().is_none());
    }
}
