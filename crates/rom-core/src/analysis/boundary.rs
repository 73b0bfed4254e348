//! Flutter boundaries in two parameters: the Hopf curve g(ū, p) = Re λ(ū, p) = 0 of one
//! mode of a model family, followed by pseudo-arclength continuation in (ū, p), with the
//! normal form's l₁ and l₂ along it, its Bautin points (l₁ = 0) and its folds in p
//! (∂g/∂ū = 0: the tangent turns back in p).
//!
//! The family is a function p ↦ model. The mode is followed by its eigenvalue: at each
//! (ū, p) the eigenvalue of A(ū; p) nearest the prediction (the full decomposition on the
//! dense path, inverse iteration from iω on the sparse one, so no n × n work for a large
//! model). ∇g comes from that eigenvalue's vectors, ∂λ/∂x = ψᴴ(∂A/∂x)φ/ψᴴφ, with (∂A/∂x)φ
//! from mixed central differences of the residual in ū and across the members at p ± δ.
//!
//! In the coordinates x = (ū/ū_s, p/p_s), with ū_s = |ū₀| at the start and p_s the width
//! of the p range, the tangent is t = (−∂g/∂p, ∂g/∂ū)/‖·‖ (scaled), and a step predicts
//! x + h t and corrects by Newton's method on [g(x) = 0, tᵀ(x − x_pred) = 0].

use crate::analysis::normal_form::{self, Criticality, NormalForm};
use crate::error::{Error, Result};
use crate::linalg::eigen;
use crate::model::{Control, Residual};
use crate::stability;
use num_complex::Complex64 as C64;
use std::sync::Arc;

/// One member of a model family.
pub type SharedModel = Arc<dyn Residual + Send + Sync>;

/// Settings of [`flutter_boundary`].
#[derive(Debug, Clone)]
pub struct BoundaryOptions {
    /// Where the flutter point at p_min is searched (the model's range by default).
    pub u_range: (Option<f64>, Option<f64>),
    /// The first step, in the scaled arclength (about 1/step points across the p range
    /// where the curve runs along p).
    pub step: f64,
    /// The largest step.
    pub max_step: f64,
    /// The curve ends when a step below this fails.
    pub min_step: f64,
    /// At most this many points.
    pub max_points: usize,
    /// Normal form at each point.
    pub normal_form: normal_form::NormalFormOptions,
}

impl Default for BoundaryOptions {
    fn default() -> Self {
        BoundaryOptions {
            u_range: (None, None),
            step: 0.05,
            max_step: 0.1,
            min_step: 1e-5,
            max_points: 200,
            normal_form: normal_form::NormalFormOptions::default(),
        }
    }
}

/// A point of the Hopf curve.
#[derive(Debug, Clone)]
pub struct BoundaryPoint {
    pub p: f64,
    pub u: f64,
    /// The critical eigenvalue (Re λ = 0 to the corrector's tolerance).
    pub lambda: C64,
    pub l1: f64,
    pub l2: f64,
    pub criticality: Criticality,
}

/// What a special point of the curve is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SpecialKind {
    /// l₁ = 0: the flutter turns from supercritical to subcritical; l₂ decides there.
    Bautin,
    /// The curve turns back in p (∂g/∂ū = 0).
    Fold,
}

impl SpecialKind {
    /// "bautin" or "fold".
    pub fn name(&self) -> &'static str {
        match self {
            SpecialKind::Bautin => "bautin",
            SpecialKind::Fold => "fold",
        }
    }
}

/// A located special point.
#[derive(Debug, Clone)]
pub struct SpecialPoint {
    pub kind: SpecialKind,
    pub point: BoundaryPoint,
}

/// The flutter boundary of [`flutter_boundary`].
#[derive(Debug, Clone)]
pub struct FlutterBoundary {
    /// The points in order along the curve, from p_min.
    pub points: Vec<BoundaryPoint>,
    /// Bautin points and folds, in order along the curve.
    pub special: Vec<SpecialPoint>,
    /// Why the curve ends: it reached p_max, left the p range at p_min, or could not be
    /// continued (with the reason).
    pub end: String,
}

/// A point of the curve in scaled coordinates with its eigenvalue, gradient and tangent.
#[derive(Clone)]
struct State {
    x: [f64; 2],
    /// p itself (exactly p_max on the last point).
    p: f64,
    lambda: C64,
    /// ∇λ in the scaled coordinates.
    grad: [C64; 2],
    /// The unit tangent (scaled).
    t: [f64; 2],
}

struct Curve<'a> {
    family: &'a (dyn Fn(f64) -> Result<SharedModel> + Sync),
    scale: [f64; 2],
    ctl: &'a Control<'a>,
}

