//! The flexible cantilever wing.

use crate::convert::{matrix, vector};
use crate::models::PyModel;
use crate::py_err;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyClassInitializer;
use rom_core::{Wing, WingParams};
use std::sync::Arc;

/// A cantilever wing in SI units (time in s, speed U in m/s, frequencies in rad/s; the
/// Goland wing by default): N Hermite bending and linear torsion elements along the
/// semi-span, Wagner/Küssner strip aerodynamics with apparent mass, and a clamped root or
/// a root held in torsion by k_θ(θ + β₃θ³ + β₅θ⁵).
///
/// States: the strains q (`strain_names`: the curvatures `kappa{i}_in`, `kappa{i}_out` at
/// the ends of element i and the twists `theta{i}`; with a root spring `theta0` first),
/// the velocities of the nodal DOFs (`dof_names`: `w{i}`, `slope{i}`, `theta{i}` node by
/// node from the root), two lag states per DOF and two gust lag states. `strains(d)` and
/// `displacements(q)` convert between nodal DOFs and strains. Outputs `tip_bending` (m), `tip_twist` (rad) and, with a root spring,
/// `root_pitch` (rad). `flutter()` searches (10, 400) m/s by default (shift-invert above
/// N = 5, cost O(N)); `eigen(u, k)` without `sigma` gives the k complex modes of largest
/// real part among those near the three lowest in-vacuo frequencies. Picklable (rebuilt
/// from `params`).
#[pyclass(name = "Wing", module = "lcorom._core", extends = PyModel, frozen)]
pub struct PyWing {
    wing: Arc<Wing>,
}

/// `n_elements` as a count: an integer of at least 1, not a bool.
fn element_count(v: &Bound<'_, PyAny>) -> PyResult<usize> {
    crate::convert::count("n_elements", v, 1)
}

