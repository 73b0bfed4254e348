//! Cost of the wing's analyses versus its size n = 12N + 6 (N elements, root spring):
//! `cargo run --release --example wing_scaling -- N [what]` prints one JSON line.
//!
//! `what` is a comma-separated list of parts (default `all` = every part below; `full` is
//! only run when named or with `all` at N ≤ 16):
//!
//! * `eigen`: (a) the k = 6 eigenpairs nearest iω_F by [`shift_invert::nearest`];
//! * `flutter`: (b) the flutter point by [`shift_invert::flutter`];
//! * `lu`: one sparse LU of Â − σE and one solve with it, the unit costs of shift-invert;
//! * `pencil`: (a′, b′) the same from the sparse descriptor pencil (Â − σE) of
//!   [`Wing::descriptor`] — three eigenpairs by inverse iteration, one sparse LU each, and the
//!   flutter point by Newton's method on Re λ(U) — written here because `shift_invert` works on
//!   the Jacobian A = E⁻¹Â, whose velocity rows are full for the wing;
//! * `rom`: (c) the three-mode (critical + its two neighbours) K = 5, p = 3 FD ROM build at
//!   U_F on the pencil's modes (left vectors biorthonormalised against the rounding of
//!   large N, the defect reported); evaluation count and memory;
//! * `eval`: (d) one full-order residual and one reduced right-hand side (medians);
//! * `lco`: (e) an LCO of the ROM at 1.05 U_F (supercritical root spring);
//! * `full`: the same LCO of the full-order model by implicit BDF, and the speed-up.
//!
//! Each part reports wall time (s) and the peak resident memory while it ran (MB, VmHWM
//! from /proc/self/status after resetting it through /proc/self/clear_refs).

use lcorom::faer::linalg::solvers::{DenseSolveCore, SolveCore};
use lcorom::faer::sparse::linalg::solvers::Lu;
use lcorom::faer::sparse::{SparseColMat, Triplet};
use lcorom::faer::{Conj, Mat, MatMut};
use lcorom::model::{Residual, Simulation};
use lcorom::num_complex::Complex64 as C64;
use lcorom::ode::{self, OdeSystem};
use lcorom::rom::{Method, Modes, Rom};
use lcorom::shift_invert::{self, Options};
use lcorom::tensor::FdOptions;
use lcorom::{implicit, lco, Theta, Wing, WingParams};
use std::time::Instant;

/// Root torsion spring of the benchmark wing (N·m/rad) and its supercritical cubic term.
const ROOT_STIFFNESS: f64 = 3e5;
const BETA3: f64 = 100.0;
const BETA5: f64 = 0.0;
/// Stiffness-proportional structural damping (s): damps the high-frequency bending and
/// torsion modes (ζ = βω/2, 0.3 % at the flutter frequency) so that the implicit
/// integrator can step over them.
const DAMPING: f64 = 1e-4;
/// FD state step of the ROM build (see the build).
const FD_STEP: f64 = 5.0;
/// Largest N at which the Jacobian-based shift-invert parts run by default: the wing's
/// `sparse_jacobian` has n_q full rows (O(n²) memory, O(n³) LU fill).
const MAX_N_JACOBIAN: usize = 100;
/// Largest N at which `all` includes the full-order BDF run.
const MAX_N_FULL: usize = 10;

fn wing(n_elements: usize) -> Wing {
    Wing::new(WingParams {
        n_elements,
        root_stiffness: Some(ROOT_STIFFNESS),
        beta3: BETA3,
        beta5: BETA5,
        damping_stiffness: DAMPING,
        ..Default::default()
    })
    .expect("valid wing")
}

/// Peak resident memory since the last reset, in MB.
fn peak_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Runs `f`, returning its value, wall time and peak memory.
fn measure<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    reset_peak();
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64(), peak_mb())
}

fn dot_h(a: &[C64], b: &[C64]) -> C64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

fn normalise(x: &mut [C64]) {
    let s = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    x.iter_mut().for_each(|v| *v /= s);
}

