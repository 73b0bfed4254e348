//! Where lcorom's work runs: one thread pool per process, entered only with the GIL
//! released; work that keeps to one thread may instead run on the caller's thread
//! ([`Place::Here`]), which then looks for signals from inside it.
//!
//! Three rules remove by construction the hangs that a pool shared with Python code can
//! cause. (1) Work on the pool is started only from [`released`] or [`interruptible_at`],
//! which release the GIL first: a thread that held the GIL while waiting for the pool
//! would deadlock with pool workers waiting for the GIL to call a Python model. (2) A
//! call made on a worker (a model's Python code calling lcorom) does its work on that
//! worker rather than handing it to the pool, whose workers may all be waiting in such
//! calls. (3) The
//! pool belongs to the process that made it: a process forked after lcorom has run (the
//! default start method of Linux's process pools) inherits the pool's bookkeeping but
//! not its threads, so work handed to it would never run. [`pool`] notices the new
//! process id and builds the child a pool of its own, and so does the ticker that asks
//! work on a caller's thread to look for signals.

use crate::progress::Progress;
use crate::py_err;
use pyo3::prelude::*;
use rom_core::model::{Cancel, CancelHandle};
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// The pool of this process, with the process id it was built in.
static POOL: Mutex<Option<(u32, &'static rayon::ThreadPool)>> = Mutex::new(None);

/// The value in `slot` if this process made it, else a new one from `make`, kept there
/// with this process's id. (What a forked process inherited is left alone: the threads
/// behind it do not exist in the child.)
fn per_process<T: 'static, E>(
    slot: &Mutex<Option<(u32, &'static T)>>,
    make: impl FnOnce() -> Result<&'static T, E>,
) -> Result<&'static T, E> {
    let pid = std::process::id();
    let mut slot = slot.lock().unwrap_or_else(|e| e.into_inner());
    match *slot {
        Some((owner, value)) if owner == pid => Ok(value),
        _ => {
            let value = make()?;
            *slot = Some((pid, value));
            Ok(value)
        }
    }
}

/// This process's thread pool, built on first use and again after a fork.
pub(crate) fn pool() -> PyResult<&'static rayon::ThreadPool> {
    per_process(&POOL, || {
        rayon::ThreadPoolBuilder::new()
            .thread_name(|i| format!("lcorom-{i}"))
            .build()
            .map(|pool| &*Box::leak(Box::new(pool)))
            .map_err(|e| {
                pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "could not start lcorom's worker threads: {e}"
                ))
            })
    })
}

/// `f` on a worker of this process's pool (the pool of any parallel work inside it), this
/// thread waiting with the GIL released; its error as the Python exception.
pub(crate) fn released<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> rom_core::Result<T> + Send,
) -> PyResult<T> {
    let pool = pool()?;
    py.detach(|| pool.install(f)).map_err(py_err)
}

/// Where [`interruptible_at`] runs its work.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Place {
    /// On a worker of the pool while this thread waits and polls: work that runs in
    /// parallel, or may (an analysis's linear algebra, a long output's fill).
    Pool,
    /// On this thread, polled from inside the work: work that keeps to one thread. It
    /// saves the hand-over to a worker, which costs 0.1–0.2 ms when the worker has to be
    /// woken (most of a short simulation).
    Here,
}

impl Place {
    /// Where a simulation integrating `n` states runs: here if it keeps to one thread.
    pub(crate) fn of(sim: &rom_core::integrate::simulation::Simulation<'_>, n: usize) -> Place {
        if sim.is_sequential(n) {
            Place::Here
        } else {
            Place::Pool
        }
    }
}

