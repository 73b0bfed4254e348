//! The Hopf normal form with quintic terms, a second built-in model with a known answer:
//!
//! ṙ = μ r + a r³ + b r⁵,  φ̇ = ω,  μ = ū − ū_c,
//!
//! written in Cartesian coordinates w = (x, y), r² = x² + y²:
//! ẋ = s x − ω y + W_g, ẏ = s y + ω x with s = μ + a r² + b r⁴. Its limit cycles have
//! a r*² + b r*⁴ = −μ and period 2π/ω; a < 0 gives a supercritical, a > 0 with b < 0 a
//! subcritical bifurcation at ū = ū_c.

use crate::error::{finite, Result};
use crate::model::{Residual, Theta};
use faer::Mat;
use num_complex::Complex64 as C64;

/// The Hopf normal form (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopfNormalForm {
    /// Frequency ω.
    pub omega: f64,
    /// Cubic coefficient a.
    pub a: f64,
    /// Quintic coefficient b.
    pub b: f64,
    /// Bifurcation value ū_c.
    pub u_c: f64,
}

impl HopfNormalForm {
    /// Checks that every coefficient is finite.
    pub fn new(omega: f64, a: f64, b: f64, u_c: f64) -> Result<Self> {
        Ok(HopfNormalForm {
            omega: finite("omega", omega)?,
            a: finite("a", a)?,
            b: finite("b", b)?,
            u_c: finite("u_c", u_c)?,
        })
    }

    /// The stable and unstable limit-cycle radii at ū (roots r* > 0 of a r² + b r⁴ = −μ).
    pub fn lco_radii(&self, u: f64) -> Vec<f64> {
        let mu = u - self.u_c;
        let (a, b) = (self.a, self.b);
        let mut r2 = Vec::new();
        if b == 0.0 {
            if a != 0.0 {
                r2.push(-mu / a);
            }
        } else {
            let disc = a * a - 4.0 * b * mu;
            if disc >= 0.0 {
                r2.push((-a + disc.sqrt()) / (2.0 * b));
                r2.push((-a - disc.sqrt()) / (2.0 * b));
            }
        }
        let mut r: Vec<f64> = r2.into_iter().filter(|&x| x > 0.0).map(f64::sqrt).collect();
        r.sort_by(f64::total_cmp);
        r.dedup();
        r
    }
}

fn dot(x: &[C64], y: &[C64]) -> C64 {
    x[0] * y[0] + x[1] * y[1]
}

impl Residual for HopfNormalForm {
    fn dim(&self) -> usize {
        2
    }

    fn description(&self) -> String {
        format!("{self:?}")
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "y".into()]
    }

    fn positive_u(&self) -> bool {
        false
    }

    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> crate::Result<()> {
        let (w, out) = crate::error::states::<2>(w, out)?;
        let r2 = w[0] * w[0] + w[1] * w[1];
        let s = theta.u - self.u_c + r2 * (self.a + self.b * r2);
        out[0] = s * w[0] - self.omega * w[1] + theta.wg;
        out[1] = s * w[1] + self.omega * w[0];
        Ok(())
    }

    fn linear_part(&self, u: f64) -> crate::Result<crate::model::LinearPart> {
        let mu = u - self.u_c;
        Ok(crate::model::LinearPart::Dense(Mat::from_fn(
            2,
            2,
            |i, j| match (i, j) {
                (0, 0) | (1, 1) => mu,
                (0, 1) => -self.omega,
                _ => self.omega,
            },
        )))
    }

    /// T₃(x,y,z) = 2a[(x·y)z + (x·z)y + (y·z)x]; T₅ = 8b Σ over the 15 ways of pairing four
    /// arguments, (x_a·x_b)(x_c·x_d) x_l, with the bilinear dot product.
    /// `false` (no analytic form) for arguments of the wrong number or length.
    fn form(&self, k: usize, j: usize, u: f64, args: &[&[C64]], out: &mut [C64]) -> bool {
        if !crate::error::form_shapes(2, k, args, out) {
            return false;
        }
        let zero = C64::new(0.0, 0.0);
        out.iter_mut().for_each(|o| *o = zero);
        match (k, j) {
            (1, 0) => {
                let x = args[0];
                let mu = u - self.u_c;
                out[0] = x[0] * mu - x[1] * self.omega;
                out[1] = x[1] * mu + x[0] * self.omega;
            }
            (1, 1) => out.copy_from_slice(args[0]),
            (3, 0) => {
                for (l, (p, q)) in [(2, (0, 1)), (1, (0, 2)), (0, (1, 2))] {
                    let d = dot(args[p], args[q]) * (2.0 * self.a);
                    out[0] += d * args[l][0];
                    out[1] += d * args[l][1];
                }
            }
            (5, 0) => {
                for l in 0..5 {
                    let rest: Vec<usize> = (0..5).filter(|&i| i != l).collect();
                    let (a, b, c, d) = (rest[0], rest[1], rest[2], rest[3]);
                    let s = dot(args[a], args[b]) * dot(args[c], args[d])
                        + dot(args[a], args[c]) * dot(args[b], args[d])
                        + dot(args[a], args[d]) * dot(args[b], args[c]);
                    let s = s * (8.0 * self.b);
                    out[0] += s * args[l][0];
                    out[1] += s * args[l][1];
                }
            }
            _ => {}
        }
        true
    }

    fn gust_input(&self, _u: f64) -> crate::Result<Option<Vec<f64>>> {
        Ok(Some(vec![1.0, 0.0]))
    }
}
