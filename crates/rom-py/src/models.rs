//! The built-in full-order models.

use crate::convert::{matrix, scalar, vector};
use crate::gust::PyGust;
use crate::py_err;
use crate::run::interruptible;
use crate::solution::PySolution;
use num_complex::Complex64 as C64;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::PyClassInitializer;
use rom_core::analysis::lco::{self, FullOrderSim, Simulator};
use rom_core::integrate::simulation::{Integrator, Record, Simulation};
use rom_core::linalg::eigen::{self, Eigen};
use rom_core::model::{self, initial_forcing_for, Output, Residual};
use rom_core::Gust;
use rom_core::{Aerofoil, AerofoilParams, HopfNormalForm, Options, PitchDamping, Theta};
use std::sync::Arc;

/// Integration settings shared by every `simulate`.
pub struct SimArgs {
    pub t_end: f64,
    pub t_eval: Option<Vec<f64>>,
    pub opts: Options,
    /// The outputs to record instead of the full state, with their names.
    pub outputs: Option<(Vec<Output>, Vec<String>)>,
}

impl SimArgs {
    /// The arguments of a run, with a limit on its steps (accepted and rejected):
    /// `max_steps` an integer of at least 1 (not a bool); None keeps the default.
    pub fn new(
        t_end: f64,
        t_eval: Option<&Bound<'_, PyAny>>,
        rtol: f64,
        atol: f64,
        max_step: Option<f64>,
        max_steps: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let steps = match max_steps {
            None => Options::default().max_steps,
            Some(v) => crate::convert::count("max_steps", v, 1)?,
        };
        let t_end = scalar("t_end", t_end)?;
        if t_end < 0.0 {
            return Err(PyValueError::new_err(format!(
                "t_end: must be non-negative, got {t_end}"
            )));
        }
        // Checked by the integrator itself (check_t_eval), before its first step.
        let t_eval = t_eval.map(|a| vector("t_eval", a, None)).transpose()?;
        let opts = Options {
            rtol,
            atol,
            max_step: max_step.unwrap_or(f64::INFINITY),
            max_steps: steps,
            ..Options::default()
        };
        opts.validate().map_err(py_err)?;
        Ok(SimArgs {
            t_end,
            t_eval,
            opts,
            outputs: None,
        })
    }

    /// Records only the states or outputs named by `names` (`outputs=` of `simulate`).
    pub fn outputs(mut self, sim: &dyn Simulator, names: Option<Vec<String>>) -> PyResult<Self> {
        if let Some(names) = names {
            if names.is_empty() {
                return Err(PyValueError::new_err(
                    "outputs: name at least one state or output, or pass None",
                ));
            }
            let outs = names
                .iter()
                .map(|n| {
                    lco::probe(sim, n).map_err(|e| match e {
                        rom_core::Error::InvalidArgument { reason, .. } => {
                            PyValueError::new_err(format!("outputs: {reason}"))
                        }
                        e => py_err(e),
                    })
                })
                .collect::<PyResult<Vec<_>>>()?;
            self.outputs = Some((outs, names));
        }
        Ok(self)
    }

    /// The run at `u` from `w0` with `gust`, as these settings ask.
    pub fn simulation<'a>(
        &'a self,
        u: f64,
        w0: &'a [f64],
        gust: Option<&'a Gust>,
    ) -> Simulation<'a> {
        let mut sim = Simulation::new(u, self.t_end, w0).options(self.opts);
        sim.gust = gust.map(|g| g as &dyn rom_core::model::Input);
        sim.t_eval = self.t_eval.as_deref();
        if let Some((outs, _)) = &self.outputs {
            sim = sim.record(Record::Outputs(outs));
        }
        sim
    }

    /// The names of the recorded rows: the outputs', or the model's states.
    pub fn row_names(&self, states: Vec<String>) -> Vec<String> {
        self.outputs.as_ref().map_or(states, |(_, n)| n.clone())
    }
}

