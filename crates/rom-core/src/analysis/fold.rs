//! Folds of cycles: where a branch of periodic orbits turns back in ū (a limit point of
//! cycles), computed as a point of its own rather than located along a branch, so that it
//! can be followed from one value of a second parameter to the next.
//!
//! At a fold the orbit equations F(y₀, T; ū) = (φ(T; y₀, ū) − y₀, n·(y₀ − y_r)) = 0 have a
//! singular Jacobian J = ∂F/∂(y₀, T): the branch's tangent has no ū component. The fold
//! solves the n + 2 equations (F, g) = 0 in (y₀, T, ū), where g is the bordered test
//! function
//!
//! [[J, b], [cᵀ, 0]] [v; g] = [0; 1],
//!
//! which vanishes exactly where J is singular, for border vectors b and c not orthogonal to
//! J's left and right null vectors (here J's approximate null vectors at each iterate, by
//! inverse iteration, oriented as the previous ones). Newton's method takes the first n + 1
//! rows of its Jacobian from the shot's monodromy, f(φ(T)) and ∂φ/∂ū, and the last, ∇g, by
//! central differences: two shots per unknown; its steps are damped to a tenth of each
//! unknown's scale.

use crate::analysis::orbit::{
    bordered, correct_counted, floquet, is_convergence_failure, norm, shoot, solve, Constraint,
    Family, Orbit, OrbitOptions, Section, Shot,
};
use crate::error::{finite_vector, Error, Result};
use crate::model::{Cancel, Control};
use faer::Mat;

/// A fold of cycles and what it cost.
#[derive(Debug, Clone)]
pub struct CycleFold {
    /// The orbit at the fold; its multipliers include a second one at 1.
    pub orbit: Orbit,
    /// Shots spent, the differences of the test function included.
    pub shots: usize,
}

/// J = ∂(φ(T) − y₀, phase)/∂(y₀, T), (n + 1) × (n + 1).
fn orbit_jacobian(shot: &Shot, section: &Section) -> Mat<f64> {
    let n = shot.y_end.len();
    let full = bordered(shot, section, &vec![0.0; n + 2]);
    Mat::from_fn(n + 1, n + 1, |i, j| full[(i, j)])
}

/// Approximate right and left null vectors of a nearly singular J: three steps of inverse
/// iteration each, from a fixed start vector.
fn null_vectors(j: &Mat<f64>) -> Result<(Vec<f64>, Vec<f64>)> {
    let k = j.nrows();
    let jt = Mat::from_fn(k, k, |r, c| j[(c, r)]);
    let iterate = |a: &Mat<f64>| -> Result<Vec<f64>> {
        let mut x: Vec<f64> = (0..k).map(|i| 1.0 + 0.1 * i as f64).collect();
        for _ in 0..3 {
            x = solve(a, &x).ok_or_else(|| {
                Error::NotFound("the orbit Jacobian has no null vector near the guess".into())
            })?;
            let s = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            x.iter_mut().for_each(|v| *v /= s);
        }
        Ok(x)
    };
    Ok((iterate(j)?, iterate(&jt)?))
}

/// The bordered test function g of J with border vectors (`right` c, `left` b).
fn test_function(j: &Mat<f64>, right: &[f64], left: &[f64]) -> Option<f64> {
    let k = j.nrows();
    let m = Mat::from_fn(k + 1, k + 1, |r, c| match (r < k, c < k) {
        (true, true) => j[(r, c)],
        (true, false) => left[r],
        (false, true) => right[c],
        (false, false) => 0.0,
    });
    let mut e = vec![0.0; k + 1];
    e[k] = 1.0;
    solve(&m, &e).map(|x| x[k])
}

