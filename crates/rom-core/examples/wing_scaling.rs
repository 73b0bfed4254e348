//! Cost of the wing's analyses versus its size n = 12N + 6 (N elements, root spring):
//! `cargo run --release --example wing_scaling -- N [what]` prints one JSON line.
//!
//! `what` is a comma-separated list of parts (default `all` = every part below; `full` is
//! only run when named or with `all` at N ≤ 100). Every eigen-analysis works on the wing's
//! sparse descriptor pencil (Â − σE) through [`shift_invert::linear`]:
//!
//! * `eigen`: (a) the k = 6 eigenpairs nearest iω_F by [`shift_invert::nearest`];
//! * `flutter`: (b) the flutter point by [`stability::flutter`];
//! * `lu`: one sparse LU of Â − σE ([`Linear::shifted`]) and one solve with it, the unit
//!   costs of shift-invert;
//! * `rom`: (c) the ROM's modes at U_F — the critical mode and its two least-damped
//!   neighbours by [`stability::rightmost`], their biorthonormality defect reported as
//!   computed — and the K = 5, p = 3 FD ROM build on them; evaluation count and memory;
//! * `eval`: (d) one full-order residual and one reduced right-hand side (medians);
//! * `lco`: (e) an LCO of the ROM at 1.05 U_F (supercritical root spring), recording only
//!   the tip twist;
//! * `full`: the same LCO of the full-order model by implicit BDF, and the speed-up.
//!
//! Each part reports wall time (s) and the peak resident memory while it ran (MB, VmHWM
//! from /proc/self/status after resetting it through /proc/self/clear_refs).

use rom_core::integrate::ode::OdeSystem;
use rom_core::integrate::simulation::{Record, Simulation};
use rom_core::linalg::shift_invert::{self, Linear, ShiftInvertOptions};
use rom_core::model::{Output, Residual};
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::tensor::FdOptions;
use rom_core::rom::{Method, Modes, Rom, RomOptions};
use rom_core::{analysis::lco, integrate::implicit, stability, Theta, Wing, WingParams};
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
/// Largest N at which `all` includes the full-order BDF run.
const MAX_N_FULL: usize = 100;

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

