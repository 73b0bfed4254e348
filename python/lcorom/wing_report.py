"""Report on the Goland wing: convergence with the number of elements, root locus through
flutter, LCO branches of a reduced model with a nonlinear root spring, and cost.

``compute(out, quick)`` writes ``report.md`` and the figures ``wing_convergence.png``,
``wing_root_locus.png`` and ``wing_lco_branches.png`` into `out` and returns the numbers as
a :class:`WingResults`; ``run`` is the command-line entry,
``python -m lcorom wing --out DIR [--quick]``. Units are SI: U in m/s, frequencies in
rad/s, time in s, twist in rad (degrees in the figures).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

import lcorom

from .plot import _pyplot, _style

__all__ = ["GOLAND", "EXACT_FREQUENCIES", "ROOT_SPRING", "WingResults", "compute", "run"]

# Goland (1945): flutter speed (m/s) and frequency (rad/s) of the clamped wing at sea level.
GOLAND = (137.2, 70.7)
# Exact coupled cantilever frequencies (rad/s) of the Goland wing in vacuo, from the 6×6
# transfer matrix of the bending–torsion equations (python/tests/wing_reference.py).
EXACT_FREQUENCIES = (48.152255, 95.702580, 243.734523)
# Jones's two-term C(k) against Theodorsen's exact one on the same discretisation (N = 16,
# frequency-domain p-k solution, python/tests/wing_reference.py, BENCHMARKS.md): U_F is
# raised by this fraction and ω_F lowered by the second.
JONES_VS_THEODORSEN = (0.0028, 0.0096)
# The wing of the LCO sections: root torsion spring (N·m/rad, about twice GJ/L) and
# stiffness-proportional damping (s), sub- and supercritical spring polynomials.
ROOT_SPRING = dict(root_stiffness=3e5, damping_stiffness=1e-4)
SPRINGS = {"supercritical": (100.0, 0.0), "subcritical": (-100.0, 1e4)}


@dataclass
class WingResults:
    """The numbers of one report run."""

    ns: list[int]
    frequencies: list[list[float]]
    flutter: list[tuple[float, float]]
    extrapolated: tuple[float, float]
    discretisation_error: float
    locus_n: int
    locus_u: np.ndarray
    locus: np.ndarray
    locus_fallbacks: int
    lco_n: int
    lco_flutter: float
    branches: dict[str, tuple[np.ndarray, np.ndarray]]
    costs: dict[str, float]
    # Each branch point's status ("settled", "decayed", "unsettled", ...).
    branch_status: dict[str, list[str]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def _twist_state(wing: lcorom.Wing, theta: float) -> np.ndarray:
    """A rigid twist θ of the whole wing (root included), at rest."""
    w0 = np.zeros(wing.n)
    for i, name in enumerate(wing.strain_names):
        if name.startswith("theta"):
            w0[i] = theta
    return w0


def _neighbours(wing: lcorom.Wing, u: float, critical: complex, k: int = 2) -> list[complex]:
    """The `k` complex eigenvalues nearest the critical one at `u` (dense: small N)."""
    values = np.asarray(wing.eigen(u).values)
    values = values[(values.imag > 0) & (np.abs(values - critical) > 1e-6 * abs(critical))]
    return [complex(v) for v in values[np.argsort(np.abs(values - critical))][:k]]


def convergence(ns: list[int]) -> tuple[list[list[float]], list[tuple[float, float]]]:
    """In-vacuo frequencies (3 lowest) and the time-domain flutter point of the clamped
    wing for each N."""
    freqs, flutter = [], []
    for n in ns:
        w = lcorom.Wing(n_elements=n)
        freqs.append([float(x) for x in w.natural_frequencies(3)])
        f = w.flutter(125.0, 155.0)
        flutter.append((f.u, f.frequency))
    return freqs, flutter


def root_locus(n: int, us: np.ndarray, sigma: complex, k: int = 6) -> tuple[np.ndarray, int]:
    """Eigenvalues (len(us), k) of the clamped wing nearest `sigma` at each U, each row
    sorted by imaginary part: ``wing.eigen(u, k, sigma)`` (shift-invert), or where that
    fails the k nearest of the dense spectrum; also returns the number of such fallbacks."""
    w = lcorom.Wing(n_elements=n)
    rows, fallbacks = [], 0
    for u in us:
        try:
            v = np.asarray(w.eigen(float(u), k=k, sigma=sigma).values)
        except RuntimeError:
            fallbacks += 1
            v = np.asarray(w.eigen(float(u)).values)
            v = v[np.argsort(np.abs(v - sigma))][:k]
        rows.append(v[np.argsort(v.imag)])
    return np.array(rows), fallbacks


def lco_branches(n: int, ratios: np.ndarray, t_end: float) -> tuple[float, dict, dict, dict]:
    """Tip-twist LCO amplitudes of three-mode ROMs (critical + its two nearest complex
    neighbours, K = 5, p = 3, analytic) of the root-spring wing, built at its flutter speed,
    along U/U_F = `ratios` from a 0.3 rad rigid twist, and each point's status; plus the
    cost of one ROM and one full-order LCO run (RK45) at 1.05 U_F."""
    lin = lcorom.Wing(n_elements=n, **ROOT_SPRING)
    f = lin.flutter(40.0, 200.0)
    modes = ["critical", *_neighbours(lin, f.u, f.eigenvalue)]
    branches, status, costs = {}, {}, {}
    for name, (b3, b5) in SPRINGS.items():
        w = lcorom.Wing(n_elements=n, beta3=b3, beta5=b5, **ROOT_SPRING)
        t0 = time.perf_counter()
        rom = lcorom.Rom.build(w, f.u, modes, order=5, param_order=3)
        costs[f"build {name}"] = time.perf_counter() - t0
        br = lcorom.stable_branch(
            rom, ratios * f.u, w0=_twist_state(w, 0.3), t_end=t_end, dt=0.0025, states=["tip_twist"]
        )
        branches[name] = (np.asarray(ratios), np.asarray(br.amplitude("tip_twist")))
        status[name] = list(br.status)
        if name == "supercritical":
            w0 = _twist_state(w, 0.02)
            t0 = time.perf_counter()
            rom.simulate(1.05 * f.u, t_end, w0=w0, t_eval=np.linspace(0.0, t_end, 4001))
            costs["ROM LCO run"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            try:
                w.simulate(1.05 * f.u, t_end, w0=w0, t_eval=np.linspace(0.0, t_end, 4001))
                costs["full-order LCO run"] = time.perf_counter() - t0
            except lcorom.IntegrationError:
                # RK45 on the stiff full model (‖A‖ ∝ N⁴) can reach its step limit.
                costs["full-order LCO run"] = math.nan
    return f.u, branches, status, costs


def _figures(r: WingResults, out: str) -> list[str]:
    plt = _pyplot()
    files = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    ns = np.array(r.ns, dtype=float)
    for j, exact in enumerate(EXACT_FREQUENCIES):
        err = [abs(fr[j] - exact) / exact for fr in r.frequencies]
        axes[0].loglog(ns, err, marker="o", **_style(j), label=f"ω{j + 1} (exact {exact:.3f} rad/s)")
    axes[0].set_xlabel("elements N")
    axes[0].set_ylabel("relative error of the in-vacuo frequency")
    axes[0].set_title("(a) in-vacuo frequencies")
    axes[0].legend(fontsize="small")
    uf = [f[0] for f in r.flutter]
    axes[1].plot(ns, uf, marker="o", **_style(0), label="time domain (Jones's C(k))")
    axes[1].axhline(r.extrapolated[0], color="tab:red", linestyle="--",
                    label=f"extrapolated {r.extrapolated[0]:.2f} m/s")
    axes[1].axhline(GOLAND[0], color="tab:blue", linestyle=":", label=f"Goland {GOLAND[0]} m/s")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("elements N")
    axes[1].set_ylabel("flutter speed U_F (m/s)")
    axes[1].set_title("(b) flutter speed")
    axes[1].legend(fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    files.append(_save(fig, out, "wing_convergence.png"))

    fig, ax = plt.subplots(figsize=(6.5, 4.8), constrained_layout=True)
    sc = None
    for j in range(r.locus.shape[1]):
        sc = ax.scatter(r.locus[:, j].real, r.locus[:, j].imag, c=r.locus_u, s=12, cmap="viridis")
    ax.axvline(0.0, color="0.5", linewidth=0.8)
    ax.set_xlabel(r"Re $\lambda$ (1/s)")
    ax.set_ylabel(r"Im $\lambda$ (rad/s)")
    ax.set_title(f"root locus, clamped wing, N = {r.locus_n}")
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="U (m/s)")
    ax.grid(True, alpha=0.3)
    files.append(_save(fig, out, "wing_root_locus.png"))

    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    for i, (name, (ratios, amp)) in enumerate(r.branches.items()):
        ax.plot(ratios, np.degrees(amp), marker="o", **_style(i + 1), label=name)
    ax.axvline(1.0, color="0.4", linestyle=":", label=f"U_F = {r.lco_flutter:.2f} m/s")
    ax.set_xlabel("U / U_F")
    ax.set_ylabel("tip twist amplitude (deg)")
    ax.set_title(f"stable LCO branches, three-mode ROM, N = {r.lco_n}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    files.append(_save(fig, out, "wing_lco_branches.png"))
    return files


def _save(fig, out: str, name: str) -> str:
    path = os.path.join(out, name)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _report(r: WingResults) -> str:
    lines = ["# Goland wing", ""]
    lines += [
        "Clamped Goland wing at sea level (`lcorom.Wing`, Euler–Bernoulli bending and linear torsion "
        "elements, strip theory with Jones's Wagner function), N elements, n = 12N + 2 states.",
        "",
        "## Convergence with N",
        "",
        "| N | n | ω₁ | ω₂ | ω₃ | U_F (m/s) | ω_F (rad/s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, fr, (u, om) in zip(r.ns, r.frequencies, r.flutter):
        lines.append(f"| {n} | {12 * n + 2} | {fr[0]:.5f} | {fr[1]:.5f} | {fr[2]:.4f} | {u:.4f} | {om:.4f} |")
    lines += [
        f"| exact | | {EXACT_FREQUENCIES[0]} | {EXACT_FREQUENCIES[1]} | {EXACT_FREQUENCIES[2]} | | |",
        "",
        "The frequencies converge as O(h²) (the linear torsion elements set the rate). The flutter "
        f"point extrapolated from the two finest N assuming O(h²) (U_N + (U_N − U_N/2)/3) is "
        f"U_F = {r.extrapolated[0]:.3f} m/s, ω_F = {r.extrapolated[1]:.3f} rad/s; the finest N differs "
        f"from it by {r.discretisation_error:.2f} m/s (the discretisation error of that N). "
        f"Goland's published values: {GOLAND[0]} m/s, {GOLAND[1]} rad/s. Jones's two-term C(k) raises U_F "
        f"by {100 * JONES_VS_THEODORSEN[0]:.2f} % and lowers ω_F by {100 * JONES_VS_THEODORSEN[1]:.2f} % "
        "against Theodorsen's exact C(k) on the same discretisation (frequency-domain p-k, N = 16), "
        "which accounts for most of the difference in ω_F from the published value.",
        "",
        "![convergence](wing_convergence.png)",
        "",
        "## Root locus",
        "",
        f"The six eigenvalues of A(U) nearest iω_F (`wing.eigen(u, 6, sigma)`), N = {r.locus_n}, "
        f"U = {r.locus_u[0]:.0f}–{r.locus_u[-1]:.0f} m/s: the torsion branch falls towards the bending "
        "one and crosses the imaginary axis at U_F; the real eigenvalues are the aerodynamic lag states. "
        f"At {r.locus_fallbacks} of the {len(r.locus_u)} speeds the shift-invert solver failed (it could "
        "not pair left and right eigenvectors in the cluster of lag eigenvalues) and the six nearest "
        "eigenvalues of the dense spectrum are shown instead.",
        "",
        "![root locus](wing_root_locus.png)",
        "",
        "## LCO branches of a reduced model",
        "",
        f"Root torsion spring k_θ = {ROOT_SPRING['root_stiffness']:.0e} N·m/rad with k_θ(β₃θ₀³ + β₅θ₀⁵), "
        f"structural damping β = {ROOT_SPRING['damping_stiffness']} s, N = {r.lco_n}: flutter at "
        f"U_F = {r.lco_flutter:.3f} m/s. Three-mode ROM (critical mode and its two nearest complex "
        "neighbours, K = 5, p = 3, analytic forms) built at U_F; stable branch from a 0.3 rad rigid "
        "twist (`lcorom.stable_branch`). Springs: "
        + ", ".join(f"{k} β₃ = {v[0]:g}, β₅ = {v[1]:g}" for k, v in SPRINGS.items())
        + ". The subcritical branch has large cycles below U_F (hysteresis); the supercritical one "
        "grows from zero at U_F. A point marked *unsettled* had not reached its limit cycle by "
        "the end of the run (near U_F the response changes slowly): its value is the last "
        "quarter's half peak-to-peak, not an LCO amplitude. (tests/wing_lco.rs checks the ROM's "
        "amplitudes against the full-order wing by BDF at 1.02 U_F: within 3 %.)",
        "",
        "| U/U_F | " + " | ".join(f"{k} tip twist (rad)" for k in r.branches) + " |",
        "|---|" + "---|" * len(r.branches),
    ]
    names = list(r.branches)
    ratios = r.branches[names[0]][0]
    for i, x in enumerate(ratios):
        cells = []
        for k in names:
            status = r.branch_status.get(k, [])
            mark = f" *{status[i]}*" if i < len(status) and status[i] not in ("settled", "decayed") else ""
            cells.append(f"{r.branches[k][1][i]:.5f}{mark}")
        lines.append(f"| {x:.3f} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "![LCO branches](wing_lco_branches.png)",
        "",
        "## Cost",
        "",
        "| what | time (s) |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.3g} |" for k, v in r.costs.items()]
    ratio = r.costs["full-order LCO run"] / r.costs["ROM LCO run"]
    verdict = (
        f"the ROM is {ratio:.0f}× faster at N = {r.lco_n}"
        if math.isfinite(ratio)
        else f"the full-order RK45 run reached its step limit at N = {r.lco_n}"
    )
    lines += [
        "",
        f"One LCO run at 1.05 U_F (same time span, output grid and tolerances; full order by RK45): "
        f"{verdict}. Cost versus n for large wings (BDF for the full order): "
        "BENCHMARKS.md, \"Wing: cost versus n\".",
        "",
    ]
    return "\n".join(lines)


def compute(out: str, quick: bool = False) -> WingResults:
    """Computes every section, writes the figures and ``report.md`` into `out`."""
    import matplotlib

    matplotlib.use("Agg")
    os.makedirs(out, exist_ok=True)
    ns = [2, 4, 8] if quick else [2, 4, 8, 16]
    freqs, flutter = convergence(ns)
    (u1, o1), (u2, o2) = flutter[-2], flutter[-1]
    extrapolated = (u2 + (u2 - u1) / 3.0, o2 + (o2 - o1) / 3.0)
    locus_n = 8 if quick else 16
    u_f = flutter[-1][0]
    us = np.linspace(0.6 * u_f, 1.15 * u_f, 12 if quick else 30)
    locus, fallbacks = root_locus(locus_n, us, 1j * flutter[-1][1])
    lco_n = 4 if quick else 6
    # Not at U_F itself, where the response decays too slowly to settle.
    ratios = np.array([0.9, 0.95, 0.99, 1.02, 1.05, 1.1]) if quick else np.linspace(0.8625, 1.1625, 13)
    lco_flutter, branches, status, costs = lco_branches(lco_n, ratios, 20.0)
    r = WingResults(
        ns=ns,
        frequencies=freqs,
        flutter=flutter,
        extrapolated=extrapolated,
        discretisation_error=abs(u2 - extrapolated[0]),
        locus_n=locus_n,
        locus_u=us,
        locus=locus,
        locus_fallbacks=fallbacks,
        lco_n=lco_n,
        lco_flutter=lco_flutter,
        branches=branches,
        costs=costs,
        branch_status=status,
    )
    r.files = _figures(r, out)
    path = os.path.join(out, "report.md")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(_report(r))
    r.files.append(path)
    return r


def run(out: str, quick: bool = False) -> int:
    """Command-line entry: writes the report, prints where, returns the exit status."""
    t0 = time.perf_counter()
    r = compute(out, quick)
    print(f"wrote {len(r.files)} files to {out} in {time.perf_counter() - t0:.1f} s")
    return 0 if all(math.isfinite(u) for u, _ in r.flutter) else 1