impl Curve<'_> {
    fn unscale(&self, x: [f64; 2]) -> (f64, f64) {
        (x[0] * self.scale[0], x[1] * self.scale[1])
    }

    /// λ of A(ū; p) nearest σ (Im λ > 0) and its gradient in the scaled coordinates from
    /// its eigenvectors: ∂λ/∂ū by [`eigen::eigenvalue_derivatives`], ∂λ/∂p by
    /// [`eigen::parameter_derivative`] with the members at p ± ε^(1/4)·(p range), so that a
    /// step costs one eigenvalue computation; λ itself at p = `p` when given (else x's).
    fn eval(&self, x: [f64; 2], sigma: C64, p: Option<f64>) -> Result<(C64, [C64; 2])> {
        self.ctl.check()?;
        let (u, px) = self.unscale(x);
        let p = p.unwrap_or(px);
        let m = (self.family)(p)?;
        let u = m.check_u(u)?;
        let (l, phi, psi) = nearest(&*m, u, sigma)?;
        let du = eigen::eigenvalue_derivatives(&*m, u, &[(&phi, &psi)])?[0];
        let delta = P_STEP * self.scale[1];
        let (plus, minus) = ((self.family)(p + delta)?, (self.family)(p - delta)?);
        let dp = eigen::parameter_derivative(&*plus, &*minus, delta, u, &phi, &psi)?;
        Ok((l, [du * self.scale[0], dp * self.scale[1]]))
    }

    /// The state at x with its tangent oriented along `along` (or towards +p).
    fn state(
        &self,
        x: [f64; 2],
        p: Option<f64>,
        lambda: C64,
        grad: [C64; 2],
        along: Option<[f64; 2]>,
    ) -> State {
        let (gu, gp) = (grad[0].re, grad[1].re);
        let n = gu.hypot(gp);
        let mut t = [-gp / n, gu / n];
        let flip = match along {
            Some(a) => t[0] * a[0] + t[1] * a[1] < 0.0,
            None => t[1] < 0.0,
        };
        if flip {
            t = [-t[0], -t[1]];
        }
        let p = p.unwrap_or(self.unscale(x).1);
        State {
            x,
            p,
            lambda,
            grad,
            t,
        }
    }

    /// Newton's method on [Re λ(x) = 0, tᵀ(x − x_pred) = 0] from x_pred = s.x + h·s.t;
    /// with `fixed_p`, on Re λ = 0 at that p instead of the arclength condition.
    fn correct(&self, s: &State, h: f64, fixed_p: Option<f64>) -> Result<State> {
        let mut x = [s.x[0] + h * s.t[0], s.x[1] + h * s.t[1]];
        if let Some(p) = fixed_p {
            x[1] = p / self.scale[1];
        }
        let pred = x;
        // The predicted eigenvalue: λ + ∇λ·Δx.
        let mut sigma = s.lambda + s.grad[0] * (x[0] - s.x[0]) + s.grad[1] * (x[1] - s.x[1]);
        let mut last = f64::INFINITY;
        for _ in 0..CORRECTOR_STEPS {
            let (l, grad) = self.eval(x, sigma, fixed_p)?;
            let (gu, gp) = (grad[0].re, grad[1].re);
            let (row, r2) = match fixed_p {
                Some(_) => ([0.0, 1.0], 0.0),
                None => (s.t, s.t[0] * (x[0] - pred[0]) + s.t[1] * (x[1] - pred[1])),
            };
            // [[gu, gp], row] Δ = −[Re λ, r2]
            let det = gu * row[1] - gp * row[0];
            if !(det.abs() > 0.0) {
                return Err(Error::NotFound(
                    "the Hopf curve's corrector is singular".into(),
                ));
            }
            let (r1, r2) = (-l.re, -r2);
            let dx = [(r1 * row[1] - gp * r2) / det, (gu * r2 - row[0] * r1) / det];
            x = [x[0] + dx[0], x[1] + dx[1]];
            sigma = l + grad[0] * dx[0] + grad[1] * dx[1];
            // Converged: a step below 10⁻¹¹, or one that no longer shrinks (λ's own
            // round-off is reached), with Re λ on the axis.
            let size = dx[0].hypot(dx[1]);
            let settled = size <= 1e-11 || size >= 0.5 * last;
            last = size;
            if settled && l.re.abs() <= 1e-9 * l.norm() {
                let (l, grad) = self.eval(x, sigma, fixed_p)?;
                return Ok(self.state(x, fixed_p, l, grad, Some(s.t)));
            }
        }
        Err(Error::NotFound(format!(
            "the Hopf curve's corrector did not converge from (u, p) = {:?}",
            self.unscale(pred)
        )))
    }

    /// The boundary point of a state: its normal form at that member of the family.
    fn point(&self, s: &State, opts: &normal_form::NormalFormOptions) -> Result<BoundaryPoint> {
        let (u, p) = (self.unscale(s.x).0, s.p);
        let m = (self.family)(p)?;
        let nf: NormalForm = normal_form::hopf(&*m, u, opts, &Control::default())?;
        Ok(BoundaryPoint {
            p,
            u,
            lambda: s.lambda,
            l1: nf.l1,
            l2: nf.l2,
            criticality: nf.criticality,
        })
    }
}

