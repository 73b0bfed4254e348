//! Where the time of a periodic-orbit continuation goes: counts right-hand sides and
//! Jacobian-vector products of the full-order aerofoil and the three-mode ROM over their
//! subcritical branches (the set-up of `benches/continuation.rs`).
//! `cargo run --release --example continuation_profile`

use rom_core::analysis::continuation::{continue_orbits, ContinuationOptions};
use rom_core::analysis::orbit::{Family, HopfPoint, Member, ModelFamily, RomFamily};
use rom_core::integrate::ode::{OdeSystem, Options};
use rom_core::linalg::eigen::ModeSelector;
use rom_core::num_complex::Complex64 as C64;
use rom_core::rom::{Rom, RomOptions};
use rom_core::{Aerofoil, AerofoilParams, Result};
use std::cell::Cell;
use std::time::Instant;

thread_local! {
    static RHS: Cell<usize> = const { Cell::new(0) };
    static JVP: Cell<usize> = const { Cell::new(0) };
    static NORM: Cell<usize> = const { Cell::new(0) };
    static JAC: Cell<usize> = const { Cell::new(0) };
}

struct Counted<'a>(Box<dyn Member + 'a>);

impl OdeSystem for Counted<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        RHS.with(|c| c.set(c.get() + 1));
        self.0.rhs(t, y, dy)
    }
    fn jvp(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) -> Result<()> {
        JVP.with(|c| c.set(c.get() + 1));
        self.0.jvp(t, y, v, out)
    }
    fn error_norm(&self, e: &[f64], y: &[f64], y_new: &[f64], opts: &Options) -> f64 {
        NORM.with(|c| c.set(c.get() + 1));
        self.0.error_norm(e, y, y_new, opts)
    }
}

impl Member for Counted<'_> {
    fn gives_parameter_derivative(&self) -> bool {
        self.0.gives_parameter_derivative()
    }
    fn linearise(
        &self,
        t: f64,
        y: &[f64],
        f: &mut [f64],
        jac: &mut [f64],
        du: &mut [f64],
    ) -> Result<()> {
        JAC.with(|c| c.set(c.get() + 1));
        self.0.linearise(t, y, f, jac, du)
    }
}

struct CountedFamily<'a>(&'a dyn Family);

impl Family for CountedFamily<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn check_u(&self, u: f64) -> Result<f64> {
        self.0.check_u(u)
    }
    fn system(&self, u: f64) -> Result<Box<dyn Member + '_>> {
        Ok(Box::new(Counted(self.0.system(u)?)))
    }
    fn observables(&self) -> Vec<String> {
        self.0.observables()
    }
    fn observe(&self, y: &[f64], out: &mut [f64]) {
        self.0.observe(y, out)
    }
    fn hopf(&self, u_min: f64, u_max: f64) -> Result<HopfPoint> {
        self.0.hopf(u_min, u_max)
    }
}

fn run(name: &str, fam: &dyn Family, ul: f64) {
    let opts = ContinuationOptions {
        ds_max: 0.08,
        ..Default::default()
    };
    let never = &rom_core::analysis::lco::Control::default();
    // Time uncounted (best of three, wall and CPU), then count once.
    let (mut best, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
    let mut br = None;
    for _ in 0..3 {
        let t = Instant::now();
        let cpu =
            cpu_time(|| br = Some(continue_orbits(fam, 0.8 * ul, 1.2 * ul, &opts, never).unwrap()));
        best = best.min(t.elapsed().as_secs_f64());
        best_cpu = best_cpu.min(cpu);
    }
    let br = br.unwrap();
    RHS.with(|c| c.set(0));
    JVP.with(|c| c.set(0));
    NORM.with(|c| c.set(0));
    JAC.with(|c| c.set(0));
    let cf = CountedFamily(fam);
    let b2 = continue_orbits(&cf, 0.8 * ul, 1.2 * ul, &opts, never).unwrap();
    assert_eq!(b2.points.len(), br.points.len());
    let (rhs, jvp, norm, jac) = (
        RHS.with(Cell::get),
        JVP.with(Cell::get),
        NORM.with(Cell::get),
        JAC.with(Cell::get),
    );
    let n = fam.dim();
    // One Jacobian per variational stage; each step (FSAL) about 6 stages.
    let stages = jac;
    let iters: Vec<usize> = br.points.iter().map(|p| p.iterations).collect();
    println!(
        "{name} (n = {n}): {:.3} s wall, {:.3} s CPU (best of 3); {} orbits, {} corrections, {} shots \
         ({:.2} per correction); {} variational stages (~{} steps, {:.0} steps/shot, \
         {} error norms: steps attempted, amplitude integrations included); rhs {rhs}, jvp {jvp} (outside Jacobians); iterations/orbit {:?}",
        best,
        best_cpu,
        br.points.len(),
        br.corrections,
        br.shots,
        br.shots as f64 / br.corrections as f64,
        stages,
        stages / 6,
        stages as f64 / 6.0 / br.shots as f64,
        norm,
        iters
    );
    let u: Vec<String> = br
        .points
        .iter()
        .map(|p| format!("{:.4}", p.u / ul))
        .collect();
    println!("  u/u_L: {}", u.join(" "));
    let a: Vec<String> = br
        .points
        .iter()
        .map(|p| {
            format!(
                "{:.2}",
                p.amplitude[br.index("alpha").unwrap()].to_degrees()
            )
        })
        .collect();
    println!("  alpha deg: {}", a.join(" "));
}

/// The right-hand side alone: its `jvp` is the trait's central difference.
struct RhsOnly<'a>(&'a dyn OdeSystem);

