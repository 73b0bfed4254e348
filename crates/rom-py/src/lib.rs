//! Python bindings of rom-core: argument checking, numpy conversion and GIL release only.

use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rom_core::{Error, Failure};

mod convert;
mod gust;
mod lco;
mod models;
mod rom;
mod solution;
mod wing;

create_exception!(
    lcorom,
    IntegrationError,
    PyRuntimeError,
    "Numerical failure of a time integration: divergence, non-finite state, step-size underflow or step limit."
);

/// Converts a rom-core error into the natural Python exception.
pub(crate) fn py_err(e: Error) -> PyErr {
    match &e {
        Error::InvalidArgument { .. } => PyValueError::new_err(e.to_string()),
        Error::Integration {
            failure: Failure::Interrupted,
            ..
        } => PyKeyboardInterrupt::new_err(e.to_string()),
        Error::Integration { .. } => IntegrationError::new_err(e.to_string()),
        Error::DefectiveMode { .. } => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// A stop callback for long computations that release the GIL: every 512th call
/// re-attaches briefly and checks for pending signals (Ctrl-C).
pub(crate) fn signal_check() -> impl FnMut(f64, &[f64]) -> bool {
    let mut calls = 0u32;
    move |_t, _w| {
        calls = calls.wrapping_add(1);
        calls % 512 == 0 && Python::attach(|py| py.check_signals().is_err())
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("IntegrationError", m.py().get_type::<IntegrationError>())?;
    m.add_class::<models::PyModel>()?;
    m.add_class::<models::PyAerofoil>()?;
    m.add_class::<models::PyHopf>()?;
    m.add_class::<wing::PyWing>()?;
    m.add_class::<models::PyEigen>()?;
    m.add_class::<rom::PyRom>()?;
    m.add_class::<models::PyFlutter>()?;
    m.add_class::<solution::PySolution>()?;
    m.add_class::<lco::PyAmplitude>()?;
    m.add_class::<lco::PyBranch>()?;
    m.add_function(wrap_pyfunction!(lco::lco_amplitude, m)?)?;
    m.add_function(wrap_pyfunction!(lco::stable_branch, m)?)?;
    m.add_function(wrap_pyfunction!(lco::critical_alpha0, m)?)?;
    m.add_function(wrap_pyfunction!(lco::unstable_branch, m)?)?;
    gust::register(m)?;
    Ok(())
}