/// Newton steps of the corrector before a step is halved.
pub const CORRECTOR_STEPS: usize = 12;

/// The relative step in p of [`eigen::parameter_derivative`] (ε^(1/4) of the p range).
const P_STEP: f64 = 1.220703125e-4;

/// The eigenpair (λ, φ, ψ) of A(ū) with Im λ > 0 nearest σ: from the full decomposition on
/// the dense path, by inverse iteration from iIm σ on the sparse one.
fn nearest(model: &dyn Residual, u: f64, sigma: C64) -> Result<(C64, Vec<C64>, Vec<C64>)> {
    let (e, k) = if stability::is_dense(model, u)? {
        let e = eigen::eigen(model, u)?;
        let k = (0..e.values.len())
            .filter(|&k| e.values[k].im > 0.0)
            .min_by(|&a, &b| {
                (e.values[a] - sigma)
                    .norm()
                    .total_cmp(&(e.values[b] - sigma).norm())
            })
            .ok_or_else(|| Error::NotFound(format!("no complex eigenvalue at u = {u}")))?;
        (e, k)
    } else {
        let e = crate::linalg::shift_invert::rightmost_near(
            model,
            u,
            1,
            &[sigma.im],
            &crate::linalg::shift_invert::ShiftInvertOptions::default(),
        )?;
        (e, 0)
    };
    Ok((e.values[k], e.phi(k)?, e.psi(k)?))
}

