//! Pseudo-arclength continuation of periodic orbits in ū from a Hopf point, with Floquet
//! stability and the location of folds, period doublings and Neimark–Sacker points.
//!
//! The branch is a curve X(s) = (y₀, T, ū) of solutions of the orbit equations of
//! [`crate::analysis::orbit`]. Distances are measured in scaled variables X̂ = (y₀, T/T_H, ū/ū_s),
//! T_H = 2π/ω the Hopf period and ū_s = max(|ū_H|, 1), so that a step ds moves the state,
//! the period and the parameter by comparable relative amounts.
//!
//! * *Start.* Near the Hopf point the orbits are y(t) ≈ 2ε Re(φ e^{iωt}) with period T_H
//!   at ū ≈ ū_H, and the branch leaves the equilibrium along X̂ ∝ (Re φ, 0, 0). The first
//!   orbit is corrected from that prediction with the arclength condition along this
//!   direction, which fixes its size to ε (whichever side of ū_H it lies on); the branch is
//!   then followed in the direction of growing amplitude.
//! * *Step.* Predictor X̂ₖ + ds·τ̂ₖ along the unit tangent τ̂ₖ; corrector: Newton on the orbit
//!   equations, the section through yₖ normal to f(yₖ), and τ̂ₖ·(X̂ − X̂_pred) = 0. The
//!   tangent at the new point is the null vector of the orbit equations' Jacobian oriented by
//!   τ̂ₖ, so the branch passes folds in ū without special treatment. ds shrinks by half on a
//!   failed correction (or one that lands more than 3 ds from its prediction), by 0.7 after
//!   a slow one (six shots or more), and grows by 1.5 after a fast one (at most three
//!   shots), within [ds_min, ds_max].
//! * *End.* At ū_min or ū_max (the last orbit is corrected onto the bound), when the
//!   largest amplitude exceeds `max_amplitude`, after `max_points` orbits, or when ds falls
//!   below ds_min.
//! * *Bifurcations.* Between consecutive orbits, a sign change of a test function flags
//!   a fold of cycles (dū/ds; a non-trivial multiplier passes +1), a branch point (a
//!   multiplier passes +1 without a fold), a period doubling (∏(μ + 1), a multiplier
//!   passes −1) or a Neimark–Sacker point (∏(|μ|² − 1) over complex pairs away from +1);
//!   each is then located by the Illinois variant of regula falsi on its test function
//!   along the arclength, every evaluation a corrected orbit.

use crate::analysis::orbit::{
    amplitudes, bordered, correct_counted, is_convergence_failure, solve, Constraint, Family,
    HopfPoint, Orbit, OrbitOptions, Section,
};
use crate::error::{Error, Result};
use crate::model::Cancel;
use num_complex::Complex64 as C64;

/// Settings of the continuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationOptions {
    /// Size ε of the first orbit, y ≈ 2ε Re(φ e^{iωt}) with ‖φ‖ = 1.
    pub epsilon: f64,
    /// First arclength step (scaled variables).
    pub ds: f64,
    /// Smallest step; the continuation ends when a correction fails at this step.
    pub ds_min: f64,
    /// Largest step.
    pub ds_max: f64,
    /// Largest number of orbits on the branch.
    pub max_points: usize,
    /// The continuation ends after the first orbit whose largest amplitude (of any
    /// observable) exceeds this.
    pub max_amplitude: f64,
    /// Samples per period for the amplitudes, in 8..=[`MAX_SAMPLES`].
    pub samples: usize,
    /// Whether to locate detected bifurcations (otherwise they are reported at the orbit
    /// after the sign change).
    pub locate: bool,
    /// Newton iteration and integration of each orbit.
    pub orbit: OrbitOptions,
}

impl Default for ContinuationOptions {
    fn default() -> Self {
        ContinuationOptions {
            epsilon: 1e-3,
            ds: 0.01,
            ds_min: 1e-6,
            ds_max: 0.05,
            max_points: 200,
            max_amplitude: f64::INFINITY,
            samples: 256,
            locate: true,
            orbit: OrbitOptions::default(),
        }
    }
}

/// The most samples per period [`ContinuationOptions::samples`] takes (each orbit's
/// amplitudes are read from that many states).
pub const MAX_SAMPLES: usize = 1 << 20;

