//! The two degree-of-freedom pitch–plunge aerofoil in incompressible flow (Sect. 3,
//! Appendix 1): Wagner aerodynamics for the motion, Küssner aerodynamics for the gust, a
//! linear plunge spring and the quintic pitch spring f_α = α + β₃α³ + β₅α⁵.
//!
//! State W = [ξ, α, ξ̇, α̇, w₁, …, w₆] (Eqs. 24–27, 30). The structural equations (13)–(14)
//! with the aerodynamic loads (16)–(22) rewritten through the augmented states read
//!
//! M Ẍ + (C_a + C_s/ū) Ẋ + (K_a + K_s/ū²) X + k_N(α)/ū² + D_f W_f = f_a(τ),
//!
//! with X = [ξ, α] and, writing s_i = Ψ_i ε_i, S = s₁ + s₂, c = ½ − a_h, e = 2a_h + 1:
//!
//! * M   = [[1 + 1/μ, x_α − a_h/μ], [x_α − a_h/μ, r_α² + (a_h² + 1/8)/μ]]
//! * C_a = [[1/μ, (1 + c)/μ], [−e/(2μ), c²/μ]],  C_s = diag(2ζ_ξ ω̄, 2ζ_α r_α²) (see below)
//! * K_a = [[2S/μ, (1 + 2cS)/μ], [−eS/μ, −e(½ + cS)/μ]],  K_s = diag(ω̄², r_α²)
//! * k_N = [0, r_α²(β₃α³ + β₅α⁵)]
//! * D_f = [2/μ, −e/μ]ᵀ ⊗ [−s₁ε₁, −s₂ε₂, s₁(1 − cε₁), s₂(1 − cε₂), Ψ₃ε₃, Ψ₄ε₄]
//! * f_a = [2/μ, −e/μ]ᵀ (ξ(0) + c α(0)) (s₁e^{−ε₁τ} + s₂e^{−ε₂τ})
//!
//! The circulatory load Q = w₀.₇₅(0)Φ_w(τ) + ∫₀^τ ẇ₀.₇₅Φ_w(τ−σ)dσ of Eq. (18) becomes, after
//! two integrations by parts, Q = ½w₀.₇₅(τ) + Σ s_i[w_{α,i} + ξ − ε_i w_{ξ,i} + c(α − ε_i w_{α,i})]
//! − (ξ(0) + cα(0)) Σ s_i e^{−ε_iτ}; the last term is f_a, which therefore enters the
//! right-hand side with a positive sign (b_a = +M⁻¹f_a). The gust load is
//! Q_g = Ψ₃ε₃w₅ + Ψ₄ε₄w₆ since Ψ_k(0) = 0.
//! The aerodynamic states obey Eq. (25): ẇ₁ = ξ − ε₁w₁, …, ẇ₆ = W_g − ε₄w₆.
//!
//! # Structural damping
//!
//! ζ_ξ and ζ_α are fractions of critical damping of the uncoupled structure in vacuo. In
//! dimensional form the pitch equation is I_α α'' + c_α α' + K_α α + … = M with
//! c_α = 2ζ_α I_α ω_α and ω_α² = K_α/I_α. With τ = Ut/b, ū = U/(bω_α) and division by mU²
//! (I_α = m b² r_α²): c_α (U/b)/(mU²) = 2ζ_α r_α²/ū, so the pitch row of Eq. (14) reads
//! r_α²α̈ + 2ζ_α(r_α²/ū)α̇ + (r_α²/ū²)f_α, and in vacuo α̈ + 2ζ_α(1/ū)α̇ + α/ū² = 0 decays
//! with damping ratio exactly ζ_α at frequency 1/ū. This derived form is the default
//! ([`PitchDamping::Derived`], C_s = diag(2ζ_ξω̄, 2ζ_α r_α²)). Eq. (14) as printed has
//! 2ζ_α(r_α/ū)α̇, whose damping ratio in vacuo is ζ_α/r_α; it is kept as
//! [`PitchDamping::AsPrinted`] (C_s = diag(2ζ_ξω̄, 2ζ_α r_α)). Both vanish for the paper's
//! ζ_α = 0. The plunge term of Eq. (13) is consistent as printed: c_h = 2ζ_ξ m ω_h gives
//! c_h (U/b)·b/(mU²) = 2ζ_ξ ω̄/ū, and ξ̈ + 2ζ_ξ(ω̄/ū)ξ̇ + (ω̄/ū)²ξ = 0 has damping ratio ζ_ξ at
//! frequency ω̄/ū.

