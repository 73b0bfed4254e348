//! The reduced-order model of Eq. (11): exactness with all modes, the term counts of Table 1,
//! the modal round trip, the Hopf normal form's limit cycles, FD against analytic builds,
//! and argument checking.
//!
//! Run with `--nocapture` to see the measured differences.

use rom_core::integrate::ode::{Problem, Trajectory};
use rom_core::integrate::simulation::simulate;
use rom_core::integrate::simulation::Simulation;
use rom_core::linalg::eigen::{dense_flutter, eigen, ModeSelector};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::tensor::FdOptions;
use rom_core::rom::{Method, Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams, Error, Gust, HopfNormalForm, Options, Residual, Theta};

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
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

fn opts(rtol: f64) -> Options {
    Options {
        rtol,
        atol: 1e-2 * rtol,
        ..Default::default()
    }
}

/// The paper's subcritical aerofoil (Sect. 4: β₃ = −3, β₅ = 20).
fn subcritical() -> Aerofoil {
    Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap()
}

fn pitch(deg: f64) -> Vec<f64> {
    let mut w = vec![0.0; 10];
    w[1] = deg.to_radians();
    w
}

/// Every eigenvalue with Im λ ≥ 0 (one member per complex pair): all n modes.
fn all_modes<M: Residual + ?Sized>(model: &M, u0: f64) -> Vec<ModeSelector> {
    eigen(model, u0)
        .unwrap()
        .values
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&l| ModeSelector::Near(l))
        .collect()
}

fn fd() -> Method {
    Method::FiniteDifference(FdOptions::default())
}

/// The finite-difference build that keeps every term, round-off included.
fn fd_all_terms() -> Method {
    Method::FiniteDifference(FdOptions {
        drop_tolerance: 0.0,
        ..Default::default()
    })
}

/// One response: the model (full or reduced) at `u` from `w0`, with an optional gust.
struct Case<'a> {
    u: f64,
    t_end: f64,
    w0: Vec<f64>,
    gust: Option<&'a dyn rom_core::model::Input>,
    t_eval: Vec<f64>,
}

impl Case<'_> {
    fn full<M: Residual + ?Sized>(&self, model: &M, rtol: f64) -> Trajectory {
        simulate(
            model,
            &Simulation {
                gust: self.gust,
                ..Simulation::new(self.u, self.t_end, &self.w0)
                    .t_eval(&self.t_eval)
                    .options(opts(rtol))
            },
        )
        .unwrap()
    }

    fn reduced(&self, rom: &Rom, w0: &[f64], rtol: f64) -> (Trajectory, Vec<C64>) {
        rom.simulate(&Simulation {
            gust: self.gust,
            ..Simulation::new(self.u, self.t_end, w0)
                .t_eval(&self.t_eval)
                .options(opts(rtol))
        })
        .unwrap()
    }

    /// A response at rtol = 1e-9 and its global integration error, estimated against the
    /// same integration at rtol = 1e-12: RK45's global error scales with the tolerance, so
    /// the tight run's own error is ~1e-3 of the estimate.
    fn full_with_error<M: Residual + ?Sized>(&self, model: &M) -> (Trajectory, f64) {
        let (a, b) = (self.full(model, 1e-9), self.full(model, 1e-12));
        let e = max_diff(&a.y, &b.y);
        (a, e)
    }

    fn reduced_with_error(&self, rom: &Rom) -> (Trajectory, f64) {
        let (a, _) = self.reduced(rom, &self.w0, 1e-9);
        let (b, _) = self.reduced(rom, &self.w0, 1e-12);
        let e = max_diff(&a.y, &b.y);
        (a, e)
    }
}