/// The fold of cycles of `family` near `guess` = (y₀, T, ū), with the phase condition
/// `section` (see the module docs). Converged when the closure ‖φ(T) − y₀‖/‖y₀‖ and the
/// Newton step are below `opts.tol` (relative), as for [`crate::analysis::orbit::correct`];
/// [`Error::NotFound`] when the iteration does not converge in `opts.max_iter` Newton
/// steps or J has no null direction near the guess (no fold there).
pub fn cycle_fold(
    family: &dyn Family,
    guess: &[f64],
    section: &Section,
    opts: &OrbitOptions,
    ctl: &Control<'_>,
) -> Result<CycleFold> {
    let cancel = ctl.cancel;
    opts.validate()?;
    crate::analysis::orbit::check_size(family)?;
    let n = family.dim();
    finite_vector("guess", guess, n + 2)?;
    finite_vector("section.point", &section.point, n)?;
    finite_vector("section.normal", &section.normal, n)?;
    // From the guess; where that fails, from the orbit through the guess at its ū (the
    // test function is the multiplier's distance from 1, exponential in the Floquet
    // exponent, so that Newton's method reaches it only from near the branch; a guess
    // already near the fold is better taken as it is, since the orbits at a fixed ū near a
    // fold lie √Δū away from it).
    let mut shots = 0;
    match newton(family, guess, section, opts, cancel, &mut shots) {
        Err(e) if is_convergence_failure(&e) => {
            let fixed = Constraint::fixed_u(n, guess[n + 1]);
            let orbit = correct_counted(family, guess, section, &fixed, opts, cancel, &mut shots)
                .map_err(|c| if is_convergence_failure(&c) { e } else { c })?;
            let mut x = orbit.y0.clone();
            x.extend([orbit.period, orbit.u]);
            newton(family, &x, section, opts, cancel, &mut shots)
        }
        r => r,
    }
    .map(|mut fold| {
        fold.shots = shots;
        fold.orbit.iterations = shots;
        fold
    })
}

/// Newton's method on the fold system from `start`, adding its shots to `shots`.
fn newton(
    family: &dyn Family,
    start: &[f64],
    section: &Section,
    opts: &OrbitOptions,
    cancel: &Cancel<'_>,
    shots: &mut usize,
) -> Result<CycleFold> {
    let n = family.dim();
    let g_of = |shot: &Shot, right: &[f64], left: &[f64]| -> Result<f64> {
        test_function(&orbit_jacobian(shot, section), right, left)
            .ok_or_else(|| Error::NotFound("the bordered fold system is singular".into()))
    };
    let floor = 1e3 * opts.ode.atol;
    let mut x = start.to_vec();
    let mut shot_at = |x: &[f64]| -> Result<Shot> {
        let (period, u) = (x[n], x[n + 1]);
        if !(period > 0.0) || family.check_u(u).is_err() {
            return Err(Error::NotFound(format!(
                "the fold iteration left the domain (T = {period}, u = {u})"
            )));
        }
        *shots += 1;
        shoot(
            family,
            u,
            &x[..n],
            period,
            &opts.ode,
            &Control::cancelled_by(cancel),
        )
    };
    let mut shot = shot_at(&x)?;
    let mut borders: Option<(Vec<f64>, Vec<f64>)> = None;
    for _ in 0..opts.max_iter {
        let (right, left) = oriented_null_vectors(&shot, section, borders.as_ref())?;
        borders = Some((right.clone(), left.clone()));
        let (y0, period, u) = (&x[..n], x[n], x[n + 1]);
        let scale = norm(y0).max(floor);
        let gap: Vec<f64> = shot.y_end.iter().zip(y0).map(|(a, b)| a - b).collect();
        let closure = norm(&gap) / scale;
        let mut r = gap;
        r.push(section.residual(y0));
        r.push(g_of(&shot, &right, &left)?);
        let grad = test_function_gradient(&x, floor, |xs| g_of(&shot_at(xs)?, &right, &left))?;
        let step = solve(&bordered(&shot, section, &grad), &r)
            .ok_or_else(|| Error::NotFound("the fold iteration met a singular Jacobian".into()))?;
        let reach = damping(&step, scale, period, u);
        x.iter_mut().zip(&step).for_each(|(v, d)| *v -= reach * d);
        let small = reach == 1.0
            && norm(&step[..n]) <= opts.tol * scale
            && step[n].abs() <= opts.tol * period
            && step[n + 1].abs() <= opts.tol * u.abs().max(1.0);
        shot = shot_at(&x)?;
        if small && closure <= opts.tol {
            return converged(&x, shot, floor);
        }
    }
    Err(Error::NotFound(format!(
        "the fold-of-cycles iteration did not converge in {} Newton steps",
        opts.max_iter
    )))
}