use crate::error::{finite, positive, Result};
use crate::model::{DecayingForcing, Residual, Theta};
use faer::Mat;
use num_complex::Complex64 as C64;

/// Wagner function constants Ψ₁, Ψ₂, ε₁, ε₂ (Eq. 19, Jones 1940).
pub const WAGNER: [f64; 4] = [0.165, 0.335, 0.0455, 0.3];
/// Küssner function constants Ψ₃, Ψ₄, ε₃, ε₄ (Eq. 23, Leishman 1994).
pub const KUSSNER: [f64; 4] = [0.5792, 0.4208, 0.1393, 1.802];

/// Number of states.
pub const N: usize = 10;

/// How the pitch structural damping ζ_α enters Eq. (14) (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PitchDamping {
    /// 2ζ_α(r_α²/ū)α̇, from c_α = 2ζ_α I_α ω_α: ζ_α is the pitch damping ratio in vacuo.
    #[default]
    Derived,
    /// 2ζ_α(r_α/ū)α̇ as printed in Eq. (14): the damping ratio in vacuo is ζ_α/r_α.
    AsPrinted,
}

impl PitchDamping {
    /// The name used by the Python API: `"derived"` or `"as-printed"`.
    pub fn name(&self) -> &'static str {
        match self {
            PitchDamping::Derived => "derived",
            PitchDamping::AsPrinted => "as-printed",
        }
    }

    /// Parses [`PitchDamping::name`]; `name` is the argument reported on failure.
    pub fn parse(name: &str, value: &str) -> Result<Self> {
        match value {
            "derived" => Ok(PitchDamping::Derived),
            "as-printed" => Ok(PitchDamping::AsPrinted),
            _ => Err(crate::error::Error::invalid(
                name,
                format!("must be \"derived\" or \"as-printed\", got {value:?}"),
            )),
        }
    }
}

/// Physical parameters of the aerofoil; defaults are the paper's (Sect. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AerofoilParams {
    /// Frequency ratio ω̄ = ω_ξ/ω_α.
    pub omega_bar: f64,
    /// Mass ratio μ = m/(πρb²).
    pub mu: f64,
    /// Elastic-axis position from mid-chord, in semi-chords.
    pub a_h: f64,
    /// Centre-of-gravity offset from the elastic axis, in semi-chords.
    pub x_alpha: f64,
    /// Radius of gyration about the elastic axis, in semi-chords.
    pub r_alpha: f64,
    /// Plunge structural damping ratio ζ_ξ (fraction of critical, in vacuo).
    pub zeta_xi: f64,
    /// Pitch structural damping ratio ζ_α (fraction of critical, in vacuo, with
    /// [`PitchDamping::Derived`]).
    pub zeta_alpha: f64,
    /// Cubic pitch-spring coefficient β₃.
    pub beta3: f64,
    /// Quintic pitch-spring coefficient β₅.
    pub beta5: f64,
    /// Form of the pitch damping term of Eq. (14).
    pub pitch_damping: PitchDamping,
}

impl Default for AerofoilParams {
    fn default() -> Self {
        AerofoilParams {
            omega_bar: 0.2,
            mu: 100.0,
            a_h: -0.5,
            x_alpha: 0.25,
            r_alpha: 0.5,
            zeta_xi: 0.0,
            zeta_alpha: 0.0,
            beta3: 0.0,
            beta5: 0.0,
            pitch_damping: PitchDamping::Derived,
        }
    }
}

