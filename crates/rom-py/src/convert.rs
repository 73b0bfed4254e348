//! numpy ↔ Rust conversions with argument checking.

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A 1-D float array argument as a vector, checked for length (when given) and finiteness.
pub fn vector(name: &str, a: &Bound<'_, PyAny>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let arr: PyArrayLike1<f64, AllowTypeChange> = a
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name}: must be a 1-D array of floats")))?;
    let v = arr.as_array().to_vec();
    if let Some(n) = len {
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name}: must have length {n}, got {}",
                v.len()
            )));
        }
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: must be finite, entry {i} is {}",
            v[i]
        )));
    }
    Ok(v)
}

/// A float argument that must be finite.
pub fn scalar(name: &str, x: f64) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(PyValueError::new_err(format!(
            "{name}: must be finite, got {x}"
        )))
    }
}

/// A row-major faer matrix as a 2-D numpy array.
pub fn matrix<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    f: impl Fn(usize, usize) -> T,
) -> Bound<'py, PyArray2<T>> {
    let mut data = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        data.extend((0..cols).map(|j| f(i, j)));
    }
    PyArray1::from_vec(py, data)
        .reshape([rows, cols])
        .expect("rows * cols elements")
}