/// The initial full-order state: `w0` (an array of every state), `initial` (a dict of
/// state name → value, all others zero) or the aerofoil's shorthands `alpha0`/`xi0`; at
/// most one of the three.
pub fn initial_state(
    names: &[String],
    alpha0: f64,
    xi0: f64,
    w0: Option<&Bound<'_, PyAny>>,
    initial: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<f64>> {
    let n = names.len();
    let shorthand = alpha0 != 0.0 || xi0 != 0.0;
    if [w0.is_some(), initial.is_some(), shorthand]
        .iter()
        .filter(|&&b| b)
        .count()
        > 1
    {
        return Err(PyValueError::new_err(format!(
            "{}: give one of w0, initial or alpha0/xi0",
            if initial.is_some() { "initial" } else { "w0" }
        )));
    }
    if let Some(w) = w0 {
        return vector("w0", w, Some(n));
    }
    let mut w = vec![0.0; n];
    let mut set = |arg: &str, name: &str, v: f64| -> PyResult<()> {
        let v = scalar(arg, v)?;
        let i = names.iter().position(|s| s == name).ok_or_else(|| {
            let shown: Vec<&str> = names.iter().take(8).map(String::as_str).collect();
            PyValueError::new_err(format!(
                "{arg}: this model has no state `{name}` (its states: {}{})",
                shown.join(", "),
                if n > 8 { ", …" } else { "" }
            ))
        })?;
        w[i] = v;
        Ok(())
    };
    match initial {
        Some(d) => {
            let d = d.cast::<pyo3::types::PyDict>().map_err(|_| {
                PyValueError::new_err("initial: must be a dict of state name → value")
            })?;
            for (k, v) in d.iter() {
                let name: String = k
                    .extract()
                    .map_err(|_| PyValueError::new_err("initial: keys must be state names"))?;
                let v: f64 = v.extract().map_err(|_| {
                    PyValueError::new_err(format!("initial[{name:?}]: must be a number"))
                })?;
                set("initial", &name, v)?;
            }
        }
        None => {
            for (arg, name, v) in [("xi0", "xi", xi0), ("alpha0", "alpha", alpha0)] {
                if v != 0.0 || !v.is_finite() {
                    set(arg, name, v)?;
                }
            }
        }
    }
    Ok(w)
}

/// A full-order model Ẇ = R(W, Θ) + b_a(τ): the base class of the built-in models.
///
/// Its methods work for every model: residual and Jacobian, eigen-analysis, flutter point,
/// eigenvalue tracing and time integration.
#[pyclass(name = "Model", module = "lcorom._core", subclass, frozen)]
pub struct PyModel {
    pub inner: Arc<dyn Residual + Send + Sync>,
    /// How to rebuild a model defined by Python functions when it is pickled (sent to a
    /// worker process): the arguments of `Model.from_function`.
    pub spec: Option<Py<PyAny>>,
}

impl PyModel {
    /// A built-in model (pickled by its subclass's `__reduce__`).
    pub fn builtin(inner: Arc<dyn Residual + Send + Sync>) -> Self {
        PyModel { inner, spec: None }
    }
}

impl PyModel {
    fn u(&self, u: f64) -> PyResult<f64> {
        self.inner.check_u(u).map_err(py_err)
    }
}

/// Eigenpairs of A(ū): `values` (n,), right eigenvectors φ and left eigenvectors ψ as the
/// columns of `right` and `left` (n, n; (n, k) for the k pairs of `eigen(u, k)`), scaled so that Ψᴴ Φ = I and Ψᴴ Φ̄ = O, with
/// ψᴴφ = ½ and real vectors for a real eigenvalue. `overlap` is |ψᴴφ|/(|ψ||φ|) before
/// scaling (near zero flags a defective eigenvalue). Unpacks as `values, right, left`.
#[pyclass(name = "Eigen", module = "lcorom._core", frozen)]
pub struct PyEigen {
    #[pyo3(get)]
    values: Py<numpy::PyArray1<C64>>,
    #[pyo3(get)]
    right: Py<PyArray2<C64>>,
    #[pyo3(get)]
    left: Py<PyArray2<C64>>,
    #[pyo3(get)]
    overlap: Py<numpy::PyArray1<f64>>,
}

impl PyEigen {
    pub fn new(py: Python<'_>, e: &Eigen) -> Self {
        let (n, k) = (e.right.nrows(), e.right.ncols());
        PyEigen {
            values: numpy::PyArray1::from_slice(py, &e.values).unbind(),
            right: matrix(py, n, k, |i, j| e.right[(i, j)]).unbind(),
            left: matrix(py, n, k, |i, j| e.left[(i, j)]).unbind(),
            overlap: numpy::PyArray1::from_slice(py, &e.overlap).unbind(),
        }
    }
}

#[pymethods]
impl PyEigen {
    fn __iter__(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let t = (
            self.values.clone_ref(py),
            self.right.clone_ref(py),
            self.left.clone_ref(py),
        );
        Ok(t.into_pyobject(py)?.try_iter()?.into_any().unbind())
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Eigen(values={})",
            self.values
                .bind(py)
                .repr()
                .map(|r| r.to_string())
                .unwrap_or_default()
        )
    }
}

/// The Hopf (flutter) point: `u` the flutter speed ū_L, `frequency` Im λ per unit τ
/// (times ū it is ω/ω_α), `eigenvalue` the critical λ (real part ≈ 0).
#[pyclass(name = "Flutter", module = "lcorom._core", frozen, get_all)]
pub struct PyFlutter {
    u: f64,
    frequency: f64,
    eigenvalue: C64,
}

#[pymethods]
impl PyFlutter {
    fn __repr__(&self) -> String {
        format!(
            "Flutter(u={:.6}, frequency={:.6}, eigenvalue={:.3e}{:+.6}j)",
            self.u, self.frequency, self.eigenvalue.re, self.eigenvalue.im
        )
    }
}