impl ContinuationOptions {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<()> {
        use crate::error::positive;
        positive("epsilon", self.epsilon)?;
        positive("ds", self.ds)?;
        positive("ds_min", self.ds_min)?;
        positive("ds_max", self.ds_max)?;
        if !(self.ds_min <= self.ds && self.ds <= self.ds_max) {
            return Err(Error::invalid(
                "ds",
                format!(
                    "must lie within [ds_min, ds_max] = [{}, {}], got {}",
                    self.ds_min, self.ds_max, self.ds
                ),
            ));
        }
        if self.max_points < 2 {
            return Err(Error::invalid("max_points", "must be at least 2"));
        }
        if self.max_amplitude.is_nan() || self.max_amplitude <= 0.0 {
            return Err(Error::invalid(
                "max_amplitude",
                format!("must be positive, got {}", self.max_amplitude),
            ));
        }
        if !(8..=MAX_SAMPLES).contains(&self.samples) {
            return Err(Error::invalid(
                "samples",
                format!("must be between 8 and {MAX_SAMPLES}, got {}", self.samples),
            ));
        }
        self.orbit.validate()
    }
}

/// One orbit of the branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint {
    /// Parameter value.
    pub u: f64,
    /// Period.
    pub period: f64,
    /// Initial state (on the phase section).
    pub y0: Vec<f64>,
    /// Half peak-to-peak of every observable ([`Family::observables`]).
    pub amplitude: Vec<f64>,
    /// Floquet multipliers: the trivial one first, then by decreasing modulus.
    pub multipliers: Vec<C64>,
    /// |μ_trivial − 1|.
    pub trivial_error: f64,
    /// Every non-trivial |μ| < 1. Where a non-trivial multiplier lies within 10 times the
    /// trivial one's error of the unit circle (next to the Hopf point), the flag of the
    /// nearest orbit of the branch whose multipliers decide it.
    pub stable: bool,
    /// dū/ds along the branch (scaled; its sign change marks a fold).
    pub du_ds: f64,
    /// Shots the correction took.
    pub iterations: usize,
}

/// Kinds of bifurcation of cycles detected along a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BifurcationKind {
    /// Fold (saddle-node) of cycles: dū/ds changes sign, a multiplier passes +1.
    Fold,
    /// A multiplier passes +1 without a fold (a transcritical or pitchfork of cycles).
    BranchPoint,
    /// Period doubling (flip): a multiplier passes −1.
    PeriodDoubling,
    /// Neimark–Sacker (torus): a complex pair crosses |μ| = 1.
    NeimarkSacker,
}

impl BifurcationKind {
    /// Name for reports: "fold", "branch_point", "period_doubling", "neimark_sacker".
    pub fn name(&self) -> &'static str {
        match self {
            BifurcationKind::Fold => "fold",
            BifurcationKind::BranchPoint => "branch_point",
            BifurcationKind::PeriodDoubling => "period_doubling",
            BifurcationKind::NeimarkSacker => "neimark_sacker",
        }
    }
}

/// A bifurcation found between two orbits of the branch.
#[derive(Debug, Clone, PartialEq)]
pub struct Bifurcation {
    /// What it is.
    pub kind: BifurcationKind,
    /// Index of the branch orbit after it (it lies between `after − 1` and `after`).
    pub after: usize,
    /// The located orbit (or, when location failed or was not asked for, the orbit after
    /// the sign change).
    pub point: BranchPoint,
    /// Whether the test function was driven to its root.
    pub located: bool,
    /// The test function's value at `point`.
    pub test: f64,
}

/// Why the continuation ended.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// The branch reached a bound of the ū range (the last orbit lies on it).
    ParameterBound(f64),
    /// An amplitude exceeded `max_amplitude`.
    AmplitudeLimit,
    /// `max_points` orbits were computed.
    PointLimit,
    /// A correction failed at the smallest step.
    StepUnderflow,
}

impl StopReason {
    /// A short description.
    pub fn describe(&self) -> String {
        match self {
            StopReason::ParameterBound(u) => format!("reached the parameter bound u = {u}"),
            StopReason::AmplitudeLimit => "reached the amplitude limit".into(),
            StopReason::PointLimit => "reached the point limit".into(),
            StopReason::StepUnderflow => "the step size fell below ds_min".into(),
        }
    }
}

