//! A flexible cantilever wing (the Goland wing by default) in SI units: Euler–Bernoulli
//! bending and linear torsion finite elements, unsteady strip-theory aerodynamics with the
//! same Wagner and Küssner indicial functions as the [`aerofoil`](crate::models::aerofoil), and an
//! optional polynomial torsion spring at the root.
//!
//! # Conventions
//! * Span coordinate y ∈ [0, L] from the root; bending deflection w(y, t) positive **up**,
//!   twist θ(y, t) positive **nose up**; time t in seconds; the bifurcation parameter is the
//!   flight speed U in m/s; the gust velocity `Theta::wg` is an upward gust in m/s.
//! * Semi-chord b = c/2; the elastic axis lies a semi-chords aft of mid-chord
//!   (a = 2·`elastic_axis` − 1 with `elastic_axis` the fraction of chord from the leading
//!   edge); the centre of gravity lies x_θ = (`centre_of_gravity` − `elastic_axis`)·c aft of
//!   the elastic axis; m is the mass per unit span and I_θ the mass moment of inertia per
//!   unit span about the elastic axis.
//! * Degrees of freedom per node: [w, w′ = ∂w/∂y, θ], node by node from the root. A clamped
//!   root removes node 0; with a root spring the root twist θ₀ is kept as DOF 0 (bending
//!   stays clamped). There are n_q = 3N (+1) nodal DOFs d.
//! * The state holds the **strains** q = S d instead of d ([`Wing::strains`],
//!   [`Wing::displacements`]): in the bending slots of node i the curvatures w″ at the two
//!   ends of element i (κ_in, κ_out: w″ is linear on a Hermite element,
//!   [κ_in, κ_out] = D_κ[w, w′]ₑ with D_κ = h⁻²[−6, −4h, 6, −2h; 6, 2h, −6, 4h]); the twists
//!   stay nodal. Velocities, lag states and loads stay on the nodal DOFs.
//!
//! # Structure
//! Per unit span the kinetic and strain energies are
//! T = ½∫(m ẇ² − 2 m x_θ ẇ θ̇ + I_θ θ̇²) dy (the c.g. moves by w − x_θθ) and
//! V = ½∫(EI w″² + GJ θ′²) dy + ½k_θθ₀² + k_θ(β₃θ₀⁴/4 + β₅θ₀⁶/6).
//! With element length h, w interpolated by the Hermite cubics H (on DOFs w₁, w′₁, w₂, w′₂)
//! and θ by the linear functions Λ (on θ₁, θ₂), the element Gram matrices are
//! G_ww = ∫HᵀH = h/420·[156, 22h, 54, −13h; 22h, 4h², 13h, −3h²; 54, 13h, 156, −22h;
//! −13h, −3h², −22h, 4h²], G_wθ = ∫HᵀΛ = h·[7/20, 3/20; h/20, h/30; 3/20, 7/20; −h/30, −h/20],
//! G_θθ = ∫ΛᵀΛ = h/6·[2, 1; 1, 2], and
//!
//! * M_s = [m G_ww, −m x_θ G_wθ; −m x_θ G_θw, I_θ G_θθ],
//! * K_s = [EI/h³·[12, 6h, −12, 6h; 6h, 4h², −6h, 2h²; −12, −6h, 12, −6h; 6h, 2h², −6h, 4h²], 0;
//!   0, GJ/h·[1, −1; −1, 1]] (+ k_θ on θ₀); on the strains the bending part is
//!   D_κᵀ·EI G_κ·D_κ with ∫w″² = κᵀG_κκ, G_κ = h/6·[2, 1; 1, 2], so that K_s = K_q S with
//!   K_q = [D_κᵀ EI G_κ, 0; 0, GJ/h·[1, −1; −1, 1]] (+ k_θ),
//! * C_s = α M_s + β K_s (Rayleigh damping, `damping_mass` α in 1/s, `damping_stiffness` β in s).
//!
//! # Aerodynamics
//! On each strip, with Q = −ẇ + Uθ + b(½ − a)θ̇ the downwash at three-quarter chord and
//! s = Ut/b the reduced time, Theodorsen's loads per unit span in Wagner's indicial form are
//!
//! * lift (up) L = πρb²(−ẅ + Uθ̇ − baθ̈) + 2πρUb·Q_W,
//! * moment about the elastic axis (nose up) M = πρb²(−baẅ − Ub(½ − a)θ̇ − b²(⅛ + a²)θ̈)
//!   + b(½ + a)·2πρUb·Q_W,
//!
//! where Q_W(s) = Q(0)Φ(s) + ∫₀ˢ Q′(σ)Φ(s − σ)dσ with Jones's Wagner function
//! Φ(s) = 1 − Ψ₁e^{−ε₁s} − Ψ₂e^{−ε₂s} ([`WAGNER`]). One integration by parts gives
//! Q_W = Φ(0)Q + Σᵢ Ψᵢεᵢzᵢ with the lag states dzᵢ/dt = (U/b)(Q − εᵢzᵢ), zᵢ(0) = 0: the
//! lag states filter Q itself, so no initial-condition forcing arises
//! ([`Residual::initial_forcing`] is empty) for any initial state. In the frequency domain
//! this is Theodorsen's theory with Jones's C(k) = 1 − Ψ₁ik/(ik + ε₁) − Ψ₂ik/(ik + ε₂).
//!
//! Because Q is linear in the DOFs, the lag fields zᵢ(y) are interpolated with the same
//! shape functions as the motion, with two lag states per nodal DOF (q_z,i filters
//! E_v ḋ + U E_p d, E_v = −1 on w, w′ and b(½ − a) on θ; E_p = 1 on θ, 0 elsewhere). The
//! model is then the exact Galerkin discretisation of strip theory with Jones's C(k). The
//! consistent loads are Fᵀδq = ∫(L δw + M δθ)dy, which gives with
//! P = [G_ww, G_wθ; b(½ + a)G_θw, b(½ + a)G_θθ] (the lift acts at the quarter chord):
//!
//! * apparent mass M_a = πρb²[G_ww, ba G_wθ; ba G_θw, b²(⅛ + a²)G_θθ],
//! * apparent damping C_nc = [0, −πρb²G_wθ; 0, πρb³(½ − a)G_θθ] (times U),
//! * circulatory load 2πρbU P(Φ(0)(E_v ḋ + U E_p d) + Σᵢ Ψᵢεᵢ q_z,i).
//!
//! The gust (Küssner function [`KUSSNER`], Ψ(0) = 0) arrives at once along the whole span
//! (no penetration delay): its lift 2πρUb Σₖ Ψₖεₖgₖ with dgₖ/dt = (U/b)(w_g − εₖgₖ) acts at
//! the quarter chord of every strip, loading the DOFs through ℓ = ∫[H, b(½ + a)Λ]ᵀdy.
//!
//! # First-order system
//! With M = M_s + M_a, v = ḋ the nodal velocities and W = [q, v, q_z,1, q_z,2, g₁, g₂]
//! (n = 4n_q + 2 states):
//!
//! * q̇ = S v,
//! * M v̇ = −K_q(q + β S v) − α M_s v + U(F_v v + Σᵢ 2πρbΨᵢεᵢ P q_z,i + 2πρb Σₖ Ψₖεₖ gₖ ℓ) + U² F_q q
//!   − k_θ(β₃θ₀³ + β₅θ₀⁵)e_θ₀, with F_v = −C_nc + 2πρbΦ(0) P E_v and F_q = 2πρbΦ(0) P E_p,
//! * q̇_z,i = (U/b)(E_v v − εᵢ q_z,i) + (U²/b) E_p q (E_p picks the twists, which q keeps),
//! * ġₖ = (U/b)(w_g − εₖ gₖ).
//!
//! The linear part is A(U) = A₀ + U A₁ + U² A₂ exactly, which gives the ∂ʲ/∂Uʲ forms. The
//! residual costs sparse products and one banded sparse Cholesky solve with M: O(n). The
//! Jacobian's velocity rows are M⁻¹(·), which is full because M⁻¹ is; the pair
//! [`Wing::descriptor`] (E Ẇ = Â W, E = [I, 0, 0; βK_q, M, 0; 0, 0, I]) is sparse for
//! large models; [`crate::integrate::implicit`] integrates it with E as the mass matrix.
//!
//! # Accuracy
//! The in-vacuo frequencies converge from above to the exact coupled solution at the rate
//! of the torsion elements, O(h²) (bending alone converges as O(h⁴)); with the Goland data
//! the exact values are 48.152, 95.703, 243.73 rad/s (the coupled first mode lies below the
//! uncoupled first bending frequency 49.49 rad/s). The flutter point converges as O(h²) to
//! about 137.33 m/s and 69.35 rad/s with Jones's C(k) (Theodorsen's exact C(k) on the same
//! discretisation: about 137.0 m/s and 70.0 rad/s; Goland's published 137.2 m/s, 70.7 rad/s).
//!
//! Why strains: with nodal deflections as states the elastic load −K_s d of a smooth shape
//! is the near-cancelling sum of entries of size EI/h³, so rounding perturbs the low
//! modes by about ε(ω_max/ω₁)² ∝ εN⁴: 10⁻⁵ relative at N = 1000, 40 % at N = 10⁴ (first
//! bending frequency by shift-invert on the pencil, `benches/beam_conditioning.py`). On the
//! strains S and K_q each lose only about εN², the same pencil gives 3·10⁻¹³ at N = 1000
//! and 3·10⁻¹⁰ at N = 10⁴ (the flutter point at N = 10⁴: 137.334693 m/s), and
//! stiffness-proportional damping is applied as βK_q(Sv) rather than through an assembled
//! βK_s (which would bring the N⁴ back in the damping).
//!
//! The first-order system is stiff: ‖A‖ grows like ω_max² ∝ N⁴ (about 5·10¹² at N = 32 and
//! 1.5·10¹⁴ at N = 64). The dense path (`model::jacobian` with `eigen::decompose`, which does
//! not balance) agrees with the frequency-domain flutter solution to 10⁻⁸ up to N = 16, to
//! 3·10⁻⁶ at N = 32, and at N = 64 returns spurious unstable high-frequency eigenvalues
//! (a balanced LAPACK eigensolver on the same Jacobian does not; `eigen::decompose` now
//! balances). For large N, [`crate::stability::flutter`] uses the sparse
//! [`Wing::descriptor`] pencil ([`crate::model::LinearPart::Descriptor`]) with shift-invert about
//! the in-vacuo frequencies ([`Residual::mode_frequencies`]), and
//! [`Wing::natural_frequencies`] above [`DENSE_DOFS`] uses shift-invert on the in-vacuo
//! pencil.
//!
//! ```
//! use rom_core::{stability, Wing, WingParams};
//! let wing = Wing::new(WingParams { n_elements: 4, ..Default::default() })?;
//! let omega = wing.natural_frequencies(2)?; // rad/s, in vacuo
//! assert!((omega[0] - 48.1762).abs() < 1e-3);
//! let f = stability::flutter(&wing, Some(125.0), Some(155.0))?; // U in m/s
//! assert!((f.u - 138.6034).abs() < 1e-3 && (f.frequency - 69.5677).abs() < 1e-3);
//! # Ok::<(), rom_core::Error>(())
//! ```

