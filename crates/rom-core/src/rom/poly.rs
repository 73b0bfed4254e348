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

/// Coefficients of a [`ReducedPoly`] summed at one parameter value: c_t(θ) and their rates
/// dc_t/dθ = Σ_{j≥1} θ^{j−1}/(j−1)! c_t^{(j)}.
#[derive(Debug, Clone, PartialEq)]
pub struct Collapsed<'a> {
    poly: &'a ReducedPoly,
    coefs: Vec<C64>,
    rates: Vec<C64>,
}

impl ReducedPoly {
    /// Builds from a map monomial → (θ-derivative → m coefficients); monomials whose
    /// coefficients are all exactly zero are dropped. Needs 1 ≤ m ≤ [`MAX_MODES`], monomials of
    /// degree ≤ 5 and, per monomial, at least `param_order + 1` series terms of m coefficients each (further
    /// terms are ignored).
    pub fn from_terms(
        m: usize,
        param_order: usize,
        terms: BTreeMap<Vec<u8>, Vec<Vec<C64>>>,
    ) -> Result<Self> {
        if m == 0 || m > MAX_MODES {
            return Err(Error::invalid(
                "m",
                format!("1 to {MAX_MODES} modes are supported, got {m}"),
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

    /// The coefficients and their θ-rates summed at parameter increment θ.
    pub fn at(&self, theta: f64) -> Collapsed<'_> {
        let mut coefs = self.coefs[0].clone();
        let mut rates = vec![C64::new(0.0, 0.0); coefs.len()];
        // w = θʲ/j!, w_prev = θ^{j−1}/(j−1)!.
        let mut w = 1.0;
        for j in 1..=self.param_order {
            let w_prev = w;
            w *= theta / j as f64;
            for ((c, r), d) in coefs.iter_mut().zip(rates.iter_mut()).zip(&self.coefs[j]) {
                *c += d * w;
                *r += d * w_prev;
            }
        }
        Collapsed {
            poly: self,
            coefs,
            rates,
        }
    }
}

impl Collapsed<'_> {
    fn check_x(&self, x: &[f64]) -> Result<()> {
        if x.len() < self.poly.vars {
            return Err(Error::invalid(
                "x",
                format!(
                    "needs at least {} coordinates, got {}",
                    self.poly.vars,
                    x.len()
                ),
            ));
        }
        Ok(())
    }

    /// Calls `visit(c, r, vars, g, prod)` for every term c·Π_{i<k} x_{v_i} of degree k ≥ 1:
    /// its m coefficients c and their θ-rates r, its variable slots v (k of them, sorted),
    /// the partial derivatives by the slots, gᵢ = Π_{j≠i} x_{v_j} (∂/∂x_u of the monomial is
    /// the sum of gᵢ over the slots holding u), and its value. gᵢ is the product of a prefix and a
    /// suffix product (3k − 2 real products per term, no division, exact at x_v = 0); the
    /// loops are unrolled per degree.
    #[inline(always)]
    fn visit_gradients(
        &self,
        x: &[f64],
        mut visit: impl FnMut(&[C64], &[C64], &[u8], &[f64], f64),
    ) {
        #[inline(always)]
        fn gradient<const K: usize>(x: &[f64], vars: &[u8; 5]) -> ([f64; K], f64) {
            let mut g = [1.0; K];
            let mut pre = 1.0;
            for i in 0..K {
                g[i] = pre;
                pre *= x[vars[i] as usize];
            }
            let mut suf = 1.0;
            for i in (0..K).rev() {
                g[i] *= suf;
                suf *= x[vars[i] as usize];
            }
            (g, pre)
        }
        let p = self.poly;
        let coefs = self
            .coefs
            .chunks_exact(p.m)
            .zip(self.rates.chunks_exact(p.m));
        for ((c, r), (vars, &deg)) in coefs.zip(p.padded.iter().zip(&p.degree)) {
            match deg {
                0 => {}
                1 => {
                    let (g, v) = gradient::<1>(x, vars);
                    visit(c, r, &vars[..1], &g, v)
                }
                2 => {
                    let (g, v) = gradient::<2>(x, vars);
                    visit(c, r, &vars[..2], &g, v)
                }
                3 => {
                    let (g, v) = gradient::<3>(x, vars);
                    visit(c, r, &vars[..3], &g, v)
                }
                4 => {
                    let (g, v) = gradient::<4>(x, vars);
                    visit(c, r, &vars[..4], &g, v)
                }
                _ => {
                    let (g, v) = gradient::<5>(x, vars);
                    visit(c, r, &vars[..5], &g, v)
                }
            }
        }
    }

    /// Whether the first term is the constant one (terms are stored by increasing degree).
    fn has_constant(&self) -> bool {
        self.poly.degree.first() == Some(&0)
    }

    /// Adds the directional derivative Dp(x)·v = Σ_t c_t Σ_{u∈t} ∂_u(Π_{w∈t} x_w) v_u at real
    /// coordinates `x` in the direction `v` (both at least [`ReducedPoly::vars`] long) to
    /// `out` (its first min(len, m) entries). Exact: the derivative of each monomial.
    pub fn jvp_add(&self, x: &[f64], v: &[f64], out: &mut [C64]) -> Result<()> {
        self.check_x(x)?;
        self.check_x(v)?;
        let m = self.poly.m;
        let mut acc = [C64::new(0.0, 0.0); MAX_MODES];
        let acc = &mut acc[..m];
        self.visit_gradients(x, |c, _, vars, g, _| {
            let s: f64 = vars.iter().zip(g).map(|(&u, d)| d * v[u as usize]).sum();
            for (o, ci) in acc.iter_mut().zip(c) {
                o.re += ci.re * s;
                o.im += ci.im * s;
            }
        });
        out.iter_mut().zip(acc.iter()).for_each(|(o, a)| *o += a);
        Ok(())
    }

    /// Adds the polynomial at real coordinates `x` (at least [`ReducedPoly::vars`] of them)
    /// to `out`, its Jacobian ∂p/∂x to `jac`, column by column (∂p/∂x_u in
    /// `jac[u * m..(u + 1) * m]` for u < [`ReducedPoly::vars`]; `jac` needs m·vars
    /// entries), and its parameter derivative ∂p/∂θ = Σ_t (dc_t/dθ) Π x to `du` (`out` and
    /// `du`: their first min(len, m) entries). One pass over the terms, each adding c_t Π x
    /// to the value, c_t ∂_u(Π x) to the column of each of its variables u and
    /// (dc_t/dθ) Π x to the parameter derivative.
    pub fn eval_jacobian_add(
        &self,
        x: &[f64],
        out: &mut [C64],
        jac: &mut [C64],
        du: &mut [C64],
    ) -> Result<()> {
        self.check_x(x)?;
        let m = self.poly.m;
        if jac.len() < m * self.poly.vars {
            return Err(Error::invalid(
                "jac",
                format!(
                    "needs {} entries (m · vars), got {}",
                    m * self.poly.vars,
                    jac.len()
                ),
            ));
        }
        // Unrolled for the usual small numbers of modes.
        match m {
            1 => self.eval_jacobian::<1>(x, out, jac, du),
            2 => self.eval_jacobian::<2>(x, out, jac, du),
            3 => self.eval_jacobian::<3>(x, out, jac, du),
            4 => self.eval_jacobian::<4>(x, out, jac, du),
            _ => self.eval_jacobian::<0>(x, out, jac, du),
        }
        Ok(())
    }

    /// [`Collapsed::eval_jacobian_add`] for M = m modes (M = 0: any m).
    #[inline(always)]
    fn eval_jacobian<const M: usize>(
        &self,
        x: &[f64],
        out: &mut [C64],
        jac: &mut [C64],
        du: &mut [C64],
    ) {
        /// o += c·s over the m entries.
        #[inline(always)]
        fn axpy<const M: usize>(o: &mut [C64], c: &[C64], s: f64) {
            if M > 0 {
                let (o, c) = (&mut o[..M], &c[..M]);
                for i in 0..M {
                    o[i].re += c[i].re * s;
                    o[i].im += c[i].im * s;
                }
            } else {
                for (o, c) in o.iter_mut().zip(c) {
                    o.re += c.re * s;
                    o.im += c.im * s;
                }
            }
        }
        let m = self.poly.m;
        let zero = C64::new(0.0, 0.0);
        let (mut acc, mut rate) = ([zero; MAX_MODES], [zero; MAX_MODES]);
        let (acc, rate) = (&mut acc[..m], &mut rate[..m]);
        if self.has_constant() {
            acc.copy_from_slice(&self.coefs[..m]);
            rate.copy_from_slice(&self.rates[..m]);
        }
        self.visit_gradients(x, |c, r, vars, g, prod| {
            axpy::<M>(acc, c, prod);
            axpy::<M>(rate, r, prod);
            // Slots holding the same variable are adjacent (sorted): one update per variable.
            let mut d = g[0];
            for i in 1..vars.len() {
                if vars[i] == vars[i - 1] {
                    d += g[i];
                } else {
                    axpy::<M>(&mut jac[vars[i - 1] as usize * m..], c, d);
                    d = g[i];
                }
            }
            axpy::<M>(&mut jac[vars[vars.len() - 1] as usize * m..], c, d);
        });
        out.iter_mut().zip(acc.iter()).for_each(|(o, a)| *o += a);
        du.iter_mut().zip(rate.iter()).for_each(|(o, a)| *o += a);
    }

    /// Adds the polynomial at real coordinates `x` (at least [`ReducedPoly::vars`] of them)
    /// to `out` (its first min(len, m) entries).
    pub fn eval_add(&self, x: &[f64], out: &mut [C64]) -> Result<()> {
        self.check_x(x)?;
        // Unrolled for the usual small numbers of modes, whose sums then stay in registers.
        match self.poly.m {
            1 => self.value::<1>(x, out),
            2 => self.value::<2>(x, out),
            3 => self.value::<3>(x, out),
            4 => self.value::<4>(x, out),
            5 => self.value::<5>(x, out),
            6 => self.value::<6>(x, out),
            7 => self.value::<7>(x, out),
            8 => self.value::<8>(x, out),
            _ => self.value::<0>(x, out),
        }
        Ok(())
    }

    /// [`Collapsed::eval_add`] for M = m modes (M = 0: any m), compiled for AVX where the
    /// CPU has it (four lanes instead of SSE2's two; the same separate multiplies and adds,
    /// no fused multiply-add, so the values are bit-identical on every x86-64 CPU).
    #[inline(always)]
    fn value<const M: usize>(&self, x: &[f64], out: &mut [C64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above).
            return unsafe { self.value_avx::<M>(x, out) };
        }
        self.value_terms::<M>(x, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn value_avx<const M: usize>(&self, x: &[f64], out: &mut [C64]) {
        self.value_terms::<M>(x, out)
    }

    /// Σ_t c_t Π_{v ∈ t} x_v added to `out`, the terms in their stored order: each output's
    /// sum is accumulated term by term (in registers for M > 0), each product left to
    /// right.
    #[inline(always)]
    fn value_terms<const M: usize>(&self, x: &[f64], out: &mut [C64]) {
        let p = self.poly;
        let m = if M > 0 { M } else { p.m };
        let x = |v: u8| x[v as usize];
        let mut acc = [C64::new(0.0, 0.0); MAX_MODES];
        for ((c, vars), &deg) in self.coefs.chunks_exact(m).zip(&p.padded).zip(&p.degree) {
            // Unused slots of `vars` point at x[0] and are masked by the degree.
            let prod = match deg {
                0 => 1.0,
                1 => x(vars[0]),
                2 => x(vars[0]) * x(vars[1]),
                3 => x(vars[0]) * x(vars[1]) * x(vars[2]),
                4 => x(vars[0]) * x(vars[1]) * x(vars[2]) * x(vars[3]),
                _ => x(vars[0]) * x(vars[1]) * x(vars[2]) * x(vars[3]) * x(vars[4]),
            };
            for (o, ci) in acc[..m].iter_mut().zip(c) {
                o.re += ci.re * prod;
                o.im += ci.im * prod;
            }
        }
        out.iter_mut().zip(&acc[..m]).for_each(|(o, a)| *o += a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every monomial of degree 0..=5 in `q` variables, coefficients c^{(0..=p)} from a fixed
    /// pseudo-random sequence in [−1, 1) (m outputs).
    fn dense(q: u8, m: usize, p: usize) -> ReducedPoly {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let mut terms = BTreeMap::new();
        let mut stack: Vec<Vec<u8>> = vec![vec![]];
        while let Some(key) = stack.pop() {
            if key.len() < 5 {
                for v in key.last().copied().unwrap_or(0)..q {
                    let mut k = key.clone();
                    k.push(v);
                    stack.push(k);
                }
            }
            let c: Vec<Vec<C64>> = (0..=p)
                .map(|_| (0..m).map(|_| C64::new(next(), next())).collect())
                .collect();
            terms.insert(key, c);
        }
        ReducedPoly::from_terms(m, p, terms).unwrap()
    }

    /// Every compiled form of the evaluation of `c` at `x`: the one `eval_add` dispatches
    /// to for M = m, the same without AVX (and with it where the CPU has it), and the
    /// general loop (M = 0). Each starts from `out` = 0.
    fn every_evaluation(c: &Collapsed<'_>, x: &[f64]) -> Vec<Vec<C64>> {
        fn forms<const M: usize>(c: &Collapsed<'_>, x: &[f64]) -> Vec<Vec<C64>> {
            let zeros = || vec![C64::new(0.0, 0.0); c.poly.m];
            let (mut plain, mut general) = (zeros(), zeros());
            c.value_terms::<M>(x, &mut plain);
            c.value_terms::<0>(x, &mut general);
            let mut out = vec![plain, general];
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                let mut avx = zeros();
                // SAFETY: the CPU has AVX (checked just above).
                unsafe { c.value_avx::<M>(x, &mut avx) };
                out.push(avx);
            }
            out
        }
        let mut out = match c.poly.m {
            1 => forms::<1>(c, x),
            2 => forms::<2>(c, x),
            3 => forms::<3>(c, x),
            4 => forms::<4>(c, x),
            5 => forms::<5>(c, x),
            6 => forms::<6>(c, x),
            7 => forms::<7>(c, x),
            8 => forms::<8>(c, x),
            _ => forms::<0>(c, x),
        };
        let mut dispatched = vec![C64::new(0.0, 0.0); c.poly.m];
        c.eval_add(x, &mut dispatched).unwrap();
        out.push(dispatched);
        out
    }

    /// The bits of each real and imaginary part (`==` would not tell −0.0 from +0.0).
    fn bits(v: &[C64]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    #[test]
    fn every_unrolled_evaluation_is_the_plain_sum_bit_for_bit() {
        // Expected value: Σ_t c_t(θ) Π_{v ∈ t} x_v written out term by term in stored order
        // from +0, each product left to right, for m = 1..=10 outputs: every compiled form
        // of the evaluation (unrolled for m ≤ 8, with and without AVX, and the general loop)
        // and the value of the pass that also forms the Jacobian must give these bits.
        let x = [0.31, -0.62, 0.45];
        for m in 1..=10 {
            let p = dense(3, m, 1);
            assert_eq!(p.len(), 56);
            let c = p.at(0.2);
            let mut expected = vec![C64::new(0.0, 0.0); m];
            for t in 0..p.len() {
                let prod = p
                    .monomial(t)
                    .unwrap()
                    .iter()
                    .fold(None, |a: Option<f64>, &v| {
                        Some(a.map_or(x[v as usize], |a| a * x[v as usize]))
                    });
                let prod = prod.unwrap_or(1.0);
                for (e, ci) in expected.iter_mut().zip(&c.coefs[t * m..(t + 1) * m]) {
                    e.re += ci.re * prod;
                    e.im += ci.im * prod;
                }
            }
            for (k, value) in every_evaluation(&c, &x).iter().enumerate() {
                assert_eq!(bits(value), bits(&expected), "m = {m}, form {k}");
            }
            let (mut val, mut jac) = (vec![C64::new(0.0, 0.0); m], vec![C64::new(0.0, 0.0); 3 * m]);
            c.eval_jacobian_add(&x, &mut val, &mut jac, &mut [])
                .unwrap();
            assert_eq!(bits(&val), bits(&expected), "m = {m}, with the Jacobian");
        }
    }

    #[test]
    fn a_polynomial_has_one_to_max_modes_outputs() {
        for m in [0, MAX_MODES + 1] {
            let e = ReducedPoly::from_terms(m, 0, BTreeMap::new()).unwrap_err();
            assert!(e.to_string().contains("modes are supported"), "{e}");
        }
        assert!(ReducedPoly::from_terms(MAX_MODES, 0, BTreeMap::new()).is_ok());
    }

    #[test]
    fn derivatives_of_a_monomial_with_repeated_variables_are_exact() {
        // p = (2 − i) x₀³x₂ + 3 x₁²: ∂p/∂x = ((2 − i)·3x₀²x₂, 6x₁, (2 − i)x₀³), by hand.
        let mut terms = BTreeMap::new();
        terms.insert(vec![0, 0, 0, 2], vec![vec![C64::new(2.0, -1.0)]]);
        terms.insert(vec![1, 1], vec![vec![C64::new(3.0, 0.0)]]);
        let p = ReducedPoly::from_terms(1, 0, terms).unwrap();
        let c = p.at(0.0);
        let x = [0.7, -1.3, 0.4];
        let a = C64::new(2.0, -1.0);
        let exact = [
            a * 3.0 * x[0] * x[0] * x[2],
            C64::new(6.0 * x[1], 0.0),
            a * x[0].powi(3),
        ];
        let mut jac = [C64::new(0.0, 0.0); 3];
        let mut val = [C64::new(0.0, 0.0)];
        c.eval_jacobian_add(&x, &mut val, &mut jac, &mut [])
            .unwrap();
        let val_exact = a * x[0].powi(3) * x[2] + 3.0 * x[1] * x[1];
        assert!((val[0] - val_exact).norm() < 1e-15 * val_exact.norm());
        let v = [0.3, 2.0, -0.5];
        let mut dv = [C64::new(0.0, 0.0)];
        c.jvp_add(&x, &v, &mut dv).unwrap();
        let dv_exact: C64 = exact.iter().zip(&v).map(|(e, b)| e * b).sum();
        for (j, e) in jac.iter().zip(&exact) {
            assert!((j - e).norm() < 1e-15 * e.norm().max(1.0), "{jac:?}");
        }
        assert!((dv[0] - dv_exact).norm() < 1e-15 * dv_exact.norm().max(1.0));
        // A zero coordinate: the products are formed without division.
        let x0 = [0.0, 1.0, 2.0];
        let mut jac = [C64::new(0.0, 0.0); 3];
        c.eval_jacobian_add(&x0, &mut [C64::new(0.0, 0.0)], &mut jac, &mut [])
            .unwrap();
        assert_eq!(
            jac,
            [C64::new(0.0, 0.0), C64::new(6.0, 0.0), C64::new(0.0, 0.0)]
        );
    }

    #[test]
    fn derivatives_agree_with_central_differences_to_truncation_order() {
        // Independent check: central differences of `eval_add` on the dense quintic in four
        // variables (126 terms, 3 outputs). For a polynomial the central difference is
        // D p·v + h²/6 D³p[v,v,v] + h⁴/120 D⁵p[v⁵] exactly, so at h = 1e-3 it agrees with the
        // exact derivative to O(h²) ≈ 1e-6 relative (rounding ε/h ≈ 1e-13 is negligible), and
        // halving h divides the disagreement by 4 (3.99–4.01 here).
        let p = dense(4, 3, 0);
        assert_eq!(p.len(), 126);
        let c = p.at(0.0);
        let x = [0.31, -0.62, 0.45, 0.27];
        let v = [0.5, 0.8, -0.3, 1.1];
        let eval = |y: &[f64]| {
            let mut o = [C64::new(0.0, 0.0); 3];
            c.eval_add(y, &mut o).unwrap();
            o
        };
        let fd = |dir: &[f64], h: f64| {
            let yp: Vec<f64> = x.iter().zip(dir).map(|(a, b)| a + h * b).collect();
            let ym: Vec<f64> = x.iter().zip(dir).map(|(a, b)| a - h * b).collect();
            let (fp, fm) = (eval(&yp), eval(&ym));
            [0, 1, 2].map(|i| (fp[i] - fm[i]) / (2.0 * h))
        };
        let err = |a: &[C64; 3], b: &[C64; 3]| -> f64 {
            let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).norm_sqr()).sum();
            let s: f64 = b.iter().map(|y| y.norm_sqr()).sum();
            (d / s).sqrt()
        };
        let mut jv = [C64::new(0.0, 0.0); 3];
        c.jvp_add(&x, &v, &mut jv).unwrap();
        let (e1, e2) = (err(&fd(&v, 1e-3), &jv), err(&fd(&v, 5e-4), &jv));
        assert!(e1 < 1e-5 && e1 > 0.0, "{e1}");
        assert!((e1 / e2 - 4.0).abs() < 0.01, "{e1} {e2}");
        // The Jacobian column by column, and J·v against the directional derivative.
        // The value from the same pass equals `eval_add`'s to rounding.
        let mut jac = [C64::new(0.0, 0.0); 12];
        let mut val = [C64::new(0.0, 0.0); 3];
        c.eval_jacobian_add(&x, &mut val, &mut jac, &mut [])
            .unwrap();
        assert!(err(&val, &eval(&x)) < 1e-14);
        let mut jv2 = [C64::new(0.0, 0.0); 3];
        for u in 0..4 {
            let mut e = [0.0; 4];
            e[u] = 1.0;
            let col = [jac[3 * u], jac[3 * u + 1], jac[3 * u + 2]];
            let (e1, e2) = (err(&fd(&e, 1e-3), &col), err(&fd(&e, 5e-4), &col));
            assert!(e1 < 1e-5, "column {u}: {e1}");
            assert!((e1 / e2 - 4.0).abs() < 0.01, "column {u}: {e1} {e2}");
            for i in 0..3 {
                jv2[i] += col[i] * v[u];
            }
        }
        assert!(err(&jv2, &jv) < 1e-14, "{}", err(&jv2, &jv));
    }

    #[test]
    fn derivatives_check_their_arguments() {
        let p = dense(3, 2, 0);
        let c = p.at(0.0);
        let mut out = [C64::new(0.0, 0.0); 2];
        assert!(c.jvp_add(&[0.0; 2], &[0.0; 3], &mut out).is_err());
        assert!(c.jvp_add(&[0.0; 3], &[0.0; 2], &mut out).is_err());
        let mut jac = [C64::new(0.0, 0.0); 5];
        assert!(c
            .eval_jacobian_add(&[0.0; 3], &mut out, &mut jac, &mut [])
            .is_err());
        assert!(c
            .eval_jacobian_add(&[0.0; 2], &mut out, &mut [C64::new(0.0, 0.0); 6], &mut [])
            .is_err());
    }

    #[test]
    fn parameter_rate_agrees_with_central_differences_in_theta() {
        // ∂p/∂θ from the collapsed rates against central differences of `at(θ ± h)`: c_t(θ)
        // is a cubic in θ, so the difference is ∂p/∂θ + h²/6 ∂³p/∂θ³ exactly (relative
        // O(h²) ≈ 1e-7 at h = 1e-3, quartering when h halves). The value from the same pass
        // is `eval_add`'s at θ.
        let p = dense(3, 2, 3);
        let (theta, x) = (0.37, [0.4, -0.7, 0.25]);
        let eval = |th: f64| {
            let mut o = [C64::new(0.0, 0.0); 2];
            p.at(th).eval_add(&x, &mut o).unwrap();
            o
        };
        let (mut val, mut du) = ([C64::new(0.0, 0.0); 2], [C64::new(0.0, 0.0); 2]);
        let mut jac = [C64::new(0.0, 0.0); 6];
        p.at(theta)
            .eval_jacobian_add(&x, &mut val, &mut jac, &mut du)
            .unwrap();
        let rel = |a: &[C64; 2], b: &[C64; 2]| {
            ((a[0] - b[0]).norm_sqr() + (a[1] - b[1]).norm_sqr()).sqrt()
                / (b[0].norm_sqr() + b[1].norm_sqr()).sqrt()
        };
        assert!(rel(&val, &eval(theta)) < 1e-14);
        let fd = |h: f64| {
            let (a, b) = (eval(theta + h), eval(theta - h));
            [0, 1].map(|i| (a[i] - b[i]) / (2.0 * h))
        };
        let (e1, e2) = (rel(&fd(1e-3), &du), rel(&fd(5e-4), &du));
        assert!(e1 < 1e-6, "{e1}");
        assert!((e1 / e2 - 4.0).abs() < 0.01, "{e1} {e2}");
    }
}