/// The largest biorthonormality defect of the modes relative to |ψ_i||φ_j|, as
/// [`Modes::new`] checks it: |ψ_iᴴφ_j − δ_ij| and |ψ_iᴴφ̄_j| (complex modes).
fn biorthonormal_defect(phi: &[Vec<C64>], psi: &[Vec<C64>]) -> f64 {
    let norm = |v: &[C64]| v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let mut d = 0.0f64;
    for (i, ps) in psi.iter().enumerate() {
        for (j, ph) in phi.iter().enumerate() {
            let s = norm(ps) * norm(ph);
            let delta = if i == j { 1.0 } else { 0.0 };
            let conj: Vec<C64> = ph.iter().map(|x| x.conj()).collect();
            d = d
                .max((dot_h(ps, ph) - delta).norm() / s)
                .max(dot_h(ps, &conj).norm() / s);
        }
    }
    d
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

/// Reference flutter point of the benchmark wing at small N (dense analysis): the range
/// of the flutter searches and the shift iω_F.
fn reference() -> rom_core::linalg::eigen::Flutter {
    rom_core::linalg::eigen::dense_flutter(&wing(8), 40.0, 200.0)
        .expect("flutter of the reference wing")
}

/// The state of a rigid twist θ (rad) of the whole wing, root included, at rest.
fn initial_twist(w: &Wing, theta: f64) -> Vec<f64> {
    let mut w0 = vec![0.0; w.dim()];
    for (i, name) in w.strain_names().iter().enumerate() {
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

fn json_err(e: impl std::fmt::Display) -> String {
    format!("{:?}", e.to_string())
}

/// The ROM's modes at `u`: the critical pair and its two least-damped neighbours.
fn rom_modes(w: &Wing, u: f64) -> rom_core::Result<rom_core::linalg::eigen::Eigen> {
    stability::rightmost(w, u, 3)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n_el: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let what = args.get(2).map(String::as_str).unwrap_or("all");
    let parts: Vec<&str> = if what == "all" {
        let mut v = vec!["eigen", "flutter", "lu", "rom", "eval", "lco"];
        if n_el <= MAX_N_FULL {
            v.push("full");
        }
        v
    } else {
        what.split(',').collect()
    };
    let has = |p: &str| parts.contains(&p);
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
    let range = (0.5 * r.u, 1.5 * r.u);
    let (w, t, mem) = measure(|| wing(n_el));
    let n = w.dim();
    put("N", n_el.to_string());
    put("n", n.to_string());
    put("setup_s", json_num(t));
    put("setup_mb", json_num(mem));
    let o = ShiftInvertOptions::default();
    let sigma = C64::new(0.0, r.frequency);
    if has("eigen") {
        let (e, t, mem) = measure(|| shift_invert::nearest(&w, r.u, 6, sigma, &o));
        put("eigen_s", json_num(t));
        put("eigen_mb", json_num(mem));
        match e {
            Ok(e) => {
                let best = e.values.iter().fold(f64::NEG_INFINITY, |m, l| m.max(l.re));
                put("eigen_max_re", json_num(best));
            }
            Err(e) => put("eigen_error", json_err(e)),
        }
    }
    let mut u_f: Option<f64> = None;
    let flutter_point = || stability::flutter(&w, Some(range.0), Some(range.1));
    if has("flutter") {
        let (f, t, mem) = measure(flutter_point);
        put("flutter_s", json_num(t));
        put("flutter_mb", json_num(mem));
        match f {
            Ok(f) => {
                put("flutter_u", format!("{:.10}", f.u));
                put("flutter_omega", format!("{:.10}", f.frequency));
                u_f = Some(f.u);
            }
            Err(e) => put("flutter_error", json_err(e)),
        }
    }
    if has("lu") {
        // The unit costs of every shift-invert iteration on the pencil: one sparse LU of
        // Â − σE (complex) and one solve with it.
        let (lin, t, _) = measure(|| shift_invert::linear(&w, r.u).expect("linear part"));
        put("linear_s", json_num(t));
        let (lu, t, mem) = measure(|| Linear::shifted(&lin, r.lambda).expect("LU"));
        put("lu_s", json_num(t));
        put("lu_mb", json_num(mem));
        let mut x = start(n);
        let t0 = Instant::now();
        for _ in 0..10 {
            lu.solve(&mut x).expect("solve");
            let s = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
            x.iter_mut().for_each(|v| *v /= s);
        }
        put("solve_s", json_num(t0.elapsed().as_secs_f64() / 10.0));
    }
    let mut rom: Option<Rom> = None;
    if has("rom") || has("eval") || has("lco") {
        let u_f = u_f.unwrap_or_else(|| flutter_point().expect("flutter point").u);
        let (e, t, mem) = measure(|| rom_modes(&w, u_f).expect("ROM modes"));
        put("modes_s", json_num(t));
        put("modes_mb", json_num(mem));
        put(
            "modes_lambdas",
            format!(
                "[{}]",
                e.values
                    .iter()
                    .map(|l| format!("[{:.8}, {:.8}]", l.re, l.im))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        let phi: Vec<Vec<C64>> = (0..e.values.len())
            .map(|k| e.phi(k).expect("right vector"))
            .collect();
        let psi: Vec<Vec<C64>> = (0..e.values.len())
            .map(|k| e.psi(k).expect("left vector"))
            .collect();
        put(
            "biorthonormal_defect",
            json_num(biorthonormal_defect(&phi, &psi)),
        );
        let m = Modes::new(e.values.clone(), phi, psi).expect("biorthonormal modes");
        drop(e);
        // The residual is a polynomial of degree 5 in the state, so the K = 5 stencils are exact
        // for any step: a large one (directions have unit max-norm, dominated by velocities
        // and lag states) keeps the rounding of the stiff residual out of the quintic terms.
        let fd = FdOptions {
            state: FD_STEP,
            ..FdOptions::default()
        };
        let (built, t, mem) = measure(|| {
            Rom::from_modes(
                &w,
                u_f,
                m,
                RomOptions {
                    method: Method::FiniteDifference(fd),
                    ..Default::default()
                },
            )
        });
        let built = built.expect("FD build");
        put("rom_s", json_num(t));
        put("rom_mb", json_num(mem));
        put("rom_evals", built.residual_evals.to_string());
        put("rom_terms", built.poly.len().to_string());
        put("rom_u0", format!("{u_f:.10}"));
        rom = Some(built);
    }
    if has("eval") {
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
    let u_lco = rom.as_ref().map_or(1.05 * r.u, |r| 1.05 * r.u0);
    let t_end = 20.0;
    let t_eval: Vec<f64> = (0..=8000).map(|k| k as f64 * t_end / 8000.0).collect();
    let w0 = initial_twist(&w, 0.02);
    let twist: Vec<Output> = w
        .outputs()
        .into_iter()
        .filter(|o| o.name == "tip_twist")
        .collect();
    assert_eq!(twist.len(), 1, "the wing has one tip_twist output");
    let lco_run = Simulation::new(u_lco, t_end, &w0)
        .t_eval(&t_eval)
        .record(Record::Outputs(&twist));
    let mut rom_time = f64::NAN;
    if has("lco") {
        let rom = rom.as_ref().expect("rom");
        let ((amp, steps), t, mem) = measure(|| {
            let (tr, _) = rom.simulate(&lco_run).expect("ROM LCO run");
            let y = tr.component(0).expect("tip twist");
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
    if has("full") {
        let (res, t, mem) = measure(|| {
            implicit::simulate(
                &w,
                &lco_run.options(rom_core::Options {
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
                let y = tr.component(0).expect("tip twist");
                let a = lco::amplitude(&tr.t, &[&y], &Default::default()).expect("amplitude");
                put("full_lco_steps", tr.stats.accepted.to_string());
                put("full_lco_tip_twist", json_num(a.values[0]));
                put("full_lco_status", format!("\"{}\"", a.status.name()));
                put("speedup", json_num(t / rom_time));
            }
            Err(e) => put("full_lco_error", json_err(e)),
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
