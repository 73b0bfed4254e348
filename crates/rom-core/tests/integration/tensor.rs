//! The Taylor terms of `tensor`: the polarisation identity, the multi-index bookkeeping of
//! Table 1, finite-difference forms against analytic ones, the evaluation count of the
//! matrix-free stencil and its a-posteriori error estimate.
//!
//! Run with `--nocapture` to see the measured errors per (ū-derivative j, state order k).

use rom_core::linalg::eigen::{eigen, select_modes, ModeSelector};
use rom_core::linalg::jacobian::jacobian;
use rom_core::model::Residual;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::tensor::{
    analytic, finite_difference, finite_difference_error, multi_indices, multiplicity_factorial,
    polarize, FdOptions, TaylorCoefficients,
};
use rom_core::{Aerofoil, AerofoilParams, HopfNormalForm, Result, Theta};
use std::sync::atomic::{AtomicUsize, Ordering};

const EPS: f64 = f64::EPSILON;

/// A deterministic pseudo-random generator (Knuth's MMIX linear congruential generator).
struct Lcg(u64);

impl Lcg {
    /// Uniform in [−1, 1).
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn complex(&mut self) -> C64 {
        C64::new(self.uniform(), self.uniform())
    }

    fn cvec(&mut self, len: usize) -> Vec<C64> {
        (0..len).map(|_| self.complex()).collect()
    }
}

fn max_abs(v: &[C64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.norm()))
}

fn max_diff(a: &[C64], b: &[C64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).norm()))
}

fn binom(a: u64, b: u64) -> u64 {
    // Independent of tensor::binomial: the product formula, exact in integers.
    (0..b).fold(1, |acc, i| acc * (a - i) / (i + 1))
}

fn factorial(k: usize) -> f64 {
    (1..=k).product::<usize>() as f64
}

fn as_slices(v: &[Vec<C64>]) -> Vec<&[C64]> {
    v.iter().map(|x| x.as_slice()).collect()
}

/// The real basis rom.rs builds on the selected modes: Re φ and Im φ of each complex mode,
/// φ of a real one, each scaled to unit max-norm.
fn modal_basis<M: Residual + ?Sized>(
    model: &M,
    u0: f64,
    selectors: &[ModeSelector],
) -> Vec<Vec<f64>> {
    let e = eigen(model, u0).unwrap();
    let unit = |v: Vec<f64>| {
        let s = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        v.iter().map(|x| x / s).collect::<Vec<f64>>()
    };
    let mut basis = Vec::new();
    for k in select_modes(&e, selectors).unwrap() {
        let p = e.phi(k).unwrap();
        basis.push(unit(p.iter().map(|x| x.re).collect()));
        if !e.is_real(k).unwrap() {
            basis.push(unit(p.iter().map(|x| x.im).collect()));
        }
    }
    basis
}

/// The aerofoil of Sect. 4 (β₃ = −3, β₅ = 20, subcritical) at elastic-axis position `a_h`,
/// its flutter speed, and the paper's three-mode basis (the two structural pairs and the
/// Küssner mode λ = −ε₃ = −0.1393, which is exact at any ū): q = 5.
fn aerofoil_case(a_h: f64) -> (Aerofoil, f64, Vec<Vec<f64>>) {
    let af = Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        a_h,
        ..Default::default()
    })
    .unwrap();
    let u0 = rom_core::linalg::eigen::dense_flutter(&af, 1.0, 20.0)
        .unwrap()
        .u;
    let e = eigen(&af, u0).unwrap();
    let mut sel: Vec<ModeSelector> = e
        .values
        .iter()
        .filter(|l| l.im > 0.0)
        .map(|&l| ModeSelector::Near(l))
        .collect();
    assert_eq!(sel.len(), 2, "two structural pairs expected (Sect. 4.1)");
    sel.push(ModeSelector::Near(C64::new(-0.1393, 0.0)));
    let basis = modal_basis(&af, u0, &sel);
    assert_eq!(basis.len(), 5);
    (af, u0, basis)
}

/// The Hopf normal form (subcritical, a = 1, b = −1) at its bifurcation ū₀ = u_c = 1, on the
/// real basis of its single complex mode (q = 2).
fn hopf_case() -> (HopfNormalForm, f64, Vec<Vec<f64>>) {
    let h = HopfNormalForm::new(1.0, 1.0, -1.0, 1.0).unwrap();
    let basis = modal_basis(&h, 1.0, &[ModeSelector::Critical]);
    assert_eq!(basis.len(), 2);
    (h, 1.0, basis)
}

