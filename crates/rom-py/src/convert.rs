//! numpy ↔ Rust conversions with argument checking.

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;

/// A 1-D float array argument as a vector, checked for length (when given) and finiteness.
pub fn vector(name: &str, a: &Bound<'_, PyAny>, len: Option<usize>) -> PyResult<Vec<f64>> {
    real(name, a)?;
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

/// A state argument of shape (n,), or (n, k) for k points as `Model.from_function(...,
/// vectorized=True)` passes them: the points one after another, their number k and whether
/// the argument was 2-D; checked for shape and finiteness.
pub fn states(name: &str, a: &Bound<'_, PyAny>, n: usize) -> PyResult<(Vec<f64>, usize, bool)> {
    real(name, a)?;
    let numpy = a.py().import("numpy")?;
    let arr = numpy
        .call_method1("asarray", (a, "float64"))
        .map_err(|_| PyValueError::new_err(format!("{name}: must be an array of floats")))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let (k, two_d) = match shape[..] {
        [len] if len == n => (1, false),
        [rows, k] if rows == n => (k, true),
        _ => {
            return Err(PyValueError::new_err(format!(
                "{name}: must have shape ({n},) or ({n}, k), got {shape:?}"
            )))
        }
    };
    // Column after column: the points one after another.
    let v = vector(name, &arr.getattr("T")?.call_method0("ravel")?, Some(n * k))?;
    Ok((v, k, two_d))
}

/// A number, or one per point (shape (k,)), as k finite values.
pub fn per_point(name: &str, a: &Bound<'_, PyAny>, k: usize) -> PyResult<Vec<f64>> {
    match a.extract::<f64>() {
        Ok(x) => Ok(vec![scalar(name, x)?; k]),
        Err(_) => vector(name, a, Some(k)),
    }
}

/// `Ok` unless `a` holds complex values, which a cast to float would silently drop the
/// imaginary part of (numpy only warns).
pub fn real(name: &str, a: &Bound<'_, PyAny>) -> PyResult<()> {
    let numpy = a.py().import("numpy")?;
    if numpy.call_method1("iscomplexobj", (a,))?.is_truthy()? {
        return Err(PyValueError::new_err(format!(
            "{name}: must be real, got complex values"
        )));
    }
    Ok(())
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

/// `value` (a scipy.sparse matrix or anything `scipy.sparse.csc_array` accepts) as an
/// n × n sparse matrix of its nonzero entries; a ValueError naming `name` if it is not
/// n × n, not real or not finite.
pub fn sparse_matrix(
    py: Python<'_>,
    name: &str,
    value: &Bound<'_, PyAny>,
    n: usize,
) -> PyResult<rom_core::faer::sparse::SparseColMat<usize, f64>> {
    use rom_core::faer::sparse::{SparseColMat, Triplet};
    let sp = py.import("scipy.sparse")?;
    let np = py.import("numpy")?;
    let coo = sp
        .call_method1("coo_array", (value,))
        .map_err(|e| PyValueError::new_err(format!("{name}: not a matrix ({e})")))?;
    let shape: (usize, usize) = coo.getattr("shape")?.extract()?;
    if shape != (n, n) {
        return Err(PyValueError::new_err(format!(
            "{name}: must be {n} × {n}, got {} × {}",
            shape.0, shape.1
        )));
    }
    let kind: String = coo.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u" | "b") {
        return Err(PyValueError::new_err(format!(
            "{name}: must be real, got dtype {}",
            coo.getattr("dtype")?
        )));
    }
    let index = |a: Bound<'_, PyAny>| -> PyResult<Vec<usize>> {
        np.call_method1("asarray", (a, "int64"))?
            .extract::<numpy::PyReadonlyArray1<i64>>()
            .map(|r| r.as_array().iter().map(|&x| x as usize).collect())
    };
    let rows = index(coo.getattr("row")?)?;
    let cols = index(coo.getattr("col")?)?;
    let data: Vec<f64> = np
        .call_method1("asarray", (coo.getattr("data")?, "float64"))?
        .extract::<numpy::PyReadonlyArray1<f64>>()?
        .as_array()
        .to_vec();
    if let Some(p) = data.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: entry ({}, {}) is {}",
            rows[p], cols[p], data[p]
        )));
    }
    let t: Vec<Triplet<usize, usize, f64>> = rows
        .iter()
        .zip(&cols)
        .zip(&data)
        .filter(|(_, v)| **v != 0.0)
        .map(|((&i, &j), &v)| Triplet::new(i, j, v))
        .collect();
    SparseColMat::try_new_from_triplets(n, n, &t)
        .map_err(|e| PyValueError::new_err(format!("{name}: {e:?}")))
}

