//! Periodic orbits of an autonomous system ẏ = f(y; ū) by single shooting, their monodromy
//! matrix and Floquet multipliers.
//!
//! # Shooting
//! An orbit through y₀ with period T solves φ(T; y₀, ū) − y₀ = 0, φ the flow of f. Two
//! scalar equations complete the n + 2 unknowns X = (y₀, T, ū): the *phase condition*
//! nᵣ·(y₀ − yᵣ) = 0, a Poincaré section through a reference point yᵣ normal to the flow
//! there (nᵣ = f(yᵣ)), which removes the freedom to shift y₀ along the orbit; and one
//! linear *constraint* c·X = c₀: ū = ū₀ for an orbit at a given ū, the pseudo-arclength
//! condition in [`crate::analysis::continuation`].
//!
//! Newton's method needs ∂φ/∂y₀ = Y(T), the monodromy matrix M, ∂φ/∂T = f(φ(T)) and
//! ∂φ/∂ū = p(T). They come from the variational equations integrated with the orbit by the
//! crate's Dormand–Prince integrator ([`crate::integrate::ode::Problem`]) as one system of n(n+2) states:
//!
//! ẏ = f(y; ū),  Ẏ = J(y)Y, Y(0) = I,  ṗ = J(y)p + ∂f/∂ū, p(0) = 0,
//!
//! with f(y) and J(y) formed once per stage by [`Member::linearise`] and applied to the
//! n + 1 columns (Y, p), and ∂f/∂ū from the same call when the system knows it
//! ([`Member::gives_parameter_derivative`]), otherwise by a central difference in ū. By
//! default J costs n Jacobian-vector products ([`OdeSystem::jvp`], two right-hand sides
//! each with central differences), so a stage costs 2n + 3 right-hand sides; a
//! reduced-order model gives f, J and ∂f/∂ū exactly in one pass over its polynomial (the
//! cost of about 3.5 right-hand sides for the three-mode quintic ROM, independent of n). On
//! top come O(n³) flops and O(n²) storage:
//! fine for n up to about 20, the size of the aerofoil and of every ROM.
//!
//! *Why single shooting:* the systems here are small and non-stiff, and their cycles only
//! mildly unstable (multipliers of modest size), so one shot over the whole period loses
//! little accuracy to error growth ‖M‖, and one adaptive integration per Newton step is both
//! the simplest and the cheapest method. Multiple shooting or collocation pay off for
//! strongly unstable or stiff orbits and for large n.
//!
//! The iteration is accepted at an iterate where both the orbit closes,
//! ‖φ(T) − y₀‖ ≤ tol·‖y₀‖, and the Newton step computed there is below tol relative to each
//! unknown (‖Δy₀‖ ≤ tol‖y₀‖, |ΔT| ≤ tol·T, |Δū| ≤ tol·max(|ū|, 1)); the monodromy returned
//! is then that of the accepted orbit.
//!
//! # Floquet multipliers
//! The eigenvalues μ of M. One of them is 1 exactly (the flow direction, M f(y₀) = f(y₀));
//! the numerical one closest to 1 is taken as this trivial multiplier and its distance from 1
//! is an accuracy measure of the orbit and its monodromy. The orbit is stable when every
//! other |μ| < 1.

use crate::error::{finite_vector, Error, Failure, Result};
use crate::integrate::ode::{OdeSystem, Options, Problem, Stats, Trajectory};
use crate::integrate::simulation::FullOrder;
use crate::linalg::eigen::{self, Flutter};
use crate::model::{Cancel, Control, Output, Residual};
use crate::rom::poly::MAX_MODES;
use crate::rom::{ReducedSystem, Rom};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use num_complex::Complex64 as C64;

/// A family of autonomous systems ẏ = f(y; ū) with real state, the object whose periodic
/// orbits are computed: a full-order model ([`ModelFamily`]) or a reduced-order model
/// ([`RomFamily`]).
pub trait Family: Sync {
    /// Length of the state.
    fn dim(&self) -> usize;
    /// Checks that `u` is a parameter value the family accepts.
    fn check_u(&self, u: f64) -> Result<f64>;
    /// The system at `u`, without gust or initial-condition forcing.
    fn system(&self, u: f64) -> Result<Box<dyn Member + '_>>;
    /// Names of the observed quantities (states of the model, then its outputs).
    fn observables(&self) -> Vec<String>;
    /// Writes the observed quantities at state `y` into `out`.
    fn observe(&self, y: &[f64], out: &mut [f64]);
    /// The first Hopf point of the equilibrium y = 0 in (`u_min`, `u_max`].
    fn hopf(&self, u_min: f64, u_max: f64) -> Result<HopfPoint>;
}