/// Σ_r x_r e_r for complex coordinates x on a real basis.
fn to_full(basis: &[Vec<f64>], x: &[C64]) -> Vec<C64> {
    let n = basis[0].len();
    (0..n)
        .map(|i| basis.iter().zip(x).map(|(e, xr)| xr * e[i]).sum())
        .collect()
}

/// A rigorous round-off scale for `tc.form(j, k, args)`: polarisation sums 2ᵏ diagonals
/// k!Σ_β a_β s^β with |s| ≤ σ = Σᵢ|argsᵢ| entrywise and divides by 2ᵏk!, so the computed
/// value is within γ_N · max_i Σ_β |a_β,i| σ^β of the exact one (N ≈ number of roundings
/// along one path: 2ᵏ terms of the sign sum, the monomials, k factors).
fn polarisation_roundoff(tc: &TaylorCoefficients, j: usize, k: usize, args: &[&[C64]]) -> f64 {
    let q = tc.q;
    let sigma: Vec<f64> = (0..q)
        .map(|r| args.iter().map(|a| a[r].norm()).sum())
        .collect();
    let idx = multi_indices(q, k);
    let mut acc = vec![0.0f64; tc.len];
    for (b, beta) in idx.iter().enumerate() {
        let mono: f64 = beta.iter().map(|&r| sigma[r]).product();
        for (o, a) in acc.iter_mut().zip(tc.get(j, k, b)) {
            *o += a.abs() * mono;
        }
    }
    let n_ops = ((1usize << k) + idx.len() + 2 * k + 8) as f64;
    n_ops * EPS * acc.iter().fold(0.0f64, |m, x| m.max(*x))
}

// ---------------------------------------------------------------------------------------
// 1. Polarisation identity.

/// A symmetric K-linear form C^d → C^n, built as an explicit symmetrisation
/// T(x₁…x_K) = Σ_t v_t (1/K!) Σ_π Π_i (a_{t,i} · x_{π(i)}) with random complex functionals
/// a_{t,i} (bilinear dot, no conjugation) and random output vectors v_t.
struct RandomForm {
    k: usize,
    a: Vec<Vec<Vec<C64>>>,
    v: Vec<Vec<C64>>,
}

fn dot(a: &[C64], x: &[C64]) -> C64 {
    a.iter().zip(x).map(|(p, q)| p * q).sum()
}

fn permutations(k: usize) -> Vec<Vec<usize>> {
    if k == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for p in permutations(k - 1) {
        for pos in 0..=p.len() {
            let mut q = p.clone();
            q.insert(pos, k - 1);
            out.push(q);
        }
    }
    out
}

impl RandomForm {
    fn new(rng: &mut Lcg, k: usize, d: usize, n: usize, terms: usize) -> Self {
        RandomForm {
            k,
            a: (0..terms)
                .map(|_| (0..k).map(|_| rng.cvec(d)).collect())
                .collect(),
            v: (0..terms).map(|_| rng.cvec(n)).collect(),
        }
    }

    /// T(x₁, …, x_K) by the explicit sum over permutations (independent of `polarize`).
    fn eval(&self, x: &[&[C64]]) -> Vec<C64> {
        let n = self.v[0].len();
        let perms = permutations(self.k);
        let mut out = vec![C64::new(0.0, 0.0); n];
        for (a, v) in self.a.iter().zip(&self.v) {
            let s: C64 = perms
                .iter()
                .map(|p| (0..self.k).map(|i| dot(&a[i], x[p[i]])).product::<C64>())
                .sum::<C64>()
                / factorial(self.k);
            out.iter_mut().zip(v).for_each(|(o, vi)| *o += vi * s);
        }
        out
    }

    /// The diagonal T(s, …, s) = Σ_t v_t Π_i (a_{t,i} · s).
    fn diag(&self, s: &[C64]) -> Vec<C64> {
        let n = self.v[0].len();
        let mut out = vec![C64::new(0.0, 0.0); n];
        for (a, v) in self.a.iter().zip(&self.v) {
            let p: C64 = a.iter().map(|ai| dot(ai, s)).product();
            out.iter_mut().zip(v).for_each(|(o, vi)| *o += vi * p);
        }
        out
    }

    /// max_i Σ_t |v_t,i| Π_j (|a_{t,j}| · σ): bounds |T(s, …, s)| entrywise for |s| ≤ σ.
    fn abs_diag(&self, sigma: &[f64]) -> f64 {
        let n = self.v[0].len();
        let mut out = vec![0.0f64; n];
        for (a, v) in self.a.iter().zip(&self.v) {
            let p: f64 = a
                .iter()
                .map(|ai| ai.iter().zip(sigma).map(|(x, s)| x.norm() * s).sum::<f64>())
                .product();
            out.iter_mut()
                .zip(v)
                .for_each(|(o, vi)| *o += vi.norm() * p);
        }
        out.iter().fold(0.0, |m, x| m.max(*x))
    }
}