/// One eigenpair of the pencil Âφ = λEφ (χᴴÂ = λχᴴE) of the wing at U.
#[derive(Clone)]
struct Pair {
    lambda: C64,
    phi: Vec<C64>,
    /// Left eigenvector of A = E⁻¹Â: ψ = Eᵀχ, scaled to ψᴴφ = 1.
    psi: Vec<C64>,
    chi: Vec<C64>,
}

/// Inverse iteration on the pencil at shift σ from (φ, χ): φ ← (Â − σE)⁻¹Eφ,
/// χ ← (Â − σE)⁻ᴴEᵀχ, λ = χᴴÂφ / χᴴEφ, until λ and both vectors settle, or the vectors
/// stop contracting (the rounding floor of large N). One sparse LU of Â − σE.
fn inverse_iteration(
    e: &SparseColMat<usize, f64>,
    a: &SparseColMat<usize, f64>,
    sigma: C64,
    mut phi: Vec<C64>,
    mut chi: Vec<C64>,
) -> Pair {
    let n = a.nrows();
    let mut t = Vec::new();
    for (m, s) in [(a, C64::new(1.0, 0.0)), (e, -sigma)] {
        let sym = m.symbolic();
        for j in 0..n {
            for p in sym.col_range(j) {
                t.push(Triplet::new(sym.row_idx()[p], j, s * m.val()[p]));
            }
        }
    }
    let shifted = SparseColMat::<usize, C64>::try_new_from_triplets(n, n, &t).expect("triplets");
    let lu: Lu<usize, C64> = shifted.sp_lu().expect("Â − σE is not singular");
    let mut tmp = vec![C64::new(0.0, 0.0); n];
    let mut lambda = sigma;
    // The change of a unit vector up to its phase.
    let moved = |new: &[C64], old: &[C64]| {
        let c = dot_h(old, new);
        let p = if c.norm() > 0.0 {
            c / c.norm()
        } else {
            C64::new(1.0, 0.0)
        };
        new.iter()
            .zip(old)
            .map(|(a, b)| (a - p * b).norm_sqr())
            .sum::<f64>()
            .sqrt()
    };
    let mut last = f64::INFINITY;
    for _ in 0..200 {
        normalise(&mut phi);
        normalise(&mut chi);
        shift_invert::apply(e.as_ref(), &phi, &mut tmp);
        lu.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut tmp, n, 1),
        );
        normalise(&mut tmp);
        let d_phi = moved(&tmp, &phi);
        std::mem::swap(&mut phi, &mut tmp);
        shift_invert::apply(e.as_ref(), &chi, &mut tmp);
        lu.solve_transpose_in_place_with_conj(
            Conj::Yes,
            MatMut::from_column_major_slice_mut(&mut tmp, n, 1),
        );
        normalise(&mut tmp);
        let d_chi = moved(&tmp, &chi);
        std::mem::swap(&mut chi, &mut tmp);
        shift_invert::apply(a.as_ref(), &phi, &mut tmp);
        let num = dot_h(&chi, &tmp);
        shift_invert::apply(e.as_ref(), &phi, &mut tmp);
        let next = num / dot_h(&chi, &tmp);
        // Converged, or at the rounding floor: the vectors no longer contract.
        let d = d_phi.max(d_chi);
        let settled = (next - lambda).norm() <= 1e-13 * next.norm();
        let floor = d < 1e-5 && d > 0.5 * last;
        last = d;
        lambda = next;
        if (settled && d < 1e-11) || floor {
            break;
        }
    }
    let mut psi = vec![C64::new(0.0, 0.0); n];
    shift_invert::apply(e.as_ref(), &chi, &mut psi);
    let c = dot_h(&psi, &phi);
    psi.iter_mut().for_each(|x| *x /= c.conj());
    Pair {
        lambda,
        phi,
        psi,
        chi,
    }
}