/// The pitch–plunge aerofoil with its matrices assembled once.
#[derive(Debug, Clone, PartialEq)]
pub struct Aerofoil {
    /// The parameters it was built from.
    pub params: AerofoilParams,
    minv: [[f64; 2]; 2],
    c_a: [[f64; 2]; 2],
    c_s: [f64; 2],
    k_a: [[f64; 2]; 2],
    k_s: [f64; 2],
    /// M⁻¹ D_f.
    minv_df: [[f64; 6]; 2],
    /// M⁻¹ [0, r_α²]ᵀ: the acceleration per unit of (β₃α³ + β₅α⁵)/ū².
    minv_kn: [f64; 2],
    /// M⁻¹ [2/μ, −e/μ]ᵀ: the acceleration per unit circulatory load.
    minv_load: [f64; 2],
}

fn mat2_inv(m: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    [
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ]
}

fn mat2_vec(m: &[[f64; 2]; 2], v: [f64; 2]) -> [f64; 2] {
    [
        m[0][0] * v[0] + m[0][1] * v[1],
        m[1][0] * v[0] + m[1][1] * v[1],
    ]
}

/// dʲ/dūʲ ū^(−p) for p ∈ {1, 2}.
fn du_inv_pow(p: i32, j: usize, u: f64) -> f64 {
    let mut c = 1.0;
    for i in 0..j {
        c *= -(p as f64 + i as f64);
    }
    c * u.powi(-p - j as i32)
}

impl Aerofoil {
    /// Builds the aerofoil; every parameter must be finite, μ, r_α, ω̄ positive, damping
    /// non-negative, and the mass matrix positive definite.
    pub fn new(p: AerofoilParams) -> Result<Self> {
        positive("omega_bar", p.omega_bar)?;
        positive("mu", p.mu)?;
        finite("a_h", p.a_h)?;
        finite("x_alpha", p.x_alpha)?;
        positive("r_alpha", p.r_alpha)?;
        crate::error::non_negative("zeta_xi", p.zeta_xi)?;
        crate::error::non_negative("zeta_alpha", p.zeta_alpha)?;
        finite("beta3", p.beta3)?;
        finite("beta5", p.beta5)?;
        let [psi1, psi2, eps1, eps2] = WAGNER;
        let [psi3, psi4, eps3, eps4] = KUSSNER;
        let mu = p.mu;
        let (s1, s2) = (psi1 * eps1, psi2 * eps2);
        let s = s1 + s2;
        let c = 0.5 - p.a_h;
        let e = 2.0 * p.a_h + 1.0;
        let m = [
            [1.0 + 1.0 / mu, p.x_alpha - p.a_h / mu],
            [
                p.x_alpha - p.a_h / mu,
                p.r_alpha.powi(2) + (p.a_h.powi(2) + 0.125) / mu,
            ],
        ];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if !det.is_finite() {
            return Err(crate::error::Error::invalid(
                "mu",
                format!("is too small: the aerodynamic mass 1/mu overflows (mu = {mu:e})"),
            ));
        }
        if !(det > 0.0) {
            return Err(crate::error::Error::invalid(
                "x_alpha",
                format!(
                    "the mass matrix must be positive definite (r_alpha² > x_alpha² roughly); det = {det}"
                ),
            ));
        }
        let minv = mat2_inv(m);
        let c_a = [[1.0 / mu, (1.0 + c) / mu], [-e / (2.0 * mu), c * c / mu]];
        let k_a = [
            [2.0 * s / mu, (1.0 + 2.0 * c * s) / mu],
            [-e * s / mu, -e * (0.5 + c * s) / mu],
        ];
        let row = [
            -s1 * eps1,
            -s2 * eps2,
            s1 * (1.0 - c * eps1),
            s2 * (1.0 - c * eps2),
            psi3 * eps3,
            psi4 * eps4,
        ];
        let minv_load = mat2_vec(&minv, [2.0 / mu, -e / mu]);
        let mut minv_df = [[0.0; 6]; 2];
        for r in 0..2 {
            for (k, v) in row.iter().enumerate() {
                minv_df[r][k] = minv_load[r] * v;
            }
        }
        Ok(Aerofoil {
            params: p,
            minv,
            c_a,
            c_s: [
                2.0 * p.zeta_xi * p.omega_bar,
                match p.pitch_damping {
                    PitchDamping::Derived => 2.0 * p.zeta_alpha * p.r_alpha.powi(2),
                    PitchDamping::AsPrinted => 2.0 * p.zeta_alpha * p.r_alpha,
                },
            ],
            k_a,
            k_s: [p.omega_bar.powi(2), p.r_alpha.powi(2)],
            minv_df,
            minv_kn: mat2_vec(&minv, [0.0, p.r_alpha.powi(2)]),
            minv_load,
        })
    }