/// A branch of periodic orbits.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitBranch {
    /// The Hopf point it starts from.
    pub hopf: HopfPoint,
    /// Names of the observables whose amplitudes are stored.
    pub names: Vec<String>,
    /// The orbits, in arclength order from the Hopf point.
    pub points: Vec<BranchPoint>,
    /// Bifurcations of cycles, in arclength order.
    pub bifurcations: Vec<Bifurcation>,
    /// Why the continuation ended.
    pub stop: StopReason,
    /// Corrected orbits, including failed attempts and those spent locating bifurcations.
    pub corrections: usize,
    /// Shots (integrations of the variational equations) in all.
    pub shots: usize,
}

impl OrbitBranch {
    /// The amplitude of observable `name` along the branch.
    pub fn amplitude(&self, name: &str) -> Result<Vec<f64>> {
        let i = self.index(name)?;
        Ok(self.points.iter().map(|p| p.amplitude[i]).collect())
    }

    /// Index of observable `name`.
    pub fn index(&self, name: &str) -> Result<usize> {
        self.names.iter().position(|s| s == name).ok_or_else(|| {
            Error::invalid(
                "state",
                format!(
                    "no state or output `{name}`; available: {}",
                    self.names.join(", ")
                ),
            )
        })
    }

    /// The folds of cycles.
    pub fn folds(&self) -> impl Iterator<Item = &Bifurcation> {
        self.bifurcations
            .iter()
            .filter(|b| b.kind == BifurcationKind::Fold)
    }
}

/// The scaling of X = (y₀, T, ū): X̂ = D∘X.
struct Scale(Vec<f64>);

impl Scale {
    fn hat(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.0).map(|(v, d)| v * d).collect()
    }
    fn unhat(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.0).map(|(v, d)| v / d).collect()
    }
}

fn unit(v: Vec<f64>) -> Vec<f64> {
    let s = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / s).collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A converged orbit with what the continuation keeps of it.
#[derive(Clone)]
struct Node {
    x: Vec<f64>,
    /// Unit tangent in scaled variables.
    tangent: Vec<f64>,
    point: BranchPoint,
}

/// Test functions at an orbit: fold, +1, −1, Neimark–Sacker.
fn tests(p: &BranchPoint) -> [f64; 4] {
    let rest = &p.multipliers[1..];
    let one = C64::new(1.0, 0.0);
    let plus = rest.iter().fold(one, |a, m| a * (m - one)).re;
    let minus = rest.iter().fold(one, |a, m| a * (m + one)).re;
    let ns = rest
        .iter()
        .filter(|m| m.im > 1e-9 * m.norm().max(1e-300) && (*m - one).norm() > 1e-3)
        .fold(1.0, |a, m| a * (m.norm_sqr() - 1.0));
    [p.du_ds, plus, minus, ns]
}

/// Factor on the trivial multiplier's error |μ₁ − 1| within which a non-trivial
/// multiplier counts as on the unit circle (its side undecided by the orbit's accuracy).
const UNDECIDED: f64 = 10.0;

/// Whether every non-trivial multiplier of `p` lies clearly inside or outside the unit
/// circle (further from it than [`UNDECIDED`] times the trivial multiplier's error).
fn decided(p: &BranchPoint) -> bool {
    let tol = UNDECIDED * p.trivial_error;
    p.multipliers[1..]
        .iter()
        .all(|m| (m.norm() - 1.0).abs() > tol)
}

/// Stability flags that the multipliers cannot decide (next to the Hopf point, where the
/// amplitude direction's multiplier tends to 1) are taken from the nearest orbit along the
/// branch whose multipliers decide it.
fn settle_stability(points: &mut [BranchPoint]) {
    let decided: Vec<bool> = points.iter().map(decided).collect();
    let flags: Vec<bool> = points.iter().map(|p| p.stable).collect();
    for i in 0..points.len() {
        if decided[i] {
            continue;
        }
        let nearest = (1..points.len())
            .flat_map(|d| [i.checked_add(d), i.checked_sub(d)])
            .flatten()
            .find(|&j| j < points.len() && decided[j]);
        if let Some(j) = nearest {
            points[i].stable = flags[j];
        }
    }
}

/// Complex multipliers (upper members) counted as in the Neimark–Sacker test.
fn complex_count(p: &BranchPoint) -> usize {
    let one = C64::new(1.0, 0.0);
    p.multipliers[1..]
        .iter()
        .filter(|m| m.im > 1e-9 * m.norm().max(1e-300) && (*m - one).norm() > 1e-3)
        .count()
}