use crate::error::{finite, non_negative, positive, Error, Result};
use crate::model::{Output, Residual, Theta};
use crate::models::aerofoil::{KUSSNER, WAGNER};
use faer::sparse::{SparseColMat, SymbolicSparseColMat, Triplet};
use faer::{Mat, MatMut, Par, Side};
use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, SMatrix, Vector2, Vector4};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// The largest number of DOFs whose [`Wing::natural_frequencies`] are computed dense.
pub const DENSE_DOFS: usize = 400;

/// The largest number of elements accepted.
pub const MAX_ELEMENTS: usize = 100_000;

/// Elements of the coarse copy on which [`Residual::mode_frequencies`] computes the wing's
/// low natural frequencies.
pub const BAND_ELEMENTS: usize = 16;

type Matrix6 = SMatrix<f64, 6, 6>;
type Vector6 = SMatrix<f64, 6, 1>;

/// Parameters of the wing; the defaults are the Goland wing (Goland 1945) at sea level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingParams {
    /// Number of finite elements N along the semi-span.
    pub n_elements: usize,
    /// Semi-span L (m).
    pub semi_span: f64,
    /// Chord c (m); the semi-chord is b = c/2.
    pub chord: f64,
    /// Elastic-axis position as a fraction of the chord from the leading edge.
    pub elastic_axis: f64,
    /// Centre-of-gravity position as a fraction of the chord from the leading edge.
    pub centre_of_gravity: f64,
    /// Mass per unit span m (kg/m).
    pub mass: f64,
    /// Mass moment of inertia per unit span about the elastic axis I_θ (kg·m²/m).
    pub inertia: f64,
    /// Bending stiffness EI (N·m²).
    pub ei: f64,
    /// Torsional stiffness GJ (N·m²).
    pub gj: f64,
    /// Air density ρ (kg/m³).
    pub rho: f64,
    /// Root torsion-spring stiffness k_θ (N·m/rad); `None` clamps the root.
    pub root_stiffness: Option<f64>,
    /// Cubic root-spring coefficient β₃ (1/rad²).
    pub beta3: f64,
    /// Quintic root-spring coefficient β₅ (1/rad⁴).
    pub beta5: f64,
    /// Mass-proportional Rayleigh damping α (1/s).
    pub damping_mass: f64,
    /// Stiffness-proportional Rayleigh damping β (s).
    pub damping_stiffness: f64,
}

impl Default for WingParams {
    fn default() -> Self {
        WingParams {
            n_elements: 16,
            semi_span: 6.096,
            chord: 1.8288,
            elastic_axis: 0.33,
            centre_of_gravity: 0.43,
            mass: 35.71,
            inertia: 8.64,
            ei: 9.77e6,
            gj: 0.987e6,
            rho: 1.225,
            root_stiffness: None,
            beta3: 0.0,
            beta5: 0.0,
            damping_mass: 0.0,
            damping_stiffness: 0.0,
        }
    }
}

impl WingParams {
    /// Semi-chord b (m).
    pub fn semi_chord(&self) -> f64 {
        0.5 * self.chord
    }

    /// Elastic-axis position a in semi-chords aft of mid-chord.
    pub fn a(&self) -> f64 {
        2.0 * self.elastic_axis - 1.0
    }

    /// Centre-of-gravity offset x_θ aft of the elastic axis (m).
    pub fn x_theta(&self) -> f64 {
        (self.centre_of_gravity - self.elastic_axis) * self.chord
    }

    /// The conditions of [`Wing::new`], each failure naming its parameter.
    fn validate(&self) -> Result<()> {
        if self.n_elements == 0 || self.n_elements > MAX_ELEMENTS {
            return Err(Error::invalid(
                "n_elements",
                format!("must be in 1..={MAX_ELEMENTS}, got {}", self.n_elements),
            ));
        }
        positive("semi_span", self.semi_span)?;
        positive("chord", self.chord)?;
        for (name, x) in [
            ("elastic_axis", self.elastic_axis),
            ("centre_of_gravity", self.centre_of_gravity),
        ] {
            if !(0.0..=1.0).contains(&x) {
                return Err(Error::invalid(
                    name,
                    format!("must be a fraction of the chord in [0, 1], got {x}"),
                ));
            }
        }
        positive("mass", self.mass)?;
        positive("inertia", self.inertia)?;
        positive("ei", self.ei)?;
        positive("gj", self.gj)?;
        non_negative("rho", self.rho)?;
        non_negative("damping_mass", self.damping_mass)?;
        non_negative("damping_stiffness", self.damping_stiffness)?;
        finite("beta3", self.beta3)?;
        finite("beta5", self.beta5)?;
        match self.root_stiffness {
            Some(k) => {
                positive("root_stiffness", k)?;
            }
            None => {
                for (name, x) in [("beta3", self.beta3), ("beta5", self.beta5)] {
                    if x != 0.0 {
                        return Err(Error::invalid(
                            name,
                            "acts on the root spring: give root_stiffness, or leave it 0 for a clamped root",
                        ));
                    }
                }
            }
        }
        let xt = self.x_theta();
        if self.inertia <= self.mass * xt * xt {
            return Err(Error::invalid(
                "inertia",
                format!(
                    "must exceed mass·x_theta² = {} (the inertia about the c.g. must be positive), got {}",
                    self.mass * xt * xt,
                    self.inertia
                ),
            ));
        }
        Ok(())
    }
}