/// A member of a [`Family`] at one ū: an [`OdeSystem`] that also gives its whole Jacobian,
/// which the variational equations apply to n + 1 vectors at every stage.
pub trait Member: OdeSystem {
    /// Whether [`Member::linearise`] also gives ∂f/∂ū; otherwise (the default) the
    /// variational equations take a central difference of the family in ū.
    fn gives_parameter_derivative(&self) -> bool {
        false
    }
    /// f(t, y) into `f`, ∂f/∂y(t, y) into `jac` (n × n, column-major: column j is J e_j)
    /// and, when [`Member::gives_parameter_derivative`], ∂f/∂ū(t, y) into `du`. The
    /// default takes [`OdeSystem::rhs`] and one [`OdeSystem::jvp`] per unit vector and
    /// leaves `du` alone; a system that forms them in one pass overrides it.
    fn linearise(
        &self,
        t: f64,
        y: &[f64],
        f: &mut [f64],
        jac: &mut [f64],
        _du: &mut [f64],
    ) -> Result<()> {
        let n = self.dim();
        self.rhs(t, y, f)?;
        let mut e = vec![0.0; n];
        for (j, col) in jac.chunks_exact_mut(n).enumerate() {
            e[j] = 1.0;
            self.jvp(t, y, &e, col)?;
            e[j] = 0.0;
        }
        Ok(())
    }
}

/// The ū step of the central difference ∂f/∂ū in the variational equations at `u`.
fn parameter_step(u: f64) -> f64 {
    6e-6 * u.abs().max(1.0)
}

/// f and ∂f/∂ū in one batched evaluation of the model, and its Jacobian in another
/// ([`Residual::jacobian_at`]): two calls per stage of the variational equations.
impl<M: Residual + ?Sized> Member for FullOrder<'_, M> {
    fn gives_parameter_derivative(&self) -> bool {
        true
    }
    fn linearise(
        &self,
        t: f64,
        y: &[f64],
        f: &mut [f64],
        jac: &mut [f64],
        du: &mut [f64],
    ) -> Result<()> {
        let h = parameter_step(self.parameter());
        self.rhs_and_parameter_difference(t, y, h, f, du)?;
        self.jacobian(t, y, jac)
    }
}

/// A Hopf point of the equilibrium: ū_H, the critical eigenvalue λ = iω and its right
/// eigenvector φ (unit 2-norm, largest component real) in the family's coordinates. Small
/// orbits near it are y(t) ≈ 2ε Re(φ e^{iωt}) with period 2π/ω.
#[derive(Debug, Clone, PartialEq)]
pub struct HopfPoint {
    /// Parameter value ū_H.
    pub u: f64,
    /// Frequency ω = Im λ.
    pub omega: f64,
    /// The critical eigenvalue (real part ≈ 0).
    pub lambda: C64,
    /// Its right eigenvector.
    pub phi: Vec<C64>,
}

/// The Hopf point of a model: [`eigen::dense_flutter`] and the eigenvector of its eigenvalue.
pub fn hopf_point<M: Residual + ?Sized>(model: &M, u_min: f64, u_max: f64) -> Result<HopfPoint> {
    let Flutter {
        u,
        frequency,
        lambda,
    } = eigen::dense_flutter(model, u_min, u_max)?;
    let e = eigen::eigen(model, u)?;
    let k = (0..e.values.len())
        .min_by(|&a, &b| {
            (e.values[a] - lambda)
                .norm()
                .total_cmp(&(e.values[b] - lambda).norm())
        })
        .ok_or_else(|| Error::NotFound("empty spectrum at the Hopf point".into()))?;
    Ok(HopfPoint {
        u,
        omega: frequency,
        lambda,
        phi: e.phi(k)?,
    })
}

/// A full-order model as a [`Family`]: its states and named outputs are observed.
pub struct ModelFamily<'a, M: ?Sized> {
    model: &'a M,
    outputs: Vec<Output>,
    zeros: Vec<f64>,
}

impl<'a, M: Residual + ?Sized> ModelFamily<'a, M> {
    /// The family ẏ = R(y, (ū, 0)) of `model`.
    pub fn new(model: &'a M) -> Self {
        ModelFamily {
            model,
            outputs: model.outputs(),
            zeros: vec![0.0; model.dim()],
        }
    }
}

impl<M: Residual + ?Sized> Family for ModelFamily<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
    fn system(&self, u: f64) -> Result<Box<dyn Member + '_>> {
        // From a zero initial state the initial-condition forcing vanishes.
        Ok(Box::new(FullOrder::new(self.model, u, &self.zeros, None)?))
    }
    fn observables(&self) -> Vec<String> {
        let mut names = self.model.state_names();
        names.extend(self.outputs.iter().map(|o| o.name.clone()));
        names
    }
    fn observe(&self, y: &[f64], out: &mut [f64]) {
        let n = y.len();
        out[..n].copy_from_slice(y);
        for (o, c) in out[n..].iter_mut().zip(&self.outputs) {
            *o = c.eval(y);
        }
    }
    fn hopf(&self, u_min: f64, u_max: f64) -> Result<HopfPoint> {
        hopf_point(self.model, u_min, u_max)
    }
}

/// A reduced-order model as a [`Family`]: the state is (Re z, Im z) without the imaginary
/// parts of real modes (which stay zero, footnote 1 of the paper, and would only add a
/// spurious multiplier 1), so its length is 2m minus the number of real modes. The
/// reconstructed full-order states w = Φz + Φ̄z̄ are observed.
pub struct RomFamily<'a> {
    rom: &'a Rom,
    active: Vec<usize>,
    zeros: Vec<f64>,
}

impl<'a> RomFamily<'a> {
    /// The family of `rom`'s reduced dynamics.
    pub fn new(rom: &'a Rom) -> Self {
        RomFamily {
            rom,
            active: rom.coordinates(),
            zeros: vec![0.0; rom.n()],
        }
    }
}