struct Tracer<'a, 'b> {
    family: &'a dyn Family,
    opts: &'a ContinuationOptions,
    scale: Scale,
    n: usize,
    cancel: &'b Cancel<'b>,
    corrections: usize,
    shots: usize,
}

impl Tracer<'_, '_> {
    /// The first orbit: y₀ = 2ε Re φ with period 2π/ω (`t_h`) at the Hopf point, corrected
    /// with the arclength along (Re φ, 0, 0).
    fn first_orbit(&mut self, hopf: &HopfPoint, t_h: f64) -> Result<Node> {
        let (family, opts) = (self.family, self.opts);
        let re_phi: Vec<f64> = hopf.phi.iter().map(|p| p.re).collect();
        let mut guess: Vec<f64> = re_phi.iter().map(|p| 2.0 * opts.epsilon * p).collect();
        let mut normal = vec![0.0; self.n];
        family.system(hopf.u)?.rhs(0.0, &guess, &mut normal)?;
        let section = Section {
            point: guess.clone(),
            normal,
        };
        guess.extend([t_h, hopf.u]);
        let mut dir = re_phi;
        dir.extend([0.0, 0.0]);
        let dir = unit(self.scale.hat(&dir));
        let row: Vec<f64> = dir.iter().zip(&self.scale.0).map(|(t, d)| t * d).collect();
        let value = dot(&row, &guess);
        self.solve(&guess, &section, &Constraint { row, value }, &dir)
            .map_err(|e| {
                if is_convergence_failure(&e) {
                    Error::NotFound(format!(
                        "no periodic orbit of size epsilon = {} near the Hopf point u = {}: {e}",
                        opts.epsilon, hopf.u
                    ))
                } else {
                    e
                }
            })
    }

