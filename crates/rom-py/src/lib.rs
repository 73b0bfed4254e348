//! Python bindings of rom-core: argument checking, numpy conversion and GIL release only.

use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rom_core::{Error, Failure};

mod alloc;
mod boundary;
mod cases;
mod check;
mod convert;
mod events;
mod forms;
mod function_model;
mod gust;
mod lco;
mod models;
mod normal_form;
mod orbit;
mod progress;
mod rom;
mod run;
mod solution;
mod wing;

#[global_allocator]
static ALLOCATOR: alloc::HugePageHint = alloc::HugePageHint;

create_exception!(
    lcorom,
    IntegrationError,
    PyRuntimeError,
    "Numerical failure of a time integration: divergence, non-finite state, step-size underflow or step limit."
);

/// Converts a rom-core error into the natural Python exception. An exception raised by a
/// model's own Python function comes back as itself, with a note naming the evaluation.
pub(crate) fn py_err(e: Error) -> PyErr {
    if let Error::Residual {
        evaluation,
        t,
        cause,
    } = &e
    {
        if let Some(cb) = cause
            .cause
            .downcast_ref::<function_model::PyCallbackError>()
        {
            return Python::attach(|py| {
                let err = cb.0.clone_ref(py);
                let mut notes = Vec::new();
                if let Some(i) = evaluation {
                    notes.push(format!("lcorom: raised in residual evaluation {i}"));
                }
                if let Some(t) = t {
                    notes.push(format!("lcorom: raised in the residual at t = {t}"));
                }
                for note in notes {
                    let _ = err.value(py).call_method1("add_note", (note,));
                }
                err
            });
        }
    }
    match &e {
        Error::File { .. } | Error::Residual { .. } => PyValueError::new_err(e.to_string()),
        Error::Io { .. } => pyo3::exceptions::PyOSError::new_err(e.to_string()),
        Error::InvalidArgument { .. } => PyValueError::new_err(e.to_string()),
        Error::Integration {
            failure: Failure::Interrupted,
            ..
        } => PyKeyboardInterrupt::new_err(e.to_string()),
        Error::Integration { .. } => IntegrationError::new_err(e.to_string()),
        Error::DefectiveMode { .. } => PyValueError::new_err(e.to_string()),
        Error::OutOfMemory { .. } => pyo3::exceptions::PyMemoryError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Loads numpy's C API and rust-numpy's borrow-checking capsule. Each is loaded once per
/// process at its first use, and a load that fails (a Ctrl-C pending at that moment makes the
/// import it runs raise) is a panic in rust-numpy; loading both at import keeps every later
/// call from being the first.
fn load_numpy_api(py: Python<'_>) -> PyResult<()> {
    use numpy::{PyArray1, PyArrayMethods};
    let probe = PyArray1::<f64>::zeros(py, 1, false);
    drop(probe.try_readwrite()?);
    Ok(())
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    load_numpy_api(m.py())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("IntegrationError", m.py().get_type::<IntegrationError>())?;
    m.add_class::<models::PyModel>()?;
    m.add_class::<models::PyAerofoil>()?;
    m.add_class::<models::PyHopf>()?;
    m.add_class::<wing::PyWing>()?;
    m.add_class::<models::PyEigen>()?;
    m.add_class::<rom::PyRom>()?;
    m.add_class::<rom::PyFdOptions>()?;
    m.add_class::<check::PyRomCheck>()?;
    m.add_class::<check::PyRankedModes>()?;
    m.add_class::<models::PyFlutter>()?;
    m.add_class::<solution::PySolution>()?;
    m.add_class::<lco::PyAmplitude>()?;
    m.add_class::<lco::PyBranch>()?;
    m.add_function(wrap_pyfunction!(models::_model_from_spec, m)?)?;
    m.add_function(wrap_pyfunction!(solution::_solution, m)?)?;
    m.add_function(wrap_pyfunction!(wing::_wing_from_params, m)?)?;
    m.add_function(wrap_pyfunction!(rom::_fd_evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(check::_residuals, m)?)?;
    m.add_function(wrap_pyfunction!(check::rank_modes, m)?)?;
    m.add_function(wrap_pyfunction!(check::harmonic_balance, m)?)?;
    m.add_function(wrap_pyfunction!(lco::lco_amplitude, m)?)?;
    m.add_function(wrap_pyfunction!(cases::_simulate_many, m)?)?;
    m.add_class::<forms::PyTaylorForms>()?;
    m.add_function(wrap_pyfunction!(forms::taylor_forms, m)?)?;
    m.add_function(wrap_pyfunction!(rom::_rom_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(lco::stable_branch, m)?)?;
    m.add_function(wrap_pyfunction!(lco::critical_alpha0, m)?)?;
    m.add_function(wrap_pyfunction!(lco::critical_disturbance, m)?)?;
    m.add_function(wrap_pyfunction!(lco::unstable_branch, m)?)?;
    m.add_class::<normal_form::PyNormalForm>()?;
    m.add_function(wrap_pyfunction!(normal_form::hopf_normal_form, m)?)?;
    m.add_class::<orbit::PyOrbitBranch>()?;
    m.add_class::<boundary::PyFlutterBoundary>()?;
    m.add_function(wrap_pyfunction!(boundary::_flutter_boundary, m)?)?;
    m.add_function(wrap_pyfunction!(orbit::continue_orbits, m)?)?;
    m.add_function(wrap_pyfunction!(orbit::cycle_fold, m)?)?;
    gust::register(m)?;
    Ok(())
}