/// Bound on how far the trajectory of `other` can drift from that of `rom` (same modes)
/// because their reduced vector fields differ. Duhamel: Δw(T) = ∫₀ᵀ G(T, s) δf(s) ds, with
/// δf = Φ(ż_other − ż_rom) the difference of the two vector fields (mapped to w) along
/// `rom`'s own trajectory and G the propagator of the linearised reduced flow, so
/// |Δw| ≤ ∫ g(s)|δf(s)| ds with g(s) = sup_{t ≥ s} ‖G(t, s)‖∞. The gain g varies strongly
/// along a transient (near the unstable cycle a perturbation shifts the whole later LCO
/// phase; on the attracting LCO it hardly grows), so it is measured at 10 restart times s_i:
/// the reduced system is restarted from its own state at s_i, perturbed in 3 random modal
/// directions by 1e-6 of the state, and g_i is the largest growth of the perturbation over
/// the rest of the response. On [s_i, s_{i+1}] the bound uses max(g_i, g_{i+1}); the total is
/// doubled for the gain between restart times and in other directions.
fn duhamel_bound(rom: &Rom, other: &Rom, case: &Case) -> f64 {
    let rtol = 1e-12;
    let (_, z) = case.reduced(rom, &case.w0, rtol);
    let m = rom.m();
    let sa = rom.system(case.u, &case.w0, case.gust).unwrap();
    let sb = other.system(case.u, &case.w0, case.gust).unwrap();
    let te = &case.t_eval;
    let df: Vec<f64> = te
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let zk = &z[k * m..(k + 1) * m];
            let (mut fa, mut fb) = (vec![C64::new(0.0, 0.0); m], vec![C64::new(0.0, 0.0); m]);
            sa.zdot(t, zk, &mut fa);
            sb.zdot(t, zk, &mut fb);
            let d: Vec<C64> = fa.iter().zip(&fb).map(|(a, b)| b - a).collect();
            max_abs(&rom.reconstruct(&d).unwrap())
        })
        .collect();
    let to_w = |tr: &Trajectory| -> Vec<f64> {
        (0..tr.t.len())
            .flat_map(|k| {
                let s = tr.state(k).unwrap();
                let zk: Vec<C64> = (0..m).map(|j| C64::new(s[j], s[m + j])).collect();
                rom.reconstruct(&zk).unwrap()
            })
            .collect()
    };
    let n_int = 10;
    let idx: Vec<usize> = (0..=n_int).map(|i| i * (te.len() - 1) / n_int).collect();
    let mut rng = Lcg(77);
    let gains: Vec<f64> = idx
        .iter()
        .map(|&i0| {
            if i0 + 1 >= te.len() {
                return 1.0;
            }
            let mut y0 = vec![0.0; 2 * m];
            for j in 0..m {
                y0[j] = z[i0 * m + j].re;
                y0[m + j] = if rom.real[j] { 0.0 } else { z[i0 * m + j].im };
            }
            let sub = &te[i0..];
            let run = |y: &[f64]| {
                to_w(
                    &Problem::new(&sa, y, case.t_end)
                        .t0(te[i0])
                        .t_eval(sub)
                        .options(opts(rtol))
                        .solve()
                        .unwrap(),
                )
            };
            let base = run(&y0);
            let scale = 1e-6 * max_abs(&y0).max(1e-3);
            (0..3)
                .map(|_| {
                    let y: Vec<f64> = y0
                        .iter()
                        .enumerate()
                        .map(|(c, v)| {
                            if c >= m && rom.real[c - m] {
                                0.0
                            } else {
                                v + scale * rng.uniform()
                            }
                        })
                        .collect();
                    let pert = run(&y);
                    let n = rom.n();
                    max_diff(&pert, &base) / max_diff(&pert[..n], &base[..n])
                })
                .fold(1.0, f64::max)
        })
        .collect();
    let mut bound = 0.0;
    let mut integral = 0.0;
    for w in 0..n_int {
        let g = gains[w].max(gains[w + 1]);
        for k in idx[w]..idx[w + 1] {
            let piece = 0.5 * (df[k] + df[k + 1]) * (te[k + 1] - te[k]);
            integral += piece;
            bound += g * piece;
        }
    }
    println!(
        "    Duhamel: ∫|δf| = {integral:.3e}, gains at the restarts {:?}, bound {:.3e}",
        gains
            .iter()
            .map(|g| (g * 10.0).round() / 10.0)
            .collect::<Vec<_>>(),
        2.0 * bound
    );
    2.0 * bound
}

// ---------------------------------------------------------------------------------------
// 1. All modes: the ROM is the full-order model in modal coordinates.

/// With all n modes ΦΨᴴ + Φ̄Ψ̄ᴴ = I (Sect. 4.2), and at ū = ū₀ (θ = 0) the ROM keeps every
/// term of the aerofoil's residual, which is exactly quintic in W; the gust input b_e and the
/// initial-condition terms b_a (Eq. 41) are linear and projected exactly. So the ROM is the
/// full-order ODE in other coordinates and the two responses differ by integration error
/// only. Expected value: the full-order response (`simulation::simulate`). Tolerance, analytic
/// build: 1.5·(e_full + e_rom), the two integrations' own global errors at rtol = 1e-9
/// (measured against rtol = 1e-12), with 50 % for the reference runs and for the
/// different error weighting of the two coordinate systems. FD build keeping every term: its j = 0
/// coefficients carry round-off (tensor.rs), bounded by [`duhamel_bound`], added on top.
fn check_full_rom<M: Residual + ?Sized>(
    label: &str,
    model: &M,
    u0: f64,
    param_order: usize,
    cases: &[Case],
) {
    let modes = all_modes(model, u0);
    assert_eq!(modes.len(), {
        let e = eigen(model, u0).unwrap();
        e.values.iter().filter(|l| l.im >= 0.0).count()
    });
    let an = Rom::build(
        model,
        u0,
        &modes,
        RomOptions {
            order: 5,
            param_order,
            ..Default::default()
        },
    )
    .unwrap();
    let fdr = Rom::build(
        model,
        u0,
        &modes,
        RomOptions {
            order: 5,
            param_order,
            method: fd_all_terms(),
        },
    )
    .unwrap();
    assert_eq!(
        an.coords.len(),
        model.dim(),
        "all modes span the state space"
    );
    for (i, case) in cases.iter().enumerate() {
        let (full, e_full) = case.full_with_error(model);
        let (ra, e_a) = case.reduced_with_error(&an);
        let (rf, e_f) = case.reduced_with_error(&fdr);
        let amp = max_abs(&full.y);
        let d_a = max_diff(&ra.y, &full.y);
        let d_f = max_diff(&rf.y, &full.y);
        println!(
            "{label} case {i} (u = {}): max|w| = {amp:.3e}; full-order integration error {e_full:.2e}; \
             analytic ROM: |ROM − full| = {d_a:.2e} (own error {e_a:.2e}); FD ROM: {d_f:.2e} (own error {e_f:.2e})",
            case.u
        );
        let tol_a = 1.5 * (e_full + e_a);
        assert!(
            d_a <= tol_a,
            "{label} case {i}: analytic |ROM − full| = {d_a:e} > {tol_a:e}"
        );
        let tol_f = 1.5 * (e_full + e_f) + duhamel_bound(&an, &fdr, case);
        assert!(
            d_f <= tol_f,
            "{label} case {i}: FD |ROM − full| = {d_f:e} > {tol_f:e}"
        );
        // Not vacuous: the responses are O(1) and the tolerances far below that.
        assert!(
            tol_f < 1e-5 * amp,
            "{label} case {i}: tolerance {tol_f:e} vs amplitude {amp:e}"
        );
    }
}

