//! The Taylor forms of a model's residual on a real subspace (`lcorom.taylor_forms`).

use crate::models::PyModel;
use crate::py_err;
use num_complex::Complex64 as C64;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::rom::tensor::{self, FdOptions, TaylorCoefficients};

/// Taylor coefficients of R(B x, ū) about (0, ū₀) on the span of the basis B (n, q):
/// ∂ʲ_ū R(Bx) = Σ_k Σ_β a^(j)_β x^β over sorted multi-indices β of degree k ≤ `order`,
/// j ≤ `param_order`. `coef(j, k)` are these vectors (terms, n); `form(k, j, *x)` the
/// symmetric k-linear form T_k(Bx₁, …, Bx_k) (the k-th state derivative of ∂ʲ_ū R, so that
/// T_k(Bx, …, Bx) = k! Σ_β a_β x^β).
#[pyclass(name = "TaylorForms", module = "lcorom._core", frozen)]
pub struct PyTaylorForms {
    tc: TaylorCoefficients,
    /// The finite-difference error estimate per (j, k) block, when asked for.
    error: Option<Vec<Vec<f64>>>,
}

#[pymethods]
impl PyTaylorForms {
    /// Number of basis vectors q.
    #[getter]
    fn q(&self) -> usize {
        self.tc.q
    }
    /// Highest state order K.
    #[getter]
    fn order(&self) -> usize {
        self.tc.order
    }
    /// Highest ū-derivative p.
    #[getter]
    fn param_order(&self) -> usize {
        self.tc.param_order
    }
    /// Residual evaluations spent (0 for the analytic forms).
    #[getter]
    fn residual_evals(&self) -> usize {
        self.tc.residual_evals
    }

    /// The state step of a finite-difference computation, after any halvings of its step
    /// check (None for analytic forms).
    #[getter]
    fn fd_step(&self) -> Option<f64> {
        self.tc.state_step
    }
    /// With `method="fd"` and `fd_error=True`: the estimated error, shape (p+1, K+1), of
    /// each block (j, k), max |a(h) − a(2h)|; otherwise None.
    #[getter]
    fn error<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.error
            .as_ref()
            .map(|e| crate::convert::matrix(py, e.len(), e[0].len(), |j, k| e[j][k]))
    }

    /// The sorted multi-indices β (r₁ ≤ … ≤ r_k) of degree `k`, shape (terms, k), in the
    /// order of the rows of `coef(j, k)`.
    fn indices<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray2<i64>>> {
        self.check_k(k)?;
        let idx = tensor::multi_indices(self.tc.q, k);
        Ok(crate::convert::matrix(py, idx.len(), k, |b, r| {
            idx[b][r] as i64
        }))
    }

    /// The coefficients a^(j)_β of ∂ʲ_ū R(Bx) = Σ_β a^(j)_β x^β, shape (terms, n), rows as
    /// `indices(k)`: Taylor coefficients in the state, the j-th ū-derivative itself in ū
    /// (not divided by j!).
    fn coef<'py>(
        &self,
        py: Python<'py>,
        j: usize,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.check_j(j)?;
        self.check_k(k)?;
        let terms = tensor::multi_indices(self.tc.q, k).len();
        let n = self.tc.len;
        Ok(crate::convert::matrix(py, terms, n, |b, i| {
            self.tc.get(j, k, b)[i]
        }))
    }

    /// T_k(B x₁, …, B x_k) with `j` ū-derivatives, shape (n,) complex; each x_i (q,) in
    /// basis coordinates (real or complex).
    #[pyo3(signature = (k, j, *x))]
    fn form<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        j: usize,
        x: Vec<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<C64>>> {
        self.check_j(j)?;
        self.check_k(k)?;
        if x.len() != k {
            return Err(PyValueError::new_err(format!(
                "x: T_{k} takes {k} arguments, got {}",
                x.len()
            )));
        }
        let args: Vec<Vec<C64>> = x
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let v: Vec<C64> = a
                    .extract::<numpy::PyArrayLike1<C64, numpy::AllowTypeChange>>()
                    .map_err(|_| {
                        PyValueError::new_err(format!("x[{i}]: must be a 1-D array of numbers"))
                    })?
                    .as_array()
                    .to_vec();
                if v.len() != self.tc.q {
                    return Err(PyValueError::new_err(format!(
                        "x[{i}]: must have length q = {}, got {}",
                        self.tc.q,
                        v.len()
                    )));
                }
                if v.iter().any(|z| !z.is_finite()) {
                    return Err(PyValueError::new_err(format!("x[{i}]: must be finite")));
                }
                Ok(v)
            })
            .collect::<PyResult<_>>()?;
        let refs: Vec<&[C64]> = args.iter().map(|a| a.as_slice()).collect();
        Ok(PyArray1::from_vec(py, self.tc.form(j, k, &refs)))
    }

    fn __repr__(&self) -> String {
        format!(
            "TaylorForms(q={}, n={}, order={}, param_order={}, residual_evals={})",
            self.tc.q, self.tc.len, self.tc.order, self.tc.param_order, self.tc.residual_evals
        )
    }
}