    /// The orbit on the range's `bound`, which the step from `last` to `next` crossed:
    /// corrected at ū = bound from the linear interpolation between them; `None` when that
    /// correction does not converge.
    fn onto_bound(
        &mut self,
        last: &Node,
        next: &Node,
        section: &Section,
        bound: f64,
    ) -> Result<Option<Node>> {
        let f = (bound - last.point.u) / (next.point.u - last.point.u);
        let guess: Vec<f64> = last
            .x
            .iter()
            .zip(&next.x)
            .map(|(a, b)| a + f * (b - a))
            .collect();
        let fixed = Constraint::fixed_u(self.n, bound);
        match self.solve(&guess, section, &fixed, &last.tangent) {
            Ok(node) => Ok(Some(node)),
            Err(e) if is_convergence_failure(&e) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Corrects `guess`, then computes the tangent (oriented by `orient`) and the point.
    fn solve(
        &mut self,
        guess: &[f64],
        section: &Section,
        constraint: &Constraint,
        orient: &[f64],
    ) -> Result<Node> {
        self.corrections += 1;
        let orbit = correct_counted(
            self.family,
            guess,
            section,
            constraint,
            &self.opts.orbit,
            self.cancel,
            &mut self.shots,
        )?;
        self.node(orbit, section, orient)
    }

    fn node(&mut self, orbit: Orbit, section: &Section, orient: &[f64]) -> Result<Node> {
        let n = self.n;
        // Tangent: the null vector of the orbit equations, normalised by orient·v̂ = 1.
        let row: Vec<f64> = orient
            .iter()
            .zip(&self.scale.0)
            .map(|(t, d)| t * d)
            .collect();
        let mut rhs = vec![0.0; n + 2];
        rhs[n + 1] = 1.0;
        let v = solve(&bordered(&orbit.shot, section, &row), &rhs)
            .ok_or_else(|| Error::NotFound("singular branch tangent".into()))?;
        let tangent = unit(self.scale.hat(&v));
        let amplitude = amplitudes(
            self.family,
            orbit.u,
            &orbit.y0,
            orbit.period,
            self.opts.samples,
            &self.opts.orbit.ode,
            &crate::model::Control::cancelled_by(self.cancel),
        )?;
        let mut x = orbit.y0.clone();
        x.extend([orbit.period, orbit.u]);
        Ok(Node {
            point: BranchPoint {
                u: orbit.u,
                period: orbit.period,
                y0: orbit.y0,
                amplitude,
                multipliers: orbit.floquet.multipliers,
                trivial_error: orbit.floquet.trivial_error,
                stable: orbit.floquet.stable,
                du_ds: tangent[n + 1],
                iterations: orbit.iterations,
            },
            x,
            tangent,
        })
    }

    /// The section through a node's orbit, normal to the flow there.
    fn section(&self, node: &Node) -> Result<Section> {
        let n = self.n;
        let mut normal = vec![0.0; n];
        self.family
            .system(node.point.u)?
            .rhs(0.0, &node.x[..n], &mut normal)?;
        Ok(Section {
            point: node.x[..n].to_vec(),
            normal,
        })
    }

    /// The orbit at arclength σ from `from` along its tangent.
    fn step(&mut self, from: &Node, section: &Section, sigma: f64) -> Result<Node> {
        let xh = self.scale.hat(&from.x);
        let pred_h: Vec<f64> = xh
            .iter()
            .zip(&from.tangent)
            .map(|(x, t)| x + sigma * t)
            .collect();
        let guess = self.scale.unhat(&pred_h);
        let row: Vec<f64> = from
            .tangent
            .iter()
            .zip(&self.scale.0)
            .map(|(t, d)| t * d)
            .collect();
        let value = dot(&row, &guess);
        let node = self.solve(&guess, section, &Constraint { row, value }, &from.tangent)?;
        // A correction that lands far from its prediction has jumped: reject it.
        let moved = self.scale.hat(&node.x);
        let dist = moved
            .iter()
            .zip(&xh)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        if dist > 3.0 * sigma.abs() + 1e-12 {
            return Err(Error::NotFound(
                "the correction jumped away from the predicted orbit".into(),
            ));
        }
        Ok(node)
    }

    /// Regula falsi (Illinois) for test function `which` on (0, σ_b) from node `a`.
    fn locate(
        &mut self,
        a: &Node,
        b: &Node,
        which: usize,
        ga: f64,
        gb: f64,
    ) -> Result<(BranchPoint, bool, f64)> {
        let section = self.section(a)?;
        let sb = dot(
            &a.tangent,
            &self
                .scale
                .hat(&b.x)
                .iter()
                .zip(self.scale.hat(&a.x))
                .map(|(p, q)| p - q)
                .collect::<Vec<_>>(),
        );
        let (mut lo, mut glo, mut hi, mut ghi) = (0.0, ga, sb, gb);
        let mut side = 0i8;
        let mut best: Option<(BranchPoint, f64)> = None;
        let g0 = ga.abs().max(gb.abs());
        for _ in 0..40 {
            let sigma = (lo * ghi - hi * glo) / (ghi - glo);
            let node = match self.step(a, &section, sigma) {
                Ok(n) => n,
                Err(e) if is_convergence_failure(&e) => break,
                Err(e) => return Err(e),
            };
            let g = if which == 0 {
                // The tangent is oriented by a's, as b's was.
                node.point.du_ds
            } else {
                tests(&node.point)[which]
            };
            let width = (hi - lo).abs();
            best = Some((node.point, g));
            if g == 0.0 || g.abs() <= 1e-12 * g0 || width <= 1e-10 * sb.abs().max(1e-300) {
                let (p, g) = best.take().unwrap_or_else(|| unreachable!());
                return Ok((p, true, g));
            }
            if (g > 0.0) == (glo > 0.0) {
                lo = sigma;
                glo = g;
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                hi = sigma;
                ghi = g;
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            }
            // Converged in σ: successive estimates agree.
            if (hi - lo).abs() <= 1e-9 * sb.abs() {
                let (p, g) = best.take().unwrap_or_else(|| unreachable!());
                return Ok((p, true, g));
            }
        }
        match best {
            Some((p, g)) => Ok((p, false, g)),
            None => Ok((b.point.clone(), false, gb)),
        }
    }
}

/// Continues the periodic orbits born at the first Hopf point of `family` in
/// (`u_min`, `u_max`] (see the module docs). `ctl` is told the orbits computed (out of
/// `max_points`) after each one; setting its cancel flag ends the continuation with
/// [`crate::Failure::Interrupted`] (it is polled during every integration).
pub fn continue_orbits(
    family: &dyn Family,
    u_min: f64,
    u_max: f64,
    opts: &ContinuationOptions,
    ctl: &crate::model::Control<'_>,
) -> Result<OrbitBranch> {
    let cancel = ctl.cancel;
    opts.validate()?;
    crate::analysis::orbit::check_size(family)?;
    let hopf = family.hopf(u_min, u_max)?;
    if hopf.omega.is_nan() || hopf.omega <= 0.0 {
        return Err(Error::NotFound(format!(
            "the Hopf point at u = {} has no positive frequency",
            hopf.u
        )));
    }
    let n = family.dim();
    let t_h = 2.0 * std::f64::consts::PI / hopf.omega;
    let mut d = vec![1.0; n + 2];
    d[n] = 1.0 / t_h;
    d[n + 1] = 1.0 / hopf.u.abs().max(1.0);
    let mut tr = Tracer {
        family,
        opts,
        scale: Scale(d),
        n,
        cancel,
        corrections: 0,
        shots: 0,
    };

    let first = tr.first_orbit(&hopf, t_h)?;

    let mut nodes = vec![first];
    let mut bifurcations = Vec::new();
    let mut ds = opts.ds;
    let stop_reason;
    loop {
        let last = nodes.last().unwrap_or_else(|| unreachable!()).clone();
        if last.point.amplitude.iter().any(|a| *a > opts.max_amplitude) {
            stop_reason = StopReason::AmplitudeLimit;
            break;
        }
        if nodes.len() >= opts.max_points {
            stop_reason = StopReason::PointLimit;
            break;
        }
        let section = tr.section(&last)?;
        let next = match tr.step(&last, &section, ds) {
            Ok(node) => node,
            Err(e) if is_convergence_failure(&e) => {
                ds *= 0.5;
                if ds < opts.ds_min {
                    stop_reason = StopReason::StepUnderflow;
                    break;
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        let iters = next.point.iterations;
        // Leaving the range: the last orbit is corrected onto the bound.
        let u_new = next.point.u;
        if u_new < u_min || u_new > u_max {
            let bound = if u_new < u_min { u_min } else { u_max };
            if let Some(node) = tr.onto_bound(&last, &next, &section, bound)? {
                detect(&mut tr, &nodes, &node, &mut bifurcations)?;
                nodes.push(node);
                (ctl.progress)(nodes.len(), opts.max_points);
            }
            stop_reason = StopReason::ParameterBound(bound);
            break;
        }
        detect(&mut tr, &nodes, &next, &mut bifurcations)?;
        nodes.push(next);
        (ctl.progress)(nodes.len(), opts.max_points);
        if iters <= 3 {
            ds = (ds * 1.5).min(opts.ds_max);
        } else if iters >= 6 {
            ds = (ds * 0.7).max(opts.ds_min);
        }
    }
    (ctl.progress)(nodes.len(), nodes.len());
    let mut points: Vec<BranchPoint> = nodes.into_iter().map(|n| n.point).collect();
    settle_stability(&mut points);
    Ok(OrbitBranch {
        hopf,
        names: family.observables(),
        points,
        bifurcations,
        stop: stop_reason,
        corrections: tr.corrections,
        shots: tr.shots,
    })
}

/// Checks the test functions between the last node and `next`, locating any sign change.
fn detect(
    tr: &mut Tracer<'_, '_>,
    nodes: &[Node],
    next: &Node,
    out: &mut Vec<Bifurcation>,
) -> Result<()> {
    let a = nodes.last().unwrap_or_else(|| unreachable!());
    let (ta, tb) = (tests(&a.point), tests(&next.point));
    let flips: Vec<bool> = (0..4).map(|i| (ta[i] > 0.0) != (tb[i] > 0.0)).collect();
    // The branch leaves the Hopf point perpendicular to the u axis with a multiplier at 1
    // (the amplitude direction): there du/ds and Π(μ − 1) are at rounding level and their
    // signs mean nothing, so the fold and +1 tests start from the second orbit, and a +1
    // test whose near-unit multiplier is within the orbit's accuracy is no branch point.
    let first = nodes.len() == 1;
    let fold = flips[0] && !first;
    let mut found = Vec::new();
    if fold {
        found.push((BifurcationKind::Fold, 0));
    } else if flips[1] && !first && decided(&a.point) && decided(&next.point) {
        found.push((BifurcationKind::BranchPoint, 1));
    }
    if flips[2] {
        found.push((BifurcationKind::PeriodDoubling, 2));
    }
    if flips[3] && complex_count(&a.point) == complex_count(&next.point) {
        found.push((BifurcationKind::NeimarkSacker, 3));
    }
    for (kind, which) in found {
        let (point, located, test) = if tr.opts.locate {
            tr.locate(a, next, which, ta[which], tb[which])?
        } else {
            (next.point.clone(), false, tb[which])
        };
        out.push(Bifurcation {
            kind,
            after: nodes.len(),
            point,
            located,
            test,
        });
    }
    Ok(())
}