/// A sparse matrix in compressed rows, for the residual's matrix–vector products.
#[derive(Debug, Clone, PartialEq)]
struct Csr {
    nrows: usize,
    ncols: usize,
    ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl Csr {
    /// Sums duplicate entries of the triplets (row, column, value).
    fn from_triplets(nrows: usize, ncols: usize, mut t: Vec<(usize, usize, f64)>) -> Self {
        t.sort_unstable_by_key(|&(r, c, _)| (r, c));
        let mut ptr = vec![0; nrows + 1];
        let (mut col, mut val): (Vec<usize>, Vec<f64>) = (Vec::new(), Vec::new());
        let mut last = None;
        for (r, c, v) in t {
            if last == Some((r, c)) {
                *val.last_mut().expect("entry") += v;
            } else {
                col.push(c);
                val.push(v);
                ptr[r + 1] += 1;
                last = Some((r, c));
            }
        }
        for r in 0..nrows {
            ptr[r + 1] += ptr[r];
        }
        Csr {
            nrows,
            ncols,
            ptr,
            col,
            val,
        }
    }

    /// y += α A x.
    fn mul_add(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        if alpha == 0.0 {
            return;
        }
        for (r, yr) in y.iter_mut().enumerate().take(self.nrows) {
            let mut s = 0.0;
            for k in self.ptr[r]..self.ptr[r + 1] {
                s += self.val[k] * x[self.col[k]];
            }
            *yr += alpha * s;
        }
    }

    /// The entries (row, column, value).
    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.nrows).flat_map(move |r| {
            (self.ptr[r]..self.ptr[r + 1]).map(move |k| (r, self.col[k], self.val[k]))
        })
    }

    fn to_dense(&self) -> Mat<f64> {
        let mut a = Mat::zeros(self.nrows, self.ncols);
        for (r, c, v) in self.entries() {
            a[(r, c)] += v;
        }
        a
    }

    fn to_faer(&self) -> SparseColMat<usize, f64> {
        let t: Vec<_> = self
            .entries()
            .map(|(r, c, v)| Triplet::new(r, c, v))
            .collect();
        SparseColMat::try_new_from_triplets(self.nrows, self.ncols, &t)
            .expect("valid, duplicate-free triplets")
    }
}

/// The element matrices of one element of length h (see the module documentation).
struct Element {
    /// ∫HᵀH.
    gww: Matrix4<f64>,
    /// ∫HᵀΛ.
    gwt: Matrix4x2<f64>,
    /// ∫ΛᵀΛ.
    gtt: Matrix2<f64>,
    /// ∫H″ᵀH″.
    kb: Matrix4<f64>,
    /// The end curvatures [w″(0), w″(h)] = D_κ[w₁, w′₁, w₂, w′₂] (w″ is linear on the
    /// element).
    curvature: Matrix2x4<f64>,
    /// ∫w″² = κᵀG_κκ for the end curvatures κ: G_κ = h/6·[2, 1; 1, 2].
    gkk: Matrix2<f64>,
    /// ∫Λ′ᵀΛ′.
    kt: Matrix2<f64>,
    /// ∫Hᵀ.
    iw: Vector4<f64>,
    /// ∫Λᵀ.
    it: Vector2<f64>,
}

impl Element {
    fn new(h: f64) -> Self {
        let h2 = h * h;
        Element {
            gww: Matrix4::new(
                156.0,
                22.0 * h,
                54.0,
                -13.0 * h,
                22.0 * h,
                4.0 * h2,
                13.0 * h,
                -3.0 * h2,
                54.0,
                13.0 * h,
                156.0,
                -22.0 * h,
                -13.0 * h,
                -3.0 * h2,
                -22.0 * h,
                4.0 * h2,
            ) * (h / 420.0),
            gwt: Matrix4x2::new(
                7.0 / 20.0,
                3.0 / 20.0,
                h / 20.0,
                h / 30.0,
                3.0 / 20.0,
                7.0 / 20.0,
                -h / 30.0,
                -h / 20.0,
            ) * h,
            gtt: Matrix2::new(2.0, 1.0, 1.0, 2.0) * (h / 6.0),
            kb: Matrix4::new(
                12.0,
                6.0 * h,
                -12.0,
                6.0 * h,
                6.0 * h,
                4.0 * h2,
                -6.0 * h,
                2.0 * h2,
                -12.0,
                -6.0 * h,
                12.0,
                -6.0 * h,
                6.0 * h,
                2.0 * h2,
                -6.0 * h,
                4.0 * h2,
            ) / (h2 * h),
            curvature: Matrix2x4::new(-6.0, -4.0 * h, 6.0, -2.0 * h, 6.0, 2.0 * h, -6.0, 4.0 * h)
                / h2,
            gkk: Matrix2::new(2.0, 1.0, 1.0, 2.0) * (h / 6.0),
            kt: Matrix2::new(1.0, -1.0, -1.0, 1.0) / h,
            iw: Vector4::new(0.5, h / 12.0, 0.5, -h / 12.0) * h,
            it: Vector2::new(0.5, 0.5) * h,
        }
    }
}

/// Local element DOFs [w₁, w′₁, θ₁, w₂, w′₂, θ₂]: where the Hermite (bending) and the
/// linear (torsion) shape functions sit.
const BENDING: [usize; 4] = [0, 1, 3, 4];
const TORSION: [usize; 2] = [2, 5];

/// The 6 × 6 element matrix with bending–bending, bending–torsion, torsion–bending and
/// torsion–torsion blocks.
fn blocks(
    ww: &Matrix4<f64>,
    wt: &Matrix4x2<f64>,
    tw: &Matrix2x4<f64>,
    tt: &Matrix2<f64>,
) -> Matrix6 {
    let mut e = Matrix6::zeros();
    for (i, &r) in BENDING.iter().enumerate() {
        for (j, &c) in BENDING.iter().enumerate() {
            e[(r, c)] = ww[(i, j)];
        }
        for (j, &c) in TORSION.iter().enumerate() {
            e[(r, c)] = wt[(i, j)];
            e[(c, r)] = tw[(j, i)];
        }
    }
    for (i, &r) in TORSION.iter().enumerate() {
        for (j, &c) in TORSION.iter().enumerate() {
            e[(r, c)] = tt[(i, j)];
        }
    }
    e
}