/// Expected value: the form itself, evaluated by explicit symmetrisation. Tolerance: the
/// sign sum adds 2ᴷ diagonals, each bounded by D(σ) = Σ_t|v_t|Π|a_{t,i}|·σ with
/// σ = Σᵢ|xᵢ| entrywise and computed with ≲ (K(d+1) + terms) roundings, then divides by
/// 2ᴷK!; so |error| ≤ (2ᴷ + K(d+1) + terms + 8)·ε·D(σ)/K!. The explicit reference adds a
/// comparable amount, bounded the same way.
#[test]
fn polarisation_reproduces_random_symmetric_forms() {
    let mut rng = Lcg(20160101);
    let (d, n, terms) = (4, 3, 3);
    for k in 1..=5 {
        for _trial in 0..5 {
            let t = RandomForm::new(&mut rng, k, d, n, terms);
            let args: Vec<Vec<C64>> = (0..k).map(|_| rng.cvec(d)).collect();
            let (err, tol, size, _) = polarised_against_explicit(&t, &args, terms);
            assert!(
                err <= tol,
                "K={k}: |polarize − T| = {err:e} > {tol:e} (|T| = {size:e})"
            );
            // Not vacuous: any error in the identity's signs or 1/(2ᴷK!) would be O(|T|).
            assert!(tol < 1e-9 * size, "K={k}: tol {tol:e} vs |T| {size:e}");
        }
    }
}

/// `polarize(args)` of the random form against its explicit symmetrisation: the error,
/// its rounding bound (see the test above), |T| and how many diagonal values it took.
fn polarised_against_explicit(
    t: &RandomForm,
    args: &[Vec<C64>],
    terms: usize,
) -> (f64, f64, f64, usize) {
    let (k, d) = (args.len(), args[0].len());
    let a = as_slices(args);
    let mut calls = 0;
    let got = polarize(&a, |s| {
        calls += 1;
        t.diag(s)
    });
    let want = t.eval(&a);
    let sigma: Vec<f64> = (0..d)
        .map(|r| args.iter().map(|x| x[r].norm()).sum())
        .collect();
    let n_ops = ((1usize << k) + k * (d + 1) + terms + 8) as f64;
    let tol = 2.0 * n_ops * EPS * t.abs_diag(&sigma) / factorial(k);
    (max_diff(&got, &want), tol, max_abs(&want), calls)
}

/// Repeated arguments, as the normal form asks for them (T(q, q, q, q̄, q̄), T(q, q̄, q)):
/// polarisation groups equal arguments and evaluates Π(m_g + 1)/2 diagonals instead of
/// 2ᴷ, with the same bound as above (the group sums still have |s| ≤ σ entrywise, and the
/// binomial weights sum to 2ᴷ). Expected: the explicit symmetrisation.
#[test]
fn polarisation_of_repeated_arguments_reproduces_random_symmetric_forms() {
    let mut rng = Lcg(20161224);
    let (d, n, terms) = (4, 3, 3);
    let patterns: [&[usize]; 7] = [
        &[0, 0],
        &[0, 1, 0],
        &[0, 0, 0],
        &[0, 0, 0, 1, 1],
        &[1, 0, 1, 0, 1],
        &[0, 0, 0, 0, 0],
        &[0, 1, 2, 2],
    ];
    for pattern in patterns {
        let k = pattern.len();
        let t = RandomForm::new(&mut rng, k, d, n, terms);
        let distinct: Vec<Vec<C64>> = (0..3).map(|_| rng.cvec(d)).collect();
        let args: Vec<Vec<C64>> = pattern.iter().map(|&i| distinct[i].clone()).collect();
        let (err, tol, size, calls) = polarised_against_explicit(&t, &args, terms);
        assert!(
            err <= tol,
            "{pattern:?}: |polarize − T| = {err:e} > {tol:e}"
        );
        assert!(tol < 1e-9 * size);
        // Π(m_g + 1)/2 diagonals, rounded down when s = 0 is among them (all m_g even).
        let mut m = [0usize; 3];
        pattern.iter().for_each(|&i| m[i] += 1);
        let choices: usize = m.iter().map(|x| x + 1).product();
        assert_eq!(calls, choices / 2, "{pattern:?}");
    }
}

// ---------------------------------------------------------------------------------------
// 2. Multi-indices and Table 1.

