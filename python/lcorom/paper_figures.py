"""Figures of ``lcorom paper`` drawn from result records (``paper_compute``) with lcorom.plot."""

from __future__ import annotations

import numpy as np

from . import plot
from .paper_compute import SubcriticalOrbitsRecord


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
