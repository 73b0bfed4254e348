//! Where lcorom's work runs: one thread pool per process, entered only with the GIL
//! released.
//!
//! Three rules remove by construction the hangs that a pool shared with Python code can
//! cause. (1) Work on the pool is started only from [`released`] or [`interruptible`],
//! which release the GIL first: a thread that held the GIL while waiting for the pool
//! would deadlock with pool workers waiting for the GIL to call a Python model. (2) A
//! call made on a worker (a model's Python code calling lcorom) does its work on that
//! worker rather than handing it to the pool, whose workers may all be waiting in such
//! calls. (3) The
//! pool belongs to the process that made it: a process forked after lcorom has run (the
//! default start method of Linux's process pools) inherits the pool's bookkeeping but
//! not its threads, so work handed to it would never run. [`pool`] notices the new
//! process id and builds the child a pool of its own.

use crate::progress::Progress;
use crate::py_err;
use pyo3::prelude::*;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// The pool of this process, with the process id it was built in.
static POOL: Mutex<Option<(u32, &'static rayon::ThreadPool)>> = Mutex::new(None);

/// This process's thread pool, built on first use and again after a fork. (A pool
/// inherited through fork is left alone: its threads do not exist in the child.)
pub(crate) fn pool() -> PyResult<&'static rayon::ThreadPool> {
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((owner, pool)) = *slot {
        if owner == pid {
            return Ok(pool);
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("lcorom-{i}"))
        .build()
        .map_err(|e| {
            pyo3::exceptions::PyRuntimeError::new_err(format!(
                "could not start lcorom's worker threads: {e}"
            ))
        })?;
    let pool: &'static rayon::ThreadPool = Box::leak(Box::new(pool));
    *slot = Some((pid, pool));
    Ok(pool)
}

/// `f` on this thread with the GIL released and this process's pool as the pool of any
/// parallel work inside it; its error as the Python exception.
pub(crate) fn released<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> rom_core::Result<T> + Send,
) -> PyResult<T> {
    let pool = pool()?;
    py.detach(|| pool.install(f)).map_err(py_err)
}

/// Runs `f` on a worker of the thread pool with the GIL released while this thread wakes
/// every 20 ms (and at once when the worker finishes) to check for signals and report
/// `progress`; on Ctrl-C (or an exception from a progress callback) the worker is
/// cancelled through the flag it is given and the exception raised. Called on a worker
/// (from a model's Python code), `f` runs there, with the GIL released.
pub(crate) fn interruptible<R: Send>(
    py: Python<'_>,
    progress: Option<&Progress>,
    f: impl FnOnce(&AtomicBool) -> rom_core::Result<R> + Send,
) -> PyResult<R> {
    let cancel = AtomicBool::new(false);
    let done = AtomicBool::new(false);
    let outcome = Mutex::new(None);
    let waiting = std::thread::current();
    let mut signal: Option<PyErr> = None;
    let work = || {
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| f(&cancel)));
        if let Ok(mut slot) = outcome.lock() {
            *slot = Some(r);
        }
        done.store(true, Ordering::Release);
        waiting.unpark();
    };
    let mut wait = || {
        while !done.load(Ordering::Acquire) {
            py.detach(|| std::thread::park_timeout(Duration::from_millis(20)));
            if done.load(Ordering::Acquire) {
                break;
            }
            if signal.is_none() {
                let polled = py
                    .check_signals()
                    .and_then(|_| progress.map_or(Ok(()), |p| p.report(py)));
                if let Err(e) = polled {
                    cancel.store(true, Ordering::Relaxed);
                    signal = Some(e);
                }
            }
        }
    };
    let pool = pool()?;
    if pool.current_thread_index().is_some() {
        // Called from inside the pool (a model's Python code calling lcorom on a worker):
        // the work runs on this worker, with the GIL released. Handed to the pool it
        // could wait forever, when every worker is in such a call (a case grid whose
        // residual simulates). Only the main thread sees signals; an interrupt there
        // cancels the outer call, which stops once this one has returned.
        py.detach(work);
    } else {
        pool.in_place_scope(|s| {
            s.spawn(|_| work());
            wait();
        });
    }
    if let Some(e) = signal {
        return Err(e);
    }
    if let Some(p) = progress {
        p.report(py)?;
    }
    match outcome.into_inner().ok().flatten() {
        Some(Ok(r)) => r.map_err(py_err),
        _ => Err(pyo3::exceptions::PyRuntimeError::new_err(
            "internal error in a worker",
        )),
    }
}