/// Expected values: C(q+k−1, k) sorted multi-indices (combinations with repetition), and for
/// q = 2m the "exploiting symmetry" column of Table 1 (Appendix 2) as printed:
/// B: m(2m+1); C: m/3(4m²+6m+2); D: m/6(4m³+12m²+11m+3); E: m/15(4m⁴+20m³+35m²+25m+6).
/// The "direct" column (2m)ᴷ counts ordered index tuples; each sorted index β stands for
/// K!/Πβ_r! of them (multinomial theorem), so Σ_β K!/Πβ_r! = qᴷ exactly.
#[test]
fn multi_index_counts_match_binomials_and_table_1() {
    for q in 1..=8usize {
        for k in 0..=5usize {
            let idx = multi_indices(q, k);
            assert_eq!(
                idx.len() as u64,
                binom((q + k - 1) as u64, k as u64),
                "q={q} k={k}"
            );
            // Sorted within, strictly increasing lexicographically (hence distinct), in range.
            for b in &idx {
                assert_eq!(b.len(), k);
                assert!(b.windows(2).all(|w| w[0] <= w[1]) && b.iter().all(|&r| r < q));
            }
            assert!(
                idx.windows(2).all(|w| w[0] < w[1]),
                "q={q} k={k}: not lexicographic"
            );
            let tuples: f64 = idx
                .iter()
                .map(|b| factorial(k) / multiplicity_factorial(b))
                .sum();
            assert_eq!(tuples, (q as f64).powi(k as i32), "q={q} k={k}");
        }
    }
    for m in 1..=4u64 {
        let q = (2 * m) as usize;
        let table1 = [
            (2, m * (2 * m + 1)),
            (3, m * (4 * m * m + 6 * m + 2) / 3),
            (4, m * (4 * m.pow(3) + 12 * m * m + 11 * m + 3) / 6),
            (
                5,
                m * (4 * m.pow(4) + 20 * m.pow(3) + 35 * m * m + 25 * m + 6) / 15,
            ),
        ];
        for (k, sym) in table1 {
            assert_eq!(multi_indices(q, k).len() as u64, sym, "m={m} K={k}");
            let direct: f64 = multi_indices(q, k)
                .iter()
                .map(|b| factorial(k) / multiplicity_factorial(b))
                .sum();
            assert_eq!(
                direct,
                (2.0 * m as f64).powi(k as i32),
                "m={m} K={k} direct"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 3. Finite-difference forms against analytic forms.

/// The splitmix64 finaliser: a deterministic hash to [−1, 1).
fn hash_uniform(mut x: u64) -> f64 {
    x = x.wrapping_add(0x9E3779B97F4A7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D049BB133111EB);
    x ^= x >> 31;
    ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// The model with pseudo-random perturbations of the size of its rounding errors, a
/// round-off probe. Component i gets δᵢ·η with δᵢ = 2ε((|A||w|)ᵢ + |R(w) − Aw|ᵢ): one
/// evaluation of Rᵢ rounds a handful of terms whose moduli sum to about (|A||w|)ᵢ plus the
/// nonlinear part, and the stencil's own rounding of l·h·d and of ū adds ≲ ε(|A||w|)ᵢ.
/// η mimics how real rounding is correlated: it is a deterministic function of the inputs
/// (identical operations on identical operands round identically), odd in w (IEEE rounding
/// is sign-symmetric, so the models' R(−w) = −R(w) holds bit for bit), and depends on ū only
/// in the components whose computed value changes with ū (elsewhere the same rounding
/// recurs at every ū point and cancels in the ū differences). The FD coefficients are
/// linear in the residual values, so FD(probe) − FD(model) measures how the stencils, the
/// lattice least squares and polarisation amplify evaluation errors of that size.
struct Noisy<'a, M: ?Sized> {
    model: &'a M,
    a: rom_core::faer::Mat<f64>,
    u0: f64,
    seed: u64,
}

impl<'a, M: Residual + ?Sized> Noisy<'a, M> {
    fn new(model: &'a M, u0: f64, seed: u64) -> Self {
        Noisy {
            model,
            a: jacobian(model, u0).unwrap(),
            u0,
            seed,
        }
    }
}

impl<M: Residual + ?Sized> Residual for Noisy<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.model.residual(w, theta, out)?;
        let mut at_u0 = vec![0.0; out.len()];
        self.model.residual(
            w,
            Theta {
                u: self.u0,
                ..theta
            },
            &mut at_u0,
        )?;
        let sign = w.iter().find(|x| **x != 0.0).map_or(0.0, |x| x.signum());
        let key_w = w.iter().fold(self.seed, |h, x| {
            (h ^ x.abs().to_bits()).wrapping_mul(0x100000001B3)
        });
        for (i, o) in out.iter_mut().enumerate() {
            let (mut lin, mut abs_lin) = (0.0, 0.0);
            for (j, wj) in w.iter().enumerate() {
                lin += self.a[(i, j)] * wj;
                abs_lin += (self.a[(i, j)] * wj).abs();
            }
            let delta = 2.0 * EPS * (abs_lin + (*o - lin).abs());
            let mut key = (key_w ^ i as u64).wrapping_mul(0x100000001B3);
            if *o != at_u0[i] {
                key = (key ^ theta.u.to_bits()).wrapping_mul(0x100000001B3);
            }
            *o += sign * delta * hash_uniform(key);
        }
        Ok(())
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
}

/// Standard central-difference weights on ū₀ + i·h_ū: 3 points i = −1..1 for p ≤ 2, 5 points
/// i = −2..2 for p = 3 (the lowest-order stencil on those points for each derivative).
fn u_stencil(j: usize, p: usize) -> Vec<(i32, f64)> {
    let w: Vec<f64> = match (j, p) {
        (0, _) => return vec![(0, 1.0)],
        (1, 1 | 2) => vec![-0.5, 0.0, 0.5],
        (2, 2) => vec![1.0, -2.0, 1.0],
        (1, 3) => vec![1.0 / 12.0, -2.0 / 3.0, 0.0, 2.0 / 3.0, -1.0 / 12.0],
        (2, 3) => vec![-1.0 / 12.0, 4.0 / 3.0, -2.5, 4.0 / 3.0, -1.0 / 12.0],
        (3, 3) => vec![-0.5, 1.0, 0.0, -1.0, 0.5],
        _ => unreachable!(),
    };
    let half = (w.len() / 2) as i32;
    w.into_iter()
        .enumerate()
        .map(|(i, x)| (i as i32 - half, x))
        .collect()
}

/// The ū-difference weights are computed (by an LU inverse of the Taylor matrix), not exact:
/// their sum, exactly 0 for j ≥ 1, is off by up to cond_∞(V)·ε·Σ|wᵢ|, and this multiplies
/// the whole stencil value, including its ū-independent part, over h_ūʲ. cond_∞ of the
/// Taylor matrix V = [iᵈ/d!] is 2.5·4 = 10 on 3 points and 7·16 = 112 on 5 points.
fn weight_rounding(j: usize, p: usize, u0: f64) -> f64 {
    if j == 0 {
        return 0.0;
    }
    let cond = if p == 3 { 112.0 } else { 10.0 };
    let sum_abs: f64 = u_stencil(j, p).iter().map(|(_, w)| w.abs()).sum();
    let hu = FdOptions::default().param * u0;
    cond * EPS * sum_abs / hu.powi(j as i32)
}

/// Relative truncation τ_j of the ū stencil for a term ∝ ū⁻² (all ū-dependence of the
/// aerofoil with ζ = 0: K_s/ū² and the spring k_N/ū²), with x = h_ū/ū₀ = `FdOptions::param`:
/// the stencil applied to (1 + i x)⁻² = Σₙ (n+1)(−i x)ⁿ, divided by the exact
/// dʲ/dūʲ ū⁻² = (−1)ʲ(j+1)! (units ū₀ = 1), minus 1. Summed as a series in x (no
/// cancellation); e.g. 7.5x² for the third derivative on 5 points, 2x² + 3x⁴ for the
/// first derivative on 3.
fn tau_inverse_square(j: usize, p: usize, x: f64) -> f64 {
    if j == 0 {
        return 0.0;
    }
    let st = u_stencil(j, p);
    let mut sum = 0.0;
    for n in j..j + 12 {
        let moment: f64 = st.iter().map(|&(i, w)| w * (i as f64).powi(n as i32)).sum();
        sum += (n + 1) as f64 * (-1f64).powi(n as i32) * x.powi((n - j) as i32) * moment;
    }
    sum / ((-1f64).powi(j as i32) * factorial(j + 1)) - 1.0
}

/// Compares FD and analytic forms for every (j, k) at random complex coordinates.
///
/// Expected value: FD_jk = (1 + τ_j)·AN_jk + (round-off), with τ_j the ū-stencil truncation
/// above (0 for the Hopf model, which is affine in ū, so every ū stencil is exact). State
/// orders have no truncation: both models are polynomials of degree 5 ≤ 2L = 6 in W, for
/// which the l = 0, ±1, ±2, ±3 stencil is exact. Tolerance: |FD − (1+τ)AN| ≤ 4·N + W + P,
/// where N is the measured response to the round-off probe [`Noisy`] (max over two seeds;
/// the factor 4 covers that actual rounding and the probe are different draws of sums of
/// many comparable, roughly independent contributions), W the effect of rounded ū weights
/// ([`weight_rounding`] times |T_k| at j = 0, the part of the stencil values that does not
/// vary with ū) and P the rigorous polarisation round-off of both evaluations.
/// Both models are odd, R(−W) = −R(W), and IEEE negation commutes with + and ×, so
/// R(+s d) = −R(−s d) bit for bit: the even orders (and k = 0, R(W₀) = 0 at every ū) are
/// exactly zero on both paths.
fn check_fd_against_analytic<M: Residual + ?Sized>(
    label: &str,
    model: &M,
    u0: f64,
    basis: &[Vec<f64>],
    param_order: usize,
    tau: &dyn Fn(usize) -> f64,
    rng: &mut Lcg,
) {
    let order = 5;
    let an = analytic(model, basis, u0, order, param_order).unwrap();
    let fd = finite_difference(model, basis, u0, order, param_order, FdOptions::default()).unwrap();
    let probes: Vec<TaylorCoefficients> = [11, 12]
        .iter()
        .map(|&s| {
            let noisy = Noisy::new(model, u0, s);
            finite_difference(&noisy, basis, u0, order, param_order, FdOptions::default()).unwrap()
        })
        .collect();
    println!("{label}: q = {}, p = {param_order}", basis.len());
    println!(
        "   j k   |AN|        |FD−AN|/|AN|  |FD−(1+τ)AN|/|AN|  probe/|AN|   τ           err/tol"
    );
    for j in 0..=param_order {
        for k in 0..=order {
            let args: Vec<Vec<C64>> = (0..k).map(|_| rng.cvec(basis.len())).collect();
            let a = as_slices(&args);
            let x_an = an.form(j, k, &a);
            let x_fd = fd.form(j, k, &a);
            if k % 2 == 0 {
                assert!(
                    x_an.iter().chain(&x_fd).all(|v| *v == C64::new(0.0, 0.0)),
                    "{label} j={j} k={k}: even order of an odd residual must be exactly 0"
                );
                continue;
            }
            let t = tau(j);
            let scale = max_abs(&x_an);
            let shifted: Vec<C64> = x_an.iter().map(|v| v * (1.0 + t)).collect();
            let err = max_diff(&x_fd, &shifted);
            let raw = max_diff(&x_fd, &x_an);
            let probe = probes
                .iter()
                .map(|pc| max_diff(&pc.form(j, k, &a), &x_fd))
                .fold(0.0, f64::max);
            let pol = polarisation_roundoff(&an, j, k, &a) + polarisation_roundoff(&fd, j, k, &a);
            let x0 = an.form(0, k, &a);
            let weights = weight_rounding(j, param_order, u0) * max_abs(&x0);
            let tol = 4.0 * probe + weights + pol;
            let rel = |x: f64| if scale > 0.0 { x / scale } else { x };
            println!(
                "   {j} {k}   {scale:.3e}   {:.3e}     {:.3e}          {:.3e}    {t:.3e}   {:.3}",
                rel(raw),
                rel(err),
                rel(probe),
                err / tol
            );
            assert!(
                err <= tol,
                "{label} j={j} k={k}: |FD − (1+τ)AN| = {err:e} > {tol:e} (|AN| = {scale:e})"
            );
            // The O(h_ū²) truncations (3-point first derivative, 5-point third derivative)
            // are resolved at k = 1, 3: without the τ shift the comparison would fail.
            let resolved = (j, param_order) == (1, 1) || (j, param_order) == (3, 3);
            if resolved && k < 5 && t != 0.0 {
                assert!(
                    tol < 0.5 * t.abs() * scale,
                    "{label} j={j} k={k}: τ not resolved"
                );
                assert!(raw > 0.5 * t.abs() * scale);
            }
        }
    }
}

#[test]
fn fd_forms_match_analytic_forms_for_the_aerofoil() {
    let mut rng = Lcg(7);
    let x = FdOptions::default().param;
    for a_h in [-0.5, -0.2] {
        let (af, u0, basis) = aerofoil_case(a_h);
        for p in [1, 3] {
            check_fd_against_analytic(
                &format!("aerofoil a_h = {a_h}, u0 = {u0:.6}"),
                &af,
                u0,
                &basis,
                p,
                &|j| tau_inverse_square(j, p, x),
                &mut rng,
            );
        }
    }
}

#[test]
fn fd_forms_match_analytic_forms_for_the_hopf_normal_form() {
    let mut rng = Lcg(8);
    let (h, u0, basis) = hopf_case();
    check_fd_against_analytic("Hopf a = 1, b = −1", &h, u0, &basis, 3, &|_| 0.0, &mut rng);
}

/// The probe itself is not vacuous: at the orders where round-off is largest it measures
/// errors comparable to the actual ones (so the 4× tolerance above is not slack by orders of
/// magnitude). Expected: for j = 0, k = 5 (pure round-off, no truncation) the actual error is
/// below 4× the probe's (the tolerance used above) and the probe's is below 30× the actual
/// one (it over-charges: it perturbs every component by 2ε(|A||w|)ᵢ, even ξ̇ = ẋ, which the
/// aerofoil computes exactly).
#[test]
fn round_off_probe_is_representative() {
    let (af, u0, basis) = aerofoil_case(-0.5);
    let an = analytic(&af, &basis, u0, 5, 0).unwrap();
    let fd = finite_difference(&af, &basis, u0, 5, 0, FdOptions::default()).unwrap();
    let noisy = Noisy::new(&af, u0, 99);
    let pr = finite_difference(&noisy, &basis, u0, 5, 0, FdOptions::default()).unwrap();
    let diff = |x: &TaylorCoefficients, y: &TaylorCoefficients| {
        x.coef[0][5]
            .iter()
            .zip(&y.coef[0][5])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
    };
    let (actual, probe) = (diff(&fd, &an), diff(&pr, &fd));
    println!("j=0 k=5 coefficient error: actual {actual:.3e}, probe {probe:.3e}");
    assert!(
        actual < 4.0 * probe && probe < 30.0 * actual,
        "actual {actual:e} probe {probe:e}"
    );
}

/// Expected value: the model's own `Residual::form` at the full-space vectors Σ args_r e_r
/// (the coefficients a_β = Tₖ(e_β)/Πβ_r! and the polarised evaluation must reconstruct the
/// multilinear form, Eq. 4, at arbitrary complex arguments). Tolerance: the rigorous
/// polarisation bound of [`polarisation_roundoff`] plus the same relative bound for the
/// direct evaluation.
#[test]
fn analytic_coefficients_reproduce_the_model_forms() {
    let mut rng = Lcg(5);
    let (af1, u1, b1) = aerofoil_case(-0.5);
    let (af2, u2, b2) = aerofoil_case(-0.2);
    let (h, u3, b3) = hopf_case();
    let cases: Vec<(&dyn Residual, f64, Vec<Vec<f64>>)> =
        vec![(&af1, u1, b1), (&af2, u2, b2), (&h, u3, b3)];
    for (model, u0, basis) in cases {
        let an = analytic(model, &basis, u0, 5, 3).unwrap();
        let n = model.dim();
        for j in 0..=3 {
            for k in 0..=5 {
                let args: Vec<Vec<C64>> = (0..k).map(|_| rng.cvec(basis.len())).collect();
                let a = as_slices(&args);
                let got = an.form(j, k, &a);
                let full: Vec<Vec<C64>> = args.iter().map(|x| to_full(&basis, x)).collect();
                let mut want = vec![C64::new(0.0, 0.0); n];
                assert!(model.form(k, j, u0, &as_slices(&full), &mut want));
                let tol = 2.0 * polarisation_roundoff(&an, j, k, &a);
                let err = max_diff(&got, &want);
                assert!(
                    err <= tol,
                    "j={j} k={k}: {err:e} > {tol:e} (|T| = {:e})",
                    max_abs(&want)
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. Evaluation count.

/// Counts residual calls.
struct Counting<'a, M: ?Sized> {
    model: &'a M,
    calls: AtomicUsize,
}

impl<M: Residual + ?Sized> Residual for Counting<'_, M> {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> Result<()> {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.model.residual(w, theta, out)
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.model.check_u(u)
    }
}

/// Expected value (tensor.rs module docs; Eq. 53 generalised): per ū point one R(W₀) plus,
/// on each of the C(q+K−1, K) lattice directions, 2L evaluations R(W₀ ± l h d), l = 1..L,
/// L = ⌈K/2⌉; 1 ū point for p = 0, 3 for p = 1, 2 and 5 for p = 3. Checked both against the
/// reported `residual_evals` and against an independent count of the calls.
#[test]
fn fd_evaluation_count() {
    let af = Aerofoil::new(AerofoilParams::default()).unwrap();
    let u0 = 6.2851;
    let n = af.dim();
    let unit = |r: usize| {
        (0..n)
            .map(|i| if i == r { 1.0 } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    for q in [1usize, 2, 3, 5, 8] {
        let basis: Vec<Vec<f64>> = (0..q).map(unit).collect();
        for order in 1..=5usize {
            for p in 0..=3usize {
                let points = [1, 3, 3, 5][p];
                let l = order.div_ceil(2) as u64;
                // The step check: ±l h/2 for odd l ≤ L along each lattice direction, at ū₀
                // (the cubic aerofoil passes it at once: no halving).
                let dirs = binom((q + order - 1) as u64, order as u64) as usize;
                let check = if order >= 2 {
                    dirs * 2 * l.div_ceil(2) as usize
                } else {
                    0
                };
                let expect = points
                    * (1 + binom((q + order - 1) as u64, order as u64) * 2 * l) as usize
                    + check;
                let counting = Counting {
                    model: &af,
                    calls: AtomicUsize::new(0),
                };
                let tc = finite_difference(&counting, &basis, u0, order, p, FdOptions::default())
                    .unwrap();
                assert_eq!(tc.residual_evals, expect, "q={q} K={order} p={p}");
                assert_eq!(
                    counting.calls.load(Ordering::Relaxed),
                    expect,
                    "q={q} K={order} p={p}"
                );
                if order == 5 && p == 3 && (q == 5 || q == 8) {
                    println!(
                        "q = {q}, K = 5, p = 3: {} residual evaluations",
                        tc.residual_evals
                    );
                    // By hand: 5·(1 + C(9, 5)·6) = 5·757 for the paper's three-mode ROM
                    // (2 complex + 1 real mode, q = 5); 5·(1 + C(12, 5)·6) = 5·4753 for q = 8;
                    // and 4 per direction for the step check.
                    let by_hand = if q == 5 {
                        3785 + 126 * 4
                    } else {
                        23765 + 792 * 4
                    };
                    assert_eq!(tc.residual_evals, by_hand);
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 5. The a-posteriori error estimate.

/// Expected relation. The estimate is e = |a(h) − a(2h)| per entry (max per block), with both
/// steps doubled. Write the error at h as T + R (truncation, round-off). The state stencils
/// are exact for the quintic aerofoil, so T comes from the ū stencils alone and scales as
/// 2ˢ with s = 2 (3-point, or the third derivative of 5 points) or s = 4 (first and second
/// derivatives on 5 points); R scales as 2^−(k+j) (it is ε/(hᵏh_ūʲ)). Truncation-dominated
/// blocks give e ≈ (2ˢ − 1)|T| ∈ {3, 15}·|T|, round-off-dominated ones e ≈ |R|(1 ± 2^−(k+j)).
/// So the estimate bounds the actual error from above within those factors; where T and R
/// are comparable and of opposite sign in some entries the estimate can dip, so the assertion
/// allows actual ≤ 3e (a third) and e ≤ 16·actual, plus 4ε·|block| on the first for the
/// rounding of the analytic reference itself (a_β = Tₖ(e_β)/Πβ_r!, a few ulps). Both are exact
/// zeros at the even orders. "Small": for j = 0 the state stencils are exact and the estimate
/// is round-off, ε|R|/(hᵏ|g_k|) ≈ 1e-10 at k = 5 (h = 0.2, |g₅| ~ 1e-3 on the lattice) times
/// the lattice least-squares amplification (≲ 1e2), so below 1e-7 of the block; for j ≥ 1
/// the estimate is tied to the actual error by the factors above, and the actual error is
/// bounded by `fd_forms_match_analytic_forms_for_the_aerofoil`.
#[test]
fn fd_error_estimate_bounds_the_actual_error() {
    for a_h in [-0.5, -0.2] {
        let (af, u0, basis) = aerofoil_case(a_h);
        let steps = FdOptions::default();
        let an = analytic(&af, &basis, u0, 5, 3).unwrap();
        let fd = finite_difference(&af, &basis, u0, 5, 3, steps).unwrap();
        let (est, evals) = finite_difference_error(&af, &basis, u0, steps, &fd).unwrap();
        let dirs = binom(basis.len() as u64 + 4, 5) as usize;
        assert_eq!(
            evals + 4 * dirs,
            fd.residual_evals,
            "the second pass costs as much as the first without its step check"
        );
        println!("a_h = {a_h}: block (j,k): actual/|block|, estimate/|block|, estimate/actual");
        for j in 0..=3 {
            for k in 0..=5 {
                let block = an.coef[j][k].iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let actual = an.coef[j][k]
                    .iter()
                    .zip(&fd.coef[j][k])
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                let e = est[j][k];
                if k % 2 == 0 {
                    assert!(block == 0.0 && actual == 0.0 && e == 0.0, "j={j} k={k}");
                    continue;
                }
                println!(
                    "  ({j},{k}): {:.2e}  {:.2e}  {:.2}",
                    actual / block,
                    e / block,
                    e / actual
                );
                assert!(
                    actual <= 3.0 * e + 4.0 * EPS * block,
                    "a_h={a_h} j={j} k={k}: actual {actual:e} est {e:e}"
                );
                assert!(
                    e <= 16.0 * actual,
                    "a_h={a_h} j={j} k={k}: actual {actual:e} est {e:e}"
                );
                if j == 0 {
                    assert!(
                        e <= 1e-7 * block,
                        "a_h={a_h} k={k}: est {e:e} block {block:e}"
                    );
                }
            }
        }
    }
}