/// The Goland-type cantilever wing as a full-order model Ẇ = R(W, Θ).
#[derive(Debug)]
pub struct Wing {
    /// The parameters it was built from.
    pub params: WingParams,
    /// Number of structural DOFs n_q.
    nq: usize,
    /// Structural mass M_s and stiffness K_s (with k_θ) on the nodal DOFs.
    ms: Csr,
    ks: Csr,
    /// The strain rates from the nodal velocities, q̇ = S v (D_κ on the curvatures, the
    /// identity on the twists).
    kin: Csr,
    /// The elastic loads from the strains, K_q q (D_κᵀEI G_κ on the curvatures, GJ K_θθ and
    /// k_θ on the twists), with K_q S = K_s.
    kq: Csr,
    /// Total mass M = M_s + M_a and its sparse Cholesky factor.
    m: Csr,
    m_llt: crate::linalg::sparse::Cholesky,
    /// Mass-proportional damping α M_s (the stiffness-proportional part acts through K_q).
    cs: Csr,
    /// F_v, F_q and P of the module documentation.
    fv: Csr,
    fq: Csr,
    p: Csr,
    /// E_v and E_p as diagonals.
    ev: Vec<f64>,
    ep: Vec<f64>,
    /// Gust load vector ℓ.
    gust_load: Vec<f64>,
    /// Index of θ₀ among the DOFs (root spring only) and M⁻¹e_θ₀.
    root: Option<(usize, Vec<f64>)>,
    /// The descriptor pair's sparsity, assembled at the first [`Wing::descriptor`].
    pencil: OnceLock<Pencil>,
    /// The sparsity analysis of Â − σE, computed at the first shift-invert analysis and
    /// kept for the later ones (the same pattern at every U).
    analysis: crate::linalg::shift_invert::AnalysisCache,
}

/// The descriptor pair (E, Â(U)) with its sparsity fixed: E, constant in U, and Â's pattern
/// with each of its entries' terms sᵢ(U)·v (a block's scale at U times a stored value), so
/// that Â at a new U is a sum over the terms, without sorting.
#[derive(Debug)]
struct Pencil {
    e: SparseColMat<usize, f64>,
    a: SymbolicSparseColMat<usize>,
    /// The terms in the order of Â's entries: the index of the scale sᵢ(U), with
    /// [`NEXT_ENTRY`] set on the first term of each entry, and v.
    scale: Vec<u8>,
    value: Vec<f64>,
}

/// The flag of [`Pencil::scale`] that starts a new entry of Â.
const NEXT_ENTRY: u8 = 0x80;

/// Kind of a nodal DOF.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dof {
    W = 0,
    Slope = 1,
    Twist = 2,
}

/// The element matrices of the module documentation on the local DOFs
/// [w₁, w′₁, θ₁, w₂, w′₂, θ₂] of one element.
struct ElementMatrices {
    /// Structural mass M_s, stiffness K_s (without k_θ) and apparent mass M_a.
    ms: Matrix6,
    ks: Matrix6,
    ma: Matrix6,
    /// Apparent damping C_nc (per unit U).
    cnc: Matrix6,
    /// The load distribution P of the circulatory lift (acting at the quarter chord).
    p: Matrix6,
    /// The gust load ℓ = ∫[H, b(½ + a)Λ]ᵀ.
    gust: Vector6,
}

impl ElementMatrices {
    fn new(p: &WingParams, el: &Element) -> Self {
        let (b, a, m, xt) = (p.semi_chord(), p.a(), p.mass, p.x_theta());
        let (z2, z4) = (Matrix2x4::zeros(), Matrix4x2::zeros());
        let nc = PI * p.rho * b * b;
        let arm = b * (0.5 + a);
        let mut gust = Vector6::zeros();
        for (i, &r) in BENDING.iter().enumerate() {
            gust[r] = el.iw[i];
        }
        for (i, &r) in TORSION.iter().enumerate() {
            gust[r] = arm * el.it[i];
        }
        ElementMatrices {
            ms: blocks(
                &(el.gww * m),
                &(el.gwt * (-m * xt)),
                &(el.gwt.transpose() * (-m * xt)),
                &(el.gtt * p.inertia),
            ),
            ks: blocks(&(el.kb * p.ei), &z4, &z2, &(el.kt * p.gj)),
            ma: blocks(
                &(el.gww * nc),
                &(el.gwt * (nc * b * a)),
                &(el.gwt.transpose() * (nc * b * a)),
                &(el.gtt * (nc * b * b * (0.125 + a * a))),
            ),
            cnc: blocks(
                &Matrix4::zeros(),
                &(el.gwt * (-nc)),
                &z2,
                &(el.gtt * (nc * b * (0.5 - a))),
            ),
            p: blocks(
                &el.gww,
                &el.gwt,
                &(el.gwt.transpose() * arm),
                &(el.gtt * arm),
            ),
            gust,
        }
    }
}

/// The numbering of the nodal DOFs: node by node from the root, [w, w′, θ] each; a clamped
/// root has none at node 0, a root spring keeps its twist θ₀ as DOF 0.
struct Dofs {
    n_el: usize,
    root_spring: bool,
}

impl Dofs {
    /// n_q = 3N (+1).
    fn count(&self) -> usize {
        3 * self.n_el + usize::from(self.root_spring)
    }

    fn dof(&self, node: usize, kind: Dof) -> Option<usize> {
        match (node, self.root_spring) {
            (0, false) => None,
            (0, true) => (kind == Dof::Twist).then_some(0),
            (i, s) => Some(usize::from(s) + 3 * (i - 1) + kind as usize),
        }
    }

    /// Element e's local DOFs (nodes e and e + 1) as global ones.
    fn local(&self, e: usize) -> [Option<usize>; 6] {
        [
            self.dof(e, Dof::W),
            self.dof(e, Dof::Slope),
            self.dof(e, Dof::Twist),
            self.dof(e + 1, Dof::W),
            self.dof(e + 1, Dof::Slope),
            self.dof(e + 1, Dof::Twist),
        ]
    }

    /// Σₑ of the element matrix on every element, plus `extra` entries.
    fn assemble(&self, e6: &Matrix6, extra: &[(usize, usize, f64)]) -> Csr {
        let mut t = Vec::with_capacity(36 * self.n_el + extra.len());
        for e in 0..self.n_el {
            let map = self.local(e);
            for (i, gi) in map.iter().enumerate() {
                for (j, gj) in map.iter().enumerate() {
                    if let (Some(r), Some(c)) = (gi, gj) {
                        if e6[(i, j)] != 0.0 {
                            t.push((*r, *c, e6[(i, j)]));
                        }
                    }
                }
            }
        }
        t.extend_from_slice(extra);
        let nq = self.count();
        Csr::from_triplets(nq, nq, t)
    }

    /// Σₑ of the element vector on every element.
    fn assemble_vector(&self, v6: &Vector6) -> Vec<f64> {
        let mut v = vec![0.0; self.count()];
        for e in 0..self.n_el {
            for (i, g) in self.local(e).iter().enumerate() {
                if let Some(r) = g {
                    v[*r] += v6[i];
                }
            }
        }
        v
    }

    /// S (the strains from the nodal DOFs) and K_q (the elastic loads from the strains,
    /// with k_θ in `root_k`), K_q S = K_s. Element e's end curvatures sit in the bending
    /// slots of its outboard node e + 1; the twists stay nodal.
    fn strain_operators(
        &self,
        el: &Element,
        ei: f64,
        gj: f64,
        root_k: &[(usize, usize, f64)],
    ) -> (Csr, Csr) {
        let loads = el.curvature.transpose() * (el.gkk * ei);
        let (mut kin_t, mut kq_t) = (Vec::new(), root_k.to_vec());
        for e in 0..self.n_el {
            let slots = [self.dof(e + 1, Dof::W), self.dof(e + 1, Dof::Slope)]
                .map(|d| d.expect("node e + 1 > 0"));
            let nodal = [
                self.dof(e, Dof::W),
                self.dof(e, Dof::Slope),
                self.dof(e + 1, Dof::W),
                self.dof(e + 1, Dof::Slope),
            ];
            for (r, &slot) in slots.iter().enumerate() {
                for (j, d) in nodal.iter().enumerate() {
                    if let Some(d) = *d {
                        kin_t.push((slot, d, el.curvature[(r, j)]));
                        kq_t.push((d, slot, loads[(j, r)]));
                    }
                }
            }
            let twists = [self.dof(e, Dof::Twist), self.dof(e + 1, Dof::Twist)];
            for (i, ti) in twists.iter().enumerate() {
                for (j, tj) in twists.iter().enumerate() {
                    if let (Some(r), Some(c)) = (ti, tj) {
                        kq_t.push((*r, *c, gj * el.kt[(i, j)]));
                    }
                }
            }
        }
        for i in 0..=self.n_el {
            if let Some(t) = self.dof(i, Dof::Twist) {
                kin_t.push((t, t, 1.0));
            }
        }
        let nq = self.count();
        (
            Csr::from_triplets(nq, nq, kin_t),
            Csr::from_triplets(nq, nq, kq_t),
        )
    }
}