/// Makes the left vectors biorthonormal to the right ones and their conjugates, as
/// `Modes::new` requires: with V = [Φ, Φ̄], W = [Ψ, Ψ̄] and G = WᴴV, W ← WG⁻ᴴ gives WᴴV = I
/// (G keeps the conjugate block structure, so Ψ̄ stays the conjugate of Ψ). Returns the
/// largest |G − I| corrected: the eigenvectors' own inaccuracy.
fn biorthonormalise(pairs: &mut [Pair]) -> f64 {
    let m = pairs.len();
    let col = |k: usize, left: bool| -> Vec<C64> {
        let v = if left {
            &pairs[k % m].psi
        } else {
            &pairs[k % m].phi
        };
        if k < m {
            v.clone()
        } else {
            v.iter().map(|x| x.conj()).collect()
        }
    };
    let g = Mat::<C64>::from_fn(2 * m, 2 * m, |i, j| dot_h(&col(i, true), &col(j, false)));
    let defect = (0..2 * m)
        .flat_map(|i| (0..2 * m).map(move |j| (i, j)))
        .map(|(i, j)| (g[(i, j)] - if i == j { 1.0 } else { 0.0 }).norm())
        .fold(0.0, f64::max);
    let h = g.adjoint().to_owned().partial_piv_lu().inverse();
    let w: Vec<Vec<C64>> = (0..2 * m).map(|k| col(k, true)).collect();
    for i in 0..m {
        let n = w[0].len();
        let mut psi = vec![C64::new(0.0, 0.0); n];
        for (k, wk) in w.iter().enumerate() {
            let c = h[(k, i)];
            psi.iter_mut().zip(wk).for_each(|(p, x)| *p += c * x);
        }
        pairs[i].psi = psi;
    }
    defect
}

/// A fixed start vector without structure.
fn start(n: usize) -> Vec<C64> {
    (0..n)
        .map(|i| {
            let x = i as f64 * 0.618_033_988_749_895;
            C64::new(
                0.5 + x.fract(),
                (x * 0.618_033_988_749_895 + 0.3).fract() - 0.5,
            )
        })
        .collect()
}

/// The flutter point by Newton's method on Re λ(U) of the pencil's critical mode from
/// (U₀, σ₀): dλ/dU = ψᴴ(∂A/∂U)φ / ψᴴφ ([`shift_invert::eigenvalue_derivative`]), each new U
/// one inverse iteration from the previous vectors at the predicted λ, until |ΔU| ≤ 10⁻¹⁰U
/// or the steps stop shrinking below 10⁻⁵U (the rounding of the residual, which grows as
/// N⁴, limits U_F to about 10⁻⁵ relative at N = 1000). Returns the pair at U_F and the
/// number of Newton steps (15 at most).
fn pencil_flutter(w: &Wing, u0: f64, sigma0: C64) -> (f64, Pair, usize) {
    let n = w.dim();
    let (e, a) = w.descriptor(u0);
    let mut p = inverse_iteration(&e, &a, sigma0, start(n), start(n));
    let mut u = u0;
    let mut last = f64::INFINITY;
    for step in 1..=15 {
        let d = shift_invert::eigenvalue_derivative(w, u, &p.phi, &p.psi).expect("dλ/dU");
        let next = u - p.lambda.re / d.re;
        let (e, a) = w.descriptor(next);
        p = inverse_iteration(&e, &a, p.lambda + d * (next - u), p.phi, p.chi);
        let du = (next - u).abs();
        u = next;
        // Converged, or at the rounding floor: the steps no longer shrink.
        if du <= 1e-10 * u || (du <= 1e-5 * u && du > 0.5 * last) {
            return (u, p, step);
        }
        last = du;
    }
    (u, p, 15)
}

/// Reference flutter point and neighbouring eigenvalues of the benchmark wing at small N
/// (dense analysis), scaled as predictions for the shifts.
struct Reference {
    u_f: f64,
    lambdas: [C64; 3],
}

fn reference() -> Reference {
    let w = wing(8);
    let f = lcorom::eigen::flutter(&w, 40.0, 200.0).expect("flutter of the reference wing");
    let e = lcorom::eigen::eigen(&w, f.u).expect("eigenvalues");
    let near = |target: C64| {
        *e.values
            .iter()
            .filter(|l| l.im > 0.0)
            .min_by(|x, y| (**x - target).norm().total_cmp(&(**y - target).norm()))
            .expect("a complex mode")
    };
    let crit = f.lambda;
    // The other branch of the coalescing pair, and the next structural mode above.
    let other = e
        .values
        .iter()
        .filter(|l| l.im > 0.0 && l.im < crit.im && l.re < -1.0)
        .max_by(|x, y| x.im.total_cmp(&y.im))
        .copied()
        .unwrap_or_else(|| near(crit * 0.85));
    let second = near(C64::new(-10.0, 3.5 * crit.im));
    Reference {
        u_f: f.u,
        lambdas: [crit, other, second],
    }
}