/// The state names of a model from a function: n non-empty, distinct names (or none).
fn state_names_arg(names: Option<&[String]>, n: usize) -> PyResult<Option<Vec<String>>> {
    let Some(s) = names else { return Ok(None) };
    if s.len() != n {
        return Err(PyValueError::new_err(format!(
            "state_names: must have {n} names, got {}",
            s.len()
        )));
    }
    if let Some(i) = s.iter().position(|x| x.is_empty()) {
        return Err(PyValueError::new_err(format!(
            "state_names: entry {i} is empty"
        )));
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(x) = s.iter().find(|x| !seen.insert(x.as_str())) {
        return Err(PyValueError::new_err(format!(
            "state_names: {x:?} appears more than once"
        )));
    }
    Ok(Some(s.to_vec()))
}

/// An optional function argument must be callable as `usage` says.
fn callable_arg(name: &str, f: Option<&Bound<'_, PyAny>>, usage: &str) -> PyResult<()> {
    match f {
        Some(f) if !f.is_callable() => Err(PyValueError::new_err(format!(
            "{name}: must be callable, {usage}"
        ))),
        _ => Ok(()),
    }
}

/// The sparsity pattern `jac_sparsity` of an (n, n) array-like or scipy.sparse matrix.
fn pattern_arg(
    py: Python<'_>,
    p: &Bound<'_, PyAny>,
    n: usize,
) -> PyResult<rom_core::model::Pattern> {
    let a = crate::convert::sparse_matrix(py, "jac_sparsity", p, n)?;
    let symbolic = a
        .symbolic()
        .to_owned()
        .map_err(|e| PyValueError::new_err(format!("jac_sparsity: {e:?}")))?;
    rom_core::model::Pattern::of(&symbolic, "jac_sparsity").map_err(py_err)
}

/// A declared parameter range: finite, increasing, and positive for a positive parameter.
fn u_range_arg((lo, hi): (f64, f64), positive: bool) -> PyResult<()> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) || (positive && lo <= 0.0) {
        return Err(PyValueError::new_err(format!(
            "u_range: must be finite (u_min, u_max) with u_min < u_max{}, got ({lo}, {hi})",
            if positive { " and u_min > 0" } else { "" }
        )));
    }
    Ok(())
}

