"""Report writing of ``lcorom paper``: result records (``lcorom.paper.computations``) → Markdown lines.

One function per section; each takes the section's record (and the names of its figure files)
and returns its lines. Numerical choices the paper does not state are written into the text."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .cases import FOM, TRANSIENT, Config
from .computations import (
    AmplitudeRecord,
    Beta3Record,
    FdBuildRecord,
    FlutterRecord,
    SubcriticalOrbitsRecord,
    TermCountRecord,
    TimingRecord,
    TransientRecord,
)


def table(headers: list[str], rows: list[list[Any]]) -> list[str]:
    """A Markdown table; floats to 4 significant digits, NaN as '—'."""

    def fmt(x: Any) -> str:
        if isinstance(x, float):
            if not math.isfinite(x):
                return "—" if math.isnan(x) else ("∞" if x > 0 else "−∞")
            return f"{x:.4g}"
        return str(x)

    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(fmt(x) for x in r) + " |" for r in rows]
    return out + [""]


def _c(z: complex) -> str:
    return f"{complex(z):.5g}".strip("()")


def flutter(rec: FlutterRecord) -> list[str]:
    lines = [
        "## Flutter point (Sect. 4.1)",
        "",
        f"- flutter speed ū_L = **{rec.u:.5f}** (paper: about 6.285; Lee et al. 1999: 6.2851)",
        f"- flutter frequency ω = **{rec.frequency:.5f}** (critical eigenvalue "
        f"{rec.eigenvalue.real:+.2e} {rec.eigenvalue.imag:+.5f}i; paper's critical mode ≈ 0.0840i)",
        "",
        "All eigenvalues of A(ū_L):",
        "",
    ]
    lines += table(["#", "λ"], [[i + 1, f"{v.real:+.5f} {v.imag:+.5f}i"] for i, v in enumerate(rec.eigenvalues)])
    lines += ["Comparison with the paper's values (nearest computed eigenvalue):", ""]
    lines += table(["paper", "lcorom", "|difference|"], [[_c(m.paper), _c(m.computed), m.difference] for m in rec.matches])
    return lines


def fd_builds(rows: list[FdBuildRecord], t_end: float, fd_all: bool) -> list[str]:
    lines = [
        "## Finite-difference (matrix-free) ROM builds",
        "",
        "Each ROM of Figs. 5–8 and 10–13 (K = 5, p = 1 and 3) rebuilt with `method=\"fd\"` (residual evaluations only) and "
        f"run on its configuration's time-history case (Fig. 5/6 or 10/11) over τ ∈ [0, {t_end:g}], against the analytic build."
        + ("" if fd_all else " (--quick: one build only.)"),
        "",
    ]
    lines += table(
        ["configuration", "modes", "p", "m", "residual evals", "analytic build (ms)", "fd build (ms)", "case",
         "max \\|Δα\\| (deg)", "max \\|Δξ\\|", "max \\|Δy\\| / max \\|y\\|", "pitch amp. diff %"],
        [[r.configuration, r.modes, r.p, r.m, r.residual_evals, r.analytic_ms, r.fd_ms, r.case, r.max_dalpha_deg,
          r.max_dxi, r.rel_dy, r.pitch_amp_diff_pct] for r in rows],
    )
    return lines


def _crit_pitch_at(branch: Any, u: float) -> float:
    """The critical initial pitch (rad) of `branch` interpolated at ū (NaN outside its range)."""
    bu, bp = np.asarray(branch.u, dtype=float), np.asarray(branch.pitch, dtype=float)
    ok = np.isfinite(bp) & (bp > 0)
    if ok.sum() < 2 or not (bu[ok].min() <= u <= bu[ok].max()):
        return math.nan
    return float(np.interp(u, bu[ok], bp[ok]))


def subcritical_orbits(rec: SubcriticalOrbitsRecord, figure: str) -> list[str]:
    ul = rec.u_flutter
    lines = [
        "## Fig. 15 — subcritical periodic orbits by continuation",
        "",
        "β3 = −3, β5 = 20. The true LCO branches from the Hopf point at ū_L, continued in ū by "
        "`lcorom.continue_orbits` (shooting with Floquet multipliers; solid: stable, dashed: unstable, "
        "x: fold of cycles), for the full-order model and the 3-mode ROM of Figs. 12–14 (2 structural + "
        "Wagner −0.03178, K = 5, p = 3, built at ū_L); the Hopf normal form's cubic (l1 = "
        f"{rec.l1:.4g}) and quintic (l2 = {rec.l2:.4g}) amplitude predictions (`hopf_normal_form`); and the "
        "paper's critical initial pitch of Fig. 13 (`unstable_branch`, markers). The critical initial "
        "pitch is a point on the basin boundary — the stable manifold of the unstable cycle — reached "
        "along the pitch axis with all other states zero; it is therefore not the unstable cycle's "
        "pitch amplitude (in the table below it lies above it), but both curves meet the large stable cycle at the fold, "
        "where the unstable and stable cycles merge and the basin boundary closes up.",
        "",
        f"![{figure}]({figure})",
        "",
    ]
    rows = []
    for m in rec.models:
        f = m.fold
        br = m.branch
        rows.append([m.label, len(br), br.stop_reason, f[0] / ul if f else math.nan,
                     float(np.degrees(f[1])) if f else math.nan, m.seconds])
    if rec.nf_fold:
        rows.append(["normal form, quintic", "", "", rec.nf_fold[0] / ul, float(np.degrees(rec.nf_fold[1])), ""])
    lines += ["Folds of cycles (turning point of the LCO branch):", ""]
    lines += table(["model", "points", "stop reason", "fold ū/ū_L", "fold pitch amp. (deg)", "continuation (s)"], rows)
    f0 = rec.models[0].fold
    if f0 and rec.nf_fold:
        lines += [f"The normal form is a local expansion at ū_L: it follows the unstable cycle near ū_L, but "
                  f"its quintic fold (ū/ū_L = {rec.nf_fold[0] / ul:.4g}, {np.degrees(rec.nf_fold[1]):.3g}°) "
                  f"misses the true one ({rec.models[0].label}: ū/ū_L = {f0[0] / ul:.4g}, "
                  f"{np.degrees(f0[1]):.3g}°), which lies at amplitudes where the r⁵ truncation no longer holds.", ""]
    # Amplitudes at a few ū below flutter: unstable and stable cycle, quintic NF, critical pitch.
    fom = rec.models[0]
    fold = fom.fold
    if fold:
        u_pts = [fold[0] + (ul - fold[0]) * s for s in (0.25, 0.5, 0.75)]
        rows = []
        for u in u_pts:
            row: list[Any] = [u / ul]
            for m in rec.models:
                un, st = m.cycles_at(u)
                row += [float(np.degrees(un)), float(np.degrees(st))]
            k = int(np.argmin(np.abs(rec.nf_u - u)))
            row += [float(np.degrees(rec.nf_quintic[k, 0])), float(np.degrees(rec.nf_cubic[k]))]
            for b in rec.critical_pitch.values():
                row.append(float(np.degrees(_crit_pitch_at(b, u))))
            rows.append(row)
        head = ["ū/ū_L"]
        for m in rec.models:
            head += [f"{m.label} unstable (deg)", f"{m.label} stable (deg)"]
        head += ["NF quintic unstable (deg)", "NF cubic (deg)"]
        head += [f"critical α(0), {lab} (deg)" for lab in rec.critical_pitch]
        lines += ["Pitch amplitudes between the fold and ū_L (normal form at the nearest of its grid points; "
                  "critical α(0) interpolated on the Fig. 13 grid):", ""]
        lines += table(head, rows)
    return lines



def _link(name: str) -> list[str]:
    return [f"![{name}]({name})", ""]


def head(cfg: Config, u_flutter: float, version: str) -> list[str]:
    return [
        "# lcorom — reproduction of Gai & Timme (2016)",
        "",
        f"Generated by `python -m lcorom paper{' --quick' if cfg.quick else ''}` (lcorom {version}). "
        f"All ROMs are built once at ū_L = {u_flutter:.5f} with Taylor order K = 5. "
        f"Sweeps: {cfg.n_grid} points per branch, t_end = {cfg.t_end:g}. Pitch in degrees, plunge ξ in "
        "semi-chords, time τ nondimensional.",
        "",
    ]


def term_counts(rec: TermCountRecord, figure: str) -> list[str]:
    lines = ["## Fig. 1 — terms per order of expansion (Table 1)", "", *_link(figure)]
    lines += [
        "Direct (2m)^K and symmetric C(2m+K−1, K) counts from Table 1's formulas against "
        f"`Rom.term_counts` of the subcritical ROMs (agree: **{rec.agree}**); `stored` is the number of "
        "non-zero monomials the ROM keeps (B and D vanish at the trivial equilibrium; a real mode "
        "adds one real variable instead of a conjugate pair).",
        "",
    ]
    lines += table(["m", "form", "direct", "symmetric", "Rom direct", "Rom symmetric", "Rom stored"],
                   [[r.m, r.form, r.direct, r.symmetric, r.rom_direct, r.rom_symmetric, r.rom_stored]
                    for r in rec.rows])
    return lines


def spring(figure: str) -> list[str]:
    return ["## Fig. 3 — torsional spring f_α", "", *_link(figure)]


def eigenvalue_traces(n_points: int, figure: str) -> list[str]:
    return ["## Fig. 4 — eigenvalue tracing", "",
            f"Structural branches over ū ∈ [1, 10] ({n_points} points; a coarse grid lets the "
            "tracer swap the two branches at their near-crossing near ū ≈ 6).", "", *_link(figure)]


def transient(rec: TransientRecord, figure: str) -> list[str]:
    disturbance = (f"initial pitch α(0) = {np.degrees(rec.alpha0):g}°" if not rec.gust
                   else "1−cos gust W0 = 0.1, L_g = 20, τ0 = 10")
    lines = [
        f"## Fig. {rec.fig_no} — {rec.title}",
        "",
        f"{rec.configuration}, ū = {rec.u} (= {rec.u / rec.u_flutter:.3f} ū_L), {disturbance}; ROMs built at ū_L "
        f"with K = 5, p = {rec.p}. Record τ ∈ [0, {rec.t_end:g}] sampled every {rec.dt}; transient errors are the "
        f"maximum absolute differences from the full-order response over τ ∈ [0, {TRANSIENT:g}]; LCO "
        "amplitudes (half peak-to-peak, `lco_amplitude`) over the settled end of the record. "
        "α(0), ξ(0) of a ROM are its initial state after projection and reconstruction, w = Φ Ψᴴ w₀ + c.c.",
        "",
    ]
    lines += [f"- {label} failed: {msg}" for label, msg in rec.failures]
    rows = []
    for m in rec.models:
        if m.label == FOM:
            rows.append([m.label, "", "", "", "", np.degrees(m.lco_pitch), m.lco_plunge, m.status, "", ""])
        else:
            rows.append([m.label, m.max_dalpha_deg, m.max_dxi, m.alpha0_deg, m.xi0, np.degrees(m.lco_pitch),
                         m.lco_plunge, m.status, m.pitch_err_pct, m.plunge_err_pct])
    lines += table(
        ["model", "max \\|Δα\\| (deg), τ≤%g" % TRANSIENT, "max \\|Δξ\\|, τ≤%g" % TRANSIENT, "ROM α(0) (deg)",
         "ROM ξ(0)", "LCO pitch (deg)", "LCO plunge", "status", "pitch amp. err %", "plunge amp. err %"],
        rows)
    return lines + _link(figure)


def _blank(x: float | None) -> Any:
    return "" if x is None else x


def _ratio(u: float, ul: float) -> float:
    return u / ul if math.isfinite(u) else u


def amplitude_errors(rec: AmplitudeRecord) -> list[str]:
    """The error table of an LCO amplitude figure (ROMs against the full order)."""
    ul = rec.u_flutter
    lines = [
        f"LCO amplitude errors against the full-order model, Fig. {rec.fig_no}, in % of the full-order "
        "amplitude at the ū where both have an LCO; 'status mismatches' counts ū where only one of "
        "them has an LCO; 'unsettled points' counts ROM points whose amplitude had not settled by t_end "
        "(`lco_amplitude` status); 'lowest ū/ū_L with LCO' locates the turning point on the grid "
        f"(full order: {_ratio(rec.reference.stable.fold, ul):.4g}). Unstable branch: errors of the critical "
        "initial pitch and plunge.",
        "",
    ]
    lines += table(
        ["model", "pitch max %", "pitch mean %", "plunge max %", "plunge mean %", "status mismatches",
         "lowest ū/ū_L with LCO", "unsettled points", "unstable α(0) max %", "unstable α(0) mean %",
         "unstable ξ(0) max %", "unstable ξ(0) mean %"],
        [[e.label, e.pitch_max, e.pitch_mean, e.plunge_max, e.plunge_mean, e.mismatches, _ratio(e.fold_u, ul),
          e.unsettled, _blank(e.unstable_pitch_max), _blank(e.unstable_pitch_mean), _blank(e.unstable_plunge_max),
          _blank(e.unstable_plunge_mean)] for e in rec.errors])
    return lines


def supercritical_amplitudes(rec: AmplitudeRecord, figure: str) -> list[str]:
    lines = [
        f"## Fig. {rec.fig_no} — supercritical LCO amplitude, p = {rec.p}",
        "",
        f"β3 = 3; {rec.us.size} points ū/ū_L ∈ [0.95, 1.2]; α(0) = 5°, t_end = {rec.t_end:g}; "
        f"ROMs K = 5, p = {rec.p}.",
        "",
        *_link(figure),
    ]
    return lines + amplitude_errors(rec)


def beta3_study(rec: Beta3Record, figure: str) -> list[str]:
    us, ul = rec.us, rec.u_flutter
    lines = [
        "## Fig. 9 — supercritical LCO amplitudes (β3 > 0) and subcritical flutter onset (β3 < 0)",
        "",
        f"β5 = 0; {us.size} points ū/ū_L ∈ [{us[0] / ul:.3g}, {us[-1] / ul:.3g}]; FOM against the 2-structural-mode "
        "ROM (K = 5, "
        "p = 3, built at ū_L for each β3). β3 > 0: stable LCO amplitude from α(0) = 5° (solid). β3 < 0: "
        "below flutter, the critical initial pitch (and, separately, plunge) above which the response "
        "diverges (dashed; divergence counts as the 'large' response); above ū_L every disturbance grows. "
        "β3 = 0 (linear): onset at ū/ū_L = 1 for any disturbance (dotted line), no LCO. With β5 = 0, "
        "α → sα maps β3 to s²β3 in an otherwise linear model, so the curves for different β3 are one "
        "curve scaled by |β3|^(−1/2), and the ROM's relative errors must agree between the β3 > 0 rows "
        "(a check of the sweeps).",
        "",
        *_link(figure),
        "2-mode ROM against full order, % of the full-order value:",
        "",
    ]
    lines += table(["β3", "quantity", "pitch max %", "pitch mean %", "plunge max %", "plunge mean %",
                    "status mismatches"],
                   [[f"{e.beta3:g}", e.errors.quantity, e.errors.pitch_max, e.errors.pitch_mean, e.errors.plunge_max,
                     e.errors.plunge_mean, e.errors.mismatches] for e in rec.entries])
    return lines


def subcritical_amplitudes(rec: AmplitudeRecord, figure: str) -> list[str]:
    us, ul = rec.us, rec.u_flutter
    lines = [
        f"## Fig. {rec.fig_no} — subcritical LCO amplitude, p = {rec.p}",
        "",
        f"β3 = −3, β5 = 20; {us.size} points ū/ū_L ∈ [{us[0] / ul:.3g}, {us[-1] / ul:.3g}]; ROMs K = 5, "
        f"p = {rec.p}. Stable branch: "
        "the largest LCO reached from α(0) ∈ {20°, 25°, 28.6°} (near the turning point a single "
        "α(0) can miss the thin basin of the large LCO). Unstable branch (dashed): critical initial "
        "pitch in (0, 0.5 rad] and plunge in (0, 3], all other states zero, for ū ≤ ū_L.",
        "",
        *_link(figure),
    ]
    return lines + amplitude_errors(rec)


def fifth_order_springs(recs: list[AmplitudeRecord], figure: str) -> list[str]:
    lines = [
        "## Fig. 14 — subcritical LCO amplitudes for three fifth-order springs",
        "",
        "Baseline β3 = −3, β5 = 20 and our two further choices β3 = −3, β5 = 15 and β3 = −3, β5 = 30 "
        "(the paper does not list its values). Since the model is linear apart from the spring, "
        "α → sα maps (β3, β5) to (s²β3, s⁴β5): only κ = β5/β3² shapes the branches, so e.g. "
        "(−2, 10) and (−4, 40) (both κ = 2.5) would give the same curves up to an amplitude scale. "
        "κ = 1.67, 2.22, 3.33 give minimum secant stiffness f_α/α = 0.85, 0.8875, 0.925 (more to less "
        "softening). FOM against the 3-mode ROM (2 structural + "
        "Wagner −0.03178), K = 5, p = 3; branches as in Fig. 13.",
        "",
        *_link(figure),
    ]
    for rec in recs:
        lines += [f"**{rec.configuration}**", "", *amplitude_errors(rec)]
    return lines


def timings(rec: TimingRecord) -> list[str]:
    lines = ["## Timings (time.perf_counter, wall clock)", ""]
    lines += [f"Whole run: **{rec.total:.1f} s** ({'--quick' if rec.quick else 'full'}; {rec.threads} "
              "threads; sweeps run in parallel over ū inside the library).", ""]
    lines += ["Totals (sweep times include the bisections of the unstable branches and, for Figs. 12–14, "
              "three stable sweeps from different α(0)). On average a ROM call took "
              + " and ".join(f"{r:.1f}×" for r in rec.rom_over_fom)
              + " the time of the corresponding full-order call (time histories, sweeps): the built-in FOM "
              "has only n = 10 states with a cheap linear-plus-quintic residual, while a ROM evaluates "
              "hundreds of monomials and takes more RK45 steps at the same tolerances; the ROM pays off "
              "only for a large FOM.", ""]
    lines += table(["category", "model", "calls", "total (s)", "mean per call (s)"],
                   [[g.kind, g.model, g.calls, g.total, g.mean] for g in rec.groups])
    lines += table(["what", "model", "wall time (s)"], [[t.what, t.model, float(t.seconds)] for t in rec.timings])
    lines += ["ROM builds:", ""]
    lines += table(["configuration", "modes", "p", "method", "build (ms)"],
                   [[b.configuration, b.modes, b.p, b.method, b.seconds * 1e3] for b in rec.builds])
    return lines