/// [`interruptible_at`] on the pool.
pub(crate) fn interruptible<R: Send>(
    py: Python<'_>,
    progress: Option<&Progress>,
    f: impl FnOnce(&Cancel<'_>) -> rom_core::Result<R> + Send,
) -> PyResult<R> {
    interruptible_at(py, progress, Place::Pool, f)
}

/// Runs `f` with the GIL released and looks every 20 ms for signals and reports `progress`
/// (and reports it once more at the end); on Ctrl-C (or an exception from a progress
/// callback) `f` is cancelled through the [`Cancel`] it is given and the exception raised.
/// At [`Place::Pool`] `f` runs on a worker while this thread waits and looks; at
/// [`Place::Here`] it runs on this thread, which looks at the first check of the cancel
/// flag after each tick of the [`Ticker`] (off the main thread, which sees no signals,
/// only to show progress). Called on a worker (from a model's Python code), `f` runs
/// there, with the GIL released.
pub(crate) fn interruptible_at<R: Send>(
    py: Python<'_>,
    progress: Option<&Progress>,
    place: Place,
    f: impl FnOnce(&Cancel<'_>) -> rom_core::Result<R> + Send,
) -> PyResult<R> {
    let outcome = if rayon::current_thread_index().is_some() {
        // Called from inside the pool (a model's Python code calling lcorom on a worker):
        // the work runs on this worker, with the GIL released. Handed to the pool it
        // could wait forever, when every worker is in such a call (a case grid whose
        // residual simulates). Only the main thread sees signals; an interrupt there
        // cancels the outer call, which stops once this one has returned.
        py.detach(|| run_caught(f, &Cancel::NEVER))
    } else if place == Place::Here {
        // Off the main thread, which sees no signals, looking serves progress only.
        let looks = on_main_thread(py)? || progress.is_some_and(Progress::shows);
        match looks.then(Ticker::get) {
            None => py.detach(|| run_caught(f, &Cancel::NEVER)),
            Some(Some(ticker)) => here(py, progress, ticker, f)?,
            // The ticker's thread could not be started.
            Some(None) => on_pool(py, pool()?, progress, f)?,
        }
    } else {
        on_pool(py, pool()?, progress, f)?
    };
    if let Some(p) = progress {
        p.report(py)?;
    }
    outcome.unwrap_or_else(|| {
        Err(pyo3::exceptions::PyRuntimeError::new_err(
            "internal error: lcorom's work panicked",
        ))
    })
}

/// Python's main thread, by `threading.get_ident()`, with the process id it was found in.
static MAIN_THREAD: Mutex<Option<(u32, u64)>> = Mutex::new(None);

/// Whether this is Python's main thread, the only one that runs signal handlers. Found
/// once per process, without holding the lock across the Python call (which may let
/// another thread take the GIL); an exception raised meanwhile (Ctrl-C during that call)
/// is raised, not lost.
fn on_main_thread(py: Python<'_>) -> PyResult<bool> {
    let pid = std::process::id();
    let known = *MAIN_THREAD.lock().unwrap_or_else(|e| e.into_inner());
    let main = match known {
        Some((owner, ident)) if owner == pid => ident,
        _ => {
            let ident: u64 = py
                .import("threading")?
                .call_method0("main_thread")?
                .getattr("ident")?
                .extract()?;
            *MAIN_THREAD.lock().unwrap_or_else(|e| e.into_inner()) = Some((pid, ident));
            ident
        }
    };
    // SAFETY: with the GIL held, `PyThread_get_thread_ident` only reads this thread's id
    // (what `threading.get_ident()` returns).
    let this = unsafe { pyo3::ffi::PyThread_get_thread_ident() } as u64;
    Ok(this == main)
}

/// `f(cancel)` as a Python result; `None` if it panicked.
fn run_caught<R>(
    f: impl FnOnce(&Cancel<'_>) -> rom_core::Result<R>,
    cancel: &Cancel<'_>,
) -> Option<PyResult<R>> {
    std::panic::catch_unwind(AssertUnwindSafe(|| f(cancel)))
        .ok()
        .map(|r| r.map_err(py_err))
}

/// Signals and progress, looked at with the GIL: the first exception, if any.
fn look(py: Python<'_>, progress: Option<&Progress>) -> PyResult<()> {
    py.check_signals()?;
    progress.map_or(Ok(()), |p| p.report(py))
}

/// [`Place::Pool`]: `f` on a worker; this thread wakes every 20 ms (and at once when the
/// worker finishes) to look. `Err` is the exception that cancelled it.
fn on_pool<R: Send>(
    py: Python<'_>,
    pool: &rayon::ThreadPool,
    progress: Option<&Progress>,
    f: impl FnOnce(&Cancel<'_>) -> rom_core::Result<R> + Send,
) -> PyResult<Option<PyResult<R>>> {
    let cancel = Cancel::new();
    let done = AtomicBool::new(false);
    let outcome = Mutex::new(None);
    let waiting = std::thread::current();
    let mut signal: Option<PyErr> = None;
    let work = || {
        let r = run_caught(f, &cancel);
        if let Ok(mut slot) = outcome.lock() {
            *slot = Some(r);
        }
        done.store(true, Ordering::Release);
        waiting.unpark();
    };
    pool.in_place_scope(|s| {
        s.spawn(|_| work());
        while !done.load(Ordering::Acquire) {
            py.detach(|| std::thread::park_timeout(TICK));
            if done.load(Ordering::Acquire) {
                break;
            }
            if signal.is_none() {
                if let Err(e) = look(py, progress) {
                    cancel.set();
                    signal = Some(e);
                }
            }
        }
    });
    match signal {
        Some(e) => Err(e),
        None => Ok(outcome.into_inner().ok().flatten().flatten()),
    }
}

/// [`Place::Here`]: `f` on this thread with the GIL released; the ticker asks its cancel
/// flag for a poll every 20 ms, and the poll takes the GIL to look.
fn here<R: Send>(
    py: Python<'_>,
    progress: Option<&Progress>,
    ticker: &'static Ticker,
    f: impl FnOnce(&Cancel<'_>) -> rom_core::Result<R> + Send,
) -> PyResult<Option<PyResult<R>>> {
    let signal = std::sync::OnceLock::new();
    let poll = || {
        Python::attach(|py| match look(py, progress) {
            Ok(()) => false,
            Err(e) => {
                let _ = signal.set(e);
                true
            }
        })
    };
    let cancel = Cancel::with_poll(&poll);
    let outcome = {
        let _ticks = ticker.watch(&cancel);
        py.detach(|| run_caught(f, &cancel))
    };
    match signal.into_inner() {
        Some(e) => Err(e),
        None => Ok(outcome),
    }
}

/// How often waiting work looks for signals and reports progress.
const TICK: Duration = Duration::from_millis(20);

/// The ticker of this process: a thread that asks each run at [`Place::Here`] for a poll
/// every [`TICK`], and sleeps while there is none. Built on first use and again after a
/// fork, as the pool is.
struct Ticker {
    runs: Mutex<Vec<(u64, CancelHandle)>>,
    /// Signalled when a run is registered.
    started: std::sync::Condvar,
    next: std::sync::atomic::AtomicU64,
}

static TICKER: Mutex<Option<(u32, &'static Ticker)>> = Mutex::new(None);

/// A run registered with the ticker, until dropped.
struct Ticks {
    ticker: &'static Ticker,
    id: u64,
    /// The process that registered it: a process forked during the run (by a progress
    /// callback) leaves the parent's ticker alone, whose lock it may have inherited held.
    pid: u32,
}

impl Ticker {
    /// This process's ticker; `None` if its thread cannot be started.
    fn get() -> Option<&'static Ticker> {
        per_process(&TICKER, || {
            let (tx, rx) = std::sync::mpsc::channel::<&'static Ticker>();
            // The thread is started first, so that nothing is leaked if it cannot be.
            std::thread::Builder::new()
                .name("lcorom-ticker".into())
                .spawn(move || {
                    if let Ok(t) = rx.recv() {
                        t.run()
                    }
                })?;
            let t: &'static Ticker = Box::leak(Box::new(Ticker {
                runs: Mutex::new(Vec::new()),
                started: std::sync::Condvar::new(),
                next: 0.into(),
            }));
            let _ = tx.send(t);
            Ok::<_, std::io::Error>(t)
        })
        .ok()
    }

    /// The ticker's thread: while there are runs, every tick a poll for each; asleep
    /// while there are none.
    fn run(&self) {
        let lock = || self.runs.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            let mut runs = lock();
            while runs.is_empty() {
                runs = self.started.wait(runs).unwrap_or_else(|e| e.into_inner());
            }
            drop(runs);
            std::thread::sleep(TICK);
            lock().iter().for_each(|(_, h)| h.request_poll());
        }
    }

    /// Registers `cancel` for polls while the returned guard lives.
    fn watch(&'static self, cancel: &Cancel<'_>) -> Ticks {
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let mut runs = self.runs.lock().unwrap_or_else(|e| e.into_inner());
        runs.push((id, cancel.handle()));
        self.started.notify_one();
        Ticks {
            ticker: self,
            id,
            pid: std::process::id(),
        }
    }
}

impl Drop for Ticks {
    fn drop(&mut self) {
        if std::process::id() != self.pid {
            return;
        }
        let mut runs = self.ticker.runs.lock().unwrap_or_else(|e| e.into_inner());
        runs.retain(|(id, _)| *id != self.id);
    }
}