#[pymethods]
impl PyModel {
    /// A model defined by a Python function: ``residual(w, u, wg) -> (n,)`` gives
    /// R(W, Θ) at state ``w`` (n,), parameter ``u`` and gust velocity ``wg``, with the
    /// equilibrium at W = 0 (so that ``residual(0, u, 0)`` = 0). With
    /// ``vectorized=True`` it is called once per batch as ``residual(W (n, k), u (k,),
    /// wg (k,)) -> (n, k)``.
    ///
    /// Optional: ``state_names`` (n names; default ``w0 … w{n-1}``), ``outputs`` (a dict
    /// {name: weights (n,)} of linear outputs y = c·w, usable wherever a state name is),
    /// ``parameter`` (the name of the bifurcation parameter), ``positive`` (whether the
    /// parameter must be positive), ``jacobian(u) -> (n, n)`` (∂R/∂W at the
    /// equilibrium; otherwise by finite differences of the residual), ``gust_input`` (∂R/∂W_g
    /// at the equilibrium: an array (n,) or a function of u; otherwise by a difference in
    /// wg). A given ``jacobian`` is checked once, at its first use, against central
    /// differences of the residual along two probe states (4 evaluations; ValueError
    /// naming ``jacobian`` when it disagrees by more than 1e-6 relative;
    /// ``check_jacobian=False`` skips it). The model works everywhere a built-in one does; its reduced models are built by
    /// finite differences (``method="fd"``), need no Python afterwards and can be saved.
    /// Exceptions raised by the functions reach the caller unchanged (with a note naming the
    /// evaluation); results of the wrong shape or dtype raise ValueError. To pickle the model
    /// (process pools, Dask), the functions must be picklable.
    #[staticmethod]
    #[pyo3(signature = (residual, n, *, state_names=None, outputs=None, parameter="u",
                        positive=true, jacobian=None, gust_input=None, vectorized=false,
                        jac_sparsity=None, jvp=None, mass=None, u_range=None,
                        check_jacobian=true))]
    #[allow(clippy::too_many_arguments)]
    fn from_function(
        py: Python<'_>,
        residual: Bound<'_, PyAny>,
        n: Bound<'_, PyAny>,
        state_names: Option<Vec<String>>,
        outputs: Option<Bound<'_, pyo3::types::PyDict>>,
        parameter: &str,
        positive: bool,
        jacobian: Option<Bound<'_, PyAny>>,
        gust_input: Option<Bound<'_, PyAny>>,
        vectorized: bool,
        jac_sparsity: Option<Bound<'_, PyAny>>,
        jvp: Option<Bound<'_, PyAny>>,
        mass: Option<Bound<'_, PyAny>>,
        u_range: Option<(f64, f64)>,
        check_jacobian: bool,
    ) -> PyResult<Self> {
        if !residual.is_callable() {
            return Err(PyValueError::new_err("residual: must be callable"));
        }
        let n = crate::convert::count("n", &n, 1)?;
        if n > crate::convert::MAX_STATES {
            return Err(PyValueError::new_err(format!(
                "n: must be at most 2^48 (one state would take 2 PiB), got {n}"
            )));
        }
        let names = state_names_arg(state_names.as_deref(), n)?;
        callable_arg(
            "jacobian",
            jacobian.as_ref(),
            "jacobian(u) -> (n, n) array or scipy.sparse matrix",
        )?;
        callable_arg("jvp", jvp.as_ref(), "jvp(w, u, v) -> (n,)")?;
        let pattern = match &jac_sparsity {
            Some(p) => Some(Arc::new(pattern_arg(py, p, n)?)),
            None => None,
        };
        let mass_matrix = match &mass {
            Some(e) => Some(
                rom_core::model::MassMatrix::new(crate::convert::sparse_matrix(py, "mass", e, n)?)
                    .map_err(py_err)?,
            ),
            None => None,
        };
        if let Some(range) = u_range {
            u_range_arg(range, positive)?;
        }
        let outs = crate::function_model::outputs(names.as_deref(), n, outputs.as_ref())?;
        let name = residual
            .getattr("__qualname__")
            .or_else(|_| residual.getattr("__name__"))
            .map(|q| q.to_string())
            .unwrap_or_else(|_| "<callable>".into());
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("state_names", state_names)?;
        kwargs.set_item("outputs", outputs.clone())?;
        kwargs.set_item("parameter", parameter)?;
        kwargs.set_item("positive", positive)?;
        kwargs.set_item("jacobian", jacobian.clone())?;
        kwargs.set_item("gust_input", gust_input.clone())?;
        kwargs.set_item("vectorized", vectorized)?;
        kwargs.set_item("jac_sparsity", jac_sparsity)?;
        kwargs.set_item("jvp", jvp.clone())?;
        kwargs.set_item("mass", mass)?;
        kwargs.set_item("u_range", u_range)?;
        kwargs.set_item("check_jacobian", check_jacobian)?;
        let spec = (residual.clone(), n, kwargs)
            .into_pyobject(py)?
            .into_any()
            .unbind();
        let model = crate::function_model::FunctionModel {
            residual: residual.unbind(),
            n,
            state_names: names,
            outputs: outs,
            parameter: parameter.to_string(),
            positive,
            jacobian: jacobian.map(|j| j.unbind()),
            pattern,
            jvp: jvp.map(|j| j.unbind()),
            mass: mass_matrix,
            u_range,
            gust_input: gust_input.map(|g| g.unbind()),
            vectorized,
            name,
            check_jacobian: std::sync::atomic::AtomicBool::new(check_jacobian),
            analysis: Default::default(),
        };
        // A constant gust input is checked now (a function of u when a build uses it).
        if model
            .gust_input
            .as_ref()
            .is_some_and(|g| !g.bind(py).is_callable())
        {
            model.gust_input(1.0).map_err(py_err)?;
        }
        Ok(PyModel {
            inner: Arc::new(model),
            spec: Some(spec),
        })
    }

    /// Subclassing in Python is refused: the residual is evaluated in Rust, so a Python
    /// override would be ignored. Define a model with `Model.from_function`.
    #[classmethod]
    #[pyo3(signature = (**_kwargs))]
    fn __init_subclass__(
        _cls: &Bound<'_, pyo3::types::PyType>,
        _kwargs: Option<&Bound<'_, pyo3::types::PyDict>>,
    ) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "lcorom models cannot be subclassed in Python (an overridden residual would be ignored \
             by the Rust core); wrap your function with Model.from_function(residual, n)",
        ))
    }

    fn __reduce__(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match &self.spec {
            Some(spec) => {
                let f = py.import("lcorom._core")?.getattr("_model_from_spec")?;
                Ok((f, (spec.clone_ref(py),))
                    .into_pyobject(py)?
                    .into_any()
                    .unbind())
            }
            None => Err(pyo3::exceptions::PyTypeError::new_err(
                "this model cannot be pickled",
            )),
        }
    }

    /// Names of the named outputs (besides the states).
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.inner.outputs().into_iter().map(|o| o.name).collect()
    }

    /// Name of the bifurcation parameter.
    #[getter]
    fn parameter(&self) -> String {
        self.inner.parameter_name()
    }

    /// Number of states.
    #[getter]
    fn n(&self) -> usize {
        self.inner.dim()
    }

    /// Names of the states, in order.
    #[getter]
    fn state_names(&self) -> PyResult<Vec<String>> {
        crate::convert::names_fit(self.inner.dim())?;
        Ok(self.inner.state_names())
    }

    /// The residual R(W, Θ) + b_a(τ) of Eq. (31) at state `w`, reduced velocity `u`, gust
    /// velocity `wg` and time `t`.
    ///
    /// `w0` is the initial state of a run: `simulate(w0=...)` (and `alpha0`/`xi0`) integrate
    /// Ẇ = R(W, Θ) + b_a(τ; W(0)), where b_a is the model's decaying initial-condition
    /// forcing; for the aerofoil the Wagner lags' memory of the initial plunge and pitch,
    /// b_a(τ) = M⁻¹[2/μ, −(1 + 2a_h)/μ]ᵀ (ξ(0) + (½ − a_h)α(0)) Σᵢ Ψᵢεᵢ e^{−εᵢτ} in the
    /// accelerations (Eq. 41). Pass the same `w0` and `t` here to evaluate exactly the
    /// right-hand side the integrator sees; without `w0` the forcing is omitted.
    #[pyo3(signature = (w, u, wg=0.0, t=0.0, w0=None))]
    fn residual<'py>(
        &self,
        py: Python<'py>,
        w: &Bound<'py, PyAny>,
        u: f64,
        wg: f64,
        t: f64,
        w0: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let n = self.inner.dim();
        let w = vector("w", w, Some(n))?;
        let u = self.u(u)?;
        let (wg, t) = (scalar("wg", wg)?, scalar("t", t)?);
        let mut out = vec![0.0; n];
        model::residual_checked(&*self.inner, &w, Theta { u, wg }, &mut out).map_err(py_err)?;
        if let Some(w0) = w0 {
            let w0 = vector("w0", w0, Some(n))?;
            for (rate, dir) in initial_forcing_for(&*self.inner, &w0) {
                let e = (-rate * t).exp();
                out.iter_mut().zip(&dir).for_each(|(o, d)| *o += e * d);
            }
        }
        Ok(numpy::PyArray1::from_vec(py, out))
    }

    /// The Jacobian A(ū) = ∂R/∂W at the equilibrium (Eq. 32), shape (n, n).
    fn jacobian<'py>(&self, py: Python<'py>, u: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (m, u) = (&*self.inner, self.u(u)?);
        let a = crate::run::released(py, || rom_core::linalg::jacobian::jacobian(m, u))?;
        Ok(matrix(py, a.nrows(), a.ncols(), |i, j| a[(i, j)]))
    }

    /// The Jacobian A(ū) at the equilibrium as a ``scipy.sparse.csc_array`` (n, n): the
    /// model's sparse Jacobian, the coloured finite difference of its ``jac_sparsity``
    /// (2 residual evaluations per colour), or its dense Jacobian with the zeros dropped.
    /// A model in descriptor form (``mass``, the wing) has a dense A = E⁻¹Â: it is formed
    /// only up to 3000 states (see `sparse_descriptor`). Raises ValueError naming
    /// ``jac_sparsity`` for a larger model that knows nothing of its Jacobian.
    fn sparse_jacobian<'py>(&self, py: Python<'py>, u: f64) -> PyResult<Bound<'py, PyAny>> {
        let u = self.u(u)?;
        let m = &*self.inner;
        let a = crate::run::released(py, || {
            match rom_core::linalg::jacobian::linear_part(m, u)? {
                model::LinearPart::Descriptor(..)
                    if m.dim() > rom_core::linalg::jacobian::DENSE_FD_MAX_DIM =>
                {
                    Err(rom_core::Error::invalid(
                        "u",
                        "the model is in descriptor form E dW/dt = Â W, whose A = E⁻¹Â is \
                         dense: use sparse_descriptor",
                    ))
                }
                model::LinearPart::Descriptor(..) => {
                    Ok(rom_core::linalg::jacobian::sparse_from_dense(
                        &rom_core::linalg::jacobian::jacobian(m, u)?,
                    ))
                }
                _ => rom_core::linalg::jacobian::sparse_jacobian(m, u),
            }
        })?;
        crate::convert::to_scipy(py, &a)
    }

    /// The descriptor form E Ẇ = Â(ū) W of the linear part as the pair ``(E, A_hat)`` of
    /// ``scipy.sparse.csc_array`` (n, n), for a model with a mass matrix (``mass`` of
    /// `Model.from_function`, the wing); None for other models.
    fn sparse_descriptor<'py>(
        &self,
        py: Python<'py>,
        u: f64,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let u = self.u(u)?;
        let m = &*self.inner;
        match crate::run::released(py, || rom_core::linalg::jacobian::linear_part(m, u))? {
            model::LinearPart::Descriptor(e, a) => {
                let pair = (
                    crate::convert::to_scipy(py, &e)?,
                    crate::convert::to_scipy(py, &a)?,
                );
                Ok(Some(pair.into_pyobject(py)?.into_any()))
            }
            _ => Ok(None),
        }
    }

    /// Eigenpairs of A(ū), sorted by decreasing real part (see `Eigen`).
    ///
    /// With `k` None (the default), all n pairs by the dense decomposition. With `k`, the
    /// k pairs nearest the complex shift `sigma` by shift-invert Krylov–Schur on the sparse
    /// linear part (the model's descriptor pair or sparse Jacobian, else the dense Jacobian
    /// converted), left vectors from the same factorisation; `right` and `left` are then
    /// (n, k). A `sigma` in the upper half-plane, say 1j·ω near a frequency ω of interest,
    /// yields the k eigenvalues nearest it: the members with Im λ > 0 of the complex pairs
    /// near ω, and their conjugates too where those are among the k nearest (a pair at
    /// small |ω|). With `sigma` None, the
    /// k eigenvalues with Im λ ≥ 0 of largest real part: from the dense decomposition for
    /// n ≤ 64 or a model without a sparse linear part; otherwise the complex modes of
    /// largest real part among those found by inverse iteration from the model's lowest
    /// mode frequencies (a wing's in-vacuo ones), which omits real eigenvalues and modes far
    /// above those frequencies. A `sigma` exactly on an eigenvalue is moved off it by
    /// 10⁻⁷|σ|, so that eigenvalue is returned first. Raises ValueError when `sigma` is
    /// given without `k`.
    #[pyo3(signature = (u, k=None, sigma=None))]
    fn eigen(
        &self,
        py: Python<'_>,
        u: f64,
        k: Option<Bound<'_, PyAny>>,
        sigma: Option<C64>,
    ) -> PyResult<PyEigen> {
        let k = k.map(|k| crate::convert::count("k", &k, 1)).transpose()?;
        let u = self.u(u)?;
        let m = &*self.inner;
        if k.is_none() && sigma.is_some() {
            return Err(PyValueError::new_err(
                "sigma: a shift needs k, the number of eigenpairs to compute",
            ));
        }
        let e = crate::run::released(py, || match (k, sigma) {
            (None, _) => eigen::eigen(m, u),
            (Some(k), Some(sigma)) => {
                rom_core::linalg::shift_invert::nearest(m, u, k, sigma, &Default::default())
            }
            (Some(k), None) => rom_core::stability::rightmost(m, u, k),
        })?;
        Ok(PyEigen::new(py, &e))
    }

    /// The first Hopf (flutter) point in (`u_min`, `u_max`]: where the largest real part of
    /// a complex pair crosses zero from below. A missing end takes the model's default
    /// range: (0.5, 20) for reduced velocities (the aerofoil, most models), (10, 400) m/s
    /// for the wing.
    ///
    /// For n ≤ 64, or a model without a sparse linear part, a scan of 200 dense
    /// decompositions brackets the crossing and Newton steps on dλ/dū refine it. Larger
    /// models with a sparse linear part (the wing from 6 elements) use shift-invert:
    /// inverse iteration from shifts at the model's lowest mode frequencies (for the wing
    /// its three lowest in-vacuo frequencies), then a march and Newton iteration on the
    /// critical eigenvalue, each step a few sparse LU factorisations, O(n) memory. The two
    /// agree to 1e-8 where both run (tested at N = 4, 8). Ctrl-C interrupts at the next
    /// evaluation of the model.
    #[pyo3(signature = (u_min=None, u_max=None))]
    fn flutter(
        &self,
        py: Python<'_>,
        u_min: Option<f64>,
        u_max: Option<f64>,
    ) -> PyResult<PyFlutter> {
        let m = &*self.inner;
        let f = interruptible(py, None, |cancel| {
            rom_core::stability::flutter(&model::Cancellable::new(m, cancel), u_min, u_max)
        })?;
        Ok(PyFlutter {
            u: f.u,
            frequency: f.frequency,
            eigenvalue: f.lambda,
        })
    }

    /// The flutter speed ū_L (see `flutter`).
    #[pyo3(signature = (u_min=None, u_max=None))]
    fn flutter_speed(
        &self,
        py: Python<'_>,
        u_min: Option<f64>,
        u_max: Option<f64>,
    ) -> PyResult<f64> {
        Ok(self.flutter(py, u_min, u_max)?.u)
    }

    /// Eigenvalues at each ū of `us`, shape (len(us), n); each column is one continuous
    /// branch, followed by eigenvector overlap and eigenvalue distance. With `k`, only the
    /// `k` complex modes (Im λ > 0) of largest real part at `us[0]`, shape (len(us), k)
    /// (on a model of more than 64 states with a sparse linear part: of largest real part
    /// among those found near its lowest mode frequencies, not over the whole spectrum):
    /// on a large sparse model each is followed by shift-invert inverse iteration from
    /// its predicted λ + (dλ/dū)Δū (no full decompositions; a step that loses a mode is
    /// halved). Without `k`, a sparse model above 3000 states is refused (`ValueError`).
    #[pyo3(signature = (us, k=None))]
    fn trace_eigenvalues<'py>(
        &self,
        py: Python<'py>,
        us: &Bound<'py, PyAny>,
        k: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<C64>>> {
        let k = k
            .filter(|k| !k.is_none())
            .map(|k| crate::convert::count("k", k, 1))
            .transpose()?;
        let us = vector("us", us, None)?;
        let m = &*self.inner;
        let rows = interruptible(py, None, |cancel| {
            rom_core::stability::trace(&model::Cancellable::new(m, cancel), &us, k)
        })?;
        let cols = rows.first().map_or(k.unwrap_or(m.dim()), Vec::len);
        Ok(matrix(py, rows.len(), cols, |i, j| rows[i][j]))
    }

    /// Integrates the full-order model from τ = 0 to `t_end`.
    ///
    /// The initial state is `w0` (every state), or `initial` (a dict of state name → value,
    /// every other state zero), or for the aerofoil pitch `alpha0` (rad) and plunge `xi0`.
    /// Output at `t_eval` (sorted, within [0, t_end]) or at every step; `max_step`
    /// bounds the step, and steps end on the gust's breakpoints. `outputs` (names of
    /// states or outputs) records only those rows in `y` instead of every state. `method`
    /// is ``"RK45"`` (Dormand–Prince, explicit) or ``"BDF"`` (implicit, with sparse LU, for
    /// stiff models such as a finely discretised wing), with the same options.
    /// `max_steps` (default 2,000,000) bounds the steps taken, accepted and rejected.
    /// `events`: a function g(t, w) of the state, or a sequence of them, as for scipy's
    /// `solve_ivp` (attributes `terminal` and `direction`); their zeros are located on the
    /// way by either method and returned as `sol.t_events` and `sol.y_events`, and a
    /// terminal one ends the run there. An exception raised by one ends the run and is
    /// raised.
    /// `progress`: None (printed on a terminal once the run has taken a second), False,
    /// True, or a callable(done, total) called with the percent of the time span done.
    /// Raises `IntegrationError` on divergence, numerical failure or the step limit; Ctrl-C
    /// interrupts. An RK45 run works on the calling thread (with the GIL released) unless
    /// its output, len(`t_eval`) × states, has 2¹⁸ values or more, which are filled in
    /// parallel on lcorom's worker threads, as a BDF run works. A Python model and `events`
    /// are called on the thread that runs the work, `progress` on the calling thread.
    #[pyo3(signature = (u, t_end, alpha0=0.0, xi0=0.0, w0=None, gust=None, t_eval=None,
                        rtol=1e-8, atol=1e-10, max_step=None, *, outputs=None, method="RK45",
                        max_steps=None, initial=None, events=None, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        &self,
        py: Python<'_>,
        u: f64,
        t_end: f64,
        alpha0: f64,
        xi0: f64,
        w0: Option<&Bound<'_, PyAny>>,
        gust: Option<PyRef<'_, PyGust>>,
        t_eval: Option<&Bound<'_, PyAny>>,
        rtol: f64,
        atol: f64,
        max_step: Option<f64>,
        outputs: Option<Vec<String>>,
        method: &str,
        max_steps: Option<&Bound<'_, PyAny>>,
        initial: Option<&Bound<'_, PyAny>>,
        events: Option<&Bound<'_, PyAny>>,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySolution> {
        let show = crate::progress::Progress::span(py, progress, "simulate")?;
        crate::convert::names_fit(self.inner.dim())?;
        let names = self.inner.state_names();
        let u = self.u(u)?;
        let w0 = initial_state(&names, alpha0, xi0, w0, initial)?;
        let m = &*self.inner;
        let args = SimArgs::new(t_end, t_eval, rtol, atol, max_step, max_steps)?
            .outputs(&FullOrderSim(m), outputs)?;
        let integrator = match method {
            "RK45" | "rk45" => Integrator::Rk45,
            "BDF" | "bdf" => Integrator::Bdf,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "method: must be \"RK45\" or \"BDF\", got {method:?}"
                )))
            }
        };
        let g = gust.as_ref().map(|g| g.inner.clone());
        let sim = args.simulation(u, &w0, g.as_ref()).integrator(integrator);
        let place = crate::run::Place::of(&sim, m.dim());
        let (tr, found) = crate::events::PyEvents::run(
            py,
            events,
            m.dim(),
            |evs| {
                crate::run::interruptible_at(py, Some(&show), place, |cancel| {
                    let ctl = rom_core::model::Control {
                        progress: &|d, t| show.update(d, t),
                        cancel,
                    };
                    rom_core::integrate::simulation::simulate(m, &sim.events(evs).control(ctl))
                })
            },
            |tr| &tr.events,
        )?;
        let sol = PySolution::new(py, tr, args.row_names(names), None, &[])?;
        Ok(match found {
            Some(f) => sol.with_events(f),
            None => sol,
        })
    }
}

