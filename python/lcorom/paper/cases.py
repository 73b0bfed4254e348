"""The paper's cases (Gai & Timme 2016, Sect. 4): parameter sets, mode sets, ū grids and the
numerical settings of ``lcorom paper``. Definitions only; no computation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# The paper's mode targets at ū_L (Sect. 4).
CRIT, STRUCT2, GUST, WAGNER = "critical", -0.0438 + 0.0759j, -0.1393, -0.03178
PAPER_CRITICAL_EIGENVALUE = 0.0840j
PAPER_REAL_EIGENVALUES = (-0.1393, -1.802, -0.03178, -0.0455, -0.3)
PAPER_FLUTTER_SPEED = 6.2851  # Lee et al. (1999), quoted by the paper
SUPER = dict(beta3=3.0)
SUB = dict(beta3=-3.0, beta5=20.0)
# Fig. 14: two further fifth-order springs besides the baseline (our choice; the paper does
# not list its values). Scaling α → sα maps (β3, β5) to (s²β3, s⁴β5), and the rest of the
# model is linear, so only κ = β5/β3² shapes the branches (amplitudes scale by 1/s): the
# choices differ in κ (baseline 2.22) and in the spring's minimum secant stiffness
# min f_α/α = 1 − 1/(4κ) (baseline 0.8875): 0.85 and 0.925.
FIG14_EXTRA = (dict(beta3=-3.0, beta5=15.0), dict(beta3=-3.0, beta5=30.0))
SUB_QUICK = (0.86, 0.95, 0.97, 0.99, 1.1, 1.2)  # --quick ū/ū_L points of Figs. 12–14
FIG9_SUPER = (1.0, 2.0, 3.0, 5.0)
FIG9_SOFT = (-1.0, -2.0, -3.0)

MODESETS: dict[str, list[Any]] = {
    "critical": [CRIT],
    "2-mode": [CRIT, STRUCT2],
    "3-mode (+gust)": [CRIT, STRUCT2, GUST],
    "4-mode (+gust, Wagner)": [CRIT, STRUCT2, GUST, WAGNER],
    "3-mode (+Wagner)": [CRIT, STRUCT2, WAGNER],
}
# The subcritical three-mode ROM of Figs. 12–14 (two structural modes and the Wagner mode),
# also the ROM of the periodic-orbit continuation.
SUB_ROM = "3-mode (+Wagner)"
# ū/ū_L range of the periodic-orbit continuation of the subcritical case (Fig. 15).
ORBIT_RANGE = (0.8, 1.2)
FOM = "full order"
TRANSIENT = 200.0  # τ window of the transient error tables


@dataclass
class Config:
    """Numerical settings of one run (full or --quick)."""

    quick: bool
    n_grid: int
    t_end: float
    dt: float = 0.1
    plot_window: float = 1000.0
    zoom: float = 200.0
    fd_all: bool = True
    n_trace: int = 401

    @classmethod
    def make(cls, quick: bool) -> "Config":
        if quick:
            return cls(quick=True, n_grid=5, t_end=1500.0, fd_all=False)
        return cls(quick=False, n_grid=40, t_end=3000.0)

    def grid(self, lo: float, hi: float, quick_points: tuple[float, ...]) -> np.ndarray:
        """ū/ū_L points of a sweep: `n_grid` evenly spaced, or for --quick a few chosen ones."""
        if self.quick:
            return np.asarray(quick_points, dtype=float)
        return np.linspace(lo, hi, self.n_grid)

    @property
    def t_eval(self) -> np.ndarray:
        return np.linspace(0.0, self.t_end, int(round(self.t_end / self.dt)) + 1)


def key(params: dict[str, float]) -> str:
    """Label of a spring configuration, e.g. 'β3 = -3, β5 = 20'."""
    b3, b5 = params.get("beta3", 0.0), params.get("beta5", 0.0)
    return f"β3 = {b3:g}" + (f", β5 = {b5:g}" if b5 else "")


ALL_MODES = ["critical", "2-mode", "3-mode (+gust)", "4-mode (+gust, Wagner)"]


@dataclass(frozen=True)
class FdCase:
    """A ROM of the figures rebuilt with ``method="fd"`` and run on its time-history case:
    initial pitch ('alpha0') or the 1−cos gust ('gust') at ū."""

    params: dict
    modes: str
    p: int
    u: float
    kind: str


def fd_cases() -> list[FdCase]:
    """Every ROM of Figs. 5–8 and 10–13, each with the time-history case of its configuration
    (Figs. 5/6 for β3 = 3 at ū = 6.599, Figs. 10/11 for β3 = −3, β5 = 20 at ū = 6.097)."""
    cases = []
    for params, u in ((SUPER, 6.599), (SUB, 6.097)):
        cases += [FdCase(params, m, 3, u, "alpha0") for m in ("critical", "2-mode")]
        cases += [FdCase(params, m, 3, u, "gust") for m in ALL_MODES[2:]]
        cases += [FdCase(params, m, 1, u, "alpha0") for m in ("critical", "2-mode")]
    cases += [FdCase(SUB, SUB_ROM, 1, 6.097, "alpha0"), FdCase(SUB, SUB_ROM, 3, 6.097, "alpha0")]
    return cases
