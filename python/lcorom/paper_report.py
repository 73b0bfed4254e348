"""Report writing of ``lcorom paper``: result records (``paper_compute``) → Markdown lines."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .paper_compute import FdBuildRecord, FlutterRecord, SubcriticalOrbitsRecord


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
         "max |Δα| (deg)", "max |Δξ|", "max |Δy| / max |y|", "pitch amp. diff %"],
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