/// The pitch–plunge aerofoil of Gai & Timme (2016), Sect. 3: n = 10 states
/// `[xi, alpha, xi_dot, alpha_dot, w1, …, w6]`, Wagner and Küssner aerodynamics and the
/// pitch spring f_α = α + β₃α³ + β₅α⁵. Parameters default to the paper's (Sect. 4).
///
/// Parameters
/// ----------
/// omega_bar : float
///     ω̄ = ω_ξ/ω_α, uncoupled plunge-to-pitch natural frequency ratio (> 0).
/// mu : float
///     μ = m/(πρb²), aerofoil-to-air mass ratio (> 0).
/// a_h : float
///     a_h, elastic-axis position aft of mid-chord, in semi-chords b.
/// x_alpha : float
///     x_α, centre-of-gravity offset aft of the elastic axis, in semi-chords.
/// r_alpha : float
///     r_α, radius of gyration about the elastic axis, in semi-chords (> 0; the mass
///     matrix must be positive definite, roughly r_α² > x_α²).
/// zeta_xi : float
///     ζ_ξ, plunge structural damping ratio (fraction of critical, ≥ 0): the term
///     2ζ_ξ(ω̄/ū)ξ̇ of Eq. (13).
/// zeta_alpha : float
///     ζ_α, pitch structural damping ratio (fraction of critical, ≥ 0).
/// beta3 : float
///     β₃, cubic coefficient of the pitch spring f_α (Eq. 15).
/// beta5 : float
///     β₅, quintic coefficient of the pitch spring f_α (Eq. 15).
/// pitch_damping : str
///     How ζ_α enters Eq. (14). ``"derived"`` (default): 2ζ_α(r_α²/ū)α̇, from the
///     dimensional c_α = 2ζ_α I_α ω_α, so that the structure in vacuo decays with damping
///     ratio exactly ζ_α. ``"as-printed"``: 2ζ_α(r_α/ū)α̇ as Eq. (14) is printed, whose
///     damping ratio in vacuo is ζ_α/r_α. Both vanish for the paper's ζ_α = 0.
#[pyclass(name = "Aerofoil", module = "lcorom._core", extends = PyModel, frozen)]
pub struct PyAerofoil {
    af: Aerofoil,
}