/// J's approximate null vectors at the current shot, oriented as the `previous` ones were
/// so that the test function g keeps its sign convention from step to step.
fn oriented_null_vectors(
    shot: &Shot,
    section: &Section,
    previous: Option<&(Vec<f64>, Vec<f64>)>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut right, mut left) = null_vectors(&orbit_jacobian(shot, section))?;
    if let Some((r0, l0)) = previous {
        for (v, v0) in [(&mut right, r0), (&mut left, l0)] {
            if v.iter().zip(v0).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                v.iter_mut().for_each(|x| *x = -*x);
            }
        }
    }
    Ok((right, left))
}

/// ∇g at x = (y₀, T, ū) by central differences, each step 10⁻⁴ of the unknown's scale
/// (|y₀ₖ| + max|y₀| for a state, T, max(|ū|, 1)); `g_at` evaluates g at a shifted x.
fn test_function_gradient(
    x: &[f64],
    floor: f64,
    mut g_at: impl FnMut(&[f64]) -> Result<f64>,
) -> Result<Vec<f64>> {
    let n = x.len() - 2;
    let (period, u) = (x[n], x[n + 1]);
    let size = x[..n].iter().fold(0.0f64, |m, v| m.max(v.abs())).max(floor);
    let mut grad = vec![0.0; n + 2];
    for k in 0..n + 2 {
        let s = match k {
            k if k < n => x[k].abs() + size,
            k if k == n => period,
            _ => u.abs().max(1.0),
        };
        let h = 1e-4 * s;
        let mut g = [0.0; 2];
        for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
            let mut xs = x.to_vec();
            xs[k] += sign * h;
            g[side] = g_at(&xs)?;
        }
        grad[k] = (g[0] - g[1]) / (2.0 * h);
    }
    Ok(grad)
}

/// The fraction of the Newton `step` taken: no unknown moves by more than a tenth of its
/// scale (‖y₀‖ for the states, T, max(|ū|, 1)), so that a rough guess does not jump to the
/// other root of the fold system, the Hopf point (where the orbit shrinks to the
/// equilibrium and J is singular too).
fn damping(step: &[f64], scale: f64, period: f64, u: f64) -> f64 {
    let n = step.len() - 2;
    (0..n + 2)
        .map(|k| {
            let s = match k {
                k if k < n => scale,
                k if k == n => period,
                _ => u.abs().max(1.0),
            };
            0.1 * s / step[k].abs().max(f64::MIN_POSITIVE)
        })
        .fold(1.0f64, f64::min)
}

/// The fold at the converged x = (y₀, T, ū) with its `shot`.
fn converged(x: &[f64], shot: Shot, floor: f64) -> Result<CycleFold> {
    let n = x.len() - 2;
    let (y0, period, u) = (&x[..n], x[n], x[n + 1]);
    let gap: Vec<f64> = shot.y_end.iter().zip(y0).map(|(a, b)| a - b).collect();
    let floquet = floquet(shot.monodromy.as_ref())?;
    Ok(CycleFold {
        orbit: Orbit {
            u,
            period,
            y0: y0.to_vec(),
            closure: norm(&gap) / norm(y0).max(floor),
            shot,
            floquet,
            // Both counts are set by the caller, which also counts a correction.
            iterations: 0,
        },
        shots: 0,
    })
}