impl RomFamily<'_> {
    /// The modal coordinates z of an active state y (a real mode's z is real).
    pub fn modal(&self, y: &[f64]) -> Vec<C64> {
        let m = self.rom.m();
        let mut s = [0.0; 2 * MAX_MODES];
        for (&i, v) in self.active.iter().zip(y) {
            s[i] = *v;
        }
        (0..m).map(|j| C64::new(s[j], s[m + j])).collect()
    }

    /// The active state of modal coordinates z (the imaginary parts of real modes are
    /// dropped).
    pub fn active_state(&self, z: &[C64]) -> Vec<f64> {
        let m = self.rom.m();
        self.active
            .iter()
            .map(|&i| if i < m { z[i].re } else { z[i - m].im })
            .collect()
    }
}

/// A reduced system seen on its active coordinates only.
struct Restricted<'a, S> {
    inner: S,
    active: &'a [usize],
}

impl<S: OdeSystem> OdeSystem for Restricted<'_, S> {
    fn dim(&self) -> usize {
        self.active.len()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        let (mut s, mut ds) = ([0.0; 2 * MAX_MODES], [0.0; 2 * MAX_MODES]);
        let full = self.inner.dim();
        for (&i, v) in self.active.iter().zip(y) {
            s[i] = *v;
        }
        self.inner.rhs(t, &s[..full], &mut ds[..full])?;
        for (&i, d) in self.active.iter().zip(dy.iter_mut()) {
            *d = ds[i];
        }
        Ok(())
    }
    /// The reduced system's own norm (on the reconstructed state), frozen parts zero.
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        let full = self.inner.dim();
        let mut s = [[0.0; 2 * MAX_MODES]; 3];
        for (k, &i) in self.active.iter().enumerate() {
            s[0][i] = e[k];
            s[1][i] = y[k];
            s[2][i] = y_new[k];
        }
        self.inner
            .error_norm(&s[0][..full], &s[1][..full], &s[2][..full], opts)
    }
    /// The reduced system's own (exact) product, frozen parts zero.
    fn jvp(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) -> Result<()> {
        let (mut s, mut dv, mut o) = (
            [0.0; 2 * MAX_MODES],
            [0.0; 2 * MAX_MODES],
            [0.0; 2 * MAX_MODES],
        );
        let full = self.inner.dim();
        for (k, &i) in self.active.iter().enumerate() {
            s[i] = y[k];
            dv[i] = v[k];
        }
        self.inner.jvp(t, &s[..full], &dv[..full], &mut o[..full])?;
        for (&i, d) in self.active.iter().zip(out.iter_mut()) {
            *d = o[i];
        }
        Ok(())
    }
}

/// The active rows and columns of the reduced system's exact linearisation.
impl Member for Restricted<'_, ReducedSystem<'_>> {
    fn gives_parameter_derivative(&self) -> bool {
        true
    }
    fn linearise(
        &self,
        t: f64,
        y: &[f64],
        f: &mut [f64],
        jac: &mut [f64],
        du: &mut [f64],
    ) -> Result<()> {
        let full = self.inner.dim();
        let mut s = [[0.0; 2 * MAX_MODES]; 3];
        for (&i, v) in self.active.iter().zip(y) {
            s[0][i] = *v;
        }
        let mut j = vec![0.0; full * full];
        let [s, ds, dus] = &mut s;
        self.inner
            .linearise(t, &s[..full], &mut ds[..full], &mut j, &mut dus[..full])?;
        for (k, &i) in self.active.iter().enumerate() {
            f[k] = ds[i];
            du[k] = dus[i];
        }
        let n = self.active.len();
        for (c, &jc) in self.active.iter().enumerate() {
            for (r, &ir) in self.active.iter().enumerate() {
                jac[c * n + r] = j[jc * full + ir];
            }
        }
        Ok(())
    }
}

impl Family for RomFamily<'_> {
    fn dim(&self) -> usize {
        self.active.len()
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        crate::model::check_u(self.rom.positive_u, u)
    }
    fn system(&self, u: f64) -> Result<Box<dyn Member + '_>> {
        Ok(Box::new(Restricted {
            inner: self.rom.system(u, &self.zeros, None)?,
            active: &self.active,
        }))
    }
    fn observables(&self) -> Vec<String> {
        self.rom.state_names.clone()
    }
    fn observe(&self, y: &[f64], out: &mut [f64]) {
        let m = self.rom.m();
        let mut s = [0.0; 2 * MAX_MODES];
        for (&i, v) in self.active.iter().zip(y) {
            s[i] = *v;
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        for (j, ph) in self.rom.phi.iter().enumerate() {
            let z = C64::new(s[j], s[m + j]);
            for (o, p) in out.iter_mut().zip(ph) {
                *o += 2.0 * (p * z).re;
            }
        }
    }
    fn hopf(&self, u_min: f64, u_max: f64) -> Result<HopfPoint> {
        hopf_point(self.rom, u_min, u_max)
    }
}

/// The orbit with its variational equations: state (y, Y column by column, p), n(n+2).
struct Variational<'a> {
    f: &'a dyn Member,
    /// For a central difference in ū when f does not give ∂f/∂ū.
    shifted: Option<Shifted<'a>>,
    n: usize,
}