impl Wing {
    /// Builds the wing. Every length, mass, inertia and stiffness must be positive and
    /// finite, the axis positions within the chord, I_θ > m x_θ² (a positive-definite mass
    /// matrix), ρ and the damping coefficients non-negative, `n_elements` in
    /// 1..=[`MAX_ELEMENTS`]; β₃ and β₅ need a root spring.
    pub fn new(p: WingParams) -> Result<Self> {
        p.validate()?;
        let dofs = Dofs {
            n_el: p.n_elements,
            root_spring: p.root_stiffness.is_some(),
        };
        let nq = dofs.count();
        let el = Element::new(p.semi_span / p.n_elements as f64);
        let e = ElementMatrices::new(&p, &el);
        let root_k: Vec<(usize, usize, f64)> = p
            .root_stiffness
            .map(|k| vec![(0, 0, k)])
            .unwrap_or_default();
        let ms = dofs.assemble(&e.ms, &[]);
        let ks = dofs.assemble(&e.ks, &root_k);
        let mtot = dofs.assemble(&(e.ms + e.ma), &[]);
        let cs = dofs.assemble(&(e.ms * p.damping_mass), &[]);
        let (kin, kq) = dofs.strain_operators(&el, p.ei, p.gj, &root_k);
        let pm = dofs.assemble(&e.p, &[]);
        let gust_load = dofs.assemble_vector(&e.gust);
        let (b, a) = (p.semi_chord(), p.a());
        let twist = |i: usize| (i + 3 - usize::from(dofs.root_spring)) % 3 == 2;
        let ev: Vec<f64> = (0..nq)
            .map(|i| if twist(i) { b * (0.5 - a) } else { -1.0 })
            .collect();
        let ep: Vec<f64> = (0..nq).map(|i| f64::from(u8::from(twist(i)))).collect();
        // F_v = −C_nc + 2πρbΦ(0) P E_v and F_q = 2πρbΦ(0) P E_p (column scalings of P).
        let phi0 = 1.0 - WAGNER[0] - WAGNER[1];
        let circ = 2.0 * PI * p.rho * b * phi0;
        let cnc = dofs.assemble(&e.cnc, &[]);
        let mut fv_t: Vec<_> = cnc.entries().map(|(r, c, v)| (r, c, -v)).collect();
        fv_t.extend(pm.entries().map(|(r, c, v)| (r, c, circ * v * ev[c])));
        let fv = Csr::from_triplets(nq, nq, fv_t);
        let fq = Csr::from_triplets(
            nq,
            nq,
            pm.entries()
                .filter(|&(_, c, _)| ep[c] != 0.0)
                .map(|(r, c, v)| (r, c, circ * v))
                .collect(),
        );
        let m_llt = crate::linalg::sparse::Cholesky::new(mtot.to_faer().as_ref())
            .ok_or_else(|| Error::invalid("inertia", "the mass matrix is not positive definite"))?;
        let mut wing = Wing {
            params: p,
            nq,
            ms,
            ks,
            kin,
            kq,
            m: mtot,
            m_llt,
            cs,
            fv,
            fq,
            p: pm,
            ev,
            ep,
            gust_load,
            root: None,
            pencil: OnceLock::new(),
            analysis: Default::default(),
        };
        if dofs.root_spring {
            let mut e0 = vec![0.0; nq];
            e0[0] = 1.0;
            wing.solve_mass(&mut e0);
            wing.root = Some((0, e0));
        }
        Ok(wing)
    }

    /// Number of structural DOFs n_q (3 per node; +1 for the root twist with a root spring).
    pub fn n_dofs(&self) -> usize {
        self.nq
    }

