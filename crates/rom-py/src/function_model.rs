//! A full-order model written in Python: rom-core's `Residual` calling back into a Python
//! function. Only the calls and the checks of what the function returns live here; every
//! numerical method stays in rom-core.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use rom_core::faer::Mat;
use rom_core::model::{LinearPart, MassMatrix, Output};
use rom_core::model::{Pattern, CENTRAL_STEP};
use rom_core::{Error, Residual, Result, Theta};
use std::sync::Arc;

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

/// A Python exception from a user's callable as a model error. One that is not an
/// `Exception` (`KeyboardInterrupt`, `SystemExit`) aborts the whole computation, so that a
/// batch of runs passes it on instead of recording it as one run's failure.
pub(crate) fn callback(e: PyErr) -> Error {
    let fatal = Python::attach(|py| !e.is_instance_of::<PyException>(py));
    if fatal {
        Error::aborting(PyCallbackError(e))
    } else {
        Error::from_model(PyCallbackError(e))
    }
}

fn bad_output(what: &str, msg: String) -> Error {
    callback(PyValueError::new_err(format!("{what}: {msg}")))
}

/// The Python callables and the description of a model defined by functions.
pub struct FunctionModel {
    pub residual: Py<PyAny>,
    pub n: usize,
    /// The names given, or None for the defaults w0 … w{n−1} (made only when asked for:
    /// nothing of size n is allocated before the model is used).
    pub state_names: Option<Vec<String>>,
    pub outputs: Vec<Output>,
    pub parameter: String,
    pub positive: bool,
    /// ∂R/∂W at the equilibrium (∂F/∂W = Â for a model with a mass matrix), dense or
    /// scipy.sparse.
    pub jacobian: Option<Py<PyAny>>,
    /// Where ∂R/∂W (Â) may be nonzero: the sparse Jacobian by coloured differences.
    pub pattern: Option<Arc<Pattern>>,
    /// jvp(w, u, v) -> ∂R/∂W(w)·v (∂F/∂W·v with a mass matrix).
    pub jvp: Option<Py<PyAny>>,
    /// E of a model given as E Ẇ = F(W, Θ): `residual` is then F, and R = E⁻¹F.
    pub mass: Option<MassMatrix>,
    /// The parameter interval searched by default.
    pub u_range: Option<(f64, f64)>,
    pub gust_input: Option<Py<PyAny>>,
    pub vectorized: bool,
    pub name: String,
    /// Whether a given `jacobian` is still to be checked against the residual (once).
    pub check_jacobian: std::sync::atomic::AtomicBool,
    /// The sparsity analysis of the linear part, kept between analyses.
    pub analysis: rom_core::linalg::shift_invert::AnalysisCache,
}

/// How far a given Jacobian may be from the residual's central differences, relative.
const JACOBIAN_TOL: f64 = 1e-6;