/// The family at ū + h and ū − h.
struct Shifted<'a> {
    plus: Box<dyn Member + 'a>,
    minus: Box<dyn Member + 'a>,
    h: f64,
}

impl OdeSystem for Variational<'_> {
    fn dim(&self) -> usize {
        self.n * (self.n + 2)
    }
    fn rhs(&self, t: f64, s: &[f64], ds: &mut [f64]) -> Result<()> {
        let n = self.n;
        let y = &s[..n];
        let mut work = vec![0.0; n * (n + 2)];
        let (jac, rest) = work.split_at_mut(n * n);
        let (fu, fm) = rest.split_at_mut(n);
        let (f, cols) = ds.split_at_mut(n);
        self.f.linearise(t, y, f, jac, fu)?;
        if let Some(Shifted { plus, minus, h }) = &self.shifted {
            plus.rhs(t, y, fu)?;
            minus.rhs(t, y, fm)?;
            fu.iter_mut()
                .zip(&*fm)
                .for_each(|(p, m)| *p = (*p - m) / (2.0 * h));
        }
        for (v, out) in s[n..].chunks_exact(n).zip(cols.chunks_exact_mut(n)) {
            out.iter_mut().for_each(|o| *o = 0.0);
            for (col, vc) in jac.chunks_exact(n).zip(v) {
                out.iter_mut().zip(col).for_each(|(o, a)| *o += a * vc);
            }
        }
        cols[n * n..]
            .iter_mut()
            .zip(&*fu)
            .for_each(|(d, g)| *d += g);
        Ok(())
    }
    /// Steps are controlled on the orbit alone, in the system's own norm, as in a
    /// simulation; the linear variational equations share its steps.
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        let n = self.n;
        self.f.error_norm(&e[..n], &y[..n], &y_new[..n], opts)
    }
}

/// The end of one shot: φ(T), f(φ(T)), the monodromy Y(T) and the ū-sensitivity p(T).
#[derive(Debug, Clone)]
pub struct Shot {
    /// φ(T; y₀, ū).
    pub y_end: Vec<f64>,
    /// f(φ(T); ū) = ∂φ/∂T.
    pub f_end: Vec<f64>,
    /// The monodromy matrix ∂φ/∂y₀ (n × n).
    pub monodromy: Mat<f64>,
    /// ∂φ/∂ū.
    pub du: Vec<f64>,
    /// Counters of the integration.
    pub stats: Stats,
}

/// The flow from `y0` over `period`, output at `t_eval`; setting `cancel` ends it with
/// [`Failure::Interrupted`].
fn flow<S: OdeSystem + ?Sized>(
    sys: &S,
    y0: &[f64],
    period: f64,
    t_eval: &[f64],
    opts: &Options,
    cancel: &Cancel<'_>,
) -> Result<Trajectory> {
    Problem::new(sys, y0, period)
        .t_eval(t_eval)
        .options(*opts)
        .cancel(cancel)
        .solve()
}

/// Checks a start (ū, y₀, T) of an orbit computation, returning the accepted ū.
/// The largest system whose orbits are computed by shooting: the variational equations
/// carry n(n + 2) states and cost n Jacobian-vector products per stage, each Newton step
/// O(n³) more, so that a shot grows as n² to n³ (7 s for three orbits of the 66-state
/// wing). Larger models take their orbits on a reduced model.
pub const MAX_DIM: usize = 500;

/// `Ok` when `family` is small enough for shooting ([`MAX_DIM`]); otherwise an error
/// naming `model_or_rom` that points to the reduced model.
pub fn check_size(family: &dyn Family) -> Result<()> {
    let n = family.dim();
    if n > MAX_DIM {
        return Err(Error::invalid(
            "model_or_rom",
            format!(
                "the system has {n} states: shooting its periodic orbits integrates {} \
                 variational states with {n} Jacobian-vector products per stage (refused \
                 above {MAX_DIM} states); take them on a reduced model, e.g. \
                 Rom.build(model, u_flutter, \"critical\") or modes=\"auto\", whose \
                 orbits give the full-order states through Rom.reconstruct; the full \
                 model's own cycle at one u is harmonic_balance(model, u, rom)",
                n * (n + 2)
            ),
        ));
    }
    Ok(())
}

fn check_start(family: &dyn Family, u: f64, y0: &[f64], period: f64) -> Result<f64> {
    check_size(family)?;
    finite_vector("y0", y0, family.dim())?;
    crate::error::positive("period", period)?;
    family.check_u(u)
}

