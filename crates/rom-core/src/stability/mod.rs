//! The flutter point and the rightmost eigenvalues of any model, by the path that suits its
//! size.
//!
//! A small model, or one without a sparse [`Residual::linear_part`], takes the dense path: the full decomposition
//! ([`eigen::eigen`]) and, for the flutter point, [`eigen::dense_flutter`]'s scan of 200 full
//! decompositions over the range, then Newton steps. A model with more than
//! [`DENSE_MAX_DIM`] states and a sparse linear part takes the shift-invert path of
//! [`shift_invert`]: inverse iterations from shifts iω at the model's mode frequencies
//! ([`Residual::mode_frequencies`]; without them, the frequencies of the slowest modes),
//! then [`shift_invert::flutter_near`]'s march and Newton iteration on the critical
//! eigenvalue. Both return the first crossing of max Re λ through zero above the range's
//! lower end, so they agree when the critical mode is among those found from the shifts
//! (the dense scan looks at every mode, the sparse path at the [`MODES`] lowest).

use crate::error::{Error, Result};
use crate::linalg::eigen::{self, Eigen, Flutter};
use crate::linalg::shift_invert::{self, Linear, ShiftInvertOptions};
use crate::model::Residual;
use num_complex::Complex64 as C64;

/// Models with at most this many states take the dense path. The dense flutter scan costs
/// 200 O(n³) decompositions: for the wing (n = 12N + 2) over (10, 400) m/s it took 0.13 s
/// at N = 4 (n = 50), 0.35 s at N = 8 and 1.4 s at N = 16, against 0.008, 0.02 and 0.03 s
/// on the sparse path. The sparse path is faster at every size, but it looks only at the
/// modes found from the model's mode frequencies; below this size the dense path, which
/// examines every mode, costs a fraction of a second and is kept.
pub const DENSE_MAX_DIM: usize = 64;

/// Modes looked for by the sparse path: the lowest [`MODES`] of the model's
/// [`Residual::mode_frequencies`] (at least `k` for [`rightmost`]).
pub const MODES: usize = 3;

/// Whether `model` at `u` takes the dense path.
pub fn is_dense<M: Residual + ?Sized>(model: &M, u: f64) -> Result<bool> {
    if model.dim() <= DENSE_MAX_DIM {
        return Ok(true);
    }
    Ok(!model.linear_part(u)?.is_sparse())
}

/// The frequencies where the sparse path starts its inverse iterations at `u`: the
/// model's [`Residual::mode_frequencies`], else the imaginary parts of the (at most)
/// `count` slowest oscillatory modes. They are those nearest 0
/// ([`shift_invert::oscillatory_near`], which lets real eigenvalues be, however many lie
/// nearer), or, where fewer converge in [`SWEEP_RESTARTS`] restarts (a model whose many
/// lag states are much slower than its oscillations, as an aeroelastic model's
/// aerodynamic states are), those found near shifts iω that climb the imaginary axis from
/// the modulus of the slowest eigenvalues in factors of [`SWEEP_FACTOR`], at most
/// [`SWEEP_SHIFTS`] of them (one LU each), until `count` are found or the shift is
/// [`SWEEP_FACTOR`] times above the fastest found.
pub fn frequencies<M: Residual + ?Sized>(model: &M, u: f64, count: usize) -> Result<Vec<f64>> {
    if let Some(f) = model.mode_frequencies(count) {
        return Ok(f);
    }
    sweep(&shift_invert::linear(model, u)?, u, count)
}

/// The search of [`frequencies`] on the linear part at `u`.
fn sweep(linear: &Linear, u: f64, count: usize) -> Result<Vec<f64>> {
    let count = count.clamp(1, linear.dim());
    let opts = ShiftInvertOptions {
        tol: SWEEP_TOL,
        max_restarts: SWEEP_RESTARTS,
        ..ShiftInvertOptions::default()
    };
    let add = |found: &mut Vec<f64>, sigma: C64| -> Result<()> {
        for l in shift_invert::oscillatory_near(linear, count, sigma, &opts)? {
            if !found.iter().any(|w| (w - l.im).abs() <= 1e-6 * l.im) {
                found.push(l.im);
            }
        }
        Ok(())
    };
    let mut found = Vec::new();
    add(&mut found, C64::new(0.0, 0.0))?;
    let mut omega = 0.0;
    if found.len() < count {
        omega = shift_invert::slowest_modulus(linear)?;
        for _ in 0..SWEEP_SHIFTS {
            let fastest = found.iter().fold(0.0f64, |a, &w| a.max(w));
            if found.len() >= count || (fastest > 0.0 && omega > SWEEP_FACTOR * fastest) {
                break;
            }
            omega *= SWEEP_FACTOR;
            add(&mut found, C64::new(0.0, omega))?;
        }
    }
    if found.is_empty() {
        return Err(Error::NotFound(format!(
            "no oscillatory eigenvalue found near 0 at u = {u} nor near the imaginary axis up \
             to {omega:.3e} to place the shifts"
        )));
    }
    found.sort_by(f64::total_cmp);
    found.truncate(count);
    Ok(found)
}