/// `value` as a C-contiguous float64 array, or a ValueError naming `what`: the function's
/// result must be real and of exactly `shape`, and floating-point for a residual or a
/// Jacobian-vector product (an integer result cannot carry the small changes that
/// differences measure; a matrix or input vector may be integer). With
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
    let floats_only = matches!(what, "residual" | "jvp");
    if !(kind == "f" || (!floats_only && matches!(kind.as_str(), "i" | "u"))) {
        let dtype = arr.getattr("dtype").map_or("?".into(), |d| d.to_string());
        let why = if matches!(kind.as_str(), "i" | "u") {
            "it must be floating-point: an integer result cannot carry the small changes \
             that lcorom differences"
        } else {
            "it must be real (float)"
        };
        return Err(bad_output(
            what,
            format!("returned an array of dtype {dtype}; {why}"),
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

impl FunctionModel {
    /// The function given as `residual` at one point (R, or F with a mass matrix).
    fn call(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        if self.vectorized {
            return self.call_batch(w, &[theta], out);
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

    /// The function at k points (point-major); vectorised: one call with W (n, k),
    /// u (k,), wg (k,) returning (n, k).
    fn call_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        let (n, k) = (self.n, theta.len());
        if !self.vectorized {
            for (i, th) in theta.iter().enumerate() {
                self.call(&w[i * n..(i + 1) * n], *th, &mut out[i * n..(i + 1) * n])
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

    /// R = E⁻¹F in place for a model with a mass matrix (k points, point-major).
    fn solve_mass(&self, out: &mut [f64]) -> Result<()> {
        match &self.mass {
            Some(m) => m.solve(out),
            None => Ok(()),
        }
    }

    /// Compares a given Jacobian J (of the function as given: R, or F with a mass matrix)
    /// with central differences of that function at W = 0 along two probe states of
    /// signs ±1 (4 evaluations, one batch): ‖Jv − (f(hv) − f(−hv))/2h‖∞ ≤ 1e-6·(‖Jv‖∞ +
    /// ‖difference‖∞), else an error naming `jacobian`.
    fn compare_jacobian(&self, a: &LinearPart, u: f64) -> Result<()> {
        let n = self.n;
        let h = CENTRAL_STEP;
        let probes: [Vec<f64>; 2] = [
            (0..n)
                .map(|i| if (i * 7 + 3) % 5 < 2 { -1.0 } else { 1.0 })
                .collect(),
            (0..n)
                .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
                .collect(),
        ];
        let mut w = vec![0.0; 4 * n];
        for (p, v) in probes.iter().enumerate() {
            for i in 0..n {
                w[(2 * p) * n + i] = h * v[i];
                w[(2 * p + 1) * n + i] = -h * v[i];
            }
        }
        let mut out = vec![0.0; 4 * n];
        self.call_batch(&w, &[Theta::at(u); 4], &mut out)?;
        rom_core::model::check_residual_finite(&out, n, 0)?;
        let inf = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (p, v) in probes.iter().enumerate() {
            let jv: Vec<f64> = match a {
                LinearPart::Dense(d) => (0..n)
                    .map(|i| (0..n).map(|j| d[(i, j)] * v[j]).sum())
                    .collect(),
                LinearPart::Sparse(s) => {
                    let mut y = vec![0.0; n];
                    for (j, vj) in v.iter().enumerate() {
                        for q in s.symbolic().col_range(j) {
                            y[s.symbolic().row_idx()[q]] += s.val()[q] * vj;
                        }
                    }
                    y
                }
                _ => return Ok(()),
            };
            let fd: Vec<f64> = (0..n)
                .map(|i| (out[(2 * p) * n + i] - out[(2 * p + 1) * n + i]) / (2.0 * h))
                .collect();
            let diff: Vec<f64> = jv.iter().zip(&fd).map(|(a, b)| a - b).collect();
            let scale = inf(&jv) + inf(&fd);
            if inf(&diff) > JACOBIAN_TOL * scale {
                let i = (0..n)
                    .max_by(|&x, &y| diff[x].abs().total_cmp(&diff[y].abs()))
                    .unwrap_or(0);
                return Err(bad_output(
                    "jacobian",
                    format!(
                        "does not match the residual at u = {u}: along a probe state of signs \
                         ±1, row {i} of J·v is {:.6e} and the residual's central difference \
                         {:.6e} ({:.1e} of the scale, allowed {JACOBIAN_TOL:.0e}); give the \
                         Jacobian of the residual as passed (of F with a mass matrix), or \
                         check_jacobian=False",
                        jv[i],
                        fd[i],
                        inf(&diff) / scale
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The function given as `jacobian(u)`: a dense array or a scipy.sparse matrix, checked
    /// for shape and finiteness.
    fn user_jacobian(&self, f: &Py<PyAny>, u: f64) -> Result<LinearPart> {
        let n = self.n;
        Python::attach(|py| {
            let a = f.call1(py, (u,)).map_err(callback)?.into_bound(py);
            // A scipy.sparse matrix (scipy itself is optional: a dense array needs none).
            let sparse =
                a.hasattr("tocoo").map_err(callback)? && a.hasattr("nnz").map_err(callback)?;
            if sparse {
                return crate::convert::sparse_matrix(py, "jacobian", &a, n)
                    .map(LinearPart::Sparse)
                    .map_err(|e| bad_output("jacobian", format!("at u = {u}: {e}")));
            }
            let a = to_vec(&real_array(py, "jacobian", a, &[n, n], false)?)?;
            if let Some(p) = a.iter().position(|x| !x.is_finite()) {
                return Err(bad_output(
                    "jacobian",
                    format!("entry ({}, {}) is {} at u = {u}", p / n, p % n, a[p]),
                ));
            }
            Ok(LinearPart::Dense(Mat::from_fn(n, n, |i, j| a[i * n + j])))
        })
    }
}

/// The trait's default Jacobian-vector product, for a model without `jvp=`.
fn jvp_default(
    m: &FunctionModel,
    w: &[f64],
    theta: Theta,
    v: &[f64],
    out: &mut [f64],
) -> Result<()> {
    struct Plain<'a>(&'a FunctionModel);
    impl Residual for Plain<'_> {
        fn dim(&self) -> usize {
            self.0.n
        }
        fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
            self.0.residual(w, theta, out)
        }
    }
    Plain(m).jvp(w, theta, v, out)
}

impl Residual for FunctionModel {
    fn dim(&self) -> usize {
        self.n
    }

    fn state_names(&self) -> Vec<String> {
        self.state_names
            .clone()
            .unwrap_or_else(|| (0..self.n).map(|i| format!("w{i}")).collect())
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
        self.call(w, theta, out)?;
        self.solve_mass(out)
    }

    fn residual_batch(&self, w: &[f64], theta: &[Theta], out: &mut [f64]) -> Result<()> {
        self.call_batch(w, theta, out)?;
        self.solve_mass(out)
    }

    /// With `jvp=`, one call of it per unit vector; else the central differences in one
    /// batched (for `vectorized=True`, one) call of the residual.
    fn jacobian_at(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        if self.jvp.is_none() {
            return rom_core::model::difference_jacobian_at(self, w, theta, out);
        }
        let mut e = vec![0.0; self.n];
        for (j, col) in out.chunks_exact_mut(self.n).enumerate() {
            e[j] = 1.0;
            self.jvp(w, theta, &e, col)?;
            e[j] = 0.0;
        }
        Ok(())
    }

    fn jvp(&self, w: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        let Some(f) = &self.jvp else {
            return jvp_default(self, w, theta, v, out);
        };
        Python::attach(|py| {
            let r = f
                .call1(
                    py,
                    (
                        PyArray1::from_slice(py, w),
                        theta.u,
                        PyArray1::from_slice(py, v),
                    ),
                )
                .map_err(callback)?;
            copy_into(
                &real_array(py, "jvp", r.into_bound(py), &[self.n], false)?,
                out,
            )
        })?;
        if let Some(i) = out.iter().position(|x| !x.is_finite()) {
            return Err(bad_output(
                "jvp",
                format!("returned {} in entry {i} at u = {}", out[i], theta.u),
            ));
        }
        self.solve_mass(out)
    }

    fn flutter_range(&self) -> (f64, f64) {
        self.u_range.unwrap_or((0.5, 20.0))
    }

    fn analysis_cache(&self) -> Option<rom_core::linalg::shift_invert::AnalysisCache> {
        Some(self.analysis.clone())
    }

    fn linear_part(&self, u: f64) -> Result<LinearPart> {
        let given = match &self.jacobian {
            Some(f) => {
                let a = self.user_jacobian(f, u)?;
                if self
                    .check_jacobian
                    .swap(false, std::sync::atomic::Ordering::Relaxed)
                {
                    self.compare_jacobian(&a, u)?;
                }
                Some(a)
            }
            None => None,
        };
        let Some(mass) = &self.mass else {
            return Ok(match (given, &self.pattern) {
                (Some(a), _) => a,
                (None, Some(p)) => LinearPart::Pattern(p.clone()),
                (None, None) => LinearPart::Unknown,
            });
        };
        // Â = ∂F/∂W: given, or by coloured (for a small model without a pattern, dense)
        // differences of F.
        let a = match given {
            Some(LinearPart::Sparse(a)) => a,
            Some(LinearPart::Dense(d)) => rom_core::linalg::jacobian::sparse_from_dense(&d),
            Some(_) => unreachable!("user_jacobian gives a dense or sparse matrix"),
            None => {
                let dense;
                let p = match &self.pattern {
                    Some(p) => &**p,
                    None if self.n > rom_core::linalg::jacobian::DENSE_FD_MAX_DIM => {
                        return Err(rom_core::linalg::jacobian::too_large_for_dense(self.n));
                    }
                    None => {
                        dense = Pattern::dense(self.n);
                        &dense
                    }
                };
                p.jacobian(
                    &vec![0.0; self.n],
                    Theta::at(u),
                    CENTRAL_STEP,
                    &mut |w, th, out| self.call_batch(w, th, out),
                )?
            }
        };
        Ok(LinearPart::Descriptor(mass.matrix().clone(), a))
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
            let b = to_vec(&real_array(
                py,
                "gust_input",
                b.into_bound(py),
                &[self.n],
                false,
            )?)?;
            if let Some(i) = b.iter().position(|x| !x.is_finite()) {
                return Err(bad_output(
                    "gust_input",
                    format!("entry {i} is {} at u = {u}", b[i]),
                ));
            }
            Ok(Some(b))
        })
    }
}

/// Whether `name` is one of the default state names w0 … w{n−1}.
fn is_default_name(name: &str, n: usize) -> bool {
    name.strip_prefix('w')
        .and_then(|d| d.parse::<usize>().ok())
        .is_some_and(|i| i < n && format!("w{i}") == name)
}

/// Checks a user's `outputs` mapping {name: weights (n,)} against the state names (the
/// given ones, or the defaults of `n` states).
pub fn outputs(
    names: Option<&[String]>,
    n: usize,
    outputs: Option<&Bound<'_, pyo3::types::PyDict>>,
) -> PyResult<Vec<Output>> {
    let Some(d) = outputs else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let name: String = k
            .extract()
            .map_err(|_| PyValueError::new_err("outputs: keys must be names (str)"))?;
        let clash = match names {
            Some(names) => names.contains(&name),
            None => is_default_name(&name, n),
        };
        if clash {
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