#[test]
fn all_mode_rom_reproduces_the_full_order_aerofoil() {
    let af = subcritical();
    let u0 = 6.2851;
    let gust = Gust::one_minus_cosine(0.1, 20.0, 10.0).unwrap();
    let t_eval: Vec<f64> = (0..=400).map(|k| k as f64).collect();
    let cases = [
        // α(0) = 13° (Sect. 4.3, Fig. 10's disturbance), all other states zero.
        Case {
            u: u0,
            t_end: 400.0,
            w0: pitch(13.0),
            gust: None,
            t_eval: t_eval.clone(),
        },
        // The 1-cosine gust of Eq. (34), W₀ = 0.1, L_g = 20, τ₀ = 10, from rest.
        Case {
            u: u0,
            t_end: 400.0,
            w0: vec![0.0; 10],
            gust: Some(&gust),
            t_eval,
        },
    ];
    check_full_rom("aerofoil", &af, u0, 3, &cases);
}

/// The Hopf normal form is affine in ū, so a ROM with ∂A/∂ū (p = 1) is exact at any ū, not
/// only at ū₀: the same comparison at θ = 0 and θ = ±0.1, with an initial state and with a
/// sharp-edged gust (b_e = (1, 0)).
#[test]
fn all_mode_rom_reproduces_the_hopf_normal_form() {
    let t_eval: Vec<f64> = (0..=300).map(|k| k as f64 * 0.5).collect();
    let gust = Gust::sharp_edged(0.05, 5.0).unwrap();
    for (a, b) in [(-1.0, 0.0), (1.0, -1.0)] {
        let h = HopfNormalForm::new(1.0, a, b, 1.0).unwrap();
        let cases: Vec<Case> = [1.0, 1.1, 0.9]
            .iter()
            .flat_map(|&u| {
                [
                    Case {
                        u,
                        t_end: 150.0,
                        w0: vec![0.3, -0.2],
                        gust: None,
                        t_eval: t_eval.clone(),
                    },
                    Case {
                        u,
                        t_end: 150.0,
                        w0: vec![0.0, 0.0],
                        gust: Some(&gust),
                        t_eval: t_eval.clone(),
                    },
                ]
            })
            .collect();
        check_full_rom(&format!("Hopf a = {a}, b = {b}"), &h, 1.0, 1, &cases);
    }
}

// ---------------------------------------------------------------------------------------
// 2. Term counts (Table 1).