/// A sparse matrix as a `scipy.sparse.csc_array`.
pub fn to_scipy<'py>(
    py: Python<'py>,
    a: &rom_core::faer::sparse::SparseColMat<usize, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = a.symbolic();
    let indptr = PyArray1::from_iter(py, s.col_ptr().iter().map(|&p| p as i64));
    let indices = PyArray1::from_iter(py, s.row_idx().iter().map(|&i| i as i64));
    let data = PyArray1::from_slice(py, a.val());
    py.import("scipy.sparse")?.call_method(
        "csc_array",
        ((data, indices, indptr),),
        Some(&[("shape", (a.nrows(), a.ncols()))].into_py_dict(py)?),
    )
}

/// An integer argument with a literal default (`from_py_with`): a bool is a TypeError (pyo3
/// names the argument), True not being a size or an order; an integer beyond i64 saturates,
/// so that the argument's range check names it with a ValueError instead of the conversion
/// raising OverflowError.
pub fn int_arg(value: &Bound<'_, PyAny>) -> PyResult<i64> {
    if value.is_instance_of::<pyo3::types::PyBool>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "must be an integer, not a bool ({value})"
        )));
    }
    match value.extract::<i64>() {
        Ok(v) => Ok(v),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(value.py()) => {
            Ok(if value.lt(0)? { i64::MIN } else { i64::MAX })
        }
        Err(e) => Err(e),
    }
}

/// The most states a model may declare (one state vector would take 2 PiB).
pub const MAX_STATES: usize = 1 << 48;

/// `Ok` when the names of `n` states fit in memory, else a MemoryError: a model may declare
/// more states than the machine can hold, and its default names w0 … w{n−1} are made only
/// when first asked for (a failed allocation there would abort the interpreter).
pub fn names_fit(n: usize) -> PyResult<()> {
    // A String and about 16 bytes of text per name.
    let bytes = n.checked_mul(std::mem::size_of::<String>() + 16);
    let mut probe: Vec<u8> = Vec::new();
    match bytes.map(|b| probe.try_reserve_exact(b)) {
        Some(Ok(())) => Ok(()),
        _ => Err(pyo3::exceptions::PyMemoryError::new_err(format!(
            "the names of the model's {n} states do not fit in memory"
        ))),
    }
}

/// An optional [`int_arg`] (`from_py_with` on an argument whose default is None).
pub fn opt_int_arg(value: &Bound<'_, PyAny>) -> PyResult<Option<i64>> {
    if value.is_none() {
        return Ok(None);
    }
    int_arg(value).map(Some)
}

/// An [`int_arg`] as a size for an options value whose check names the argument: a
/// negative value becomes 0, which every such check refuses.
pub fn size(value: i64) -> usize {
    usize::try_from(value).unwrap_or(0)
}

/// A count argument (a size, a number of pairs): a Python integer of at least `min`, not a
/// bool (True is not a size); a ValueError naming `name` otherwise.
pub fn count(name: &str, value: &Bound<'_, PyAny>, min: usize) -> PyResult<usize> {
    if value.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyValueError::new_err(format!(
            "{name}: must be an integer, not a bool ({value})"
        )));
    }
    let v: i128 = value.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "{name}: must be an integer, got {}",
            value
                .get_type()
                .name()
                .map_or("?".into(), |n| n.to_string())
        ))
    })?;
    if v < min as i128 || v > usize::MAX as i128 {
        return Err(PyValueError::new_err(format!(
            "{name}: must be an integer of at least {min}, got {v}"
        )));
    }
    Ok(v as usize)
}
