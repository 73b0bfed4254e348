//! The reduced dynamics as one sparse polynomial map ż = Σ_t c_t(θ) Π_{v ∈ t} x_v in the
//! real modal coordinates x of w = Σ x_r e_r (w = Φz + Φ̄z̄ is real, so x is: for a complex
//! mode x = (2 Re z, −2 Im z) scaled, for a real one 2z scaled). Each monomial is stored
//! once with sorted variables — the symmetric storage of Appendix 2 (Eqs. 49–52), with the
//! same C(q+k−1, k) terms per order — and its m complex output coefficients carry one
//! series in θ, c_t(θ) = Σ_j θʲ/j! c_t^{(j)}, summed once per parameter value. Real
//! variables make each term cost k − 1 real products and m complex-by-real multiply–adds.

use crate::error::{Error, Result};
use num_complex::Complex64 as C64;
use std::collections::BTreeMap;

/// Largest supported number of modes; the evaluation works on stack arrays of ≤ 2m entries.
pub const MAX_MODES: usize = 16;

/// A sparse polynomial ℝ^q → ℂ^m with parameter-series coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedPoly {
    /// Number of outputs m.
    pub m: usize,
    /// Highest ū-derivative stored.
    pub param_order: usize,
    /// One more than the largest variable index of any term (the length `x` must have).
    vars: usize,
    /// The sorted variables of each term padded to five slots, and its degree.
    padded: Vec<[u8; 5]>,
    degree: Vec<u8>,
    /// `coefs[j][t * m + i]`: output i of term t, j-th θ-derivative.
    coefs: Vec<Vec<C64>>,
}

/// Coefficients of a [`ReducedPoly`] summed at one parameter value.
#[derive(Debug, Clone, PartialEq)]
pub struct Collapsed<'a> {
    poly: &'a ReducedPoly,
    coefs: Vec<C64>,
}

impl ReducedPoly {
    /// Builds from a map monomial → (θ-derivative → m coefficients); monomials whose
    /// coefficients are all exactly zero are dropped. Needs m ≤ [`MAX_MODES`], monomials of
    /// degree ≤ 5 and, per monomial, at least `param_order + 1` series terms of m coefficients each (further
    /// terms are ignored).
    pub fn from_terms(
        m: usize,
        param_order: usize,
        terms: BTreeMap<Vec<u8>, Vec<Vec<C64>>>,
    ) -> Result<Self> {
        if m > MAX_MODES {
            return Err(Error::invalid(
                "m",
                format!("at most {MAX_MODES} modes are supported, got {m}"),
            ));
        }
        let mut keys: Vec<&Vec<u8>> = terms.keys().collect();
        keys.sort_by(|a, b| a.len().cmp(&b.len()).then(a.cmp(b)));
        let mut p = ReducedPoly {
            m,
            param_order,
            vars: 0,
            padded: Vec::new(),
            degree: Vec::new(),
            coefs: vec![Vec::new(); param_order + 1],
        };
        for key in keys {
            let c = &terms[key];
            if key.len() > 5 {
                return Err(Error::invalid(
                    "terms",
                    format!("monomial {key:?} has degree above 5"),
                ));
            }
            if c.len() <= param_order || c.iter().take(param_order + 1).any(|cj| cj.len() != m) {
                return Err(Error::invalid(
                    "terms",
                    format!(
                        "monomial {key:?} needs {} series terms of {m} coefficients each",
                        param_order + 1
                    ),
                ));
            }
            if c.iter()
                .all(|cj| cj.iter().all(|x| *x == C64::new(0.0, 0.0)))
            {
                continue;
            }
            let mut pad = [0u8; 5];
            pad[..key.len()].copy_from_slice(key);
            if let Some(&v) = key.iter().max() {
                p.vars = p.vars.max(v as usize + 1);
            }
            p.padded.push(pad);
            p.degree.push(key.len() as u8);
            for (j, cj) in c.iter().enumerate().take(param_order + 1) {
                p.coefs[j].extend_from_slice(cj);
            }
        }
        Ok(p)
    }

    /// Number of stored monomials.
    pub fn len(&self) -> usize {
        self.degree.len()
    }

    /// Whether no monomial is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn term(&self, t: usize) -> Result<usize> {
        if t < self.len() {
            Ok(t)
        } else {
            Err(Error::invalid(
                "t",
                format!("must be below the number of terms {}, got {t}", self.len()),
            ))
        }
    }

    /// The variables of term `t`.
    pub fn monomial(&self, t: usize) -> Result<&[u8]> {
        let t = self.term(t)?;
        Ok(&self.padded[t][..self.degree[t] as usize])
    }

    /// Number of stored monomials of degree k.
    pub fn count_of_degree(&self, k: usize) -> usize {
        self.degree.iter().filter(|&&d| d as usize == k).count()
    }

    /// The m coefficients of term `t` for θ-derivative `j` (`j` ≤ `param_order`).
    pub fn coefficient(&self, j: usize, t: usize) -> Result<&[C64]> {
        let t = self.term(t)?;
        let cj = self.coefs.get(j).ok_or_else(|| {
            Error::invalid(
                "j",
                format!("must not exceed param_order {}, got {j}", self.param_order),
            )
        })?;
        Ok(&cj[t * self.m..(t + 1) * self.m])
    }

    /// Number of real coordinates the polynomial reads (the length `x` needs).
    pub fn vars(&self) -> usize {
        self.vars
    }

    /// The coefficients summed at parameter increment θ.
    pub fn at(&self, theta: f64) -> Collapsed<'_> {
        let mut coefs = self.coefs[0].clone();
        let mut w = 1.0;
        for j in 1..=self.param_order {
            w *= theta / j as f64;
            coefs
                .iter_mut()
                .zip(&self.coefs[j])
                .for_each(|(c, d)| *c += d * w);
        }
        Collapsed { poly: self, coefs }
    }
}

impl Collapsed<'_> {
    /// Adds the polynomial at real coordinates `x` (at least [`ReducedPoly::vars`] of them)
    /// to `out` (its first min(len, m) entries).
    pub fn eval_add(&self, x: &[f64], out: &mut [C64]) -> Result<()> {
        let p = self.poly;
        let m = p.m;
        if x.len() < p.vars {
            return Err(Error::invalid(
                "x",
                format!("needs at least {} coordinates, got {}", p.vars, x.len()),
            ));
        }

        let mut acc = [C64::new(0.0, 0.0); MAX_MODES];
        let acc = &mut acc[..m];
        for ((c, vars), &deg) in self.coefs.chunks_exact(m).zip(&p.padded).zip(&p.degree) {
            // Unused slots of `vars` point at x[0] and are masked by the degree.
            let prod = match deg {
                0 => 1.0,
                1 => x[vars[0] as usize],
                2 => x[vars[0] as usize] * x[vars[1] as usize],
                3 => x[vars[0] as usize] * x[vars[1] as usize] * x[vars[2] as usize],
                4 => {
                    x[vars[0] as usize]
                        * x[vars[1] as usize]
                        * x[vars[2] as usize]
                        * x[vars[3] as usize]
                }
                _ => {
                    x[vars[0] as usize]
                        * x[vars[1] as usize]
                        * x[vars[2] as usize]
                        * x[vars[3] as usize]
                        * x[vars[4] as usize]
                }
            };
            for (o, ci) in acc.iter_mut().zip(c) {
                o.re += ci.re * prod;
                o.im += ci.im * prod;
            }
        }
        out.iter_mut().zip(acc.iter()).for_each(|(o, a)| *o += a);
        Ok(())
    }
}