    /// The effective mass matrix M of Eq. (28).
    pub fn mass(&self) -> [[f64; 2]; 2] {
        mat2_inv(self.minv)
    }

    /// The pitch-spring polynomial f_α(α) of Eq. (15).
    pub fn spring(&self, alpha: f64) -> f64 {
        let a2 = alpha * alpha;
        alpha * (1.0 + a2 * (self.params.beta3 + self.params.beta5 * a2))
    }

    /// ∂ʲ/∂ūʲ of the 4×4 structural block [[0, I], [−M⁻¹K, −M⁻¹C]] and the coupling
    /// blocks, written into the full 10×10 matrix `a` (j = 0 gives A(ū) of Eq. 32).
    fn linear_matrix(&self, u: f64, j: usize) -> Mat<f64> {
        let mut a = Mat::zeros(N, N);
        let inv_u = du_inv_pow(1, j, u);
        let inv_u2 = du_inv_pow(2, j, u);
        let on = if j == 0 { 1.0 } else { 0.0 };
        for r in 0..2 {
            for col in 0..2 {
                let mut kk = 0.0;
                let mut cc = 0.0;
                for q in 0..2 {
                    let ks = if q == col { self.k_s[q] * inv_u2 } else { 0.0 };
                    let cs = if q == col { self.c_s[q] * inv_u } else { 0.0 };
                    kk += self.minv[r][q] * (on * self.k_a[q][col] + ks);
                    cc += self.minv[r][q] * (on * self.c_a[q][col] + cs);
                }
                a[(2 + r, col)] = -kk;
                a[(2 + r, 2 + col)] = -cc;
            }
            if j == 0 {
                for k in 0..6 {
                    a[(2 + r, 4 + k)] = -self.minv_df[r][k];
                }
            }
        }
        if j == 0 {
            let [_, _, eps1, eps2] = WAGNER;
            let [_, _, eps3, eps4] = KUSSNER;
            a[(0, 2)] = 1.0;
            a[(1, 3)] = 1.0;
            for (k, (src, eps)) in [(0, eps1), (0, eps2), (1, eps1), (1, eps2)]
                .into_iter()
                .enumerate()
            {
                a[(4 + k, src)] = 1.0;
                a[(4 + k, 4 + k)] = -eps;
            }
            a[(8, 8)] = -eps3;
            a[(9, 9)] = -eps4;
        }
        a
    }
}

impl Residual for Aerofoil {
    fn dim(&self) -> usize {
        N
    }

    fn description(&self) -> String {
        format!("{:?}", self.params)
    }