/// Tolerance of the searches in [`frequencies`]: the shifts need only a frequency.
pub const SWEEP_TOL: f64 = 1e-8;

/// Krylov–Schur restarts of each search in [`frequencies`] before the next shift.
pub const SWEEP_RESTARTS: usize = 20;

/// The factor between successive shifts iω of the sweep in [`frequencies`].
pub const SWEEP_FACTOR: f64 = 4.0;

/// At most this many shifts of the sweep in [`frequencies`] (a range of 4¹² ≈ 1.7·10⁷).
pub const SWEEP_SHIFTS: usize = 12;

/// The first flutter (Hopf) point in (`u_min`, `u_max`]: where max Re λ over the complex
/// pairs crosses zero from below. Missing ends default to [`Residual::flutter_range`].
pub fn flutter<M: Residual + ?Sized>(
    model: &M,
    u_min: Option<f64>,
    u_max: Option<f64>,
) -> Result<Flutter> {
    let (lo, hi) = model.flutter_range();
    let (lo, hi) = (u_min.unwrap_or(lo), u_max.unwrap_or(hi));
    let lo = model.check_u(lo).map_err(|e| e.renamed("u_min"))?;
    if !(hi > lo && hi.is_finite()) {
        return Err(Error::invalid(
            "u_max",
            format!("must be finite and greater than u_min = {lo}, got {hi}"),
        ));
    }
    if is_dense(model, lo)? {
        return eigen::dense_flutter(model, lo, hi);
    }
    // The linear part at ū_min serves both the frequencies and the march's first step.
    let linear_lo = shift_invert::linear(model, lo)?;
    let f = match model.mode_frequencies(MODES) {
        Some(f) => f,
        None => sweep(&linear_lo, lo, MODES)?,
    };
    let opts = ShiftInvertOptions::default();
    match shift_invert::flutter_near_on(model, (lo, hi), &f, linear_lo, &opts) {
        // Modes followed from ū_min can lose the one that turns unstable where two modes
        // coalesce (panel flutter): then the rightmost mode found afresh at each ū.
        Err(Error::NotFound(_)) => flutter_scan(model, lo, hi),
        Ok(f) => eigen::hopf_crossing(f.u, f.lambda, (lo, hi)),
        Err(e) => Err(e),
    }
}

/// Points of the grid of [`flutter_scan`].
pub const SCAN_POINTS: usize = 24;

