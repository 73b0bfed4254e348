//! A reduced model is a model: its dynamics ṡ = f(s, Θ) as a [`Residual`] in the real
//! coordinates
//!
//! s = (Re z₀, …, Re z_{m−1}, Im z_j for each complex mode j),
//!
//! (a real mode's z stays real, so its Im z is no state), with its exact Jacobian, so that
//! every analysis of a model — eigenvalues, flutter point, normal form, periodic orbits —
//! takes a ROM as it is. The gust enters through Θ as for the full-order model:
//! ż += Ψᴴb_e W_g.

use super::{ReducedSystem, Rom};
use crate::error::{Error, Result};
use crate::integrate::ode::OdeSystem;
use crate::model::{LinearPart, Residual, Theta};
use crate::rom::poly::MAX_MODES;
use faer::Mat;
use num_complex::Complex64 as C64;

impl Rom {
    /// Where each real coordinate s_k sits in (Re z, Im z) (length 2m): Re z_j at j, Im z_j
    /// at m + j, complex modes only.
    pub fn coordinates(&self) -> Vec<usize> {
        let m = self.m();
        (0..m)
            .chain((0..m).filter(|&j| !self.real[j]).map(|j| m + j))
            .collect()
    }

    /// The full-order vector W = Φz + Φ̄z̄ = Σ_j 2(Re φ_j Re z_j − Im φ_j Im z_j) of the real
    /// coordinates `s`, extended complex-linearly (a complex s, an eigenvector of the
    /// reduced Jacobian, gives the full-order vector it stands for).
    pub fn lift(&self, s: &[C64]) -> Vec<C64> {
        let m = self.m();
        let mut w = vec![C64::new(0.0, 0.0); self.n()];
        for (&i, x) in self.coordinates().iter().zip(s) {
            let (ph, im) = if i < m {
                (&self.phi[i], false)
            } else {
                (&self.phi[i - m], true)
            };
            for (wi, p) in w.iter_mut().zip(ph) {
                *wi += x * if im { -2.0 * p.im } else { 2.0 * p.re };
            }
        }
        w
    }

    /// The reduced system at `u` without gust or initial-condition forcing.
    fn autonomous(&self, u: f64) -> Result<ReducedSystem<'_>> {
        crate::model::check_u(self.positive_u, u)?;
        Ok(ReducedSystem {
            rom: self,
            poly: self.poly.at(u - self.u0),
            gust: None,
            forcing: Vec::new(),
        })
    }

    /// (Re z, Im z) of the real coordinates s (length 2m, at most 2·[`MAX_MODES`]).
    fn spread(&self, s: &[f64]) -> Result<[f64; 2 * MAX_MODES]> {
        let d = Residual::dim(self);
        if s.len() != d {
            return Err(Error::invalid(
                "w",
                format!("must have length {d}, got {}", s.len()),
            ));
        }
        let mut y = [0.0; 2 * MAX_MODES];
        for (&i, v) in self.coordinates().iter().zip(s) {
            y[i] = *v;
        }
        Ok(y)
    }

    /// The real coordinates of (Re z, Im z) into `out`.
    fn gather(&self, y: &[f64], out: &mut [f64]) {
        for (o, &i) in out.iter_mut().zip(&self.coordinates()) {
            *o = y[i];
        }
    }

    /// ∂ṡ/∂s at (s, ū) (d × d, column-major).
    fn exact_jacobian(&self, s: &[f64], u: f64, out: &mut [f64]) -> Result<()> {
        let (m, d) = (self.m(), Residual::dim(self));
        let y = self.spread(s)?;
        let (mut f, mut du) = (vec![0.0; 2 * m], vec![0.0; 2 * m]);
        let mut jac = vec![0.0; 4 * m * m];
        self.autonomous(u)?
            .linearise(0.0, &y[..2 * m], &mut f, &mut jac, &mut du)?;
        let at = self.coordinates();
        for (c, &jc) in at.iter().enumerate() {
            for (r, &ir) in at.iter().enumerate() {
                out[c * d + r] = jac[jc * 2 * m + ir];
            }
        }
        Ok(())
    }

    /// The Jacobian A(ū) = ∂ṡ/∂s at s = 0.
    fn linear_matrix(&self, u: f64) -> Result<Mat<f64>> {
        let d = Residual::dim(self);
        let mut a = vec![0.0; d * d];
        self.exact_jacobian(&vec![0.0; d], u, &mut a)?;
        Ok(Mat::from_fn(d, d, |r, c| a[c * d + r]))
    }
}

