//! A large sparse test model: the pitch–plunge aerofoil coupled weakly to a chain of m
//! stable first-order states with a tridiagonal Jacobian,
//!
//! Ẇ_a = R_a(W_a) + ε x₀ e₃,   ẋ_i = −d_i x_i + c (x_{i−1} − 2x_i + x_{i+1}) + ε δ_{i0} α,
//!
//! with d_i = ½ + 2i/m, c = ¼, x_{−1} = x_m = 0, α = W_a[1] the pitch and e₃ the plunge
//! velocity's equation. The chain alone
//! is symmetric negative definite (eigenvalues in [−3.5, −0.5]); ε couples it both ways.
#![allow(dead_code)]

use rom_core::faer::sparse::{SparseColMat, Triplet};
use rom_core::model::{Residual, Theta};
use rom_core::num_complex::Complex64 as C64;
use rom_core::{Aerofoil, AerofoilParams, Result};

/// Number of aerofoil states.
pub const NA: usize = 10;

pub struct Chain {
    pub af: Aerofoil,
    /// Chain length m (n = 10 + m).
    pub m: usize,
    /// Coupling ε.
    pub eps: f64,
    /// Whether ∂A/∂ū·φ is offered analytically through `form(1, 1, ..)`.
    pub du_form: bool,
}

impl Chain {
    pub fn new(m: usize, eps: f64) -> Self {
        let af = Aerofoil::new(AerofoilParams {
            beta3: 3.0,
            ..Default::default()
        })
        .unwrap();
        Chain {
            af,
            m,
            eps,
            du_form: true,
        }
    }

    fn d(&self, i: usize) -> f64 {
        0.5 + 2.0 * i as f64 / self.m as f64
    }

    const C: f64 = 0.25;

    /// The Jacobian's entries as triplets (the aerofoil block from its analytic Jacobian).
    fn triplets(&self, u: f64) -> Vec<Triplet<usize, usize, f64>> {
        let ja = rom_core::linalg::jacobian::jacobian(&self.af, u)
            .expect("the aerofoil's analytic Jacobian");
        let mut t = Vec::with_capacity(NA * NA + 3 * self.m + 2);
        for j in 0..NA {
            for i in 0..NA {
                if ja[(i, j)] != 0.0 {
                    t.push(Triplet::new(i, j, ja[(i, j)]));
                }
            }
        }
        let m = self.m;
        t.push(Triplet::new(2, NA, self.eps));
        t.push(Triplet::new(NA, 1, self.eps));
        for i in 0..m {
            let r = NA + i;
            t.push(Triplet::new(r, r, -self.d(i) - 2.0 * Self::C));
            if i > 0 {
                t.push(Triplet::new(r, r - 1, Self::C));
            }
            if i + 1 < m {
                t.push(Triplet::new(r, r + 1, Self::C));
            }
        }
        t
    }
}

impl Residual for Chain {
    fn dim(&self) -> usize {
        NA + self.m
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let m = self.m;
        self.af.residual(&w[..NA], theta, &mut out[..NA])?;
        out[2] += self.eps * w[NA];
        let x = &w[NA..];
        for i in 0..m {
            let left = if i > 0 { x[i - 1] } else { 0.0 };
            let right = if i + 1 < m { x[i + 1] } else { 0.0 };
            out[NA + i] = -self.d(i) * x[i] + Self::C * (left - 2.0 * x[i] + right);
        }
        out[NA] += self.eps * w[1];
        Ok(())
    }

    fn jvp(&self, w: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        // The chain part is linear: its product is exact; the aerofoil's by its own jvp.
        let m = self.m;
        self.af.jvp(&w[..NA], theta, &v[..NA], &mut out[..NA])?;
        out[2] += self.eps * v[NA];
        let x = &v[NA..];
        for i in 0..m {
            let left = if i > 0 { x[i - 1] } else { 0.0 };
            let right = if i + 1 < m { x[i + 1] } else { 0.0 };
            out[NA + i] = -self.d(i) * x[i] + Self::C * (left - 2.0 * x[i] + right);
        }
        out[NA] += self.eps * v[1];
        Ok(())
    }

    fn linear_part(&self, u: f64) -> rom_core::Result<rom_core::model::LinearPart> {
        let n = self.dim();
        SparseColMat::try_new_from_triplets(n, n, &self.triplets(u))
            .map(rom_core::model::LinearPart::Sparse)
            .map_err(|e| rom_core::Error::residual(format!("{e:?}")))
    }

    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        // ∂A/∂ū·φ: only the aerofoil block depends on ū.
        if self.du_form && k == 1 && j == 1 {
            let ok = self.af.form(1, 1, u, &[&args[0][..NA]], &mut out[..NA]);
            out[NA..].iter_mut().for_each(|o| *o = C64::new(0.0, 0.0));
            return ok;
        }
        false
    }
}
