"""Computations of ``lcorom paper`` that return result records (numbers only, no Markdown,
no figures): the flutter point and eigenvalues (Sect. 4.1), the finite-difference ROM builds,
and the periodic-orbit continuation of the subcritical case."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import lcorom

from .paper_cases import (
    ORBIT_RANGE,
    PAPER_CRITICAL_EIGENVALUE,
    PAPER_REAL_EIGENVALUES,
    STRUCT2,
)


@dataclass
class EigenMatch:
    """A paper eigenvalue and the nearest eigenvalue of A(ū_L) computed by lcorom."""

    paper: complex
    computed: complex

    @property
    def difference(self) -> float:
        return abs(self.computed - self.paper)


@dataclass
class FlutterRecord:
    """Flutter point of the built-in aerofoil and the spectrum of A(ū_L)."""

    u: float
    frequency: float
    eigenvalue: complex
    eigenvalues: np.ndarray  # all eigenvalues of A(ū_L), by decreasing real part
    matches: list[EigenMatch]

    def match(self, paper: complex) -> EigenMatch:
        return next(m for m in self.matches if m.paper == paper)


def flutter_point(aerofoil: Any | None = None) -> FlutterRecord:
    """Flutter speed, frequency and eigenvalues at ū_L, matched to the paper's values."""
    af = aerofoil if aerofoil is not None else lcorom.Aerofoil()
    fl = af.flutter()
    vals = np.asarray(af.eigen(float(fl.u)).values)
    vals = vals[np.argsort(vals.real)[::-1]]
    matches = []
    for target in [PAPER_CRITICAL_EIGENVALUE, STRUCT2, *PAPER_REAL_EIGENVALUES]:
        k = int(np.argmin(np.abs(vals - target)))
        matches.append(EigenMatch(complex(target), complex(vals[k])))
    return FlutterRecord(float(fl.u), float(fl.frequency), complex(fl.eigenvalue), vals, matches)


@dataclass
class FdBuildRecord:
    """A ROM rebuilt with ``method="fd"`` and run against its analytic build."""

    configuration: str
    modes: str
    p: int
    m: int
    residual_evals: int
    analytic_ms: float
    fd_ms: float
    case: str
    max_dalpha_deg: float
    max_dxi: float
    rel_dy: float
    pitch_amp_diff_pct: float


@dataclass
class OrbitModelRecord:
    """Continuation of periodic orbits of one model (full order or a ROM)."""

    label: str
    branch: Any  # lcorom.OrbitBranch
    seconds: float

    @property
    def fold(self) -> tuple[float, float] | None:
        """(ū, pitch amplitude in rad) of the fold of cycles, if located."""
        folds = self.branch.folds
        return (float(folds[0][0]), float(folds[0][1])) if folds else None

    def pitch(self) -> np.ndarray:
        """Pitch amplitude (rad) at each point of the branch."""
        return np.asarray(self.branch.amplitude("alpha"))

    def cycles_at(self, u: float) -> tuple[float, float]:
        """Pitch amplitudes (rad) of the unstable and the stable cycle at ū, linearly
        interpolated along each part of the branch (NaN where that part does not reach ū)."""
        bu, amp, stable = np.asarray(self.branch.u), self.pitch(), np.asarray(self.branch.stable)
        out = []
        for want in (False, True):
            uu, aa = bu[stable == want], amp[stable == want]
            if uu.size < 2:
                out.append(math.nan)
                continue
            order = np.argsort(uu)
            uu, aa = uu[order], aa[order]
            out.append(float(np.interp(u, uu, aa)) if uu[0] <= u <= uu[-1] else math.nan)
        return out[0], out[1]


@dataclass
class SubcriticalOrbitsRecord:
    """True stable and unstable LCO branches of the subcritical aerofoil, the Hopf normal form's
    predictions, and the paper's critical initial pitch (`unstable_branch`) beside them."""

    u_flutter: float
    models: list[OrbitModelRecord]
    nf_u: np.ndarray  # ū where the normal form is evaluated
    nf_cubic: np.ndarray  # (len(nf_u),) pitch amplitude (rad), cubic truncation; NaN where none
    nf_quintic: np.ndarray  # (len(nf_u), 2) small (unstable) and large (stable) quintic cycles
    nf_fold: tuple[float, float] | None  # quintic normal form's fold (ū, pitch amplitude)
    l1: float
    l2: float
    critical_pitch: dict[str, Any] = field(default_factory=dict)  # label → branch (u, pitch)

    def model(self, label: str) -> OrbitModelRecord:
        return next(m for m in self.models if m.label == label)


def _nf_amplitudes(nf: Any, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cubic = np.full(us.size, math.nan)
    quintic = np.full((us.size, 2), math.nan)
    for i, u in enumerate(us):
        c = sorted(nf.amplitude(float(u), "alpha", 3))
        if c:
            cubic[i] = c[0]
        q = sorted(nf.amplitude(float(u), "alpha", 5))
        if len(q) == 2:
            quintic[i] = q
        elif len(q) == 1:
            quintic[i, 1] = q[0]
    return cubic, quintic


def subcritical_orbits(
    aerofoil: Any, rom: Any, labels: tuple[str, str], critical_pitch: dict[str, Any], n_nf: int = 801
) -> SubcriticalOrbitsRecord:
    """Continues the LCO branch from the flutter point for `aerofoil` and `rom` over
    ū/ū_L ∈ ORBIT_RANGE, and evaluates the cubic and quintic normal forms of `aerofoil`."""
    nf = lcorom.hopf_normal_form(aerofoil)
    ul = float(nf.u)
    lo, hi = ORBIT_RANGE
    models = []
    for label, m in zip(labels, (aerofoil, rom)):
        t0 = time.perf_counter()
        br = lcorom.continue_orbits(m, lo * ul, hi * ul)
        models.append(OrbitModelRecord(label, br, time.perf_counter() - t0))
    us = ul * np.linspace(lo, hi, n_nf)
    cubic, quintic = _nf_amplitudes(nf, us)
    fold = nf.fold("alpha")
    return SubcriticalOrbitsRecord(
        u_flutter=ul,
        models=models,
        nf_u=us,
        nf_cubic=cubic,
        nf_quintic=quintic,
        nf_fold=(float(fold[0]), float(fold[1])) if fold else None,
        l1=float(nf.l1),
        l2=float(nf.l2),
        critical_pitch=dict(critical_pitch),
    )