#[pymethods]
impl PyAerofoil {
    #[new]
    #[pyo3(signature = (omega_bar=0.2, mu=100.0, a_h=-0.5, x_alpha=0.25, r_alpha=0.5,
                        zeta_xi=0.0, zeta_alpha=0.0, beta3=0.0, beta5=0.0,
                        pitch_damping="derived"),
           text_signature = "(omega_bar=0.2, mu=100.0, a_h=-0.5, x_alpha=0.25, r_alpha=0.5, zeta_xi=0.0, zeta_alpha=0.0, beta3=0.0, beta5=0.0, pitch_damping='derived')")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        omega_bar: f64,
        mu: f64,
        a_h: f64,
        x_alpha: f64,
        r_alpha: f64,
        zeta_xi: f64,
        zeta_alpha: f64,
        beta3: f64,
        beta5: f64,
        pitch_damping: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let p = AerofoilParams {
            omega_bar,
            mu,
            a_h,
            x_alpha,
            r_alpha,
            zeta_xi,
            zeta_alpha,
            beta3,
            beta5,
            pitch_damping: PitchDamping::parse("pitch_damping", pitch_damping).map_err(py_err)?,
        };
        let af = Aerofoil::new(p).map_err(py_err)?;
        Ok(
            PyClassInitializer::from(PyModel::builtin(Arc::new(af.clone())))
                .add_subclass(PyAerofoil { af }),
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let p = &slf.get().af.params;
        let args = (
            p.omega_bar,
            p.mu,
            p.a_h,
            p.x_alpha,
            p.r_alpha,
            p.zeta_xi,
            p.zeta_alpha,
            p.beta3,
            p.beta5,
        );
        Ok((slf.get_type(), args).into_pyobject(slf.py())?.into_any())
    }

    /// The parameters as a dict (keys as in the constructor, so that
    /// `Aerofoil(**af.params)` rebuilds the same aerofoil).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let p = &self.af.params;
        let d = pyo3::types::PyDict::new(py);
        for (k, v) in [
            ("omega_bar", p.omega_bar),
            ("mu", p.mu),
            ("a_h", p.a_h),
            ("x_alpha", p.x_alpha),
            ("r_alpha", p.r_alpha),
            ("zeta_xi", p.zeta_xi),
            ("zeta_alpha", p.zeta_alpha),
            ("beta3", p.beta3),
            ("beta5", p.beta5),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("pitch_damping", p.pitch_damping.name())?;
        Ok(d)
    }

    /// The pitch-spring polynomial f_α(α) = α + β₃α³ + β₅α⁵ (Eq. 15), α in radians (a
    /// float or an array).
    fn spring<'py>(
        &self,
        py: Python<'py>,
        alpha: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        if let Ok(a) = alpha.extract::<f64>() {
            return Ok(self.af.spring(a).into_pyobject(py)?.into_any());
        }
        let a = vector("alpha", alpha, None)?;
        Ok(
            numpy::PyArray1::from_vec(py, a.iter().map(|&x| self.af.spring(x)).collect())
                .into_any(),
        )
    }

    fn __repr__(&self) -> String {
        let p = &self.af.params;
        format!(
            "Aerofoil(omega_bar={}, mu={}, a_h={}, x_alpha={}, r_alpha={}, zeta_xi={}, zeta_alpha={}, beta3={}, beta5={}, pitch_damping={:?})",
            p.omega_bar, p.mu, p.a_h, p.x_alpha, p.r_alpha, p.zeta_xi, p.zeta_alpha, p.beta3, p.beta5,
            p.pitch_damping.name()
        )
    }
}