/// Integrates the orbit from `y0` over `period` at `u` with its variational equations.
pub fn shoot(
    family: &dyn Family,
    u: f64,
    y0: &[f64],
    period: f64,
    opts: &Options,
    ctl: &Control<'_>,
) -> Result<Shot> {
    let cancel = ctl.cancel;
    let n = family.dim();
    let u = check_start(family, u, y0, period)?;
    let f = family.system(u)?;
    let shifted = if f.gives_parameter_derivative() {
        None
    } else {
        let h = parameter_step(u);
        Some(Shifted {
            plus: family.system(u + h)?,
            minus: family.system(u - h)?,
            h,
        })
    };
    let var = Variational { f: &*f, shifted, n };
    let mut s0 = vec![0.0; n * (n + 2)];
    s0[..n].copy_from_slice(y0);
    for j in 0..n {
        s0[(j + 1) * n + j] = 1.0;
    }
    let tr = flow(&var, &s0, period, &[period], opts, cancel)?;
    let s = tr.state(0)?;
    let mut f_end = vec![0.0; n];
    f.rhs(period, &s[..n], &mut f_end)?;
    Ok(Shot {
        y_end: s[..n].to_vec(),
        f_end,
        monodromy: Mat::from_fn(n, n, |i, j| s[(j + 1) * n + i]),
        du: s[(n + 1) * n..].to_vec(),
        stats: tr.stats,
    })
}

/// Floquet multipliers of an orbit.
#[derive(Debug, Clone, PartialEq)]
pub struct Floquet {
    /// The eigenvalues of the monodromy: the trivial one first, then the others by
    /// decreasing modulus.
    pub multipliers: Vec<C64>,
    /// |μ_trivial − 1|: an accuracy measure of the orbit and its monodromy.
    pub trivial_error: f64,
    /// Every non-trivial |μ| < 1.
    pub stable: bool,
}

/// The Floquet multipliers of a monodromy matrix (dense eigenvalues by faer).
pub fn floquet(monodromy: MatRef<'_, f64>) -> Result<Floquet> {
    let n = monodromy.nrows();
    if n == 0 || monodromy.ncols() != n {
        return Err(Error::invalid("monodromy", "must be square and non-empty"));
    }
    if (0..n).any(|i| (0..n).any(|j| !monodromy[(i, j)].is_finite())) {
        return Err(Error::invalid("monodromy", "must be finite"));
    }
    let mut mu: Vec<C64> = monodromy
        .to_owned()
        .eigenvalues()
        .map_err(|_| Error::EigenFailed)?
        .into_iter()
        .map(|z| C64::new(z.re, z.im))
        .collect();
    let one = C64::new(1.0, 0.0);
    let k = (0..n)
        .min_by(|&a, &b| (mu[a] - one).norm().total_cmp(&(mu[b] - one).norm()))
        .unwrap_or(0);
    let trivial = mu.swap_remove(k);
    mu.sort_by(|a, b| b.norm().total_cmp(&a.norm()).then(b.im.total_cmp(&a.im)));
    let stable = mu.iter().all(|m| m.norm() < 1.0);
    mu.insert(0, trivial);
    Ok(Floquet {
        multipliers: mu,
        trivial_error: (trivial - one).norm(),
        stable,
    })
}

/// Settings of the periodic-orbit Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitOptions {
    /// Integration of the orbit and its variational equations.
    pub ode: Options,
    /// Relative tolerance of the closure ‖φ(T) − y₀‖ and of the Newton step.
    pub tol: f64,
    /// Largest number of shots (Newton iterates evaluated).
    pub max_iter: usize,
}

impl Default for OrbitOptions {
    fn default() -> Self {
        OrbitOptions {
            ode: Options {
                rtol: 1e-9,
                atol: 1e-12,
                // The monodromy of an unstable orbit may be large: guard only against blow-up.
                divergence_guard: 1e12,
                ..Options::default()
            },
            tol: 1e-7,
            max_iter: 10,
        }
    }
}

impl OrbitOptions {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<()> {
        self.ode.validate()?;
        crate::error::positive("tol", self.tol)?;
        if self.max_iter == 0 {
            return Err(Error::invalid("max_iter", "must be at least 1"));
        }
        Ok(())
    }
}

/// The phase condition normal·(y₀ − point) = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// The reference point yᵣ.
    pub point: Vec<f64>,
    /// The normal, f(yᵣ).
    pub normal: Vec<f64>,
}

impl Section {
    /// normal·(y₀ − point), zero on the section.
    pub fn residual(&self, y0: &[f64]) -> f64 {
        self.normal
            .iter()
            .zip(y0.iter().zip(&self.point))
            .map(|(c, (a, b))| c * (a - b))
            .sum()
    }
}

/// The closing linear equation row·(y₀, T, ū) = value.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// Coefficients of (y₀, T, ū), length n + 2.
    pub row: Vec<f64>,
    /// Right-hand side.
    pub value: f64,
}

impl Constraint {
    /// ū = u.
    pub fn fixed_u(n: usize, u: f64) -> Self {
        let mut row = vec![0.0; n + 2];
        row[n + 1] = 1.0;
        Constraint { row, value: u }
    }
}

/// A converged periodic orbit.
#[derive(Debug, Clone)]
pub struct Orbit {
    /// Parameter value.
    pub u: f64,
    /// Period T.
    pub period: f64,
    /// Initial state y₀ (on the section).
    pub y0: Vec<f64>,
    /// The last shot, from the accepted (y₀, T, ū): monodromy and sensitivities.
    pub shot: Shot,
    /// Floquet multipliers.
    pub floquet: Floquet,
    /// ‖φ(T) − y₀‖ / ‖y₀‖ at the accepted iterate.
    pub closure: f64,
    /// Shots spent (Newton iterates evaluated).
    pub iterations: usize,
}