/// Expected values: Table 1 (Appendix 2) for m = 1..4 — direct (2m)ᴷ and "exploiting
/// symmetry" B: m(2m+1), C: m/3(4m²+6m+2), D: m/6(4m³+12m²+11m+3), E: m/15(4m⁴+20m³+35m²+
/// 25m+6) — with the paper's modes at the flutter speed: critical, second structural
/// (−0.0438 + 0.0759i), gust (−0.1393), Wagner (−0.03178) (Sects. 4.2–4.3).
/// `stored`: B and D vanish at the trivial equilibrium (Sect. 4.2; the spring is odd), and
/// so does R(W₀) at every ū, so orders 0, 2, 4 store nothing — on the FD path too, since the
/// residual is odd bit for bit. C and E do not vanish (β₃, β₅ ≠ 0) and every monomial of
/// α³, α⁵ in the modal coordinates appears, because every mode moves the pitch: the ROM
/// stores them in the q real coordinates of w (rom.rs: two per complex mode, one per real
/// mode), so stored = C(q+k−1, k), which is Table 1's symmetric count when all modes are
/// complex (m = 1, 2) and fewer when real modes are included (m = 3, 4). Order 1 stores the
/// q ū-derivative terms of the Jacobian (Λ is kept apart), none when p = 0.
#[test]
fn term_counts_match_table_1() {
    let af = subcritical();
    let uf = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let paper = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.1393, 0.0)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ];
    let binom = |a: usize, b: usize| (0..b).fold(1usize, |acc, i| acc * (a - i) / (i + 1));
    for m in 1..=4usize {
        let table1 = [
            (2, m * (2 * m + 1)),
            (3, m * (4 * m * m + 6 * m + 2) / 3),
            (4, m * (4 * m.pow(3) + 12 * m * m + 11 * m + 3) / 6),
            (
                5,
                m * (4 * m.pow(4) + 20 * m.pow(3) + 35 * m * m + 25 * m + 6) / 15,
            ),
        ];
        for method in [Method::Analytic, fd_all_terms()] {
            for p in [0, 3] {
                let rom = Rom::build(
                    &af,
                    uf,
                    &paper[..m],
                    RomOptions {
                        order: 5,
                        param_order: p,
                        method,
                    },
                )
                .unwrap();
                let q = rom.coords.len();
                let n_real = rom.real.iter().filter(|&&r| r).count();
                assert_eq!(q, 2 * m - n_real);
                assert_eq!(
                    n_real,
                    m.saturating_sub(2),
                    "the gust and Wagner modes are real"
                );
                let tc = &rom.term_counts;
                assert_eq!(tc.len(), 6);
                for &(k, sym) in &table1 {
                    assert_eq!(tc[k].order, k);
                    assert_eq!(tc[k].direct, (2 * m).pow(k as u32), "m={m} K={k} direct");
                    assert_eq!(tc[k].symmetric, sym, "m={m} K={k} symmetric");
                }
                for k in [0, 2, 4] {
                    assert_eq!(tc[k].stored, 0, "m={m} K={k} p={p} {method:?}");
                }
                for k in [3, 5] {
                    assert_eq!(tc[k].stored, binom(q + k - 1, k), "m={m} K={k} p={p}");
                    assert!(tc[k].stored <= tc[k].symmetric);
                    if n_real == 0 {
                        assert_eq!(tc[k].stored, tc[k].symmetric, "m={m} K={k}");
                    }
                }
                assert_eq!(tc[1].stored, if p == 0 { 0 } else { q }, "m={m} p={p}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 3. Projection and reconstruction.

/// Expected value: with all modes, reconstruct(project(w)) = (ΦΨᴴ + Φ̄Ψ̄ᴴ) w = w (Sect. 4.2).
/// Tolerance: each rank-one term 2 Re(φ_k ψ_kᴴ w) is computed with relative error ~nε and
/// the biorthonormal scaling holds to ~nε relative to |φ_k||ψ_k| (|ψ_k| ≈ 1/overlap_k, up
/// to ~700 here); so |error| ≤ 4nε·Σ_k 2|φ_k|₂|ψ_k|₂·|w|₂. With fewer modes the projector
/// property holds instead: project(reconstruct(z)) = z (Ψᴴ Φ = I, Ψᴴ Φ̄ = O, and a real
/// mode's amplitude is real), to the same tolerance.
#[test]
fn reconstruct_inverts_project_with_all_modes() {
    let af = subcritical();
    let u0 = 6.2851;
    let rom = Rom::build(
        &af,
        u0,
        &all_modes(&af, u0),
        RomOptions {
            order: 1,
            param_order: 0,
            ..Default::default()
        },
    )
    .unwrap();
    let n = rom.n();
    let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let cond: f64 = rom
        .phi
        .iter()
        .zip(&rom.psi)
        .map(|(p, s)| 2.0 * norm(p) * norm(s))
        .sum();
    let mut rng = Lcg(3);
    for _ in 0..20 {
        let w: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
        let back = rom.reconstruct(&rom.project(&w).unwrap()).unwrap();
        let wn = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        let tol = 4.0 * n as f64 * EPS * cond * wn;
        let err = max_diff(&back, &w);
        assert!(err <= tol, "|ΦΨᴴw + c.c. − w| = {err:e} > {tol:e}");
        assert!(tol < 1e-9 * wn);
    }
    // The paper's four modes (2 complex, 2 real).
    let uf = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let four = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.1393, 0.0)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ];
    let rom = Rom::build(
        &af,
        uf,
        &four,
        RomOptions {
            order: 1,
            param_order: 0,
            ..Default::default()
        },
    )
    .unwrap();
    let cond: f64 = rom
        .phi
        .iter()
        .zip(&rom.psi)
        .map(|(p, s)| 2.0 * norm(p) * norm(s))
        .sum();
    for _ in 0..20 {
        let z: Vec<C64> = rom
            .real
            .iter()
            .map(|&r| C64::new(rng.uniform(), if r { 0.0 } else { rng.uniform() }))
            .collect();
        let back = rom.project(&rom.reconstruct(&z).unwrap()).unwrap();
        let err = back
            .iter()
            .zip(&z)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).norm()));
        let tol = 4.0 * n as f64 * EPS * cond * norm(&z);
        assert!(err <= tol, "|ΨᴴΦz + ΨᴴΦ̄z̄ − z| = {err:e} > {tol:e}");
    }
}

// ---------------------------------------------------------------------------------------
// 4. The Hopf normal form's limit cycles.