impl Residual for Rom {
    fn dim(&self) -> usize {
        self.m() + self.real.iter().filter(|&&r| !r).count()
    }

    fn state_names(&self) -> Vec<String> {
        let m = self.m();
        self.coordinates()
            .iter()
            .map(|&i| {
                if i < m {
                    format!("Re z{i}")
                } else {
                    format!("Im z{}", i - m)
                }
            })
            .collect()
    }

    fn description(&self) -> String {
        format!(
            "reduced model on {} modes (K = {}, p = {}) at {} = {} of: {}",
            self.m(),
            self.order,
            self.param_order,
            self.provenance.parameter,
            self.u0,
            self.provenance.model
        )
    }

    fn parameter_name(&self) -> String {
        self.provenance.parameter.clone()
    }

    fn residual(&self, s: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        let m = self.m();
        let y = self.spread(s)?;
        let mut dy = [0.0; 2 * MAX_MODES];
        self.autonomous(theta.u)?
            .rhs(0.0, &y[..2 * m], &mut dy[..2 * m])?;
        if theta.wg != 0.0 {
            for (j, (b, &real)) in self.gust_input.iter().zip(&self.real).enumerate() {
                dy[j] += b.re * theta.wg;
                if !real {
                    dy[m + j] += b.im * theta.wg;
                }
            }
        }
        self.gather(&dy, out);
        Ok(())
    }

    /// Exact: one pass over the polynomial ([`ReducedSystem`]'s product).
    fn jvp(&self, s: &[f64], theta: Theta, v: &[f64], out: &mut [f64]) -> Result<()> {
        let m = self.m();
        let (y, dv) = (self.spread(s)?, self.spread(v)?);
        let mut o = [0.0; 2 * MAX_MODES];
        self.autonomous(theta.u)?
            .jvp(0.0, &y[..2 * m], &dv[..2 * m], &mut o[..2 * m])?;
        self.gather(&o, out);
        Ok(())
    }

    /// Exact ([`ReducedSystem::linearise`]).
    fn jacobian_at(&self, s: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.exact_jacobian(s, theta.u, out)
    }

    fn positive_u(&self) -> bool {
        self.positive_u
    }

    /// The exact Jacobian at s = 0, dense (d ≤ 2·[`MAX_MODES`]).
    fn linear_part(&self, u: f64) -> Result<LinearPart> {
        self.linear_matrix(u).map(LinearPart::Dense)
    }

    /// ū₀ ± 0.1·max(|ū₀|, 10⁻³): the neighbourhood of the expansion point where a ROM
    /// built at a flutter point finds it again.
    fn flutter_range(&self) -> (f64, f64) {
        let d = 0.1 * self.u0.abs().max(1e-3);
        (self.u0 - d, self.u0 + d)
    }

    /// Only ∂A/∂ū (k = 1, j = 1), by the five-point stencil in ū on the exact Jacobian,
    /// exact for the ROM's polynomial of degree p ≤ 3 in ū.
    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        if (k, j) != (1, 1) {
            return false;
        }
        let h = if self.positive_u {
            0.25 * u.abs()
        } else {
            0.25 * u.abs().max(1.0)
        };
        let d = Residual::dim(self);
        let mut da = Mat::<f64>::zeros(d, d);
        for (c, du) in [(-1.0, 2.0), (8.0, 1.0), (-8.0, -1.0), (1.0, -2.0)] {
            let Ok(a) = self.linear_matrix(u + du * h) else {
                return false;
            };
            da += Mat::<f64>::from_fn(d, d, |r, col| c / (12.0 * h) * a[(r, col)]);
        }
        for (r, o) in out.iter_mut().enumerate().take(d) {
            *o = (0..d).map(|c| args[0][c] * da[(r, c)]).sum();
        }
        true
    }

    /// Ψᴴb_e in the real coordinates.
    fn gust_input(&self, _u: f64) -> Result<Option<Vec<f64>>> {
        let m = self.m();
        let mut y = [0.0; 2 * MAX_MODES];
        for (j, b) in self.gust_input.iter().enumerate() {
            y[j] = b.re;
            y[m + j] = if self.real[j] { 0.0 } else { b.im };
        }
        let mut g = vec![0.0; Residual::dim(self)];
        self.gather(&y, &mut g);
        Ok(Some(g))
    }
}
