//! The Hopf normal form at a flutter point.

use crate::py_err;
use num_complex::Complex64 as C64;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rom_core::analysis::normal_form::{self, FormsMethod, NormalForm, NormalFormOptions};

/// The Hopf normal form ż = iωz + c₁z|z|² + c₂z|z|⁴ at a flutter point ū₀.
///
/// Normalisation: W = z q + z̄ q̄ + O(|z|²) with A q = iω q, ‖q‖₂ = 1 (largest component
/// real positive), Aᴴ p = −iω p, pᴴq = 1; real time. `l1` = Re c₁/ω and `l2` = Re c₂/ω are
/// the first and second Lyapunov coefficients; `dlambda_du` is dλ/dū at ū₀. For a `Rom`
/// the same normalisation holds for the full-order vector W(q) = Φz + Φ̄z̄ of the ROM's
/// critical vector, so a ROM's coefficients are the model's numbers. Only signs and
/// scale-free combinations (Re c₂·Re dλ/dū/(Re c₁)², the fold, the amplitudes) do not
/// depend on the scaling of q. The amplitudes are local, leading-order predictions
/// (relative error O(ū − ū₀)); the quintic truncation is consistent only near a
/// degenerate point (small l₁) and can be worse than the cubic one elsewhere, and a fold
/// far from ū₀ is out of its reach.
#[pyclass(name = "NormalForm", module = "lcorom._core", frozen)]
pub struct PyNormalForm {
    inner: NormalForm,
}

#[pymethods]
impl PyNormalForm {
    /// The Hopf point ū₀.
    #[getter]
    fn u(&self) -> f64 {
        self.inner.u
    }
    /// The frequency ω = Im λ at ū₀.
    #[getter]
    fn omega(&self) -> f64 {
        self.inner.omega
    }
    /// The critical eigenvalue at ū₀.
    #[getter]
    fn eigenvalue(&self) -> C64 {
        self.inner.eigenvalue
    }
    /// dλ/dū at ū₀ (its real part is the transversality coefficient).
    #[getter]
    fn dlambda_du(&self) -> C64 {
        self.inner.dlambda_du
    }
    /// The cubic coefficient c₁.
    #[getter]
    fn c1(&self) -> C64 {
        self.inner.c1
    }
    /// The quintic coefficient c₂.
    #[getter]
    fn c2(&self) -> C64 {
        self.inner.c2
    }
    /// The first Lyapunov coefficient Re c₁/ω.
    #[getter]
    fn l1(&self) -> f64 {
        self.inner.l1
    }
    /// The second Lyapunov coefficient Re c₂/ω.
    #[getter]
    fn l2(&self) -> f64 {
        self.inner.l2
    }
    /// "supercritical", "subcritical" or "degenerate".
    #[getter]
    fn criticality(&self) -> &'static str {
        self.inner.criticality.name()
    }
    /// The right eigenvector q in the model's coordinates.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<C64>> {
        PyArray1::from_slice(py, &self.inner.q)
    }
    /// The left eigenvector p (pᴴq = 1).
    #[getter]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<C64>> {
        PyArray1::from_slice(py, &self.inner.p)
    }
    /// "analytic" or "fd": where the forms came from.
    #[getter]
    fn method(&self) -> &'static str {
        if self.inner.analytic {
            "analytic"
        } else {
            "fd"
        }
    }
    /// The finite-difference step used, or None.
    #[getter]
    fn fd_step(&self) -> Option<f64> {
        self.inner.fd_step
    }
    /// Estimated errors (|Δc₁|, |Δc₂|) of finite-difference forms, when the step was chosen
    /// automatically; otherwise None.
    #[getter]
    fn fd_error(&self) -> Option<(f64, f64)> {
        self.inner.fd_error
    }
    /// Residual evaluations spent on the forms.
    #[getter]
    fn residual_evals(&self) -> usize {
        self.inner.residual_evals
    }

    /// The predicted limit-cycle amplitudes (half peak-to-peak, leading order 2r|c·q|) of
    /// a state or named output at `u`, ascending; empty where there are none. `order` 3
    /// uses ṙ = r(α₁μ + Re c₁ r²), 5 adds Re c₂ r⁴ (μ = u − ū₀, α₁ = Re dλ/dū).
    #[pyo3(signature = (u, state="alpha", order=3))]
    fn amplitude(
        &self,
        u: f64,
        state: &str,
        #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
    ) -> PyResult<Vec<f64>> {
        self.inner
            .amplitude(u, state, checked_order(order)?)
            .map_err(py_err)
    }

    /// The predicted radii r of z = r e^{iφ} at `u`, ascending (see `amplitude`).
    #[pyo3(signature = (u, order=3))]
    fn radius(
        &self,
        u: f64,
        #[pyo3(from_py_with = crate::convert::int_arg)] order: i64,
    ) -> PyResult<Vec<f64>> {
        self.inner.radii(u, checked_order(order)?).map_err(py_err)
    }

    /// The fold of cycles of the quintic truncation as (u, amplitude of `state`), or None
    /// when Re c₁ Re c₂ ≥ 0.
    #[pyo3(signature = (state="alpha"))]
    fn fold(&self, state: &str) -> PyResult<Option<(f64, f64)>> {
        self.inner.fold_amplitude(state).map_err(py_err)
    }

    /// |c·q| of a state or named output: its amplitude is 2r times this.
    fn gain(&self, state: &str) -> PyResult<f64> {
        self.inner.gain(state).map_err(py_err)
    }

    fn __repr__(&self) -> String {
        let n = &self.inner;
        format!(
            "NormalForm(u={:.6}, omega={:.6}, l1={:.6e}, l2={:.6e}, criticality={:?}, method={:?})",
            n.u,
            n.omega,
            n.l1,
            n.l2,
            n.criticality.name(),
            self.method()
        )
    }
}