/// Expected value: the stable LCO radius of ṙ = μr + ar³ + br⁵, the largest root of
/// μ + ar² + br⁴ = 0 (`HopfNormalForm::lco_radii`, itself checked against the quadratic
/// formula here). The ROM is built once at ū₀ = u_c on the critical mode by finite
/// differences, and run at ū = u_c + μ. Tolerance: near the cycle the radial error obeys
/// ė = f′(r*)e + (defects), f′(r*) = 2ar*² + 4br*⁴ < 0, so it settles below (defect rate)
/// / |f′|. Defects: the integrator's local errors, ≤ √2(atol + rtol·r*) per accepted step,
/// times the measured steps per unit time; and the ROM's vector-field error on the cycle,
/// measured as max |Φż_ROM − R(w)| over 64 points of the circle r = r*. The run lasts
/// 40/|f′| (the initial offset decays by e⁻⁴⁰) and the radius is read over its last two
/// periods; the bound is doubled for the sampling of the defects.
#[test]
fn hopf_rom_lco_radius_matches_the_normal_form() {
    let rtol = 1e-10;
    for (a, b, mus) in [
        (-1.0, 0.0, vec![0.05, 0.2, 0.5]),
        (1.0, -1.0, vec![-0.2, -0.1, 0.1, 0.3]),
    ] {
        let h = HopfNormalForm::new(1.0, a, b, 1.0).unwrap();
        let rom = Rom::build(
            &h,
            1.0,
            &[ModeSelector::Critical],
            RomOptions {
                order: 5,
                param_order: 1,
                method: fd(),
            },
        )
        .unwrap();
        assert_eq!(rom.m(), 1);
        for mu in mus {
            let u = 1.0 + mu;
            let radii = h.lco_radii(u);
            let r_star = *radii.last().expect("a stable cycle exists");
            // Independent check of lco_radii: the largest positive root of the quadratic in r².
            let r2 = if b == 0.0 {
                -mu / a
            } else {
                (-a - (a * a - 4.0 * b * mu).sqrt()) / (2.0 * b)
            };
            assert!(
                (r_star - r2.sqrt()).abs() <= 4.0 * EPS * r_star,
                "lco_radii {radii:?}"
            );
            let slope = 2.0 * a * r_star.powi(2) + 4.0 * b * r_star.powi(4);
            assert!(slope < 0.0);
            let t_end = (40.0 / slope.abs()).max(60.0);
            let period = 2.0 * std::f64::consts::PI;
            let t_eval: Vec<f64> = (0..=200)
                .map(|k| t_end - 2.0 * period * (1.0 - k as f64 / 200.0))
                .collect();
            // Start off the cycle: inside it when supercritical, outside when subcritical
            // (between the unstable and the stable cycle would also do; outside is safe).
            let r0 = if a < 0.0 { 0.5 * r_star } else { 1.2 * r_star };
            let (tr, _) = rom
                .simulate(
                    &Simulation::new(u, t_end, &[r0, 0.0])
                        .t_eval(&t_eval)
                        .options(opts(rtol)),
                )
                .unwrap();
            let r_err = (0..tr.t.len())
                .map(|k| {
                    let s = tr.state(k).unwrap();
                    (s[0].hypot(s[1]) - r_star).abs()
                })
                .fold(0.0f64, f64::max);
            let steps_per_time = tr.stats.accepted as f64 / t_end;
            let integ = 2f64.sqrt() * (1e-2 * rtol + rtol * r_star) * steps_per_time;
            let sys = rom.system(u, &[0.0, 0.0], None).unwrap();
            let mut field: f64 = 0.0;
            for i in 0..64 {
                let th = i as f64 * period / 64.0;
                let w = [r_star * th.cos(), r_star * th.sin()];
                let z = rom.project(&w).unwrap();
                let mut zd = [C64::new(0.0, 0.0)];
                sys.zdot(0.0, &z, &mut zd);
                let wd = rom.reconstruct(&zd).unwrap();
                let mut r = [0.0; 2];
                h.residual(&w, Theta::at(u), &mut r).unwrap();
                field = field.max(max_diff(&wd, &r));
            }
            let tol = 2.0 * (integ + field) / slope.abs();
            println!(
                "Hopf a={a} b={b} μ={mu}: r* = {r_star:.6}, |r − r*| = {r_err:.2e} (tol {tol:.2e}; \
                 vector-field error {field:.1e}, {steps_per_time:.1} steps per unit time)"
            );
            assert!(
                r_err <= tol,
                "a={a} b={b} mu={mu}: |r − r*| = {r_err:e} > {tol:e}"
            );
            assert!(tol < 1e-6 * r_star);
        }
    }
}

// ---------------------------------------------------------------------------------------
// 5. FD against analytic builds.