/// The Euclidean norm ‖v‖₂.
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The (n+1) × (n+2) Jacobian of (φ(T) − y₀, phase) with respect to (y₀, T, ū), with a
/// last row `row`.
pub(crate) fn bordered(shot: &Shot, section: &Section, row: &[f64]) -> Mat<f64> {
    let n = shot.y_end.len();
    Mat::from_fn(n + 2, n + 2, |i, j| {
        if i < n {
            match j {
                j if j < n => shot.monodromy[(i, j)] - if i == j { 1.0 } else { 0.0 },
                j if j == n => shot.f_end[i],
                _ => shot.du[i],
            }
        } else if i == n {
            if j < n {
                section.normal[j]
            } else {
                0.0
            }
        } else {
            row[j]
        }
    })
}

/// Solves A x = b by LU with partial pivoting; `None` when the solution is not finite.
pub(crate) fn solve(a: &Mat<f64>, b: &[f64]) -> Option<Vec<f64>> {
    let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
    let x = a.partial_piv_lu().solve(&rhs);
    let x: Vec<f64> = (0..b.len()).map(|i| x[(i, 0)]).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Whether an error is a failure of the iteration (the caller may retry from elsewhere)
/// rather than of the model or the caller (a residual error, bad input, an interrupt).
pub fn is_convergence_failure(e: &Error) -> bool {
    match e {
        Error::Integration { failure, .. } => *failure != Failure::Interrupted,
        Error::NotFound(_) | Error::EigenFailed => true,
        _ => false,
    }
}

/// Newton's method for (y₀, T, ū) = `guess` on the orbit equations with the phase condition
/// `section` and the linear `constraint`. A failure to converge (or an integration that
/// fails on the way) is [`Error::NotFound`] or [`Error::Integration`]; see
/// [`is_convergence_failure`].
pub fn correct(
    family: &dyn Family,
    guess: &[f64],
    section: &Section,
    constraint: &Constraint,
    opts: &OrbitOptions,
    ctl: &Control<'_>,
) -> Result<Orbit> {
    let cancel = ctl.cancel;
    correct_counted(family, guess, section, constraint, opts, cancel, &mut 0)
}

/// [`correct`], adding the shots it takes (whether or not it converges) to `shots`.
pub(crate) fn correct_counted(
    family: &dyn Family,
    guess: &[f64],
    section: &Section,
    constraint: &Constraint,
    opts: &OrbitOptions,
    cancel: &Cancel<'_>,
    shots: &mut usize,
) -> Result<Orbit> {
    opts.validate()?;
    let n = family.dim();
    finite_vector("guess", guess, n + 2)?;
    finite_vector("section.point", &section.point, n)?;
    finite_vector("section.normal", &section.normal, n)?;
    finite_vector("constraint.row", &constraint.row, n + 2)?;
    let floor = 1e3 * opts.ode.atol;
    let mut x = guess.to_vec();
    let mut last = f64::INFINITY;
    for it in 0..opts.max_iter {
        let (y0, period, u) = (&x[..n], x[n], x[n + 1]);
        if period.is_nan() || period <= 0.0 || family.check_u(u).is_err() {
            return Err(Error::NotFound(format!(
                "the orbit iteration left the domain (T = {period}, u = {u})"
            )));
        }
        *shots += 1;
        let shot = shoot(
            family,
            u,
            y0,
            period,
            &opts.ode,
            &Control::cancelled_by(cancel),
        )?;
        let gap: Vec<f64> = shot.y_end.iter().zip(y0).map(|(a, b)| a - b).collect();
        let scale = norm(y0).max(floor);
        let closure = norm(&gap) / scale;
        let mut r = gap;
        r.push(section.residual(y0));
        r.push(
            constraint
                .row
                .iter()
                .zip(&x)
                .map(|(c, v)| c * v)
                .sum::<f64>()
                - constraint.value,
        );
        let step = solve(&bordered(&shot, section, &constraint.row), &r)
            .ok_or_else(|| Error::NotFound("the orbit iteration met a singular Jacobian".into()))?;
        let small = norm(&step[..n]) <= opts.tol * scale
            && step[n].abs() <= opts.tol * period
            && step[n + 1].abs() <= opts.tol * u.abs().max(1.0);
        if closure <= opts.tol && small {
            let floquet = floquet(shot.monodromy.as_ref())?;
            return Ok(Orbit {
                u,
                period,
                y0: y0.to_vec(),
                shot,
                floquet,
                closure,
                iterations: it + 1,
            });
        }
        // Give up early on a diverging iteration.
        if it >= 2 && closure > 2.0 * last {
            break;
        }
        last = closure;
        x.iter_mut().zip(&step).for_each(|(v, d)| *v -= d);
    }
    Err(Error::NotFound(format!(
        "the periodic-orbit iteration did not converge in {} shots",
        opts.max_iter
    )))
}

/// The periodic orbit at a given ū from a guess (y₀, T), for example a state and period
/// read off a long simulation; the phase condition is the section through the guess normal
/// to the flow.
pub fn periodic_orbit(
    family: &dyn Family,
    u: f64,
    y0: &[f64],
    period: f64,
    opts: &OrbitOptions,
    ctl: &Control<'_>,
) -> Result<Orbit> {
    let n = family.dim();
    let u = check_start(family, u, y0, period)?;
    let mut normal = vec![0.0; n];
    family.system(u)?.rhs(0.0, y0, &mut normal)?;
    if norm(&normal) == 0.0 {
        return Err(Error::invalid("y0", "is an equilibrium (f(y0) = 0)"));
    }
    let section = Section {
        point: y0.to_vec(),
        normal,
    };
    let mut guess = y0.to_vec();
    guess.extend([period, u]);
    correct(
        family,
        &guess,
        &section,
        &Constraint::fixed_u(n, u),
        opts,
        ctl,
    )
}

/// Half the peak-to-peak of every observable over one period, from `samples` equally spaced
/// points of the orbit (the integrator's continuous extension) with each extremum refined by
/// the parabola through it and its neighbours (error O(h⁴) in the sample spacing h).
pub fn amplitudes(
    family: &dyn Family,
    u: f64,
    y0: &[f64],
    period: f64,
    samples: usize,
    opts: &Options,
    ctl: &Control<'_>,
) -> Result<Vec<f64>> {
    let cancel = ctl.cancel;
    if samples < 8 {
        return Err(Error::invalid("samples", "must be at least 8"));
    }
    let sys = family.system(u)?;
    let t: Vec<f64> = (0..samples)
        .map(|k| period * k as f64 / samples as f64)
        .collect();
    let tr = flow(&*sys, y0, period, &t, opts, cancel)?;
    let names = family.observables().len();
    let mut obs = vec![0.0; names * samples];
    for k in 0..samples {
        family.observe(tr.state(k)?, &mut obs[k * names..(k + 1) * names]);
    }
    Ok((0..names)
        .map(|i| {
            let s: Vec<f64> = (0..samples).map(|k| obs[k * names + i]).collect();
            0.5 * (periodic_extremum(&s, 1.0) + periodic_extremum(&s, -1.0))
        })
        .collect())
}

/// sign · (the extremum of sign·s) of a periodic sampled signal, refined by a parabola.
fn periodic_extremum(s: &[f64], sign: f64) -> f64 {
    let n = s.len();
    let k = (0..n)
        .max_by(|&a, &b| (sign * s[a]).total_cmp(&(sign * s[b])))
        .unwrap_or(0);
    let (a, b, c) = (
        sign * s[(k + n - 1) % n],
        sign * s[k],
        sign * s[(k + 1) % n],
    );
    let curv = a - 2.0 * b + c;
    if curv < 0.0 {
        let p = 0.5 * (a - c) / curv;
        b - 0.25 * (a - c) * p
    } else {
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::HopfNormalForm;

    #[test]
    fn variational_monodromy_matches_finite_differences_of_the_flow() {
        // The monodromy from the variational equations against central differences of the
        // flow map itself (an independent computation), off any orbit.
        let hnf = HopfNormalForm::new(1.3, 1.0, -1.0, 0.0).unwrap();
        let fam = ModelFamily::new(&hnf);
        let opts = OrbitOptions::default().ode;
        let (u, y0, t) = (-0.1, [0.5, 0.2], 3.0);
        let shot = shoot(&fam, u, &y0, t, &opts, &Default::default()).unwrap();
        let flow = |y: &[f64], u: f64| {
            let sys = fam.system(u).unwrap();
            let te = [t];
            let tr = Problem::new(&*sys, y, t)
                .t_eval(&te)
                .options(opts)
                .solve()
                .unwrap();
            tr.state(0).unwrap().to_vec()
        };
        let h = 1e-5;
        for j in 0..2 {
            let (mut yp, mut ym) = (y0, y0);
            yp[j] += h;
            ym[j] -= h;
            let (fp, fm) = (flow(&yp, u), flow(&ym, u));
            for i in 0..2 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!((shot.monodromy[(i, j)] - fd).abs() < 1e-6, "M[{i},{j}]");
            }
        }
        let (fp, fm) = (flow(&y0, u + h), flow(&y0, u - h));
        for i in 0..2 {
            assert!((shot.du[i] - (fp[i] - fm[i]) / (2.0 * h)).abs() < 1e-6);
        }
    }

    #[test]
    fn default_jvp_matches_the_exact_derivative() {
        // ẏ = (y₁², sin y₀): J(y)v = (2y₁v₁, cos y₀ v₀), exact, against the central difference.
        struct S;
        impl OdeSystem for S {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
                dy[0] = y[1] * y[1];
                dy[1] = y[0].sin();
                Ok(())
            }
        }
        let (y, v) = ([0.7, -1.3], [0.4, 2.0]);
        let mut out = [0.0; 2];
        S.jvp(0.0, &y, &v, &mut out).unwrap();
        let exact = [2.0 * y[1] * v[1], y[0].cos() * v[0]];
        for i in 0..2 {
            assert!(
                (out[i] - exact[i]).abs() < 1e-9 * exact[i].abs().max(1.0),
                "{out:?}"
            );
        }
    }

    #[test]
    fn reduced_linearisation_agrees_with_central_differences() {
        // The three-mode ROM of the subcritical aerofoil (K = 5, p = 3): its exact JVP,
        // Jacobian and ū-derivative against central differences of its right-hand side (an
        // independent computation). The reduced dynamics are polynomial of degree 5 in the
        // state and 3 in ū, so a central difference with step h is the derivative plus
        // h²/6 times a third derivative plus O(h⁴): at h = 1e-3 (state entries ≈ 0.3) it
        // agrees to ≈ 1e-7 relative or better, and halving h divides the disagreement by 4
        // (rounding, ε‖f‖/h ≈ 1e-13, is negligible above 1e-10).
        use crate::linalg::eigen::ModeSelector;
        use crate::models::aerofoil::{Aerofoil, AerofoilParams};
        use crate::rom::RomOptions;
        let af = Aerofoil::new(AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        })
        .unwrap();
        let ul = eigen::dense_flutter(&af, 1.0, 20.0).unwrap().u;
        let modes = [
            ModeSelector::Critical,
            ModeSelector::Near(C64::new(-0.0438, 0.0759)),
            ModeSelector::Near(C64::new(-0.03178, 0.0)),
        ];
        let rom = Rom::build(&af, ul, &modes, RomOptions::default()).unwrap();
        let fam = RomFamily::new(&rom);
        let n = fam.dim();
        let u = 0.95 * ul;
        let sys = fam.system(u).unwrap();
        assert!(sys.gives_parameter_derivative());
        let y = [0.31, -0.22, 0.05, 0.17, -0.28];
        let v = [0.4, 1.0, -0.6, 0.3, 0.8];
        let (mut f, mut jac, mut du) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n]);
        sys.linearise(0.0, &y, &mut f, &mut jac, &mut du).unwrap();
        let mut f0 = vec![0.0; n];
        sys.rhs(0.0, &y, &mut f0).unwrap();
        assert_eq!(f, f0);
        let rel = |a: &[f64], b: &[f64]| {
            let d: f64 = a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum();
            (d / b.iter().map(|q| q * q).sum::<f64>()).sqrt()
        };
        // Central difference of the right-hand side along `dir` (state) or in ū.
        let fd_y = |dir: &[f64], h: f64| {
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            let yp: Vec<f64> = y.iter().zip(dir).map(|(p, q)| p + h * q).collect();
            let ym: Vec<f64> = y.iter().zip(dir).map(|(p, q)| p - h * q).collect();
            sys.rhs(0.0, &yp, &mut a).unwrap();
            sys.rhs(0.0, &ym, &mut b).unwrap();
            a.iter()
                .zip(&b)
                .map(|(p, q)| (p - q) / (2.0 * h))
                .collect::<Vec<_>>()
        };
        let check = |exact: &[f64], fd: &dyn Fn(f64) -> Vec<f64>, what: &str| {
            let (e1, e2) = (rel(&fd(1e-3), exact), rel(&fd(5e-4), exact));
            println!("{what}: relative disagreement {e1:.2e} at h = 1e-3, {e2:.2e} at h/2");
            assert!(e1 < 1e-5, "{what}: {e1}");
            // The ratio is only meaningful well above rounding (a column dominated by the
            // linear part agrees to ≈ 1e-12 already).
            assert!(
                e1 < 1e-10 || (e1 / e2 - 4.0).abs() < 0.05,
                "{what}: {e1} {e2}"
            );
        };
        let mut jv = vec![0.0; n];
        sys.jvp(0.0, &y, &v, &mut jv).unwrap();
        check(&jv, &|h| fd_y(&v, h), "jvp");
        for j in 0..n {
            let mut e = [0.0; 5];
            e[j] = 1.0;
            check(
                &jac[j * n..(j + 1) * n],
                &|h| fd_y(&e, h),
                "jacobian column",
            );
        }
        // J·v from the Jacobian equals the directional derivative to rounding.
        let jv2: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| jac[j * n + i] * v[j]).sum())
            .collect();
        assert!(rel(&jv2, &jv) < 1e-13, "{}", rel(&jv2, &jv));
        let fd_u = |h: f64| {
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            fam.system(u + h).unwrap().rhs(0.0, &y, &mut a).unwrap();
            fam.system(u - h).unwrap().rhs(0.0, &y, &mut b).unwrap();
            a.iter()
                .zip(&b)
                .map(|(p, q)| (p - q) / (2.0 * h))
                .collect::<Vec<_>>()
        };
        // ū is about 6: the same relative steps.
        check(&du, &|h| fd_u(6.0 * h), "du");
    }

    #[test]
    fn floquet_puts_the_trivial_multiplier_first() {
        let m = Mat::from_fn(3, 3, |i, j| match (i, j) {
            (0, 0) => 0.5,
            (1, 1) => 1.0 + 1e-9,
            (2, 2) => -0.9,
            _ => 0.0,
        });
        let f = floquet(m.as_ref()).unwrap();
        assert!((f.multipliers[0].re - 1.0).abs() < 1e-8);
        assert!((f.multipliers[1].re + 0.9).abs() < 1e-12);
        assert!(f.stable && f.trivial_error < 2e-9);
    }

    #[test]
    fn extremum_refinement_is_exact_for_a_sine_to_sample_accuracy() {
        let s: Vec<f64> = (0..64)
            .map(|k| 0.3 * (2.0 * std::f64::consts::PI * (k as f64 + 0.37) / 64.0).sin())
            .collect();
        let a = 0.5 * (periodic_extremum(&s, 1.0) + periodic_extremum(&s, -1.0));
        assert!((a - 0.3).abs() < 1e-5 * 0.3, "{a}");
    }
}
