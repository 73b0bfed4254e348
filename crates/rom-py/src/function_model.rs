//! A full-order model written in Python: rom-core's `Residual` calling back into a Python
//! function. Only the calls and the checks of what the function returns live here; every
//! numerical method stays in rom-core.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::faer::Mat;
use rom_core::model::Output;
use rom_core::{Error, Residual, Result, Theta};

/// A Python exception raised inside a model's function, carried through rom-core so that
/// the caller sees the user's own exception.
#[derive(Debug)]
pub struct PyCallbackError(pub PyErr);

impl std::fmt::Display for PyCallbackError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for PyCallbackError {}

fn callback(e: PyErr) -> Error {
    Error::from_model(PyCallbackError(e))
}

fn bad_output(what: &str, msg: String) -> Error {
    callback(PyValueError::new_err(format!("{what}: {msg}")))
}

/// The Python callables and the description of a model defined by functions.
pub struct FunctionModel {
    pub residual: Py<PyAny>,
    pub n: usize,
    pub state_names: Vec<String>,
    pub outputs: Vec<Output>,
    pub parameter: String,
    pub positive: bool,
    pub jacobian: Option<Py<PyAny>>,
    pub gust_input: Option<Py<PyAny>>,
    pub vectorized: bool,
    pub name: String,
}

/// `value` as a C-contiguous float64 array, or a ValueError naming `what`: the function's
/// result must be real (integer or floating dtype) and of exactly `shape`. With
/// `transpose` its axes are reversed first, so that a column-major result (as numpy makes
/// from the transposed batch it was given) needs no copy.
fn real_array<'py>(
    py: Python<'py>,
    what: &str,
    value: Bound<'py, PyAny>,
    shape: &[usize],
    transpose: bool,
) -> Result<Bound<'py, numpy::PyArrayDyn<f64>>> {
    let np = py.import("numpy").map_err(callback)?;
    let arr = np.call_method1("asarray", (value,)).map_err(callback)?;
    let kind: String = arr
        .getattr("dtype")
        .and_then(|d| d.getattr("kind"))
        .and_then(|k| k.extract())
        .map_err(callback)?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let dtype = arr.getattr("dtype").map_or("?".into(), |d| d.to_string());
        return Err(bad_output(
            what,
            format!("returned an array of dtype {dtype}; it must be real (float)"),
        ));
    }
    let got: Vec<usize> = arr
        .getattr("shape")
        .and_then(|s| s.extract())
        .map_err(callback)?;
    if got != shape {
        return Err(bad_output(
            what,
            format!("returned an array of shape {got:?}, expected {shape:?}"),
        ));
    }
    let arr = if transpose {
        arr.getattr("T").map_err(callback)?
    } else {
        arr
    };
    let arr = np
        .call_method1("ascontiguousarray", (arr, "float64"))
        .map_err(callback)?;
    arr.cast_into::<numpy::PyArrayDyn<f64>>()
        .map_err(|e| callback(e.into()))
}

/// Copies a contiguous array's data into `out` (of the same length).
fn copy_into(arr: &Bound<'_, numpy::PyArrayDyn<f64>>, out: &mut [f64]) -> Result<()> {
    let r = arr.readonly();
    out.copy_from_slice(r.as_slice().map_err(|e| callback(e.into()))?);
    Ok(())
}

/// A contiguous array's data as a vector.
fn to_vec(arr: &Bound<'_, numpy::PyArrayDyn<f64>>) -> Result<Vec<f64>> {
    let r = arr.readonly();
    Ok(r.as_slice().map_err(|e| callback(e.into()))?.to_vec())
}

impl Residual for FunctionModel {
    fn dim(&self) -> usize {
        self.n
    }

    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    fn description(&self) -> String {
        format!("Model.from_function({}, n={})", self.name, self.n)
    }

    fn parameter_name(&self) -> String {
        self.parameter.clone()
    }

    fn outputs(&self) -> Vec<Output> {
        self.outputs.clone()
    }

    fn positive_u(&self) -> bool {
        self.positive
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        if self.vectorized {
            return self.residual_batch(w, &[theta], out);
        }
        Python::attach(|py| {
            let r = self
                .residual
                .call1(py, (PyArray1::from_slice(py, w), theta.u, theta.wg))
                .map_err(callback)?;
            copy_into(
                &real_array(py, "residual", r.into_bound(py), &[self.n], false)?,
                out,
            )
        })
    }

    /// Vectorised: one call with W (n, k), u (k,), wg (k,) returning (n, k).
    fn residual_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        let (n, k) = (self.n, theta.len());
        if !self.vectorized {
            for (i, th) in theta.iter().enumerate() {
                self.residual(&w[i * n..(i + 1) * n], *th, &mut out[i * n..(i + 1) * n])
                    .map_err(|e| e.at_evaluation(i))?;
            }
            return Ok(());
        }
        Python::attach(|py| {
            // Point-major (k, n) data seen as its transpose, (n, k).
            let wk = PyArray1::from_slice(py, w)
                .reshape([k, n])
                .map_err(callback)?;
            let wt = wk.transpose().map_err(callback)?;
            let us = PyArray1::from_iter(py, theta.iter().map(|t| t.u));
            let wgs = PyArray1::from_iter(py, theta.iter().map(|t| t.wg));
            let r = self.residual.call1(py, (wt, us, wgs)).map_err(callback)?;
            // (n, k) seen as its transpose (k, n): point-major, as `out`.
            copy_into(
                &real_array(py, "residual", r.into_bound(py), &[n, k], true)?,
                out,
            )
        })
    }

    fn jacobian(&self, u: f64) -> Result<Option<Mat<f64>>> {
        let Some(f) = &self.jacobian else {
            return Ok(None);
        };
        Python::attach(|py| {
            let a = f.call1(py, (u,)).map_err(callback)?;
            let a = to_vec(&real_array(
                py,
                "jacobian",
                a.into_bound(py),
                &[self.n, self.n],
                false,
            )?)?;
            Ok(Some(Mat::from_fn(self.n, self.n, |i, j| a[i * self.n + j])))
        })
    }

    fn gust_input(&self, u: f64) -> Result<Option<Vec<f64>>> {
        let Some(f) = &self.gust_input else {
            return Ok(None);
        };
        Python::attach(|py| {
            let b = if f.bind(py).is_callable() {
                f.call1(py, (u,)).map_err(callback)?
            } else {
                f.clone_ref(py)
            };
            Ok(Some(to_vec(&real_array(
                py,
                "gust_input",
                b.into_bound(py),
                &[self.n],
                false,
            )?)?))
        })
    }
}

/// Checks a user's `outputs` mapping {name: weights (n,)} against the state names.
pub fn outputs(
    names: &[String],
    outputs: Option<&Bound<'_, pyo3::types::PyDict>>,
) -> PyResult<Vec<Output>> {
    let n = names.len();
    let Some(d) = outputs else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let name: String = k
            .extract()
            .map_err(|_| PyValueError::new_err("outputs: keys must be names (str)"))?;
        if names.contains(&name) {
            return Err(PyValueError::new_err(format!(
                "outputs: `{name}` is already a state name"
            )));
        }
        let w = crate::convert::vector(&format!("outputs[{name:?}]"), &v, Some(n))?;
        out.push(Output {
            name,
            weights: w
                .iter()
                .enumerate()
                .filter(|(_, c)| **c != 0.0)
                .map(|(i, &c)| (i, c))
                .collect(),
        });
    }
    Ok(out)
}