/// The paper's two-mode ROM of the subcritical case (Sect. 4.3, Fig. 10: ū = 6.097 from
/// α(0) = 13°), built at the flutter speed with K = 5, p = 3, θ = −0.188. Expected value: the
/// analytic ROM's response. The FD ROM differs only through its coefficients (tensor.rs:
/// ≲ 1e-7 relative at j = 0, ~1e-4…1e-3 at j = 3, weighted by θ³/6); the resulting drift is
/// bounded by [`duhamel_bound`] from the measured difference of the two vector fields along
/// the response, plus both integrations' own errors (×1.5 as in test 1).
#[test]
fn fd_and_analytic_roms_agree_on_the_subcritical_transient() {
    let af = subcritical();
    let uf = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
    ];
    let an = Rom::build(&af, uf, &modes, RomOptions::default()).unwrap();
    let fdr = Rom::build(
        &af,
        uf,
        &modes,
        RomOptions {
            method: fd(),
            ..Default::default()
        },
    )
    .unwrap();
    let case = Case {
        u: 6.097,
        t_end: 1000.0,
        w0: pitch(13.0),
        gust: None,
        t_eval: (0..=1000).map(|k| k as f64).collect(),
    };
    let (ra, e_a) = case.reduced_with_error(&an);
    let (rf, e_f) = case.reduced_with_error(&fdr);
    let d = max_diff(&ra.y, &rf.y);
    let amp = max_abs(&ra.y);
    let pitch_amp = max_abs(&ra.component(1).unwrap()[500..]).to_degrees();
    println!(
        "two-mode ROM at u = 6.097: max|w| = {amp:.3e}, late pitch amplitude ≈ {pitch_amp:.2}°, \
         |FD − analytic| = {d:.2e} (integration errors {e_a:.1e}, {e_f:.1e}); FD build {} evaluations",
        fdr.residual_evals
    );
    let tol = 1.5 * (e_a + e_f) + duhamel_bound(&an, &fdr, &case);
    assert!(d <= tol, "|FD − analytic| = {d:e} > {tol:e}");
    // Not vacuous: the tolerance resolves the third ū-derivative terms (θ³/6 · ∂³_ū), i.e.
    // an analytic ROM with p = 2 differs from the p = 3 one by far more than it.
    let an2 = Rom::build(
        &af,
        uf,
        &modes,
        RomOptions {
            order: 5,
            param_order: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let (r2, _) = case.reduced(&an2, &case.w0, 1e-9);
    let d3 = max_diff(&ra.y, &r2.y);
    println!("    |p=3 − p=2| = {d3:.2e}");
    assert!(
        tol < 0.1 * d3,
        "tolerance {tol:e} vs the p = 3 terms' effect {d3:e}"
    );
    // The response is the LCO of Fig. 10, not a decay: the pitch keeps oscillating.
    assert!(pitch_amp > 1.0, "pitch amplitude {pitch_amp}°");
}

// ---------------------------------------------------------------------------------------
// 6. Invalid arguments.

fn invalid_name(r: rom_core::Result<Rom>) -> String {
    match r {
        Err(Error::InvalidArgument { name, .. }) => name,
        Err(e) => panic!("expected InvalidArgument, got {e:?}"),
        Ok(_) => panic!("expected an error"),
    }
}

/// Expected: `Error::InvalidArgument` naming the offending argument (the API contract:
/// invalid arguments are errors that name the argument).
#[test]
fn invalid_arguments_name_the_argument() {
    let af = subcritical();
    let u0 = 6.2851;
    let crit = [ModeSelector::Critical];
    for method in [Method::Analytic, fd()] {
        let build = |modes: &[ModeSelector], order: usize, p: usize| {
            Rom::build(
                &af,
                u0,
                modes,
                RomOptions {
                    order,
                    param_order: p,
                    method,
                },
            )
        };
        assert_eq!(invalid_name(build(&crit, 0, 1)), "order");
        assert_eq!(invalid_name(build(&crit, 6, 1)), "order");
        assert_eq!(invalid_name(build(&crit, 5, 4)), "param_order");
        assert_eq!(invalid_name(build(&[], 5, 1)), "modes");
        // The critical pair twice: once by name, once by its eigenvalue ≈ 0.0840i.
        assert_eq!(
            invalid_name(build(
                &[
                    ModeSelector::Critical,
                    ModeSelector::Near(C64::new(0.0, 0.084))
                ],
                5,
                1
            )),
            "modes"
        );
        assert_eq!(
            invalid_name(build(
                &[ModeSelector::Critical, ModeSelector::Critical],
                5,
                1
            )),
            "modes"
        );
        // Far from every eigenvalue (the spectrum lies in [−1.802, 0] × [−0.084, 0.084]).
        assert_eq!(
            invalid_name(build(&[ModeSelector::Near(C64::new(5.0, 0.0))], 5, 1)),
            "modes"
        );
        assert_eq!(
            invalid_name(build(&[ModeSelector::Near(C64::new(0.0, 3.0))], 5, 1)),
            "modes"
        );
        assert_eq!(
            invalid_name(Rom::build(
                &af,
                -1.0,
                &crit,
                RomOptions {
                    order: 5,
                    param_order: 1,
                    method
                }
            )),
            "u0"
        );
        assert_eq!(
            invalid_name(Rom::build(
                &af,
                f64::NAN,
                &crit,
                RomOptions {
                    order: 5,
                    param_order: 1,
                    method
                }
            )),
            "u0"
        );
    }
    let bad_step = Method::FiniteDifference(FdOptions {
        state: -0.1,
        ..Default::default()
    });
    assert_eq!(
        invalid_name(Rom::build(
            &af,
            u0,
            &crit,
            RomOptions {
                order: 5,
                param_order: 1,
                method: bad_step
            }
        )),
        "FdOptions::state"
    );
    let bad_param = Method::FiniteDifference(FdOptions {
        param: 0.0,
        ..Default::default()
    });
    assert_eq!(
        invalid_name(Rom::build(
            &af,
            u0,
            &crit,
            RomOptions {
                order: 5,
                param_order: 1,
                method: bad_param
            }
        )),
        "FdOptions::param"
    );
    // A valid build for contrast.
    assert!(Rom::build(
        &af,
        u0,
        &crit,
        RomOptions {
            order: 5,
            param_order: 1,
            ..Default::default()
        }
    )
    .is_ok());
}

// ---------------------------------------------------------------------------------------
// The parameter domain of the model carries over to its ROM.

/// A ROM accepts every ū its model accepts. The Hopf normal form accepts any finite ū
/// (`Residual::positive_u` is false), and `simulation::simulate` runs it at ū = −0.1; its ROM —
/// exact for this model — runs there too. Expected value: the full-order response (the ROM
/// is exact, as in `all_mode_rom_reproduces_the_hopf_normal_form`).
#[test]
fn rom_accepts_every_u_its_model_accepts() {
    let h = HopfNormalForm::new(1.0, -1.0, 0.0, 0.0).unwrap();
    let rom = Rom::build(
        &h,
        0.0,
        &[ModeSelector::Critical],
        RomOptions {
            order: 5,
            param_order: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let t_eval: Vec<f64> = (0..=40).map(|k| k as f64).collect();
    let case = Case {
        u: -0.1,
        t_end: 40.0,
        w0: vec![0.3, 0.0],
        gust: None,
        t_eval,
    };
    let (full, e_full) = case.full_with_error(&h);
    let (red, e_rom) = case.reduced_with_error(&rom);
    assert!(max_diff(&full.y, &red.y) <= 1.5 * (e_full + e_rom));
}

/// The finite-difference build drops terms that are round-off (`FdOptions::drop_tolerance`),
/// so that it is as sparse as the analytic build. Expected values: the analytic build's
/// monomials. With β₅ = 0 the aerofoil's residual has no quintic terms, and the FD build
/// must store exactly the analytic monomials (24 for two modes, 62 for four), where keeping
/// every term stores all C(q+k−1, k) (80 and 314). With β₅ ≠ 0 the only terms it may drop
/// are those too small for the stencil to resolve: the largest analytic quintic coefficient
/// it drops must be below 1e-6 of the largest quintic coefficient.
#[test]
fn fd_build_drops_round_off_terms() {
    let paper = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.1393, 0.0)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ];
    let monomials = |r: &Rom| -> std::collections::BTreeSet<Vec<u8>> {
        (0..r.poly.len())
            .map(|t| r.poly.monomial(t).unwrap().to_vec())
            .collect()
    };
    for (beta3, beta5, m, analytic_terms, all_terms) in
        [(3.0, 0.0, 2, 24, 80), (3.0, 0.0, 4, 62, 314)]
    {
        let af = Aerofoil::new(AerofoilParams {
            beta3,
            beta5,
            ..Default::default()
        })
        .unwrap();
        let uf = dense_flutter(&af, 1.0, 20.0).unwrap().u;
        let an = Rom::build(&af, uf, &paper[..m], RomOptions::default()).unwrap();
        let fdr = Rom::build(
            &af,
            uf,
            &paper[..m],
            RomOptions {
                method: fd(),
                ..Default::default()
            },
        )
        .unwrap();
        let kept = Rom::build(
            &af,
            uf,
            &paper[..m],
            RomOptions {
                method: fd_all_terms(),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(an.poly.len(), analytic_terms, "m = {m}");
        assert_eq!(kept.poly.len(), all_terms, "m = {m}");
        assert_eq!(monomials(&fdr), monomials(&an), "m = {m}");
    }
    let af = subcritical();
    let uf = dense_flutter(&af, 1.0, 20.0).unwrap().u;
    let an = Rom::build(&af, uf, &paper, RomOptions::default()).unwrap();
    let fdr = Rom::build(
        &af,
        uf,
        &paper,
        RomOptions {
            method: fd(),
            ..Default::default()
        },
    )
    .unwrap();
    let kept = monomials(&fdr);
    assert!(kept.is_subset(&monomials(&an)));
    let (mut largest, mut dropped) = (0.0f64, 0.0f64);
    for t in 0..an.poly.len() {
        let mono = an.poly.monomial(t).unwrap();
        if mono.len() == 5 {
            let c = (0..=3)
                .flat_map(|j| an.poly.coefficient(j, t).unwrap().iter().map(|x| x.norm()))
                .fold(0.0f64, f64::max);
            largest = largest.max(c);
            if !kept.contains(mono) {
                dropped = dropped.max(c);
            }
        }
    }
    assert!(largest > 0.0);
    assert!(
        dropped < 1e-6 * largest,
        "dropped a quintic term of size {dropped:e} (largest {largest:e})"
    );
}

#[test]
fn the_default_method_builds_a_model_without_forms_by_finite_differences() {
    // RomOptions::default() is Method::Auto: the aerofoil by its analytic forms, the same
    // aerofoil seen through its residual alone by differences with the default steps,
    // which is the ROM an explicit finite-difference build gives, bit for bit. (Before,
    // the default was the analytic method, which fails for every model without forms.)
    let af = crate::support::aerofoil(3.0, 0.0);
    let (uf, modes) = (6.2851, [ModeSelector::Critical]);
    let analytic = Rom::build(&af, uf, &modes, RomOptions::default()).unwrap();
    assert_eq!(analytic.method, Method::Analytic);
    let own = crate::support::BlackBox(&af);
    let auto = Rom::build(&own, uf, &modes, RomOptions::default()).unwrap();
    let fd = RomOptions {
        method: Method::FiniteDifference(FdOptions::default()),
        ..Default::default()
    };
    let explicit = Rom::build(&own, uf, &modes, fd).unwrap();
    assert_eq!(auto.method, fd.method);
    let mut w0 = vec![0.0; 10];
    w0[1] = 0.05;
    let sim = Simulation::new(6.6, 300.0, &w0);
    let (a, b) = (
        auto.simulate(&sim).unwrap().0,
        explicit.simulate(&sim).unwrap().0,
    );
    assert_eq!((&a.t, &a.y), (&b.t, &b.y));
    // The same modes as the forms' build (the Jacobian differenced: to 1e-7).
    let d = (auto.eigenvalues[0] - analytic.eigenvalues[0]).norm();
    assert!(d < 1e-7 * analytic.eigenvalues[0].norm(), "{d:e}");
}

// ---------------------------------------------------------------------------------------
// The step check of finite-difference builds. The oscillator ẍ + x + 3x³/(1 + 10x²) =
// (u − x²)ẋ has its Hopf point at u = 0 and a pitch-like stiffness that is not a
// polynomial: its Taylor series converges only for |x| < 1/√10 ≈ 0.32, inside the reach
// 3h = 0.6 of the default stencil (K = 5). The conservative stiffness does not enter l₁,
// so the reference is the full model's own normal form (by its own finite differences,
// steps chosen by agreement), −0.25 for the −x²ẋ damping.
// ---------------------------------------------------------------------------------------

/// ẍ + x + s(x) = (u − x²)ẋ with the stiffness s.
struct Oscillator(fn(f64) -> f64);

impl Residual for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn positive_u(&self) -> bool {
        false
    }
    fn residual(&self, w: &[f64], theta: Theta, out: &mut [f64]) -> rom_core::Result<()> {
        let (x, y) = (w[0], w[1]);
        out[0] = y;
        out[1] = -x - (self.0)(x) + (theta.u - x * x) * y;
        Ok(())
    }
}

/// The soft spring 3x³/(1 + 10x²).
const SOFT_SPRING: Oscillator = Oscillator(|x| 3.0 * x.powi(3) / (1.0 + 10.0 * x * x));

fn soft_spring_rom(fd: FdOptions) -> rom_core::Result<Rom> {
    let options = RomOptions {
        order: 5,
        param_order: 1,
        method: Method::FiniteDifference(fd),
    };
    Rom::build(&SOFT_SPRING, 0.0, &[ModeSelector::Critical], options)
}

fn rom_l1(rom: &Rom) -> f64 {
    let opts = rom_core::analysis::normal_form::NormalFormOptions::default();
    rom_core::analysis::normal_form::hopf_rom(rom, 0.0, &opts, &Default::default())
        .unwrap()
        .l1
}

#[test]
fn a_step_beyond_the_nonlinearity_s_range_is_found_and_halved() {
    let opts = rom_core::analysis::normal_form::NormalFormOptions::default();
    let exact =
        rom_core::analysis::normal_form::hopf(&SOFT_SPRING, 0.0, &opts, &Default::default())
            .unwrap()
            .l1;
    assert!((exact + 0.25).abs() < 1e-4, "model l1 {exact}");
    // Unchecked, the default step gives l₁ the wrong sign.
    let unchecked = soft_spring_rom(FdOptions {
        step_tolerance: f64::INFINITY,
        ..Default::default()
    })
    .unwrap();
    assert!(
        rom_l1(&unchecked) > 0.0,
        "unchecked l1 {}",
        rom_l1(&unchecked)
    );
    // Checked (the default), the step is halved until the forms agree: l₁ to 1e-4.
    let checked = soft_spring_rom(FdOptions::default()).unwrap();
    let Method::FiniteDifference(used) = checked.method else {
        panic!("an FD build reports its steps")
    };
    assert!(used.state < 0.05, "step used {}", used.state);
    let l1 = rom_l1(&checked);
    assert!(
        (l1 - exact).abs() < 1e-4 * exact.abs(),
        "checked l1 {l1}, model {exact}"
    );
    // The evaluations of the larger steps are counted too.
    assert!(checked.residual_evals > 3 * unchecked.residual_evals);
    // A residual that is not smooth at the equilibrium (x|x|, C¹ only) has no Taylor
    // polynomial to converge to: its terms scale with the step, and after eight halvings
    // the build is refused, naming the step.
    let options = RomOptions {
        order: 3,
        param_order: 1,
        method: Method::FiniteDifference(FdOptions::default()),
    };
    // ẍ + x + x|x| = (u − x²)ẋ.
    let kink = Oscillator(|x| x * x.abs());
    let err = Rom::build(&kink, 0.0, &[ModeSelector::Critical], options).unwrap_err();
    match err {
        Error::InvalidArgument { name, reason } => {
            assert_eq!(name, "FdOptions::state");
            assert!(reason.contains("after 8 halvings"), "{reason}");
        }
        e => panic!("unexpected error {e}"),
    }
}

#[test]
fn the_step_check_leaves_a_polynomial_model_s_build_as_it_was() {
    // The quintic aerofoil at K = 5 is a polynomial the stencil reproduces exactly, so the
    // check passes at the default step and the terms are those of an unchecked build.
    let af = Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap();
    let build = |fd| {
        let options = RomOptions {
            order: 5,
            param_order: 1,
            method: Method::FiniteDifference(fd),
        };
        Rom::build(&af, 6.2851, &[ModeSelector::Critical], options).unwrap()
    };
    let checked = build(FdOptions::default());
    let unchecked = build(FdOptions {
        step_tolerance: f64::INFINITY,
        ..Default::default()
    });
    assert_eq!(checked.poly, unchecked.poly);
    // ±h/2 and ±3h/2 along each of the C(2 + 5 − 1, 5) = 6 lattice directions.
    assert_eq!(checked.residual_evals, unchecked.residual_evals + 6 * 4);
}
