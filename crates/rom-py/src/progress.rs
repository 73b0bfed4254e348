//! Progress of long calls: the work records it without the GIL; the thread that waits for
//! it, or the work itself when it runs on the caller's thread, takes the GIL every 20 ms to
//! report it through Python's `sys.stderr`, so that it shows in terminals and in Jupyter
//! alike, or hands it to a user callback.

use pyo3::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Seconds a time integration runs before its progress is printed.
const SPAN_DELAY: f64 = 1.0;

enum Mode {
    Silent,
    Print,
    Call(Py<PyAny>),
}

/// A progress reporter for `progress=`: `None` automatic (printed when `sys.stderr` is a
/// terminal or a Jupyter stream), `False` silent, `True` printed, a callable
/// `callback(done, total)` called instead of printing.
pub struct Progress {
    mode: Mode,
    what: &'static str,
    /// Whether the items are percent of a time span (printed as a percentage, and
    /// only once the call has taken [`SPAN_DELAY`] seconds, so that short runs stay quiet).
    span: bool,
    printed: std::sync::atomic::AtomicBool,
    done: AtomicUsize,
    total: AtomicUsize,
    shown: AtomicUsize,
    start: Instant,
}

fn interactive(py: Python<'_>) -> PyResult<bool> {
    let stderr = py.import("sys")?.getattr("stderr")?;
    if stderr.is_none() {
        return Ok(false);
    }
    let tty = stderr
        .call_method0("isatty")
        .and_then(|r| r.extract::<bool>())
        .unwrap_or(false);
    let module: String = stderr
        .get_type()
        .getattr("__module__")
        .and_then(|m| m.extract())
        .unwrap_or_default();
    Ok(tty || module.starts_with("ipykernel"))
}

impl Progress {
    /// Reads the `progress` argument of a call that reports on `what`.
    pub fn new(
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        what: &'static str,
    ) -> PyResult<Self> {
        let mode = match progress {
            None => {
                if interactive(py)? {
                    Mode::Print
                } else {
                    Mode::Silent
                }
            }
            Some(p) if p.is_none() => {
                if interactive(py)? {
                    Mode::Print
                } else {
                    Mode::Silent
                }
            }
            Some(p) if p.is_instance_of::<pyo3::types::PyBool>() => {
                if p.extract::<bool>()? {
                    Mode::Print
                } else {
                    Mode::Silent
                }
            }
            Some(p) if p.is_callable() => Mode::Call(p.clone().unbind()),
            Some(_) => {
                return Err(pyo3::exceptions::PyValueError::new_err(
                    "progress: must be None, True, False or a callable(done, total)",
                ))
            }
        };
        Ok(Progress {
            mode,
            what,
            span: false,
            printed: std::sync::atomic::AtomicBool::new(false),
            done: AtomicUsize::new(0),
            total: AtomicUsize::new(0),
            shown: AtomicUsize::new(0),
            start: Instant::now(),
        })
    }

    /// As [`Progress::new`] for the progress of a time integration through its span, which
    /// reports percent of it: printed as a percentage once the run has taken
    /// [`SPAN_DELAY`] seconds.
    pub fn span(
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        what: &'static str,
    ) -> PyResult<Self> {
        Ok(Progress {
            span: true,
            ..Progress::new(py, progress, what)?
        })
    }

    /// Whether reports reach the user (printed or called back).
    pub fn shows(&self) -> bool {
        !matches!(self.mode, Mode::Silent)
    }

    /// Records that `done` of `total` items are finished (from any thread, no GIL).
    pub fn update(&self, done: usize, total: usize) {
        self.total.store(total, Ordering::Relaxed);
        self.done.fetch_max(done, Ordering::Relaxed);
    }

    /// Reports progress made since the last report (with the GIL).
    pub fn report(&self, py: Python<'_>) -> PyResult<()> {
        let (done, total) = (
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
        );
        if total == 0 || self.shown.swap(done, Ordering::Relaxed) == done {
            return Ok(());
        }
        match &self.mode {
            Mode::Silent => Ok(()),
            Mode::Call(f) => f.bind(py).call1((done, total)).map(|_| ()),
            Mode::Print => {
                let elapsed = self.start.elapsed().as_secs_f64();
                let eta = if done > 0 && done < total {
                    format!(
                        ", about {:.0} s left",
                        elapsed / done as f64 * (total - done) as f64
                    )
                } else {
                    format!(" in {elapsed:.1} s")
                };
                if self.span && elapsed < SPAN_DELAY && !self.printed.load(Ordering::Relaxed) {
                    return Ok(());
                }
                self.printed.store(true, Ordering::Relaxed);
                let end = if done >= total { "\n" } else { "" };
                let line = if self.span {
                    let percent = 100.0 * done as f64 / total as f64;
                    format!("\r{}: {percent:.0} % of the time span{eta}{end}", self.what)
                } else {
                    format!("\r{}: {done}/{total} points{eta}{end}", self.what)
                };
                let stderr = py.import("sys")?.getattr("stderr")?;
                if !stderr.is_none() {
                    stderr.call_method1("write", (line,))?;
                    stderr.call_method0("flush")?;
                }
                Ok(())
            }
        }
    }
}