impl OdeSystem for RhsOnly<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        self.0.rhs(t, y, dy)
    }
}

/// CPU time of this thread in seconds (Linux scheduler statistics; wall time elsewhere),
/// which a loaded machine inflates less than wall time.
fn cpu_seconds(start: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or_else(|| start.elapsed().as_secs_f64(), |ns| ns * 1e-9)
}

/// Seconds of CPU time `f` takes.
fn cpu_time(mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    let t0 = cpu_seconds(start);
    f();
    cpu_seconds(start) - t0
}

/// CPU nanoseconds per call of `f`, best of five batches of `k` calls.
fn per_call(k: usize, mut f: impl FnMut()) -> f64 {
    (0..5)
        .map(|_| {
            cpu_time(|| {
                for _ in 0..k {
                    f();
                }
            }) * 1e9
                / k as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// Cost of one right-hand side, one Jacobian-vector product and one Jacobian.
fn kernels(name: &str, fam: &dyn Family, u: f64) {
    use std::hint::black_box;
    let sys = fam.system(u).unwrap();
    let n = sys.dim();
    let y: Vec<f64> = (0..n).map(|i| 0.05 * (i as f64 + 1.0)).collect();
    let v: Vec<f64> = (0..n).map(|i| 1.0 - 0.1 * i as f64).collect();
    let (mut out, mut jac, mut du) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n]);
    let k = 100_000;
    let rhs = per_call(k, || sys.rhs(0.0, black_box(&y), &mut out).unwrap());
    let jvp = per_call(k, || sys.jvp(0.0, black_box(&y), &v, &mut out).unwrap());
    let fd = RhsOnly(&*sys);
    let jvp_fd = per_call(k, || fd.jvp(0.0, black_box(&y), &v, &mut out).unwrap());
    let j = per_call(k, || {
        sys.linearise(0.0, black_box(&y), &mut out, &mut jac, &mut du)
            .unwrap()
    });
    println!(
        "{name} kernels (ns): rhs {rhs:.0}, jvp {jvp:.0} (central difference {jvp_fd:.0}), \
         rhs and jacobian {j:.0}"
    );
}

fn main() {
    let af = Aerofoil::new(AerofoilParams {
        beta3: -3.0,
        beta5: 20.0,
        ..Default::default()
    })
    .unwrap();
    let ul = rom_core::stability::flutter(&af, Some(1.0), Some(20.0))
        .unwrap()
        .u;
    let modes = [
        ModeSelector::Critical,
        ModeSelector::Near(C64::new(-0.0438, 0.0759)),
        ModeSelector::Near(C64::new(-0.03178, 0.0)),
    ];
    let rom = Rom::build(&af, ul, &modes, RomOptions::default()).unwrap();
    kernels("full order", &ModelFamily::new(&af), 0.97 * ul);
    kernels("three-mode ROM", &RomFamily::new(&rom), 0.97 * ul);
    if std::env::args().any(|a| a == "--kernels") {
        return;
    }
    // `fom` or `rom` runs one branch only.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let both = !args.iter().any(|a| a == "fom" || a == "rom");
    if both || args.iter().any(|a| a == "fom") {
        run("full order", &ModelFamily::new(&af), ul);
    }
    if both || args.iter().any(|a| a == "rom") {
        run("three-mode ROM", &RomFamily::new(&rom), ul);
    }
}