    /// Names of the structural DOFs: `w{i}`, `slope{i}`, `theta{i}` at node i (node 0 is
    /// the root).
    pub fn dof_names(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.nq);
        if self.root.is_some() {
            names.push("theta0".to_string());
        }
        for i in 1..=self.params.n_elements {
            names.extend([format!("w{i}"), format!("slope{i}"), format!("theta{i}")]);
        }
        names
    }

    /// Names of the strains q, the first n_q states: `kappa{i}_in` and `kappa{i}_out`, the
    /// curvature w″ (1/m) at the inboard and outboard end of element i (between nodes i − 1
    /// and i), where the DOFs `w{i}` and `slope{i}` sit; the twists `theta{i}` as in
    /// [`Wing::dof_names`].
    pub fn strain_names(&self) -> Vec<String> {
        self.dof_names()
            .into_iter()
            .map(|d| {
                if let Some(i) = d.strip_prefix("slope") {
                    format!("kappa{i}_out")
                } else if let Some(i) = d.strip_prefix('w') {
                    format!("kappa{i}_in")
                } else {
                    d
                }
            })
            .collect()
    }

    /// The strains q = S d (end curvatures and twists) of the nodal DOFs d
    /// ([`Wing::dof_names`] order); O(n_q).
    pub fn strains(&self, dofs: &[f64]) -> Result<Vec<f64>> {
        self.check_dofs("dofs", dofs)?;
        let mut q = vec![0.0; self.nq];
        self.kin.mul_add(1.0, dofs, &mut q);
        Ok(q)
    }

    /// The nodal DOFs d of the strains q, the inverse of [`Wing::strains`]: the slopes and
    /// deflections integrated from the clamped root, w′ᵢ = w′ᵢ₋₁ + h(κ_in + κ_out)/2 and
    /// wᵢ = wᵢ₋₁ + h w′ᵢ₋₁ + h²(κ_in/3 + κ_out/6) over element i; O(n_q).
    pub fn displacements(&self, strains: &[f64]) -> Result<Vec<f64>> {
        self.check_dofs("strains", strains)?;
        let s = usize::from(self.root.is_some());
        let h = self.params.semi_span / self.params.n_elements as f64;
        let mut d = strains.to_vec();
        let (mut w, mut slope) = (0.0, 0.0);
        for e in 0..self.params.n_elements {
            let (k_in, k_out) = (strains[s + 3 * e], strains[s + 3 * e + 1]);
            w += h * slope + h * h * (k_in / 3.0 + k_out / 6.0);
            slope += 0.5 * h * (k_in + k_out);
            d[s + 3 * e] = w;
            d[s + 3 * e + 1] = slope;
        }
        Ok(d)
    }

    fn check_dofs(&self, name: &str, x: &[f64]) -> Result<()> {
        if x.len() != self.nq {
            return Err(Error::invalid(
                name,
                format!("must have n_dofs = {} entries, got {}", self.nq, x.len()),
            ));
        }
        Ok(())
    }

    /// The structural mass matrix M_s (n_q × n_q, dense: for small models).
    pub fn structural_mass(&self) -> Mat<f64> {
        self.ms.to_dense()
    }

    /// The structural stiffness matrix K_s including k_θ (n_q × n_q, dense).
    pub fn structural_stiffness(&self) -> Mat<f64> {
        self.ks.to_dense()
    }

    /// The `k` lowest in-vacuo natural frequencies (rad/s, ascending). Up to
    /// [`DENSE_DOFS`] DOFs from the generalized symmetric problem K_s x = ω² M_s x solved
    /// dense (M_s = LLᵀ, eigenvalues of L⁻¹K_sL⁻ᵀ, O(n_q³)); above, by shift-invert about 0
    /// on the in-vacuo pencil of the strains, [I, 0; 0, M_s](q̇, v̇) = [0, S; −K_q, 0](q, v),
    /// whose eigenvalues are ±iω: O(n_q) work and memory.
    pub fn natural_frequencies(&self, k: usize) -> Result<Vec<f64>> {
        if k == 0 || k > self.nq {
            return Err(Error::invalid(
                "k",
                format!("must be in 1..={}, got {k}", self.nq),
            ));
        }
        if self.nq <= DENSE_DOFS {
            self.natural_frequencies_dense(k)
        } else {
            self.natural_frequencies_sparse(k)
        }
    }

    fn natural_frequencies_dense(&self, k: usize) -> Result<Vec<f64>> {
        let llt = self.ms.to_dense().llt(Side::Lower).map_err(|_| {
            Error::invalid("inertia", "the structural mass is not positive definite")
        })?;
        let l = llt.L();
        let mut x = self.ks.to_dense();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
        let mut s = x.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, s.as_mut(), Par::Seq);
        let ev = s
            .self_adjoint_eigenvalues(Side::Lower)
            .map_err(|_| Error::EigenFailed)?;
        Ok(ev.iter().take(k).map(|&l| l.max(0.0).sqrt()).collect())
    }

    fn natural_frequencies_sparse(&self, k: usize) -> Result<Vec<f64>> {
        let nq = self.nq;
        let mut e: Vec<Triplet<usize, usize, f64>> =
            (0..nq).map(|i| Triplet::new(i, i, 1.0)).collect();
        e.extend(
            self.ms
                .entries()
                .map(|(r, c, v)| Triplet::new(nq + r, nq + c, v)),
        );
        let mut a: Vec<(usize, usize, f64)> =
            self.kin.entries().map(|(r, c, v)| (r, nq + c, v)).collect();
        a.extend(self.kq.entries().map(|(r, c, v)| (nq + r, c, -v)));
        let e = SparseColMat::try_new_from_triplets(2 * nq, 2 * nq, &e).expect("valid triplets");
        let a = Csr::from_triplets(2 * nq, 2 * nq, a).to_faer();
        let pencil = crate::linalg::shift_invert::Linear::descriptor(e, a)?;
        // ±iω in pairs: the 2k eigenvalues nearest 0.
        let eig = crate::linalg::shift_invert::nearest_linear(
            &pencil,
            (2 * k).min(2 * nq),
            C64::new(0.0, 0.0),
            &crate::linalg::shift_invert::ShiftInvertOptions::default(),
        )?;
        let mut omega: Vec<f64> = eig
            .values
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| l.im)
            .collect();
        omega.sort_by(f64::total_cmp);
        if omega.len() < k {
            return Err(Error::NotFound(format!(
                "found {} of the {k} lowest natural frequencies",
                omega.len()
            )));
        }
        omega.truncate(k);
        Ok(omega)
    }

    /// The descriptor form E Ẇ = Â(U) W of the linear part, E = [I, 0, 0; βK_q, M, 0;
    /// 0, 0, I] with M = M_s + M_a (the stiffness-proportional damping βK_q q̇ of the
    /// strain rates moved to the left): both sparse, so that shift-invert eigen-analysis
    /// can factor Â − σE without forming M⁻¹. A(U) = E⁻¹Â(U). The sparsity is the same at
    /// every U (assembled at the first call and kept, so that a later U only sums the
    /// entries' terms; an entry whose terms vanish stays as an explicit zero).
    pub fn descriptor(&self, u: f64) -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>) {
        let pencil = self.pencil.get_or_init(|| self.pencil());
        let scales = self.descriptor_scales(u);
        let mut values: Vec<f64> = Vec::with_capacity(pencil.a.compute_nnz());
        for (&k, &v) in pencil.scale.iter().zip(&pencil.value) {
            let term = scales[usize::from(k & !NEXT_ENTRY)] * v;
            match values.last_mut() {
                Some(last) if k & NEXT_ENTRY == 0 => *last += term,
                _ => values.push(term),
            }
        }
        (
            pencil.e.clone(),
            SparseColMat::new(pencil.a.clone(), values),
        )
    }

    /// The scales sᵢ(U) of the blocks of Â(U), indexed as in [`Wing::pencil`]: the
    /// structure (1, −1), the aerodynamic stiffness U², damping U, the Wagner and Küssner
    /// lag couplings and rates.
    fn descriptor_scales(&self, u: f64) -> [f64; 14] {
        let b = self.params.semi_chord();
        let circ = 2.0 * PI * self.params.rho * b;
        let [psi1, psi2, eps1, eps2] = WAGNER;
        let [psi3, psi4, eps3, eps4] = KUSSNER;
        let u2 = u * u;
        [
            1.0,
            -1.0,
            u2,
            u,
            u * circ * psi1 * eps1,
            u * circ * psi2 * eps2,
            u / b,
            u2 / b,
            -u / b * eps1,
            -u / b * eps2,
            u * circ * psi3 * eps3,
            u * circ * psi4 * eps4,
            -u / b * eps3,
            -u / b * eps4,
        ]
    }

    /// E and the sparsity of Â with its terms: E = [I, 0, 0; βK_q, M, 0; 0, 0, I] and
    /// Â(U) = [0, S, 0; −K_q + U²F_q, −αM_s + UF_v, U·2πρb ψᵢεᵢ P; (U²/b)E_p, (U/b)E_v,
    /// −(U/b)εᵢ] on the strains, velocities and Wagner lag states, and the Küssner states'
    /// gust column and rates.
    fn pencil(&self) -> Pencil {
        let n = self.dim();
        let nq = self.nq;
        let mut e: Vec<Triplet<usize, usize, f64>> = Vec::new();
        for i in 0..n {
            if !(nq..2 * nq).contains(&i) {
                e.push(Triplet::new(i, i, 1.0));
            }
        }
        e.extend(
            self.m
                .entries()
                .map(|(r, c, v)| Triplet::new(nq + r, nq + c, v)),
        );
        let beta = self.params.damping_stiffness;
        if beta != 0.0 {
            e.extend(
                self.kq
                    .entries()
                    .map(|(r, c, v)| Triplet::new(nq + r, c, beta * v)),
            );
        }
        let e = SparseColMat::try_new_from_triplets(n, n, &e).expect("valid triplets");
        // (row, column, scale index, value) of every term.
        let mut t: Vec<(usize, usize, u8, f64)> = Vec::new();
        let block = |t: &mut Vec<_>, csr: &Csr, k: u8, r0: usize, c0: usize| {
            t.extend(csr.entries().map(|(r, c, v)| (r0 + r, c0 + c, k, v)));
        };
        let (qo, vo) = (0, nq);
        block(&mut t, &self.kin, 0, qo, vo);
        block(&mut t, &self.kq, 1, vo, qo);
        block(&mut t, &self.fq, 2, vo, qo);
        block(&mut t, &self.cs, 1, vo, vo);
        block(&mut t, &self.fv, 3, vo, vo);
        for i in 0..2u8 {
            let zo = (2 + usize::from(i)) * nq;
            block(&mut t, &self.p, 4 + i, vo, zo);
            for d in 0..nq {
                t.push((zo + d, vo + d, 6, self.ev[d]));
                t.push((zo + d, qo + d, 7, self.ep[d]));
                t.push((zo + d, zo + d, 8 + i, 1.0));
            }
        }
        for k in 0..2u8 {
            let g = 4 * nq + usize::from(k);
            t.extend((0..nq).map(|d| (vo + d, g, 10 + k, self.gust_load[d])));
            t.push((g, g, 12 + k, 1.0));
        }
        t.retain(|t| t.3 != 0.0);
        // Columns in order, rows sorted in each: the pattern, and the terms in its order.
        t.sort_unstable_by_key(|&(r, c, _, _)| (c, r));
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::new();
        let (mut scale, mut value) = (Vec::with_capacity(t.len()), Vec::with_capacity(t.len()));
        let mut last = None;
        for (r, c, k, v) in t {
            if last == Some((r, c)) {
                scale.push(k);
            } else {
                row_idx.push(r);
                col_ptr[c + 1] += 1;
                last = Some((r, c));
                scale.push(k | NEXT_ENTRY);
            }
            value.push(v);
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        let a = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Pencil { e, a, scale, value }
    }

    /// x ← M⁻¹x.
    fn solve_mass(&self, x: &mut [f64]) {
        let nq = self.nq;
        self.m_llt
            .solve_in_place(MatMut::from_column_major_slice_mut(x, nq, 1));
    }

    /// out = (c₀A₀ + c₁A₁ + c₂A₂)x + [0, −M⁻¹ e_θ₀ f_root, 0], with A(U) = A₀ + UA₁ + U²A₂:
    /// q̇ = Sv and Mv̇ = −K_q(q + βSv) − αM_s v + (aerodynamic and gust loads).
    fn apply(&self, c: [f64; 3], x: &[f64], f_root: f64, out: &mut [f64]) {
        self.apply_form(c, x, f_root, out, true);
    }

    /// As [`Wing::apply`]; with `explicit` false, the velocity rows are left as the loads
    /// of the descriptor form (no damping term βK_q q̇, no solve with M).
    fn apply_form(&self, c: [f64; 3], x: &[f64], f_root: f64, out: &mut [f64], explicit: bool) {
        let nq = self.nq;
        let b = self.params.semi_chord();
        let (q, rest) = x.split_at(nq);
        let (v, rest) = rest.split_at(nq);
        let (z1, rest) = rest.split_at(nq);
        let (z2, g) = rest.split_at(nq);
        let (oq, orest) = out.split_at_mut(nq);
        let (ov, orest) = orest.split_at_mut(nq);
        let (oz1, orest) = orest.split_at_mut(nq);
        let (oz2, og) = orest.split_at_mut(nq);
        oq.iter_mut().for_each(|o| *o = 0.0);
        self.kin.mul_add(1.0, v, oq);
        ov.iter_mut().for_each(|o| *o = 0.0);
        self.kq.mul_add(-c[0], q, ov);
        if explicit {
            self.kq
                .mul_add(-c[0] * self.params.damping_stiffness, oq, ov);
        }
        oq.iter_mut().for_each(|o| *o *= c[0]);
        self.cs.mul_add(-c[0], v, ov);
        self.fv.mul_add(c[1], v, ov);
        self.fq.mul_add(c[2], q, ov);
        let [psi1, psi2, eps1, eps2] = WAGNER;
        let [psi3, psi4, eps3, eps4] = KUSSNER;
        let circ = 2.0 * PI * self.params.rho * b;
        self.p.mul_add(c[1] * circ * psi1 * eps1, z1, ov);
        self.p.mul_add(c[1] * circ * psi2 * eps2, z2, ov);
        let gust = c[1] * circ * (psi3 * eps3 * g[0] + psi4 * eps4 * g[1]);
        if gust != 0.0 {
            for (o, l) in ov.iter_mut().zip(&self.gust_load) {
                *o += gust * l;
            }
        }
        if let Some((i, _)) = &self.root {
            ov[*i] -= f_root;
        }
        if explicit {
            self.solve_mass(ov);
        }
        let (c1b, c2b) = (c[1] / b, c[2] / b);
        for (oz, z, eps) in [(oz1, z1, eps1), (oz2, z2, eps2)] {
            for d in 0..nq {
                oz[d] = c1b * (self.ev[d] * v[d] - eps * z[d]) + c2b * self.ep[d] * q[d];
            }
        }
        og[0] = -c1b * eps3 * g[0];
        og[1] = -c1b * eps4 * g[1];
    }

    /// The coefficients (c₀, c₁, c₂) of ∂ʲA/∂Uʲ = c₀A₀ + c₁A₁ + c₂A₂.
    fn coefficients(j: usize, u: f64) -> [f64; 3] {
        match j {
            0 => [1.0, u, u * u],
            1 => [0.0, 1.0, 2.0 * u],
            2 => [0.0, 0.0, 2.0],
            _ => [0.0; 3],
        }
    }

    /// The columns of ∂ʲA/∂Uʲ, one per call of `each(column index, column)`.
    fn columns(&self, j: usize, u: f64, mut each: impl FnMut(usize, &[f64])) {
        let n = self.dim();
        let c = Self::coefficients(j, u);
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
        for k in 0..n {
            e[k] = 1.0;
            self.apply(c, &e, 0.0, &mut col);
            e[k] = 0.0;
            each(k, &col);
        }
    }

    /// The right-hand side F of the descriptor form E Ẇ = F(W, Θ) (E of
    /// [`Wing::descriptor`]): the residual before the solve with the mass matrix, so that
    /// E·R(W) = F(W) and ∂F/∂W at W = 0 is Â.
    pub fn descriptor_residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        crate::error::finite_vector("w", w, self.dim())?;
        if out.len() != self.dim() {
            return Err(Error::invalid(
                "out",
                format!("has length {}, expected {}", out.len(), self.dim()),
            ));
        }
        self.evaluate(w, theta, out, false)
    }

    /// R (`explicit`) or F of the descriptor form at (W, Θ).
    fn evaluate(&self, w: &[f64], theta: Theta, out: &mut [f64], explicit: bool) -> Result<()> {
        let u = theta.u;
        let f_root = match (&self.root, self.params.root_stiffness) {
            (Some((i, _)), Some(k)) => {
                let t = w[*i];
                let t2 = t * t;
                k * t * t2 * (self.params.beta3 + self.params.beta5 * t2)
            }
            _ => 0.0,
        };
        self.apply_form([1.0, u, u * u], w, f_root, out, explicit);
        let ub = u / self.params.semi_chord();
        let n = self.dim();
        out[n - 2] += ub * theta.wg;
        out[n - 1] += ub * theta.wg;
        Ok(())
    }

    /// The explicit Jacobian A(ū) = E⁻¹Â, dense (small N).
    pub fn jacobian(&self, u: f64) -> Mat<f64> {
        let n = self.dim();
        let mut a = Mat::zeros(n, n);
        self.columns(0, u, |k, col| {
            for (i, v) in col.iter().enumerate() {
                a[(i, k)] = *v;
            }
        });
        a
    }

    /// The explicit Jacobian A(ū) as a sparse matrix (full velocity rows: small N).
    pub fn sparse_jacobian(&self, u: f64) -> Result<SparseColMat<usize, f64>> {
        let n = self.dim();
        let mut t = Vec::new();
        self.columns(0, u, |k, col| {
            t.extend(
                col.iter()
                    .enumerate()
                    .filter(|(_, v)| **v != 0.0)
                    .map(|(i, v)| Triplet::new(i, k, *v)),
            );
        });
        SparseColMat::try_new_from_triplets(n, n, &t).map_err(|e| {
            Error::invalid(
                "u",
                format!("the sparse Jacobian could not be assembled: {e:?}"),
            )
        })
    }
}