/// The Hopf normal form ṙ = μr + a r³ + b r⁵, φ̇ = ω with μ = ū − ū_c, in Cartesian
/// states `[x, y]`; gust velocity enters ẋ. A model with a known answer: its limit cycles
/// have a r² + b r⁴ = −μ.
#[pyclass(name = "HopfNormalForm", module = "lcorom._core", extends = PyModel, frozen)]
pub struct PyHopf {
    h: HopfNormalForm,
}

#[pymethods]
impl PyHopf {
    #[new]
    #[pyo3(signature = (omega=1.0, a=-1.0, b=0.0, u_c=1.0),
           text_signature = "(omega=1.0, a=-1.0, b=0.0, u_c=1.0)")]
    fn new(omega: f64, a: f64, b: f64, u_c: f64) -> PyResult<PyClassInitializer<Self>> {
        let h = HopfNormalForm::new(omega, a, b, u_c).map_err(py_err)?;
        Ok(PyClassInitializer::from(PyModel::builtin(Arc::new(h))).add_subclass(PyHopf { h }))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let h = &slf.get().h;
        let args = (h.omega, h.a, h.b, h.u_c);
        Ok((slf.get_type(), args).into_pyobject(slf.py())?.into_any())
    }

    /// Limit-cycle radii at ū (the positive roots of a r² + b r⁴ = −μ), ascending.
    fn lco_radii(&self, u: f64) -> PyResult<Vec<f64>> {
        Ok(self.h.lco_radii(scalar("u", u)?))
    }

    fn __repr__(&self) -> String {
        let h = &self.h;
        format!(
            "HopfNormalForm(omega={}, a={}, b={}, u_c={})",
            h.omega, h.a, h.b, h.u_c
        )
    }
}

/// Rebuilds a pickled `Model.from_function` model from its arguments.
#[pyfunction]
pub fn _model_from_spec(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<PyModel> {
    let (residual, n, kw): (
        Bound<'_, PyAny>,
        Bound<'_, PyAny>,
        Bound<'_, pyo3::types::PyDict>,
    ) = spec.extract()?;
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
        Ok(kw.get_item(k)?.filter(|v| !v.is_none()))
    };
    PyModel::from_function(
        py,
        residual,
        n,
        get("state_names")?.map(|v| v.extract()).transpose()?,
        get("outputs")?
            .map(|v| v.cast_into().map_err(PyErr::from))
            .transpose()?,
        &get("parameter")?.map_or(Ok("u".to_string()), |v| v.extract())?,
        get("positive")?.map_or(Ok(true), |v| v.extract())?,
        get("jacobian")?,
        get("gust_input")?,
        get("vectorized")?.map_or(Ok(false), |v| v.extract())?,
        get("jac_sparsity")?,
        get("jvp")?,
        get("mass")?,
        get("u_range")?.map(|v| v.extract()).transpose()?,
        get("check_jacobian")?.map_or(Ok(true), |v| v.extract())?,
    )
}