/// The Hopf curve of the mode that flutters first at p_min, continued from p_min while p
/// stays in `p_range` (to p_max, or until it turns back out of the range).
///
/// Each point costs one eigenvalue computation per Newton step (λ with its eigenvectors,
/// which give its derivatives in ū and p) and one normal form. Bautin points are located
/// by the secant method on l₁ along the step where l₁ changes sign, folds by the secant
/// method on the tangent's p component; `ctl` is told the points done and can cancel between evaluations.
pub fn flutter_boundary(
    family: &(dyn Fn(f64) -> Result<SharedModel> + Sync),
    p_range: (f64, f64),
    opts: &BoundaryOptions,
    ctl: &Control<'_>,
) -> Result<FlutterBoundary> {
    check_arguments(p_range, opts)?;
    let (p_min, p_max) = p_range;
    let m0 = family(p_min)?;
    let f0 = stability::flutter(&*m0, opts.u_range.0, opts.u_range.1)?;
    let curve = Curve {
        family,
        scale: [f0.u.abs().max(f64::MIN_POSITIVE), p_max - p_min],
        ctl,
    };
    let x0 = [f0.u / curve.scale[0], p_min / curve.scale[1]];
    let (l0, g0) = curve.eval(x0, f0.lambda, Some(p_min))?;
    let mut s = curve.state(x0, Some(p_min), l0, g0, None);
    let mut points = vec![curve.point(&s, &opts.normal_form)?];
    let mut special = Vec::new();
    let mut h = opts.step.min(opts.max_step);
    let total = opts.max_points;
    (ctl.progress)(1, total);
    let end = loop {
        if points.len() >= opts.max_points {
            break format!("{} points (max_points)", points.len());
        }
        let next = match curve.correct(&s, h, None) {
            Ok(n) => n,
            Err(Error::NotFound(why)) | Err(Error::InvalidArgument { reason: why, .. }) => {
                h *= 0.5;
                if h < opts.min_step {
                    break format!("the curve could not be continued: {why}");
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        let p = next.p;
        // Past p_max: land on it. Back below p_min: the curve has left the range.
        let (next, last) = if p > p_max {
            match curve.correct(&s, h, Some(p_max)) {
                Ok(n) => (n, Some("reached p_max".to_string())),
                Err(_) => {
                    h *= 0.5;
                    continue;
                }
            }
        } else if p < p_min {
            break "left the p range at p_min (the curve turned back)".to_string();
        } else {
            (next, None)
        };
        let pt = curve.point(&next, &opts.normal_form)?;
        let prev = points.last().expect("the first point");
        special.extend(special_points(&curve, &s, &next, prev, &pt, opts)?);
        points.push(pt);
        (ctl.progress)(points.len(), total);
        if let Some(why) = last {
            break why;
        }
        s = next;
        h = (h * 1.5).min(opts.max_step);
    };
    Ok(FlutterBoundary {
        points,
        special,
        end,
    })
}

/// The arguments of [`flutter_boundary`], checked.
fn check_arguments(p_range: (f64, f64), opts: &BoundaryOptions) -> Result<()> {
    let (p_min, p_max) = p_range;
    if !(p_min.is_finite() && p_max.is_finite() && p_min < p_max) {
        return Err(Error::invalid(
            "p_range",
            format!("must be finite with p_min < p_max, got ({p_min}, {p_max})"),
        ));
    }
    for (name, v) in [
        ("step", opts.step),
        ("max_step", opts.max_step),
        ("min_step", opts.min_step),
    ] {
        crate::error::positive(name, v)?;
    }
    if opts.max_points < 2 {
        return Err(Error::invalid(
            "max_points",
            format!("must be at least 2, got {}", opts.max_points),
        ));
    }
    Ok(())
}

/// The special points on the step from `s` (boundary point `prev`) to `next` (`pt`): a
/// fold where the tangent's p component changes sign, a Bautin point where l₁ does (both
/// located along the step), or `pt` itself when it is degenerate after a decided point.
fn special_points(
    curve: &Curve<'_>,
    s: &State,
    next: &State,
    prev: &BoundaryPoint,
    pt: &BoundaryPoint,
    opts: &BoundaryOptions,
) -> Result<Vec<SpecialPoint>> {
    let mut found = Vec::new();
    let dist = ((next.x[0] - s.x[0]).powi(2) + (next.x[1] - s.x[1]).powi(2)).sqrt();
    // Special points between s and next, located along the step from s.
    if next.t[1] * s.t[1] < 0.0 {
        let f = |st: &State, _: &BoundaryPoint| st.t[1];
        if let Some(sp) = locate(curve, s, dist, s.t[1], next.t[1], &f, opts)? {
            found.push(SpecialPoint {
                kind: SpecialKind::Fold,
                point: sp,
            });
        }
    }
    let decided = |c: Criticality| c != Criticality::Degenerate;
    if prev.l1 * pt.l1 < 0.0 && decided(prev.criticality) && decided(pt.criticality) {
        let f = |_: &State, b: &BoundaryPoint| b.l1;
        if let Some(sp) = locate(curve, s, dist, prev.l1, pt.l1, &f, opts)? {
            found.push(SpecialPoint {
                kind: SpecialKind::Bautin,
                point: sp,
            });
        }
    } else if pt.criticality == Criticality::Degenerate && decided(prev.criticality) {
        // A point of the curve on the Bautin point itself.
        found.push(SpecialPoint {
            kind: SpecialKind::Bautin,
            point: pt.clone(),
        });
    }
    Ok(found)
}

/// The point on the step of length `dist` from `s` where `f` (a function of the state
/// and its boundary point, `fa` at s and `fb` at the step's end) vanishes: the secant
/// method on the arclength, each iterate corrected onto the curve. `None` if an iterate
/// cannot be corrected.
fn locate(
    curve: &Curve<'_>,
    s: &State,
    dist: f64,
    fa: f64,
    fb: f64,
    f: &dyn Fn(&State, &BoundaryPoint) -> f64,
    opts: &BoundaryOptions,
) -> Result<Option<BoundaryPoint>> {
    // Illinois false position on the arclength h ∈ (0, dist): a and b bracket the zero.
    let (mut a, mut b) = ((0.0, fa), (dist, fb));
    let tol = 1e-12 * fa.abs().max(fb.abs());
    let mut side = 0;
    let mut best = None;
    for _ in 0..LOCATE_STEPS {
        let h = (a.0 * b.1 - b.0 * a.1) / (b.1 - a.1);
        let h = if h > a.0 && h < b.0 {
            h
        } else {
            0.5 * (a.0 + b.0)
        };
        let st = match curve.correct(s, h, None) {
            Ok(st) => st,
            Err(Error::NotFound(_)) => return Ok(best),
            Err(e) => return Err(e),
        };
        let pt = curve.point(&st, &opts.normal_form)?;
        let v = f(&st, &pt);
        best = Some(pt);
        if v.abs() <= tol || b.0 - a.0 <= 1e-10 * dist {
            break;
        }
        if v * a.1 > 0.0 {
            a = (h, v);
            if side == -1 {
                b.1 *= 0.5;
            }
            side = -1;
        } else {
            b = (h, v);
            if side == 1 {
                a.1 *= 0.5;
            }
            side = 1;
        }
    }
    Ok(best)
}

/// Secant steps of the search for a Bautin point or a fold along the boundary.
pub const LOCATE_STEPS: usize = 30;
