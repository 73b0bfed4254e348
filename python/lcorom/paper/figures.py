"""Figures of ``lcorom paper`` drawn from result records (``lcorom.paper.computations``) with lcorom.plot.
Each function returns a matplotlib figure; saving is the caller's."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import plot
from .cases import FOM
from .computations import AmplitudeRecord, Beta3Record, EigenTraceRecord, SubcriticalOrbitsRecord, TransientRecord


def term_counts():
    """Fig. 1: Table 1's direct and symmetric term counts for m = 1 … 8 modes."""
    return plot.term_counts(range(1, 9))


def spring(models: dict[str, Any]):
    """Fig. 3: the torsional spring f_α of each labelled model."""
    return plot.spring(models)


def eigenvalue_traces(rec: EigenTraceRecord, model: Any, u_flutter: float):
    """Fig. 4: the traced structural eigenvalue branches of `rec` (branches named from `model`)."""
    return plot.eigenvalue_traces(model, rec.us, flutter_speed=u_flutter, trace=rec.trace)


def transient(rec: TransientRecord, plot_window: float, zoom: float):
    """Figs. 5, 6, 10, 11: time histories of every model over τ ∈ [0, plot_window]."""
    window = rec.t_eval[rec.t_eval <= min(plot_window, rec.t_end)]
    return plot.time_histories(window, {m.label: m.solution for m in rec.models},
                               title=f"Fig. {rec.fig_no}: {rec.title}", zoom=zoom)


def supercritical_amplitudes(rec: AmplitudeRecord):
    """Figs. 7–8: stable LCO amplitudes against ū/ū_L."""
    return plot.amplitude_diagram(rec.branches, flutter_speed=rec.u_flutter,
                                  title=f"Fig. {rec.fig_no}: supercritical LCO amplitude, p = {rec.p}")


def subcritical_amplitudes(rec: AmplitudeRecord):
    """Figs. 12–13: stable and unstable branches against ū/ū_L."""
    return plot.amplitude_diagram(rec.branches, flutter_speed=rec.u_flutter, show_zero=False,
                                  title=f"Fig. {rec.fig_no}: subcritical LCO amplitude, p = {rec.p}")


def _model_style(label: str, colour: str) -> dict[str, Any]:
    return dict(color=colour, marker=None if label == FOM else "o", linewidth=1.6 if label == FOM else 0.9)


def beta3_study(rec: Beta3Record):
    """Fig. 9: LCO amplitude (β3 > 0) and onset α(0) (β3 < 0), a colour per β3."""
    cmap = ["tab:blue", "tab:green", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:olive"]
    branches, styles = {}, {}
    for i, e in enumerate(rec.entries):
        for b in (e.fom, e.rom):
            lab = f"β3 = {e.beta3:g}, {b.label}"
            branches[lab] = (b.stable, b.unstable)
            styles[lab] = _model_style(b.label, cmap[i])
    return plot.amplitude_diagram(branches, flutter_speed=rec.u_flutter, styles=styles,
                                  title="Fig. 9: LCO amplitude (β3 > 0) and onset α(0) (β3 < 0)")


def fifth_order_springs(recs: list[AmplitudeRecord]):
    """Fig. 14: the branches of each spring configuration in one colour."""
    colours = ["tab:blue", "tab:red", "tab:green"]
    branches, styles = {}, {}
    for i, rec in enumerate(recs):
        for b in rec.pairs:
            lab = f"{rec.configuration}, {b.label}"
            branches[lab] = (b.stable, b.unstable)
            styles[lab] = _model_style(b.label, colours[i])
    return plot.amplitude_diagram(branches, flutter_speed=recs[0].u_flutter, show_zero=False, styles=styles,
                                  title="Fig. 14: subcritical LCO amplitude, three fifth-order springs")


def subcritical_orbits(rec: SubcriticalOrbitsRecord):
    """Fig. 15: continued LCO branches (stable solid, unstable dashed, folds x), the normal
    form's cubic and quintic amplitudes, and the critical initial pitch, against ū/ū_L."""
    ul = rec.u_flutter
    fig = plot.orbit_branches({m.label: m.branch for m in rec.models}, state="alpha", flutter_speed=ul,
                              title="Fig. 15: subcritical LCO branches (β3 = −3, β5 = 20)")
    ax = fig.axes[0]
    x = rec.nf_u / ul
    ax.plot(x, np.degrees(rec.nf_cubic), color="0.5", linestyle=":", linewidth=1.2, label="normal form, cubic")
    ax.plot(x, np.degrees(rec.nf_quintic[:, 0]), color="k", linestyle="-.", linewidth=1.0,
            label="normal form, quintic")
    ax.plot(x, np.degrees(rec.nf_quintic[:, 1]), color="k", linestyle="-.", linewidth=1.0)
    styles = (dict(marker="s", color="tab:green", markersize=5),
              dict(marker="o", markerfacecolor="none", color="tab:purple", markersize=8))
    for (label, b), st in zip(rec.critical_pitch.items(), styles):
        ax.plot(np.asarray(b.u) / ul, np.degrees(np.asarray(b.pitch, dtype=float)), linestyle="none", **st,
                label=f"critical α(0), {label}")
    top = max(float(np.nanmax(np.degrees(m.pitch()))) for m in rec.models)
    ax.set_ylim(0.0, 1.15 * top)
    old = ax.get_legend()
    kept = list(getattr(old, "legend_handles", None) or getattr(old, "legendHandles", [])) if old else []
    ax.legend(handles=kept + ax.get_legend_handles_labels()[0], fontsize=7, loc="upper left")
    return fig