impl PyTaylorForms {
    fn check_k(&self, k: usize) -> PyResult<()> {
        if k > self.tc.order {
            return Err(PyValueError::new_err(format!(
                "k: must be in 0..={}, got {k}",
                self.tc.order
            )));
        }
        Ok(())
    }
    fn check_j(&self, j: usize) -> PyResult<()> {
        if j > self.tc.param_order {
            return Err(PyValueError::new_err(format!(
                "j: must be in 0..={}, got {j}",
                self.tc.param_order
            )));
        }
        Ok(())
    }
}

/// The Taylor forms of `model` about the equilibrium at ū = `u0` on the span of `basis`
/// (n, q) real, up to state order `order` ≤ 5 and ū-order `param_order` ≤ 3: from the
/// model's analytic forms (`method="analytic"`) or by central finite differences of the
/// residual only (`method="fd"`, steps `fd_step` along basis directions scaled to unit
/// max-norm, default 0.2, and `fd_param_step` relative to |ū₀| (to max(|ū₀|, 1) for a
/// parameter that need not be positive), default 0.003; `fd_error=True` adds an error
/// estimate from a second pass with doubled steps). A finite-difference computation
/// checks its step as `Rom.build` does (`fd_step_tolerance`, default 1e-3, `math.inf`
/// for no check) and halves it where the nonlinear terms found with half the step differ;
/// the step used is `.fd_step`.
#[pyfunction]
#[pyo3(signature = (model, u0, basis, order=5, param_order=3, method="analytic",
                    fd_step=None, fd_param_step=None, fd_error=false, fd_step_tolerance=None))]
#[allow(clippy::too_many_arguments)]
pub fn taylor_forms(
    py: Python<'_>,
    model: PyRef<'_, PyModel>,
    u0: f64,
    basis: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
    #[pyo3(from_py_with = crate::convert::int_arg)] param_order: i64,
    method: &str,
    fd_step: Option<f64>,
    fd_param_step: Option<f64>,
    fd_error: bool,
    fd_step_tolerance: Option<f64>,
) -> PyResult<PyTaylorForms> {
    let m = model.inner.clone();
    let n = m.dim();
    let u0 = m
        .check_u(crate::convert::scalar("u0", u0)?)
        .map_err(py_err)?;
    let b: PyReadonlyArray2<f64> = basis.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "basis: must be a real 2-D array of shape (n = {n}, q)"
        ))
    })?;
    let b = b.as_array();
    if b.nrows() != n || b.ncols() == 0 {
        return Err(PyValueError::new_err(format!(
            "basis: must have shape (n = {n}, q ≥ 1), got {:?}",
            b.shape()
        )));
    }
    let cols: Vec<Vec<f64>> = (0..b.ncols()).map(|r| b.column(r).to_vec()).collect();
    let (order, param_order) = (order.max(-1) as usize, param_order.max(-1) as usize);
    tensor::check_orders(order, param_order).map_err(py_err)?;
    let given = fd_step.is_some() || fd_param_step.is_some() || fd_error;
    if method == "analytic" && (given || fd_step_tolerance.is_some()) {
        return Err(PyValueError::new_err(
            "method: fd_step, fd_param_step, fd_error and fd_step_tolerance apply to \
             method=\"fd\"",
        ));
    }
    let mut steps = FdOptions::default();
    if let Some(h) = fd_step {
        steps.state = h;
    }
    if let Some(h) = fd_param_step {
        steps.param = h;
    }
    if let Some(t) = fd_step_tolerance {
        if !(t > 0.0) {
            return Err(PyValueError::new_err(format!(
                "fd_step_tolerance: must be positive (math.inf for no check), got {t}"
            )));
        }
        steps.step_tolerance = t;
    }
    let (tc, error) = match method {
        "analytic" => (
            crate::run::released(py, || tensor::analytic(&*m, &cols, u0, order, param_order))?,
            None,
        ),
        "fd" => crate::run::released(py, || {
            let tc = tensor::finite_difference(&*m, &cols, u0, order, param_order, steps)
                .map_err(crate::rom::rename_fd)?;
            if fd_error {
                let (e, extra) = tensor::finite_difference_error(&*m, &cols, u0, steps, &tc)
                    .map_err(crate::rom::rename_fd)?;
                let mut tc = tc;
                tc.residual_evals += extra;
                Ok((tc, Some(e)))
            } else {
                Ok((tc, None))
            }
        })?,
        other => {
            return Err(PyValueError::new_err(format!(
                "method: must be \"analytic\" or \"fd\", got {other:?}"
            )))
        }
    };
    Ok(PyTaylorForms { tc, error })
}
