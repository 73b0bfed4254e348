"""Figures of Gai & Timme (2016) from lcorom results (optional: needs matplotlib).

Every function returns a :class:`matplotlib.figure.Figure`; nothing is shown or saved. The
figures are made with ``matplotlib.pyplot``, so they display in notebooks; choose the backend
before calling (``matplotlib.use("Agg")`` for files only) and close them when done.

Units follow the paper: nondimensional time τ, reduced velocity ū (or ū/ū_L), plunge ξ
(semi-chords) and pitch α in degrees (the API's radians are converted here).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = [
    "amplitude_diagram",
    "eigenvalue_traces",
    "flutter_boundary",
    "orbit_branches",
    "spring",
    "term_counts",
    "time_histories",
]

_TAU = r"nondimensional time $\tau$"
_PLUNGE = r"plunge $\xi$"
_PITCH = r"pitch $\alpha$ (deg)"
# Reference first (black), then one colour and line style per reduced model.
_COLOURS = ["k", "tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown"]
_DASHES = ["-", "--", "-.", ":", (0, (5, 2, 1, 2)), (0, (3, 1)), (0, (1, 1))]
_MARKERS = [None, "o", "s", "^", "D", "v", "P"]


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "lcorom.plot needs matplotlib: pip install 'lcorom[plot]' (or matplotlib)"
        ) from e
    return plt


def _style(i: int) -> dict[str, Any]:
    return dict(
        color=_COLOURS[i % len(_COLOURS)],
        linestyle=_DASHES[i % len(_DASHES)],
        linewidth=1.6 if i == 0 else 1.2,
    )


def term_counts(ms: Iterable[int] = range(1, 9)):
    """Fig. 1: number of terms of the multilinear functions B–E (derivative order K = 2..5)
    against the number of modes m, computed directly, (2m)^K, and exploiting symmetry,
    C(2m + K − 1, K) (Table 1 of the paper; log scale)."""
    plt = _pyplot()
    ms = np.asarray(list(ms), dtype=int)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True, constrained_layout=True)
    names = {2: r"$\mathcal{B}$", 3: r"$\mathcal{C}$", 4: r"$\mathcal{D}$", 5: r"$\mathcal{E}$"}
    for ax, title, count in (
        (axes[0], "(a) direct", lambda m, k: (2 * m) ** k),
        (axes[1], "(b) exploiting symmetry", lambda m, k: math.comb(2 * m + k - 1, k)),
    ):
        for i, (k, name) in enumerate(names.items()):
            ax.semilogy(
                ms,
                [count(int(m), k) for m in ms],
                marker=_MARKERS[i + 1],
                color=_COLOURS[i + 1],
                label=f"{name} (K = {k})",
            )
        ax.set_xlabel("number of modes $m$")
        ax.set_title(title)
        ax.set_xticks(ms)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[0].set_ylabel("number of terms")
    return fig


def spring(models: Mapping[str, Any], alpha_max_deg: float = 30.0):
    """Fig. 3: the pitch spring f_α = α + β₃α³ + β₅α⁵ of each model against α (both in
    degrees, so the linear spring is the diagonal), with the linear spring for comparison."""
    plt = _pyplot()
    alpha = np.radians(np.linspace(-alpha_max_deg, alpha_max_deg, 401))
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    ax.plot(np.degrees(alpha), np.degrees(alpha), **_style(0), label=r"linear, $f_\alpha = \alpha$")
    for i, (label, model) in enumerate(models.items(), start=1):
        f = np.asarray(model.spring(alpha))
        ax.plot(np.degrees(alpha), np.degrees(f), **_style(i), label=label)
    ax.set_xlabel(r"pitch $\alpha$ (deg)")
    ax.set_ylabel(r"spring $f_\alpha$ (deg)")
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.axvline(0.0, color="0.6", linewidth=0.6)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def _structural_columns(tr: np.ndarray) -> list[int]:
    """Columns of a trace that are complex somewhere, one member of each conjugate pair (a
    pair that splits into two real eigenvalues keeps both members, which then differ)."""
    complex_cols = [j for j in range(tr.shape[1]) if np.max(np.abs(tr[:, j].imag)) > 1e-9]
    keep: list[int] = []
    for j in complex_cols:
        partner = [k for k in keep if np.max(np.abs(tr[:, j] - np.conj(tr[:, k]))) < 1e-9]
        if not partner:
            keep.append(j)
    return keep


def eigenvalue_traces(model, us, flutter_speed: float | None = None, structural_only: bool = True,
                      trace=None):
    """Fig. 4: real and imaginary parts of the eigenvalues of A(ū) along `us`, traced as
    continuous branches (`model.trace_eigenvalues`; use a fine grid so the tracer follows
    the branches through their near-crossing). By default only the branches of the two
    structural modes are drawn, named after the state (plunge ξ or pitch α) that dominates
    their eigenvector at the first ū; `flutter_speed` adds a marker line. `trace` is
    ``model.trace_eigenvalues(us)`` if already computed."""
    plt = _pyplot()
    us = np.asarray(us, dtype=float)
    tr = np.asarray(model.trace_eigenvalues(us) if trace is None else trace)
    if structural_only:
        cols = _structural_columns(tr)
    else:
        cols = [j for j in range(tr.shape[1]) if np.mean(tr[:, j].imag) >= -1e-12]
    # Name each branch by its dominant structural state at us[0].
    eig = model.eigen(float(us[0]))
    names = {}
    for j in cols:
        k = int(np.argmin(np.abs(eig.values - tr[0, j])))
        phi = eig.right[:, k]
        if abs(tr[0, j].imag) < 1e-9:
            names[j] = f"real branch ({tr[0, j].real:.4g} at ū = {us[0]:.3g})"
        else:
            names[j] = "plunge mode" if abs(phi[0]) > abs(phi[1]) else "pitch mode"
    seen: dict[str, int] = {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for i, j in enumerate(cols, start=1):
        name = names[j]
        seen[name] = seen.get(name, 0) + 1
        values = tr[:, j]
        if seen[name] > 1:
            # The other member of a pair that splits into two real eigenvalues: drawn only
            # where it differs from its partner.
            label = f"{name}, second real eigenvalue"
            partner = cols[[names[c] for c in cols].index(name)]
            same = np.abs(values - np.conj(tr[:, partner])) < 1e-9
        else:
            label = name
            same = np.zeros(us.size, dtype=bool)
        re, im = values.real.copy(), np.abs(values.imag)
        re[same] = im[same] = np.nan
        st = dict(color=_COLOURS[i % len(_COLOURS)], linestyle=_DASHES[(i - 1) % 2], linewidth=1.4)
        axes[0].plot(us, re, **st, label=label)
        axes[1].plot(us, im, **st, label=label)
    axes[0].axhline(0.0, color="0.5", linewidth=0.8)
    axes[0].set_ylabel(r"real part Re $\lambda$")
    axes[0].set_title("(a) real part")
    axes[1].set_ylabel(r"imaginary part |Im $\lambda$|")
    axes[1].set_title("(b) imaginary part")
    for ax in axes:
        if flutter_speed is not None:
            ax.axvline(flutter_speed, color="0.4", linestyle=":", linewidth=1.0,
                       label=rf"flutter $\bar u_L$ = {flutter_speed:.4f}")
        ax.set_xlabel(r"reduced velocity $\bar u$")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    return fig


def _on_grid(t: np.ndarray, sol_t: np.ndarray, y: np.ndarray) -> np.ndarray:
    if sol_t.shape == t.shape and np.allclose(sol_t, t):
        return y
    return np.interp(t, sol_t, y, left=np.nan, right=np.nan)


def time_histories(t, curves: Mapping[str, Any], title: str | None = None, zoom: float | None = None):
    """Figs. 5, 6, 10, 11: plunge ξ(τ) and pitch α(τ) (deg) of several solutions, one line
    per label; the first entry is taken as the reference (solid black). `t` is the time
    grid to draw on: pass a part of the solutions' grid to show a window (a solution on
    another grid is interpolated onto `t`). `zoom` adds a column of panels showing
    τ ∈ [t[0], t[0] + zoom], the transient."""
    plt = _pyplot()
    t = np.asarray(t, dtype=float)
    if zoom:
        fig, grid = plt.subplots(2, 2, figsize=(13, 6.5), sharex="col", constrained_layout=True,
                                 gridspec_kw=dict(width_ratios=[2.3, 1.0]))
        columns = [(grid[:, 0], t), (grid[:, 1], t[t <= t[0] + zoom])]
    else:
        fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
        columns = [(axes, t)]
    for c, (axes, tc) in enumerate(columns):
        for i, (label, sol) in enumerate(curves.items()):
            st = _style(i)
            axes[0].plot(tc, _on_grid(tc, sol.t, sol.xi), **st, label=label)
            axes[1].plot(tc, np.degrees(_on_grid(tc, sol.t, sol.alpha)), **st, label=label)
        zoomed = " (transient)" if c == 1 else ""
        axes[0].set_ylabel(_PLUNGE)
        axes[0].set_title("(a) plunge response" + zoomed)
        axes[1].set_ylabel(_PITCH)
        axes[1].set_title("(b) pitch response" + zoomed)
        axes[1].set_xlabel(_TAU)
        axes[1].set_xlim(tc[0], tc[-1])
        for ax in axes:
            ax.grid(True, alpha=0.3)
    handles, labels = columns[0][0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize="small", ncol=min(len(curves), 5))
    if title:
        fig.suptitle(title)
    return fig


def _branch_values(branch, which: str, show_zero: bool, stable: bool) -> np.ndarray:
    v = np.array(getattr(branch, which), dtype=float)
    if which == "pitch":
        v = np.degrees(v)
    v[~np.isfinite(v)] = np.nan  # diverged (inf) or no unstable branch (NaN): a gap
    if stable and not show_zero:
        v[v <= 0.0] = np.nan
    return v


def _isolated(ax, x: np.ndarray, v: np.ndarray, st: Mapping[str, Any]) -> None:
    """Marks points without finite neighbours, which a line without markers would hide."""
    if st.get("marker") is not None:
        return
    ok = np.isfinite(v)
    prev = np.concatenate([[False], ok[:-1]])
    nxt = np.concatenate([ok[1:], [False]])
    lone = ok & ~prev & ~nxt
    if lone.any():
        ax.plot(x[lone], v[lone], linestyle="none", marker="o", markersize=3.5,
                color=st.get("color"))


def amplitude_diagram(
    branches: Mapping[str, tuple[Any, Any]],
    flutter_speed: float | None = None,
    show_zero: bool = True,
    styles: Mapping[str, Mapping[str, Any]] | None = None,
    title: str | None = None,
):
    """Figs. 7–9 and 12–14: LCO amplitude in plunge ξ and pitch α (deg) against ū, or against
    ū/ū_L when `flutter_speed` ū_L is given. `branches` maps each model's label to
    (stable Branch, unstable Branch or None); the stable branch is drawn solid and the
    unstable one (critical initial plunge and pitch) dashed in the same colour. Diverged
    points are gaps; decayed points (amplitude 0) are drawn at zero unless `show_zero` is
    False. The first entry is the reference (black, no markers); `styles` overrides the
    matplotlib keywords per label (e.g. colour per configuration, markers per model)."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    styles = dict(styles or {})
    scale = 1.0 if flutter_speed is None else 1.0 / flutter_speed
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.6), constrained_layout=True)
    any_unstable = False
    for i, (label, (stable, unstable)) in enumerate(branches.items()):
        st: dict[str, Any] = dict(
            color=_COLOURS[i % len(_COLOURS)],
            linewidth=1.8 if i == 0 else 1.2,
            marker=_MARKERS[i % len(_MARKERS)],
            markersize=4,
            markerfacecolor="none",
        )
        st.update(styles.get(label, {}))
        for ax, which in zip(axes, ("plunge", "pitch")):
            x = np.asarray(stable.u) * scale
            v = _branch_values(stable, which, show_zero, True)
            ax.plot(x, v, linestyle="-", label=label, **st)
            _isolated(ax, x, v, st)
            if unstable is not None:
                any_unstable = True
                x = np.asarray(unstable.u) * scale
                v = _branch_values(unstable, which, show_zero, False)
                ax.plot(x, v, linestyle="--", **st)
                _isolated(ax, x, v, st)
    xs = np.concatenate([np.asarray(b.u, dtype=float) for pair in branches.values() for b in pair
                         if b is not None]) * scale
    xlabel = r"reduced velocity $\bar u$" if flutter_speed is None else r"$\bar u / \bar u_L$"
    axes[0].set_ylabel(r"plunge amplitude $\xi$")
    axes[0].set_title("(a) plunge amplitude")
    axes[1].set_ylabel(r"pitch amplitude $\alpha$ (deg)")
    axes[1].set_title("(b) pitch amplitude")
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.set_ylim(bottom=0.0)
        if xs.size:
            pad = 0.02 * (xs.max() - xs.min())
            ax.set_xlim(xs.min() - pad, xs.max() + pad)
        ax.grid(True, alpha=0.3)
        if flutter_speed is not None:
            ax.axvline(1.0, color="0.5", linestyle=":", linewidth=0.9)
    handles, labels = axes[1].get_legend_handles_labels()
    if len(labels) > 5:  # many models: one legend below both panels
        fig.legend(handles, labels, loc="outside lower center", fontsize="small", ncol=4)
    else:
        axes[1].legend(handles, labels, loc="upper left", fontsize="small")
    if any_unstable:
        kinds = [Line2D([], [], color="0.3", linestyle="-", label="stable branch (LCO amplitude)"),
                 Line2D([], [], color="0.3", linestyle="--",
                        label="unstable branch (critical initial value)")]
        axes[0].legend(handles=kinds, loc="upper left", fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def _segments(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """Runs [i, j] of equal stability, each sharing its end point with the next run."""
    runs, start = [], 0
    for k in range(1, len(stable) + 1):
        if k == len(stable) or stable[k] != stable[start]:
            runs.append((start, min(k, len(stable) - 1), bool(stable[start])))
            start = k
    return runs


def orbit_branches(
    branches: Mapping[str, Any] | Any,
    state: str | None = None,
    flutter_speed: float | None = None,
    ax=None,
    title: str | None = None,
):
    """Amplitude of `state` along branches of periodic orbits (from ``continue_orbits``)
    against ū, or ū/ū_L when `flutter_speed` is given: stable orbits solid, unstable dashed,
    folds of cycles marked (x), period doublings (s) and Neimark–Sacker points (d), and the
    Hopf point (o) on the axis. `branches` is one OrbitBranch or a mapping label → branch;
    `state` defaults to each branch's own (``branch.state``). A pitch ("alpha") is drawn in
    degrees. Draws into `ax` when given."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    if not isinstance(branches, Mapping):
        branches = {"": branches}
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    else:
        fig = ax.figure
    scale = 1.0 if flutter_speed is None else 1.0 / flutter_speed
    markers = {"fold": "x", "period_doubling": "s", "neimark_sacker": "d", "branch_point": "+"}
    name = None
    labelled = []
    for i, (label, br) in enumerate(branches.items()):
        name = state or br.state
        conv = np.degrees if name == "alpha" else (lambda v: v)
        colour = _COLOURS[i % len(_COLOURS)]
        u = np.asarray(br.u) * scale
        a = conv(np.asarray(br.amplitude(name)))
        hu = br.hopf[0] * scale
        u = np.concatenate([[hu], u])
        a = np.concatenate([[0.0], a])
        stable = np.concatenate([[bool(br.stable[0])], np.asarray(br.stable, dtype=bool)])
        for s, e, st in _segments(stable):
            ax.plot(u[s:e + 1], a[s:e + 1], color=colour, linestyle="-" if st else "--",
                    linewidth=1.6)
        if label:
            labelled.append(Line2D([], [], color=colour, linestyle="-", label=label))
        ax.plot([hu], [0.0], marker="o", color=colour, linestyle="none", markersize=4)
        for b in br.bifurcations:
            ax.plot([b["u"] * scale], [conv(b["amplitude"][name])], linestyle="none",
                    marker=markers.get(b["kind"], "*"), color=colour, markersize=8,
                    markeredgewidth=1.6)
    ax.set_xlabel(r"reduced velocity $\bar u$" if flutter_speed is None else r"$\bar u / \bar u_L$")
    ax.set_ylabel(_PITCH.replace("pitch", "pitch amplitude") if name == "alpha"
                  else f"amplitude of {name}")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    kinds = [Line2D([], [], color="0.3", linestyle="-", label="stable"),
             Line2D([], [], color="0.3", linestyle="--", label="unstable"),
             Line2D([], [], color="0.3", marker="x", linestyle="none", label="fold")]
    ax.legend(handles=labelled + kinds, loc="upper left", fontsize="small")
    if title:
        ax.set_title(title)
    return fig


_CRITICALITY = {"supercritical": "tab:blue", "subcritical": "tab:red", "degenerate": "0.4"}


def flutter_boundary(boundary, ax=None, title: str | None = None, u_label: str | None = None):
    """The flutter boundary ū(p) of ``lcorom.flutter_boundary``: p across, ū up, each
    segment coloured by the criticality of its points (supercritical blue, subcritical
    red, degenerate grey), Bautin points (o) and folds in p (x) marked. Draws into `ax`
    when given."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    else:
        fig = ax.figure
    p, u, crit = np.asarray(boundary.p), np.asarray(boundary.u), list(boundary.criticality)
    for k in range(len(p) - 1):
        # A segment takes the criticality of its end away from a degenerate point.
        c = crit[k] if crit[k] != "degenerate" else crit[k + 1]
        ax.plot(p[k:k + 2], u[k:k + 2], color=_CRITICALITY[c], linewidth=1.8)
    for sp in boundary.special_points:
        ax.plot([sp["p"]], [sp["u"]], linestyle="none", color="k", markersize=7,
                marker="o" if sp["kind"] == "bautin" else "x", markerfacecolor="none",
                markeredgewidth=1.5)
    ax.set_xlabel(boundary.parameter)
    ax.set_ylabel(u_label or r"flutter speed $\bar u_F$")
    ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color=c, label=k) for k, c in _CRITICALITY.items() if k in crit]
    handles += [Line2D([], [], color="k", marker="o", markerfacecolor="none", linestyle="none",
                       label="Bautin point"),
                Line2D([], [], color="k", marker="x", linestyle="none", label="fold in p")]
    ax.legend(handles=handles, fontsize="small")
    if title:
        ax.set_title(title)
    return fig