#[pymethods]
impl PyWing {
    #[new]
    #[pyo3(signature = (n_elements=16, rho=1.225, root_stiffness=None, beta3=0.0, beta5=0.0,
                        semi_span=6.096, chord=1.8288, elastic_axis=0.33, centre_of_gravity=0.43,
                        mass=35.71, inertia=8.64, ei=9.77e6, gj=0.987e6, damping_mass=0.0,
                        damping_stiffness=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = element_count)] n_elements: usize,
        rho: f64,
        root_stiffness: Option<f64>,
        beta3: f64,
        beta5: f64,
        semi_span: f64,
        chord: f64,
        elastic_axis: f64,
        centre_of_gravity: f64,
        mass: f64,
        inertia: f64,
        ei: f64,
        gj: f64,
        damping_mass: f64,
        damping_stiffness: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let p = WingParams {
            n_elements,
            semi_span,
            chord,
            elastic_axis,
            centre_of_gravity,
            mass,
            inertia,
            ei,
            gj,
            rho,
            root_stiffness,
            beta3,
            beta5,
            damping_mass,
            damping_stiffness,
        };
        let wing = Arc::new(Wing::new(p).map_err(py_err)?);
        Ok(PyClassInitializer::from(PyModel::builtin(wing.clone())).add_subclass(PyWing { wing }))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let kwargs = slf.get().params(py)?;
        let f = py.import("lcorom._core")?.getattr("_wing_from_params")?;
        Ok((f, (kwargs,)).into_pyobject(py)?.into_any())
    }

    /// The parameters as a dict (keys as in the constructor, so that `Wing(**w.params)`
    /// rebuilds the same wing).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.wing.params;
        let d = PyDict::new(py);
        d.set_item("n_elements", p.n_elements)?;
        for (k, v) in [
            ("rho", p.rho),
            ("beta3", p.beta3),
            ("beta5", p.beta5),
            ("semi_span", p.semi_span),
            ("chord", p.chord),
            ("elastic_axis", p.elastic_axis),
            ("centre_of_gravity", p.centre_of_gravity),
            ("mass", p.mass),
            ("inertia", p.inertia),
            ("ei", p.ei),
            ("gj", p.gj),
            ("damping_mass", p.damping_mass),
            ("damping_stiffness", p.damping_stiffness),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("root_stiffness", p.root_stiffness)?;
        Ok(d)
    }

    /// Names of the structural DOFs q, in order.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.wing.dof_names()
    }

    /// Names of the strains q, the first `n_dofs` states: the curvatures w″ (1/m)
    /// `kappa{i}_in`, `kappa{i}_out` at the inboard and outboard end of element i, and the
    /// twists `theta{i}` (rad).
    #[getter]
    fn strain_names(&self) -> Vec<String> {
        self.wing.strain_names()
    }

    /// The strains q (the first `len(dof_names)` states) of nodal DOFs `dofs` (in
    /// `dof_names` order: deflections in m, slopes, twists in rad).
    fn strains<'py>(
        &self,
        py: Python<'py>,
        dofs: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let d = vector("dofs", dofs, Some(self.wing.n_dofs()))?;
        let q = self.wing.strains(&d).map_err(py_err)?;
        Ok(numpy::PyArray1::from_vec(py, q))
    }

    /// The nodal DOFs (`dof_names` order) of strains `q`, integrated from the root: the
    /// deflection and slope shape of a state or a mode (`q = state[:len(dof_names)]`).
    fn displacements<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let q = vector("q", q, Some(self.wing.n_dofs()))?;
        let d = self.wing.displacements(&q).map_err(py_err)?;
        Ok(numpy::PyArray1::from_vec(py, d))
    }

    /// The `k` lowest in-vacuo natural frequencies (rad/s, ascending) of K x = ω² M x:
    /// dense up to 400 DOFs, above by shift-invert on the in-vacuo pencil (O(N)).
    #[pyo3(signature = (k=3))]
    fn natural_frequencies<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::int_arg)] k: i64,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let k = usize::try_from(k)
            .map_err(|_| PyValueError::new_err(format!("k: must be positive, got {k}")))?;
        let w = &self.wing;
        let f = crate::run::released(py, || w.natural_frequencies(k))?;
        Ok(numpy::PyArray1::from_vec(py, f))
    }

    /// The right-hand side F(W, Θ) of the wing's descriptor form E Ẇ = F(W, Θ), with E the
    /// first matrix of `sparse_descriptor(u)` (constant in u): the residual before the
    /// solve with the mass matrix, so that E·residual(w, u, wg) = F. `w` of shape (n,), or
    /// (n, k) for k states at once with `u` and `wg` numbers or of shape (k,), as
    /// `Model.from_function(..., vectorized=True)` passes them (the result then has shape
    /// (n, k)). With E and the pattern of Â, the wing can be wrapped as a black box:
    /// ``Model.from_function(wing.descriptor_residual, wing.n, mass=E, jac_sparsity=A != 0,
    /// vectorized=True)``.
    #[pyo3(signature = (w, u, wg=None))]
    fn descriptor_residual<'py>(
        &self,
        py: Python<'py>,
        w: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        wg: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        use rom_core::Residual;
        let n = self.wing.dim();
        let (w, k, two_d) = crate::convert::states("w", w, n)?;
        let us = crate::convert::per_point("u", u, k)?;
        let wgs = wg.map_or(Ok(vec![0.0; k]), |wg| {
            crate::convert::per_point("wg", wg, k)
        })?;
        let mut out = vec![0.0; n * k];
        for ((wi, oi), (&u, &wg)) in w.chunks(n).zip(out.chunks_mut(n)).zip(us.iter().zip(&wgs)) {
            let u = self.wing.check_u(u).map_err(py_err)?;
            self.wing
                .descriptor_residual(wi, rom_core::Theta { u, wg }, oi)
                .map_err(py_err)?;
        }
        if !two_d {
            return Ok(numpy::PyArray1::from_vec(py, out).into_any());
        }
        Ok(matrix(py, n, k, |i, j| out[j * n + i]).into_any())
    }

    /// The structural mass matrix M_s over the DOFs `dof_names` (dense, (n_q, n_q)).
    fn mass_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = self.wing.structural_mass();
        matrix(py, m.nrows(), m.ncols(), |i, j| m[(i, j)])
    }

    /// The structural stiffness matrix K_s (with the linear root spring k_θ) over the DOFs
    /// `dof_names` (dense, (n_q, n_q)).
    fn stiffness_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let k = self.wing.structural_stiffness();
        matrix(py, k.nrows(), k.ncols(), |i, j| k[(i, j)])
    }

    fn __repr__(&self) -> String {
        let p = &self.wing.params;
        let root = p
            .root_stiffness
            .map_or_else(|| "None".to_string(), |k| k.to_string());
        format!(
            "Wing(n_elements={}, rho={}, root_stiffness={}, beta3={}, beta5={})",
            p.n_elements, p.rho, root, p.beta3, p.beta5
        )
    }
}

/// Rebuilds a pickled `Wing` from its `params`.
#[pyfunction]
pub fn _wing_from_params(py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<Py<PyWing>> {
    let cls = py.get_type::<PyWing>();
    let w = cls.call((), Some(params))?;
    Ok(w.cast_into::<PyWing>()?.unbind())
}