impl Residual for Wing {
    fn dim(&self) -> usize {
        4 * self.nq + 2
    }

    fn state_names(&self) -> Vec<String> {
        let dofs = self.dof_names();
        let mut names = self.strain_names();
        names.extend(dofs.iter().map(|d| format!("{d}_dot")));
        for i in 1..=2 {
            names.extend(dofs.iter().map(|d| format!("z{i}_{d}")));
        }
        names.extend(["g1".to_string(), "g2".to_string()]);
        names
    }

    fn parameter_name(&self) -> String {
        "U [m/s]".into()
    }

    fn outputs(&self) -> Vec<Output> {
        let s = usize::from(self.root.is_some());
        let n_el = self.params.n_elements;
        let tip = s + 3 * (n_el - 1);
        // w_N of [`Wing::displacements`]: each curvature's weight in the tip deflection.
        let h = self.params.semi_span / n_el as f64;
        let bending = (0..n_el)
            .flat_map(|e| {
                let outboard = (n_el - 1 - e) as f64 * 0.5 * h * h;
                [
                    (s + 3 * e, h * h / 3.0 + outboard),
                    (s + 3 * e + 1, h * h / 6.0 + outboard),
                ]
            })
            .collect();
        let mut out = vec![
            Output {
                name: "tip_bending".into(),
                weights: bending,
            },
            Output::state("tip_twist", tip + 2),
        ];
        if self.root.is_some() {
            out.push(Output::state("root_pitch", 0));
        }
        out
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.evaluate(w, theta, out, true)
    }