/// The state of a rigid twist θ (rad) of the whole wing, root included, at rest.
fn initial_twist(w: &Wing, theta: f64) -> Vec<f64> {
    let mut w0 = vec![0.0; w.dim()];
    for (i, name) in w.dof_names().iter().enumerate() {
        if name.starts_with("theta") {
            w0[i] = theta;
        }
    }
    w0
}

fn json_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6e}")
    } else {
        "null".into()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n_el: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let what = args.get(2).map(String::as_str).unwrap_or("all");
    let parts: Vec<&str> = if what == "all" {
        let mut v = vec!["lu", "pencil", "rom", "eval", "lco"];
        if n_el <= MAX_N_JACOBIAN {
            v.splice(0..0, ["eigen", "flutter"]);
        }
        if n_el <= MAX_N_FULL {
            v.push("full");
        }
        v
    } else {
        what.split(',').collect()
    };
    let has = |p: &str| parts.contains(&p) || (p == "pencil" && parts.contains(&"rom"));
    // A failing part ends the run, still printing what was measured with the failure.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| info.payload().downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        put("error", format!("{msg:?}"));
        print_json();
    }));
    let r = reference();
    let (w, t, mem) = measure(|| wing(n_el));
    let n = w.dim();
    put("N", n_el.to_string());
    put("n", n.to_string());
    put("setup_s", json_num(t));
    put("setup_mb", json_num(mem));
    let o = Options::default();
    let sigma = C64::new(0.0, r.lambdas[0].im);
    if has("eigen") {
        let (e, t, mem) = measure(|| shift_invert::nearest(&w, r.u_f, 6, sigma, &o));
        put("eigen_s", json_num(t));
        put("eigen_mb", json_num(mem));
        match e {
            Ok(e) => {
                let best = e.values.iter().fold(f64::NEG_INFINITY, |m, l| m.max(l.re));
                put("eigen_max_re", json_num(best));
            }
            Err(e) => put("eigen_error", format!("{:?}", e.to_string())),
        }
    }
    if has("flutter") {
        let (f, t, mem) = measure(|| {
            shift_invert::flutter(&w, 0.9 * r.u_f, (0.5 * r.u_f, 1.5 * r.u_f), sigma, 6, &o)
        });
        put("flutter_s", json_num(t));
        put("flutter_mb", json_num(mem));
        match f {
            Ok(f) => {
                put("flutter_u", format!("{:.10}", f.u));
                put("flutter_omega", format!("{:.10}", f.frequency));
            }
            Err(e) => put("flutter_error", format!("{:?}", e.to_string())),
        }
    }
    if has("lu") {
        // The unit costs of every shift-invert iteration on the pencil: one sparse LU of
        // Â − σE (complex) and one solve with it.
        let (e, a) = w.descriptor(r.u_f);
        let ((lu, mat), t, mem) = measure(|| {
            let mut t = Vec::new();
            for (m, s) in [(&a, C64::new(1.0, 0.0)), (&e, -r.lambdas[0])] {
                let sym = m.symbolic();
                for j in 0..n {
                    for p in sym.col_range(j) {
                        t.push(Triplet::new(sym.row_idx()[p], j, s * m.val()[p]));
                    }
                }
            }
            let mat =
                SparseColMat::<usize, C64>::try_new_from_triplets(n, n, &t).expect("triplets");
            (mat.sp_lu().expect("LU"), mat)
        });
        put("lu_s", json_num(t));
        put("lu_mb", json_num(mem));
        put("pencil_nnz", mat.val().len().to_string());
        let mut x = start(n);
        let t0 = Instant::now();
        for _ in 0..10 {
            lu.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut x, n, 1),
            );
            normalise(&mut x);
        }
        put("solve_s", json_num(t0.elapsed().as_secs_f64() / 10.0));
    }
    let mut modes: Option<(f64, Vec<Pair>)> = None;
    if has("pencil") {
        let ((u_f, crit, steps), t, mem) = measure(|| pencil_flutter(&w, r.u_f, r.lambdas[0]));
        put("pencil_flutter_s", json_num(t));
        put("pencil_flutter_mb", json_num(mem));
        put("pencil_flutter_u", format!("{u_f:.10}"));
        put("pencil_flutter_omega", format!("{:.10}", crit.lambda.im));
        put("pencil_newton_steps", steps.to_string());
        let (pairs, t, mem) = measure(|| {
            let (e, a) = w.descriptor(u_f);
            let mut v = vec![inverse_iteration(
                &e,
                &a,
                crit.lambda,
                crit.phi.clone(),
                crit.chi.clone(),
            )];
            for l in &r.lambdas[1..] {
                v.push(inverse_iteration(&e, &a, *l, start(n), start(n)));
            }
            v
        });
        put("pencil_modes_s", json_num(t));
        put("pencil_modes_mb", json_num(mem));
        put(
            "pencil_lambdas",
            format!(
                "[{}]",
                pairs
                    .iter()
                    .map(|p| format!("[{:.8}, {:.8}]", p.lambda.re, p.lambda.im))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        modes = Some((u_f, pairs));
    }
    let mut rom: Option<Rom> = None;
    if parts.contains(&"rom") || parts.contains(&"eval") || parts.contains(&"lco") {
        let (u_f, pairs) = match modes.take() {
            Some(m) => m,
            None => {
                let (u_f, crit, _) = pencil_flutter(&w, r.u_f, r.lambdas[0]);
                let (e, a) = w.descriptor(u_f);
                let mut v = vec![crit];
                for l in &r.lambdas[1..] {
                    v.push(inverse_iteration(&e, &a, *l, start(n), start(n)));
                }
                (u_f, v)
            }
        };
        let mut pairs = pairs;
        put(
            "biorthonormal_defect",
            json_num(biorthonormalise(&mut pairs)),
        );
        let m = Modes::new(
            pairs.iter().map(|p| p.lambda).collect(),
            pairs.iter().map(|p| p.phi.clone()).collect(),
            pairs.iter().map(|p| p.psi.clone()).collect(),
        )
        .expect("biorthonormal modes");
        drop(pairs);
        // The residual is a polynomial of degree 5 in the state, so the K = 5 stencils are exact
        // for any step: a large one (directions have unit max-norm, dominated by velocities
        // and lag states) keeps the rounding of the stiff residual out of the quintic terms.
        let fd = FdOptions {
            state: FD_STEP,
            ..FdOptions::default()
        };
        let (built, t, mem) =
            measure(|| Rom::from_modes(&w, u_f, m, 5, 3, Method::FiniteDifference(fd)));
        let built = built.expect("FD build");
        put("rom_s", json_num(t));
        put("rom_mb", json_num(mem));
        put("rom_evals", built.residual_evals.to_string());
        put("rom_terms", built.poly.len().to_string());
        put("rom_u0", format!("{u_f:.10}"));
        rom = Some(built);
    }
    if parts.contains(&"eval") {
        let x: Vec<f64> = start(n).iter().map(|c| 1e-3 * c.re).collect();
        let mut y = vec![0.0; n];
        let reps = (2_000_000 / n).clamp(5, 20_000);
        let mut times: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..reps {
                    w.residual(&x, Theta::at(100.0), &mut y).expect("residual");
                }
                t.elapsed().as_secs_f64() / reps as f64
            })
            .collect();
        times.sort_by(f64::total_cmp);
        put("residual_s", json_num(times[3]));
        if let Some(rom) = &rom {
            let sys = rom
                .system(1.02 * rom.u0, &vec![0.0; n], None)
                .expect("system");
            let d = sys.dim();
            let s: Vec<f64> = (0..d).map(|i| 1e-3 * (i as f64 + 1.0)).collect();
            let mut ds = vec![0.0; d];
            let mut times: Vec<f64> = (0..7)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..20_000 {
                        sys.rhs(0.0, &s, &mut ds).expect("rhs");
                    }
                    t.elapsed().as_secs_f64() / 20_000.0
                })
                .collect();
            times.sort_by(f64::total_cmp);
            put("rom_rhs_s", json_num(times[3]));
        }
    }
    let u_lco = rom.as_ref().map_or(1.05 * r.u_f, |r| 1.05 * r.u0);
    let t_end = 20.0;
    let t_eval: Vec<f64> = (0..=8000).map(|k| k as f64 * t_end / 8000.0).collect();
    let w0 = initial_twist(&w, 0.02);
    let mut rom_time = f64::NAN;
    if parts.contains(&"lco") {
        let rom = rom.as_ref().expect("rom");
        let twist = w
            .outputs()
            .into_iter()
            .find(|o| o.name == "tip_twist")
            .expect("output");
        let c = rom.output_weights(&twist);
        let ((amp, steps), t, mem) = measure(|| {
            let sys = rom.system(u_lco, &w0, None).expect("system");
            let z0 = rom.project(&w0).expect("project");
            let m = rom.m();
            let mut y0 = vec![0.0; 2 * m];
            for (j, z) in z0.iter().enumerate() {
                y0[j] = z.re;
                y0[m + j] = z.im;
            }
            let tr = ode::Problem::new(&sys, &y0, t_end)
                .t_eval(&t_eval)
                .solve()
                .expect("ROM LCO run");
            let y: Vec<f64> = (0..tr.t.len())
                .map(|k| {
                    let s = tr.state(k).expect("state");
                    (0..m)
                        .map(|j| 2.0 * (c[j] * C64::new(s[j], s[m + j])).re)
                        .sum()
                })
                .collect();
            let a = lco::amplitude(&tr.t, &[&y], &Default::default()).expect("amplitude");
            (a, tr.stats.accepted)
        });
        rom_time = t;
        put("rom_lco_s", json_num(t));
        put("rom_lco_mb", json_num(mem));
        put("rom_lco_steps", steps.to_string());
        put("rom_lco_tip_twist", json_num(amp.values[0]));
        put("rom_lco_status", format!("\"{}\"", amp.status.name()));
    }
    if parts.contains(&"full") {
        let (res, t, mem) = measure(|| {
            implicit::simulate(
                &w,
                &Simulation::new(u_lco, t_end, &w0)
                    .t_eval(&t_eval)
                    .options(lcorom::Options {
                        rtol: 1e-6,
                        atol: 1e-9,
                        ..Default::default()
                    }),
            )
        });
        put("full_lco_s", json_num(t));
        put("full_lco_mb", json_num(mem));
        match res {
            Ok(tr) => {
                let i = w
                    .outputs()
                    .into_iter()
                    .find(|o| o.name == "tip_twist")
                    .expect("output");
                let y: Vec<f64> = (0..tr.t.len())
                    .map(|k| {
                        i.weights
                            .iter()
                            .map(|&(j, c)| c * tr.state(k).unwrap()[j])
                            .sum()
                    })
                    .collect();
                let a = lco::amplitude(&tr.t, &[&y], &Default::default()).expect("amplitude");
                put("full_lco_steps", tr.stats.accepted.to_string());
                put("full_lco_tip_twist", json_num(a.values[0]));
                put("full_lco_status", format!("\"{}\"", a.status.name()));
                put("speedup", json_num(t / rom_time));
            }
            Err(e) => put("full_lco_error", format!("{:?}", e.to_string())),
        }
    }
    print_json();
}

/// The measurements, in order, as (key, JSON value).
static OUT: std::sync::Mutex<Vec<(String, String)>> = std::sync::Mutex::new(Vec::new());

fn put(k: &str, v: String) {
    if let Ok(mut o) = OUT.lock() {
        o.push((k.to_string(), v));
    }
}

fn print_json() {
    if let Ok(o) = OUT.lock() {
        let body: Vec<String> = o.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect();
        println!("{{{}}}", body.join(", "));
    }
}