    fn state_names(&self) -> Vec<String> {
        [
            "xi",
            "alpha",
            "xi_dot",
            "alpha_dot",
            "w1",
            "w2",
            "w3",
            "w4",
            "w5",
            "w6",
        ]
        .map(String::from)
        .to_vec()
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> crate::Result<()> {
        let (w, out) = crate::error::states::<N>(w, out)?;
        let [_, _, eps1, eps2] = WAGNER;
        let [_, _, eps3, eps4] = KUSSNER;
        let u = theta.u;
        let (iu, iu2) = (1.0 / u, 1.0 / (u * u));
        let x = [w[0], w[1]];
        let v = [w[2], w[3]];
        let alpha = w[1];
        let a2 = alpha * alpha;
        let nl = alpha * a2 * (self.params.beta3 + self.params.beta5 * a2) * iu2;
        // Force per unit mass before M⁻¹: −(C_a + C_s/ū)Ẋ − (K_a + K_s/ū²)X.
        let mut f = [0.0; 2];
        for (r, fr) in f.iter_mut().enumerate() {
            let mut acc = -(self.c_s[r] * iu * v[r] + self.k_s[r] * iu2 * x[r]);
            for q in 0..2 {
                acc -= self.c_a[r][q] * v[q] + self.k_a[r][q] * x[q];
            }
            *fr = acc;
        }
        let acc = mat2_vec(&self.minv, f);
        for r in 0..2 {
            let mut a = acc[r] - self.minv_kn[r] * nl;
            for k in 0..6 {
                a -= self.minv_df[r][k] * w[4 + k];
            }
            out[2 + r] = a;
        }
        out[0] = v[0];
        out[1] = v[1];
        out[4] = x[0] - eps1 * w[4];
        out[5] = x[0] - eps2 * w[5];
        out[6] = x[1] - eps1 * w[6];
        out[7] = x[1] - eps2 * w[7];
        out[8] = theta.wg - eps3 * w[8];
        out[9] = theta.wg - eps4 * w[9];
        Ok(())
    }

    fn linear_part(&self, u: f64) -> Result<crate::model::LinearPart> {
        Ok(crate::model::LinearPart::Dense(self.linear_matrix(u, 0)))
    }

    /// Analytic forms; `false` (none available) for arguments of the wrong number or length.
    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        if !crate::error::form_shapes(N, k, args, out) {
            return false;
        }
        out.iter_mut().for_each(|o| *o = C64::new(0.0, 0.0));
        match k {
            0 => {}
            1 => {
                let a = self.linear_matrix(u, j);
                for r in 0..N {
                    out[r] = (0..N).map(|c| args[0][c] * a[(r, c)]).sum();
                }
            }
            3 | 5 => {
                // Dᵏ(β α^k)[x₁…x_k] = k! β Π x_{i,α}, scaled by ∂ʲ(ū⁻²) and −M⁻¹[0, r_α²].
                let (beta, fact) = if k == 3 {
                    (self.params.beta3, 6.0)
                } else {
                    (self.params.beta5, 120.0)
                };
                let prod: C64 = args.iter().map(|x| x[1]).product();
                let s = prod * (fact * beta * du_inv_pow(2, j, u));
                out[2] = -s * self.minv_kn[0];
                out[3] = -s * self.minv_kn[1];
            }
            _ => {}
        }
        true
    }

    fn gust_input(&self, _u: f64) -> Result<Option<Vec<f64>>> {
        let mut b = vec![0.0; N];
        b[8] = 1.0;
        b[9] = 1.0;
        Ok(Some(b))
    }

    fn initial_forcing(&self) -> Vec<DecayingForcing> {
        let [psi1, psi2, eps1, eps2] = WAGNER;
        let mut weights = vec![0.0; N];
        weights[0] = 1.0;
        weights[1] = 0.5 - self.params.a_h;
        [(psi1, eps1), (psi2, eps2)]
            .into_iter()
            .map(|(psi, eps)| {
                let mut direction = vec![0.0; N];
                direction[2] = psi * eps * self.minv_load[0];
                direction[3] = psi * eps * self.minv_load[1];
                DecayingForcing {
                    rate: eps,
                    weights: weights.clone(),
                    direction,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_vanishes_at_equilibrium_and_spring_matches_eq15() {
        let af = Aerofoil::new(AerofoilParams {
            beta3: -3.0,
            beta5: 20.0,
            ..Default::default()
        })
        .unwrap();
        let mut out = [1.0; N];
        af.residual(&[0.0; N], Theta::at(6.0), &mut out).unwrap();
        assert!(out.iter().all(|&x| x == 0.0));
        assert!((af.spring(0.1) - (0.1 - 3e-3 + 20e-5)).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_parameters() {
        for p in [
            AerofoilParams {
                mu: 0.0,
                ..Default::default()
            },
            AerofoilParams {
                r_alpha: -1.0,
                ..Default::default()
            },
            AerofoilParams {
                beta3: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(Aerofoil::new(p).is_err());
        }
    }
}