fn checked_order(order: i64) -> PyResult<usize> {
    if order == 3 || order == 5 {
        Ok(order as usize)
    } else {
        Err(PyValueError::new_err(format!(
            "order: must be 3 or 5, got {order}"
        )))
    }
}

/// The Hopf normal form of a model or a ROM at its flutter point.
///
/// `u=None` locates the flutter point first: for a model in (`u_min`, `u_max`] (by default
/// the model's own range: 0.5–20 for the aerofoil, 10–400 m/s for the wing, `u_range` of
/// `Model.from_function`), for a ROM by default within 10 % of its expansion point ū₀. `method` is "auto" (the model's analytic
/// forms when it has them), "analytic" or "fd" (finite differences of the residual; a ROM
/// always uses them, with a step at which c₁ of its polynomial is exact to round-off).
/// `fd_step` fixes the finite-difference step (state units, unit max-norm directions);
/// by default a model's step is chosen among 0.005…0.16 by agreement of neighbouring
/// steps, and `fd_error` reports the estimated error. l₁ counts as zero ("degenerate")
/// when |Re c₁| ≤ `degenerate_tol` times the sum of the magnitudes of its cubic part and of
/// its part through the second-order manifold (h₂₀, h₁₁).
/// `progress`: None (shown on a terminal), False, True, or a callable(steps done, steps)
/// over the candidate finite-difference steps. Ctrl-C interrupts between steps.
#[pyfunction]
#[pyo3(signature = (model_or_rom, u=None, *, u_min=None, u_max=None, method="auto", fd_step=None, degenerate_tol=1e-6, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn hopf_normal_form(
    py: Python<'_>,
    model_or_rom: &Bound<'_, PyAny>,
    u: Option<f64>,
    u_min: Option<f64>,
    u_max: Option<f64>,
    method: &str,
    fd_step: Option<f64>,
    degenerate_tol: f64,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<PyNormalForm> {
    let show = crate::progress::Progress::new(py, progress.as_ref(), "normal form")?;
    let method = match method {
        "auto" => FormsMethod::Auto,
        "analytic" => FormsMethod::Analytic,
        "fd" => FormsMethod::FiniteDifference,
        other => {
            return Err(PyValueError::new_err(format!(
                "method: must be \"auto\", \"analytic\" or \"fd\", got {other:?}"
            )))
        }
    };
    if let Some(h) = fd_step {
        if !(h > 0.0 && h.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "fd_step: must be positive and finite, got {h}"
            )));
        }
    }
    if !(degenerate_tol >= 0.0 && degenerate_tol.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "degenerate_tol: must be non-negative and finite, got {degenerate_tol}"
        )));
    }
    if let Some(u) = u {
        crate::convert::scalar("u", u)?;
    }
    let opts = NormalFormOptions {
        method,
        fd_step,
        degenerate_tol,
    };
    let target = crate::lco::Target::from(model_or_rom)?;
    let inner = crate::run::interruptible(py, Some(&show), |cancel| {
        let ctl = rom_core::model::Control {
            progress: &|d, t| show.update(d, t),
            cancel,
        };
        match &target {
            crate::lco::Target::Model(model) => {
                let u = match u {
                    Some(u) => u,
                    None => {
                        let stoppable = rom_core::model::Cancellable::new(&**model, cancel);
                        rom_core::stability::flutter(&stoppable, u_min, u_max)?.u
                    }
                };
                normal_form::hopf(&**model, u, &opts, &ctl)
            }
            crate::lco::Target::Rom(rom) => {
                let u = match u {
                    Some(u) => u,
                    None => rom_core::stability::flutter(&**rom, u_min, u_max)?.u,
                };
                normal_form::hopf_rom(rom, u, &opts, &ctl)
            }
        }
    });
    Ok(PyNormalForm { inner: inner? })
}