/// The first ū in (`lo`, `hi`] where g(ū) = Re λ of the rightmost complex mode
/// ([`rightmost`], found afresh at every ū, so that no mode is followed) crosses zero
/// from below: the first sign change on a grid of [`SCAN_POINTS`], then Newton on the
/// unstable mode at the bracket's top followed down to its crossing
/// ([`shift_invert::flutter_from`]), or where
/// that fails Illinois false position to |Δū| ≤ 10⁻¹²(|ū| + 1) or g = 0. One shift-invert
/// search per grid point.
pub fn flutter_scan<M: Residual + ?Sized>(model: &M, lo: f64, hi: f64) -> Result<Flutter> {
    let g = |u: f64| -> Result<Eigen> { rightmost(model, u, 1) };
    let mut a = (lo, g(lo)?.values[0]);
    if a.1.re >= 0.0 {
        return Err(Error::NotFound(format!(
            "no flutter point in [{lo}, {hi}]: the rightmost complex mode is unstable at \
             u = {lo} ({:.6e})",
            a.1
        )));
    }
    let mut b = None;
    for i in 1..=SCAN_POINTS {
        let u = lo + (hi - lo) * i as f64 / SCAN_POINTS as f64;
        let e = g(u)?;
        if e.values[0].re >= 0.0 {
            b = Some((u, e));
            break;
        }
        a = (u, e.values[0]);
    }
    let Some((bu, unstable)) = b else {
        return Err(Error::NotFound(format!(
            "no flutter point in [{lo}, {hi}]: the rightmost complex mode is {:.6e} at u = {hi}",
            a.1
        )));
    };
    // Inside the bracket the unstable mode at its top is the one that crosses: Newton on
    // its Re λ, followed down from there (a few LUs a step, no searches).
    if let Ok(f) = shift_invert::flutter_from(
        model,
        bu,
        &unstable,
        (a.0, bu),
        &ShiftInvertOptions::default(),
    ) {
        if f.u >= a.0 && f.u <= bu {
            return eigen::hopf_crossing(f.u, f.lambda, (lo, hi));
        }
    }
    let mut b = (bu, unstable.values[0]);
    let g = |u: f64| -> Result<C64> { Ok(g(u)?.values[0]) };
    // Else Illinois false position on Re λ (a: Re < 0, b: Re ≥ 0).
    let (mut fa, mut fb) = (a.1.re, b.1.re);
    let mut side = 0;
    for _ in 0..100 {
        if (b.0 - a.0).abs() <= 1e-12 * (b.0.abs() + 1.0) || fb == 0.0 {
            break;
        }
        let u = (a.0 * fb - b.0 * fa) / (fb - fa);
        let u = if u > a.0 && u < b.0 {
            u
        } else {
            0.5 * (a.0 + b.0)
        };
        let l = g(u)?;
        if l.re < 0.0 {
            a = (u, l);
            fa = l.re;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = (u, l);
            fb = l.re;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    let (u, lambda) = if a.1.re.abs() < b.1.re.abs() { a } else { b };
    eigen::hopf_crossing(u, lambda, (lo, hi))
}

/// The `k` eigenpairs with Im λ ≥ 0 (one member of each complex pair) of largest real
/// part at `u`, sorted by decreasing real part: from the full decomposition on the dense
/// path; on the sparse one the complex modes of largest real part among those found from
/// the model's lowest max(`k`, [`MODES`]) + 2 mode frequencies ([`shift_invert::rightmost_near`]),
/// which leaves out real eigenvalues (an aeroelastic model's lag states).
pub fn rightmost<M: Residual + ?Sized>(model: &M, u: f64, k: usize) -> Result<Eigen> {
    let u = model.check_u(u)?;
    let n = model.dim();
    if k == 0 || k > n {
        return Err(Error::invalid(
            "k",
            format!("must be between 1 and n = {n}, got {k}"),
        ));
    }
    if !is_dense(model, u)? {
        let f = frequencies(model, u, k.max(MODES) + 2)?;
        return shift_invert::rightmost_near(model, u, k, &f, &ShiftInvertOptions::default());
    }
    let e = eigen::eigen(model, u)?;
    let keep: Vec<usize> = (0..e.values.len())
        .filter(|&j| e.values[j].im >= 0.0)
        .take(k)
        .collect();
    if keep.len() < k {
        return Err(Error::invalid(
            "k",
            format!(
                "the model has {} eigenvalues with Im λ ≥ 0, fewer than k = {k}",
                keep.len()
            ),
        ));
    }
    Ok(Eigen {
        values: keep.iter().map(|&j| e.values[j]).collect(),
        right: faer::Mat::from_fn(n, k, |i, c| e.right[(i, keep[c])]),
        left: faer::Mat::from_fn(n, k, |i, c| e.left[(i, keep[c])]),
        overlap: keep.iter().map(|&j| e.overlap[j]).collect(),
    })
}

/// Eigenvalues over the sequence `us`, one continuous branch per column.
///
/// Without `k`, every eigenvalue, from full decompositions ([`eigen::trace`]; dense, so
/// refused above [`TRACE_DENSE_MAX_DIM`] states). With `k`, the `k` complex modes
/// (Im λ > 0) of largest real part at `us[0]` ([`rightmost`]), followed: on the dense path
/// as the matching columns of [`eigen::trace`], on the sparse path by
/// [`shift_invert::trace`] (per ū, one sparse analysis and a few LUs per mode).
pub fn trace<M: Residual + ?Sized>(
    model: &M,
    us: &[f64],
    k: Option<usize>,
) -> Result<Vec<Vec<C64>>> {
    let Some(&u0) = us.first() else {
        return Ok(Vec::new());
    };
    let u0 = model.check_u(u0).map_err(|_| {
        Error::invalid("us", format!("entry 0 must be a valid parameter, got {u0}"))
    })?;
    let n = model.dim();
    let dense = is_dense(model, u0)?;
    let Some(k) = k else {
        if !dense && n > TRACE_DENSE_MAX_DIM {
            return Err(Error::invalid(
                "k",
                format!(
                    "tracing all {n} eigenvalues takes {n}-by-{n} decompositions at every u; \
                     give k, the number of rightmost modes to follow (the sparse path)"
                ),
            ));
        }
        return eigen::trace(model, us);
    };
    if k == 0 || k > n {
        return Err(Error::invalid(
            "k",
            format!("must be between 1 and n = {n}, got {k}"),
        ));
    }
    if !dense {
        let start = rightmost(model, u0, k)?;
        return shift_invert::trace(model, us, &start, &ShiftInvertOptions::default());
    }
    let rows = eigen::trace(model, us)?;
    let mut columns: Vec<usize> = (0..n).filter(|&j| rows[0][j].im > 0.0).collect();
    columns.sort_by(|&a, &b| rows[0][b].re.total_cmp(&rows[0][a].re));
    if columns.len() < k {
        return Err(Error::invalid(
            "k",
            format!(
                "the model has {} complex modes at u = {u0}, fewer than k = {k}",
                columns.len()
            ),
        ));
    }
    columns.truncate(k);
    Ok(rows
        .iter()
        .map(|r| columns.iter().map(|&j| r[j]).collect())
        .collect())
}

/// Models with a sparse linear part and more states than this are not traced in full
/// ([`trace`] without `k`): each ū would cost an O(n³) decomposition.
pub const TRACE_DENSE_MAX_DIM: usize = 3000;