    /// The descriptor pair (E, Â): the explicit Jacobian E⁻¹Â has full velocity rows.
    fn linear_part(&self, u: f64) -> Result<crate::model::LinearPart> {
        let (e, a) = self.descriptor(u);
        Ok(crate::model::LinearPart::Descriptor(e, a))
    }

    fn analysis_cache(&self) -> Option<crate::linalg::shift_invert::AnalysisCache> {
        Some(self.analysis.clone())
    }

    /// (10, 400) m/s: from well below to well above the Goland wing's 137 m/s, up to the
    /// speeds where incompressible strip theory has long stopped applying (Mach 1.2 at sea
    /// level).
    fn flutter_range(&self) -> (f64, f64) {
        (10.0, 400.0)
    }

    /// The lowest in-vacuo natural frequencies, computed on a copy with at most
    /// [`BAND_ELEMENTS`] elements (the low frequencies converge long before: 0.3 % at
    /// N = 16), so that they cost the same at any N.
    fn mode_frequencies(&self, count: usize) -> Option<Vec<f64>> {
        let coarse;
        let w = if self.params.n_elements <= BAND_ELEMENTS {
            self
        } else {
            coarse = Wing::new(WingParams {
                n_elements: BAND_ELEMENTS,
                ..self.params
            })
            .ok()?;
            &coarse
        };
        w.natural_frequencies(count.clamp(1, w.nq)).ok()
    }

    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        out.iter_mut().for_each(|o| *o = C64::new(0.0, 0.0));
        match k {
            1 => {
                let c = Self::coefficients(j, u);
                let n = self.dim();
                let (mut xr, mut xi) = (vec![0.0; n], vec![0.0; n]);
                for (i, x) in args[0].iter().enumerate() {
                    xr[i] = x.re;
                    xi[i] = x.im;
                }
                let (mut yr, mut yi) = (vec![0.0; n], vec![0.0; n]);
                self.apply(c, &xr, 0.0, &mut yr);
                self.apply(c, &xi, 0.0, &mut yi);
                for (o, (r, i)) in out.iter_mut().zip(yr.iter().zip(&yi)) {
                    *o = C64::new(*r, *i);
                }
            }
            3 | 5 if j == 0 => {
                // Dᵏ(k_θ β θ₀ᵏ)[x₁…x_k] = k! k_θ β Π x_{i,θ₀}, entering as −M⁻¹e_θ₀ (·).
                if let (Some((i, minv_e)), Some(kt)) = (&self.root, self.params.root_stiffness) {
                    let (beta, fact) = if k == 3 {
                        (self.params.beta3, 6.0)
                    } else {
                        (self.params.beta5, 120.0)
                    };
                    let prod: C64 = args.iter().map(|x| x[*i]).product();
                    let s = prod * (fact * kt * beta);
                    for (o, m) in out[self.nq..2 * self.nq].iter_mut().zip(minv_e) {
                        *o = -s * m;
                    }
                }
            }
            _ => {}
        }
        true
    }

    fn gust_input(&self, u: f64) -> Result<Option<Vec<f64>>> {
        let n = self.dim();
        let mut b = vec![0.0; n];
        let ub = u / self.params.semi_chord();
        b[n - 2] = ub;
        b[n - 1] = ub;
        Ok(Some(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gauss–Legendre nodes and weights on [0, 1] (5 points: exact to degree 9).
    fn gauss5() -> [(f64, f64); 5] {
        let x = [
            0.0,
            -0.538_469_310_105_683,
            0.538_469_310_105_683,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        let w = [
            0.568_888_888_888_889,
            0.478_628_670_499_366,
            0.478_628_670_499_366,
            0.236_926_885_056_189,
            0.236_926_885_056_189,
        ];
        std::array::from_fn(|i| (0.5 * (1.0 + x[i]), 0.5 * w[i]))
    }

    /// The shift-invert path of the natural frequencies equals the dense one (two
    /// independent computations: a non-symmetric first-order pencil on the strains against
    /// the symmetric nodal K_s x = ω²M_s x), at N = 16 where the dense path's own rounding
    /// (∝ N⁴ on the nodal K_s) is still below 10⁻⁹; at N = 40 it is 1.4·10⁻⁹.
    #[test]
    fn sparse_natural_frequencies_equal_the_dense_ones() {
        for root in [None, Some(3e5)] {
            let w = Wing::new(WingParams {
                n_elements: 16,
                root_stiffness: root,
                ..Default::default()
            })
            .unwrap();
            let (d, s) = (
                w.natural_frequencies_dense(5).unwrap(),
                w.natural_frequencies_sparse(5).unwrap(),
            );
            for (a, b) in d.iter().zip(&s) {
                assert!((a - b).abs() < 1e-9 * a, "{d:?} vs {s:?}");
            }
        }
    }

    #[test]
    fn element_matrices_match_quadrature_of_the_shape_functions() {
        // Expected values: Gauss quadrature of the Hermite cubics H and linear Λ on [0, h].
        let h = 0.37;
        let el = Element::new(h);
        let hf = |s: f64| {
            [
                1.0 - 3.0 * s * s + 2.0 * s.powi(3),
                h * (s - 2.0 * s * s + s.powi(3)),
                3.0 * s * s - 2.0 * s.powi(3),
                h * (s.powi(3) - s * s),
            ]
        };
        let hpp = |s: f64| {
            [
                (-6.0 + 12.0 * s) / (h * h),
                (-4.0 + 6.0 * s) / h,
                (6.0 - 12.0 * s) / (h * h),
                (-2.0 + 6.0 * s) / h,
            ]
        };
        let lf = |s: f64| [1.0 - s, s];
        let mut err = 0.0f64;
        for i in 0..4 {
            let (mut iw, mut gwt) = (0.0, [0.0; 2]);
            for j in 0..4 {
                let (mut g, mut k) = (0.0, 0.0);
                for (s, w) in gauss5() {
                    g += w * h * hf(s)[i] * hf(s)[j];
                    k += w * h * hpp(s)[i] * hpp(s)[j];
                }
                err = err.max((g - el.gww[(i, j)]).abs() / h);
                err = err.max((k - el.kb[(i, j)]).abs() * h.powi(3));
            }
            for (s, w) in gauss5() {
                iw += w * h * hf(s)[i];
                for (jj, g) in gwt.iter_mut().enumerate() {
                    *g += w * h * hf(s)[i] * lf(s)[jj];
                }
            }
            err = err.max((iw - el.iw[i]).abs() / h);
            for (jj, g) in gwt.iter().enumerate() {
                err = err.max((g - el.gwt[(i, jj)]).abs() / h);
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                let g: f64 = gauss5()
                    .iter()
                    .map(|&(s, w)| w * h * lf(s)[i] * lf(s)[j])
                    .sum();
                err = err.max((g - el.gtt[(i, j)]).abs() / h);
                let k = if i == j { 1.0 / h } else { -1.0 / h };
                err = err.max((k - el.kt[(i, j)]).abs() * h);
            }
        }
        assert!(err < 1e-12, "element matrices differ by {err}");
    }
}
