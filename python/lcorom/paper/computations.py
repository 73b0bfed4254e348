"""Computations of ``lcorom paper`` that return result records (numbers only, no Markdown,
no figures). One function per figure or table of Gai & Timme (2016), Sect. 4: the flutter point
and eigenvalues (Sect. 4.1), term counts (Table 1), eigenvalue traces (Fig. 4), time histories
and their transient errors (Figs. 5–6, 10–11), stable and unstable LCO branches with their
errors against the full-order model (Figs. 7–9, 12–14), the periodic-orbit continuation of the
subcritical case (Fig. 15), finite-difference ROM builds and the run's timings.

Every function takes its inputs explicitly (a ``Models`` builder, the run's ``Config``, and the
records of earlier sections it depends on) and returns a record; records of timed computations
(sweeps, time histories, traces, continuation) list the wall times of their own calls in
``timings``, and ``Models.builds`` records every ROM build."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

import lcorom

from .cases import (
    FOM,
    MODESETS,
    ORBIT_RANGE,
    PAPER_CRITICAL_EIGENVALUE,
    PAPER_REAL_EIGENVALUES,
    STRUCT2,
    SUB_QUICK,
    SUPER,
    TRANSIENT,
    Config,
    FdCase,
    key,
)

# ------------------------------------------------------------------ shared pieces


@dataclass
class Timing:
    """Wall time (time.perf_counter) of one call: what was computed, on which model."""

    what: str
    model: str
    seconds: float


def _timed(timings: list[Timing], what: str, model: str, fn: Callable[[], Any]) -> Any:
    t0 = time.perf_counter()
    r = fn()
    timings.append(Timing(what, model, time.perf_counter() - t0))
    return r


@dataclass
class RomBuild:
    """One ROM build (K = 5 at ū_L) and its wall time."""

    configuration: str
    modes: str
    p: int
    method: str
    seconds: float


class Models:
    """The aerofoils and ROMs of a run, each built once: ROMs at the flutter point `u_flutter`
    with Taylor order K = 5, mode set ``MODESETS[modes]`` and parameter order p. Every ROM
    build is recorded in ``builds`` (in build order)."""

    def __init__(self, u_flutter: float):
        self.u_flutter = float(u_flutter)
        self._aerofoils: dict[str, Any] = {}
        self._roms: dict[tuple[str, str, int, str], Any] = {}
        self.builds: list[RomBuild] = []

    def aerofoil(self, params: dict[str, float]) -> Any:
        k = key(params)
        if k not in self._aerofoils:
            self._aerofoils[k] = lcorom.Aerofoil(**params)
        return self._aerofoils[k]

    def rom(self, params: dict[str, float], modes: str, p: int, method: str = "analytic") -> Any:
        k = (key(params), modes, p, method)
        if k not in self._roms:
            t0 = time.perf_counter()
            self._roms[k] = lcorom.Rom.build(
                self.aerofoil(params), self.u_flutter, MODESETS[modes], order=5, param_order=p, method=method
            )
            self.builds.append(RomBuild(*k, time.perf_counter() - t0))
        return self._roms[k]

    def build_seconds(self, params: dict[str, float], modes: str, p: int, method: str = "analytic") -> float:
        """Wall time of the build of that ROM (which must have been built)."""
        k = (key(params), modes, p, method)
        return next(b.seconds for b in self.builds if (b.configuration, b.modes, b.p, b.method) == k)


def pct(a: float, ref: float) -> float:
    """Signed error of `a` in % of `ref` (NaN if either is not finite or `ref` is 0)."""
    if a is None or ref is None or not (math.isfinite(a) and math.isfinite(ref)) or ref == 0.0:
        return math.nan
    return 100.0 * (a - ref) / ref


# ------------------------------------------------------------------ Sect. 4.1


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


# ------------------------------------------------------------------ Table 1, Fig. 4


@dataclass
class TermCountRow:
    """Table 1 counts of the order-K form of an m-mode ROM, from the formulas and from the ROM."""

    m: int
    form: str  # B, C, D, E for K = 2 … 5
    direct: int  # (2m)^K
    symmetric: int  # C(2m + K − 1, K)
    rom_direct: int
    rom_symmetric: int
    rom_stored: int  # non-zero monomials the ROM keeps


@dataclass
class TermCountRecord:
    """Table 1 against ``Rom.term_counts`` of the subcritical ROMs with m = 1 … 4 modes."""

    rows: list[TermCountRow]

    @property
    def agree(self) -> bool:
        return all(r.direct == r.rom_direct and r.symmetric == r.rom_symmetric for r in self.rows)


def term_counts(aerofoil: Any, u_flutter: float) -> TermCountRecord:
    """Builds the critical, 2-, 3- and 4-mode ROMs (K = 5, p = 0) of `aerofoil` at ū_L and
    compares their term counts with Table 1's formulas."""
    rows = []
    for m, name in enumerate(["critical", "2-mode", "3-mode (+gust)", "4-mode (+gust, Wagner)"], 1):
        tc = lcorom.Rom.build(aerofoil, u_flutter, MODESETS[name], order=5, param_order=0).term_counts
        for k in range(2, 6):
            rows.append(TermCountRow(m, "BCDE"[k - 2], (2 * m) ** k, math.comb(2 * m + k - 1, k),
                                     tc[k]["direct"], tc[k]["symmetric"], tc[k]["stored"]))
    return TermCountRecord(rows)


@dataclass
class EigenTraceRecord:
    """Fig. 4: eigenvalues of A(ū) traced as continuous branches (``trace_eigenvalues``)."""

    us: np.ndarray
    trace: np.ndarray  # (len(us), n) complex
    timings: list[Timing]


def eigenvalue_trace(aerofoil: Any, us: np.ndarray) -> EigenTraceRecord:
    """Eigenvalues of A(ū) of `aerofoil` along `us`, traced as continuous branches."""
    timings: list[Timing] = []
    us = np.asarray(us, dtype=float)
    tr = _timed(timings, "eigenvalue trace", "full order", lambda: np.asarray(aerofoil.trace_eigenvalues(us)))
    return EigenTraceRecord(us, tr, timings)


# ------------------------------------------------------------------ Figs. 5–6, 10–11


@dataclass
class TransientModelRecord:
    """One model's response in a time-history figure. For a ROM: transient errors against the
    full-order response over τ ∈ [0, TRANSIENT], its initial α(0), ξ(0) after projection and
    reconstruction (0 for a gust case), and the signed LCO amplitude errors in %."""

    label: str  # "full order" or "ROM <mode set>"
    solution: Any  # lcorom.Solution
    lco_pitch: float  # rad (half peak-to-peak, lco_amplitude)
    lco_plunge: float
    status: str
    max_dalpha_deg: float = math.nan
    max_dxi: float = math.nan
    alpha0_deg: float = math.nan
    xi0: float = math.nan
    pitch_err_pct: float = math.nan
    plunge_err_pct: float = math.nan


@dataclass
class TransientRecord:
    """A time-history figure (Figs. 5, 6, 10, 11): the full-order model and ROMs (built at ū_L,
    K = 5, parameter order p) at ū from an initial pitch or a 1−cos gust."""

    fig_no: int
    title: str
    configuration: str
    u: float
    u_flutter: float
    p: int
    alpha0: float  # rad; 0 for a gust case
    gust: bool
    t_end: float
    dt: float
    t_eval: np.ndarray
    models: list[TransientModelRecord]  # full order first
    failures: list[tuple[str, str]]  # (ROM label, error message) of ROM runs that failed
    timings: list[Timing]

    def model(self, label: str) -> TransientModelRecord:
        return next(m for m in self.models if m.label == label)


def transient(models: Models, cfg: Config, fig_no: int, title: str, params: dict, u: float,
              modesets: list[str], alpha0: float = 0.0, gust: Any = None, p: int = 3) -> TransientRecord:
    """Runs the full-order model and the ROMs of `modesets` over τ ∈ [0, t_end] from α(0) =
    `alpha0` or under `gust`, and compares each ROM with the full-order response."""
    timings: list[Timing] = []
    kw: dict[str, Any] = dict(t_eval=cfg.t_eval)
    if gust is not None:
        kw["gust"] = gust
    else:
        kw["alpha0"] = alpha0
    af = models.aerofoil(params)
    ref = _timed(timings, f"Fig. {fig_no} run", FOM, lambda: af.simulate(u, cfg.t_end, **kw))
    a_ref = lcorom.lco_amplitude(ref)
    recs = [TransientModelRecord(FOM, ref, a_ref.pitch, a_ref.plunge, a_ref.status)]
    failures = []
    tr = ref.t <= TRANSIENT
    w0 = np.zeros(af.n)
    w0[1] = alpha0
    for name in modesets:
        rom = models.rom(params, name, p)
        label = f"ROM {name}"
        try:
            sol = _timed(timings, f"Fig. {fig_no} run", label, lambda: rom.simulate(u, cfg.t_end, **kw))
        except lcorom.IntegrationError as e:
            failures.append((label, str(e)))
            continue
        a = lcorom.lco_amplitude(sol)
        rec = rom.reconstruct(rom.project(w0))
        recs.append(TransientModelRecord(
            label, sol, a.pitch, a.plunge, a.status,
            max_dalpha_deg=float(np.degrees(np.max(np.abs(sol.alpha[tr] - ref.alpha[tr])))),
            max_dxi=float(np.max(np.abs(sol.xi[tr] - ref.xi[tr]))),
            alpha0_deg=float(np.degrees(rec[1])) if gust is None else 0.0,
            xi0=float(rec[0]) if gust is None else 0.0,
            pitch_err_pct=pct(a.pitch, a_ref.pitch),
            plunge_err_pct=pct(a.plunge, a_ref.plunge),
        ))
    return TransientRecord(fig_no, title, key(params), u, models.u_flutter, p, alpha0, gust is not None,
                           cfg.t_end, cfg.dt, cfg.t_eval, recs, failures, timings)


# ------------------------------------------------------------------ Figs. 7–9, 12–14


@dataclass
class Branch:
    """LCO amplitudes (stable branch) or critical initial values (unstable branch) over ū:
    plunge ξ, pitch α (rad), and ``lco_amplitude``'s status at each point."""

    u: np.ndarray
    plunge: np.ndarray
    pitch: np.ndarray
    status: list[str]

    @classmethod
    def of(cls, b: Any) -> "Branch":
        return cls(np.asarray(b.u, dtype=float), np.array(b.plunge, dtype=float), np.array(b.pitch, dtype=float),
                   list(b.status))

    @classmethod
    def empty(cls, us: np.ndarray) -> "Branch":
        return cls(np.asarray(us, dtype=float), np.full(len(us), np.nan), np.full(len(us), np.nan), [""] * len(us))

    @property
    def fold(self) -> float:
        """Lowest ū with an LCO (amplitude > 0) on the grid; NaN if none."""
        ok = np.isfinite(self.pitch) & (self.pitch > 0)
        return float(np.min(self.u[ok])) if ok.any() else math.nan


def stable_sweep(model: Any, us: np.ndarray, alpha0s: list[float], t_end: float) -> Branch:
    """Stable branch; with several initial pitches, the largest settled LCO at each ū (near the
    fold the basin of the large LCO is thin and not an interval in α(0))."""
    bs = [Branch.of(lcorom.stable_branch(model, us, alpha0=a, t_end=t_end)) for a in alpha0s]
    if len(bs) == 1:
        return bs[0]
    pitch = np.vstack([np.where(np.isfinite(b.pitch), b.pitch, -1.0) for b in bs])
    k = np.argmax(pitch, axis=0)
    j = np.arange(len(us))
    return Branch(
        u=bs[0].u,
        plunge=np.vstack([b.plunge for b in bs])[k, j],
        pitch=np.vstack([b.pitch for b in bs])[k, j],
        status=[bs[kk].status[jj] for jj, kk in zip(j, k)],
    )


def unstable_sweep(model: Any, us: np.ndarray, u_flutter: float, t_end: float,
                   hi_alpha: float = 0.5, hi_xi: float = 3.0) -> Branch:
    """Unstable branch: critical initial pitch in (0, hi_alpha] and plunge in (0, hi_xi], all
    other states zero; NaN at ū ≥ ū_L (no unstable LCO above flutter: the equilibrium itself
    is unstable)."""
    b = Branch.of(lcorom.unstable_branch(model, us, hi_alpha=hi_alpha, hi_xi=hi_xi, t_end=t_end))
    above = b.u >= u_flutter * (1.0 - 1e-9)
    b.pitch[above] = np.nan
    b.plunge[above] = np.nan
    return b


@dataclass
class BranchPair:
    """One model's stable branch and (if swept) unstable branch on a figure's ū grid."""

    label: str
    stable: Branch
    unstable: Branch | None
    timings: list[Timing]


def branch_pair(model: Any, label: str, us: np.ndarray, cfg: Config, u_flutter: float, what: str,
                alpha0s: list[float] | None = None, unstable: bool = False, timing_label: str | None = None
                ) -> BranchPair:
    """Stable branch from each initial pitch in `alpha0s` (an empty branch if None) and, if
    `unstable`, the unstable branch of `model`; timings under `what` and `timing_label`."""
    timings: list[Timing] = []
    tl = timing_label or label
    s = (_timed(timings, f"{what} stable sweep", tl, lambda: stable_sweep(model, us, alpha0s, cfg.t_end))
         if alpha0s is not None else Branch.empty(us))
    un = (_timed(timings, f"{what} unstable sweep", tl, lambda: unstable_sweep(model, us, u_flutter, cfg.t_end))
          if unstable else None)
    return BranchPair(label, s, un, timings)


def rel_errors(v: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, int]:
    """|v − ref| / ref in % at the ū where both are finite and > 0, and the number of ū where
    only one of them is."""
    v, ref = np.asarray(v, dtype=float), np.asarray(ref, dtype=float)
    has_v = np.isfinite(v) & (v > 0)
    has_r = np.isfinite(ref) & (ref > 0)
    both = has_v & has_r
    return 100.0 * np.abs(v[both] - ref[both]) / ref[both], int(np.sum(has_v != has_r))


def _max(e: np.ndarray) -> float:
    return float(np.max(e)) if e.size else math.nan


def _mean(e: np.ndarray) -> float:
    return float(np.mean(e)) if e.size else math.nan


@dataclass
class BranchErrors:
    """A ROM's branches against the full-order ones: max and mean relative errors (%) of the
    stable LCO amplitudes and of the unstable branch's critical α(0), ξ(0) (None without an
    unstable branch), status mismatches, lowest ū with an LCO, and unsettled points."""

    label: str
    pitch_max: float
    pitch_mean: float
    plunge_max: float
    plunge_mean: float
    mismatches: int
    fold_u: float
    unsettled: int
    unstable_pitch_max: float | None = None
    unstable_pitch_mean: float | None = None
    unstable_plunge_max: float | None = None
    unstable_plunge_mean: float | None = None


def branch_errors(pair: BranchPair, ref: BranchPair) -> BranchErrors:
    """Errors of `pair` (a ROM's branches) against `ref` (the full order's) on the same grid."""
    ep, mis = rel_errors(pair.stable.pitch, ref.stable.pitch)
    ex, _ = rel_errors(pair.stable.plunge, ref.stable.plunge)
    e = BranchErrors(pair.label, _max(ep), _mean(ep), _max(ex), _mean(ex), mis, pair.stable.fold,
                     sum(st == "unsettled" for st in pair.stable.status))
    if pair.unstable is not None and ref.unstable is not None:
        up, _ = rel_errors(pair.unstable.pitch, ref.unstable.pitch)
        ux, _ = rel_errors(pair.unstable.plunge, ref.unstable.plunge)
        e.unstable_pitch_max, e.unstable_pitch_mean = _max(up), _mean(up)
        e.unstable_plunge_max, e.unstable_plunge_mean = _max(ux), _mean(ux)
    return e


@dataclass
class AmplitudeRecord:
    """An LCO amplitude figure (Figs. 7, 8, 12, 13, one configuration of 14): the full-order
    branches (first), each ROM's, and each ROM's errors against the full order."""

    fig_no: int
    configuration: str
    p: int
    us: np.ndarray
    u_flutter: float
    t_end: float
    pairs: list[BranchPair]
    errors: list[BranchErrors]

    @property
    def reference(self) -> BranchPair:
        return self.pairs[0]

    def pair(self, label: str) -> BranchPair:
        return next(b for b in self.pairs if b.label == label)

    def error(self, label: str) -> BranchErrors:
        return next(e for e in self.errors if e.label == label)

    @property
    def branches(self) -> dict[str, tuple[Branch, Branch | None]]:
        return {b.label: (b.stable, b.unstable) for b in self.pairs}

    @property
    def timings(self) -> list[Timing]:
        """Wall times of the ROM sweeps (the reference's are in its own ``BranchPair``, which
        several figures may share)."""
        return [t for b in self.pairs[1:] for t in b.timings]


def amplitude_record(fig_no: int, params: dict, p: int, cfg: Config, u_flutter: float,
                     pairs: list[BranchPair]) -> AmplitudeRecord:
    """The record of a figure from branches already swept (the full order first, all on one
    grid) and each ROM's errors against the full order."""
    us = pairs[0].stable.u
    return AmplitudeRecord(fig_no, key(params), p, us, u_flutter, cfg.t_end, pairs,
                           [branch_errors(b, pairs[0]) for b in pairs[1:]])


SUPER_ALPHA0 = (np.radians(5.0),)  # initial pitch of the supercritical sweeps (Figs. 7–9)
SUB_ALPHA0 = tuple(np.radians(a) for a in (20.0, 25.0, 28.6))  # subcritical stable sweeps (Figs. 12–14)


def supercritical_grid(cfg: Config, u_flutter: float) -> np.ndarray:
    """ū grid of Figs. 7–8."""
    return u_flutter * cfg.grid(0.95, 1.2, (0.95, 1.02, 1.05, 1.1, 1.2))


def subcritical_grid(cfg: Config, u_flutter: float) -> np.ndarray:
    """ū grid of Figs. 12–14."""
    return u_flutter * cfg.grid(0.85, 1.2, SUB_QUICK)


def supercritical_reference(models: Models, cfg: Config) -> BranchPair:
    """Full-order stable branch of β3 = 3 from α(0) = 5° on the grid of Figs. 7–8."""
    us = supercritical_grid(cfg, models.u_flutter)
    return branch_pair(models.aerofoil(SUPER), FOM, us, cfg, models.u_flutter, "Figs. 7–8", list(SUPER_ALPHA0))


def supercritical_amplitudes(models: Models, cfg: Config, fig_no: int, p: int, fom: BranchPair) -> AmplitudeRecord:
    """Figs. 7–8: stable branches of the critical and 2-mode ROMs (parameter order p) against
    the full-order branch `fom` (``supercritical_reference``)."""
    pairs = [fom]
    for name in ("critical", "2-mode"):
        pairs.append(branch_pair(models.rom(SUPER, name, p), f"ROM {name}", fom.stable.u, cfg, models.u_flutter,
                                 f"Fig. {fig_no}", list(SUPER_ALPHA0)))
    return amplitude_record(fig_no, SUPER, p, cfg, models.u_flutter, pairs)


def subcritical_reference(models: Models, cfg: Config, params: dict, what: str) -> BranchPair:
    """Full-order stable (largest LCO from α(0) ∈ {20°, 25°, 28.6°}) and unstable branches of
    `params` on the grid of Figs. 12–14."""
    us = subcritical_grid(cfg, models.u_flutter)
    return branch_pair(models.aerofoil(params), FOM, us, cfg, models.u_flutter, what, list(SUB_ALPHA0),
                       unstable=True, timing_label=f"{FOM} {key(params)}")


def subcritical_amplitudes(models: Models, cfg: Config, fig_no: int, params: dict, modesets: list[str], p: int,
                           fom: BranchPair) -> AmplitudeRecord:
    """Figs. 12–14: stable and unstable branches of the ROMs of `modesets` (parameter order p)
    against the full-order branches `fom` (``subcritical_reference`` of the same `params`)."""
    pairs = [fom]
    for name in modesets:
        pairs.append(branch_pair(models.rom(params, name, p), f"ROM {name}", fom.stable.u, cfg, models.u_flutter,
                                 f"Fig. {fig_no}", list(SUB_ALPHA0), unstable=True,
                                 timing_label=f"ROM {name} {key(params)}"))
    return amplitude_record(fig_no, params, p, cfg, models.u_flutter, pairs)


@dataclass
class Beta3Errors:
    """Fig. 9: the 2-mode ROM against the full order for one β3 — stable LCO amplitudes
    (β3 > 0) or critical α(0), ξ(0) (β3 < 0), relative errors in %."""

    beta3: float
    quantity: str
    pitch_max: float
    pitch_mean: float
    plunge_max: float
    plunge_mean: float
    mismatches: int


@dataclass
class Beta3Entry:
    """Fig. 9, one β3: full-order and ROM branches and the ROM's errors."""

    beta3: float
    fom: BranchPair
    rom: BranchPair
    errors: Beta3Errors


@dataclass
class Beta3Record:
    """Fig. 9: FOM and 2-mode ROM (K = 5, p = 3) for several β3 (β5 = 0)."""

    us: np.ndarray
    u_flutter: float
    entries: list[Beta3Entry]

    def entry(self, beta3: float) -> Beta3Entry:
        return next(e for e in self.entries if e.beta3 == beta3)

    @property
    def timings(self) -> list[Timing]:
        return [t for e in self.entries for b in (e.fom, e.rom) for t in b.timings]


def beta3_study(models: Models, cfg: Config, betas: tuple[float, ...]) -> Beta3Record:
    """Fig. 9: for β3 > 0 the stable branch from α(0) = 5°, for β3 < 0 the unstable branch, of
    the full-order model and of the 2-mode ROM built for that β3."""
    ul = models.u_flutter
    us = ul * cfg.grid(0.8, 1.2, (0.8, 0.9, 0.97, 1.05, 1.2))
    entries = []
    for b3 in betas:
        params = dict(beta3=b3)
        pairs = []
        for label, model in ((FOM, models.aerofoil(params)), ("ROM 2-mode", models.rom(params, "2-mode", 3))):
            pairs.append(branch_pair(model, label, us, cfg, ul, "Fig. 9",
                                     list(SUPER_ALPHA0) if b3 > 0 else None, unstable=b3 <= 0,
                                     timing_label=f"{label} β3={b3:g}"))
        fom, rom = pairs
        if b3 > 0:
            ep, mis = rel_errors(rom.stable.pitch, fom.stable.pitch)
            ex, _ = rel_errors(rom.stable.plunge, fom.stable.plunge)
            kind = "stable LCO amplitude"
        else:
            ep, mis = rel_errors(rom.unstable.pitch, fom.unstable.pitch)
            ex, _ = rel_errors(rom.unstable.plunge, fom.unstable.plunge)
            kind = "critical α(0), ξ(0)"
        entries.append(Beta3Entry(b3, fom, rom, Beta3Errors(b3, kind, _max(ep), _mean(ep), _max(ex), _mean(ex), mis)))
    return Beta3Record(us, ul, entries)


# ------------------------------------------------------------------ finite-difference builds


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


def fd_build(models: Models, cfg: Config, c: FdCase) -> FdBuildRecord:
    """Builds case `c` analytically and by finite differences and runs both on its time-history
    case (initial pitch 5° for β3 = 3, 13° otherwise, or the 1−cos gust)."""
    an = models.rom(c.params, c.modes, c.p)
    fd = models.rom(c.params, c.modes, c.p, method="fd")
    kw: dict[str, Any] = dict(t_eval=cfg.t_eval)
    if c.kind == "gust":
        kw["gust"] = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    else:
        kw["alpha0"] = np.radians(5.0 if c.params is SUPER else 13.0)
    sa = an.simulate(c.u, cfg.t_end, **kw)
    sf = fd.simulate(c.u, cfg.t_end, **kw)
    amp_a, amp_f = lcorom.lco_amplitude(sa), lcorom.lco_amplitude(sf)
    return FdBuildRecord(
        configuration=key(c.params), modes=c.modes, p=c.p, m=an.m, residual_evals=fd.residual_evals,
        analytic_ms=models.build_seconds(c.params, c.modes, c.p) * 1e3,
        fd_ms=models.build_seconds(c.params, c.modes, c.p, "fd") * 1e3, case=f"{c.kind} at ū = {c.u}",
        max_dalpha_deg=float(np.degrees(np.max(np.abs(sf.alpha - sa.alpha)))),
        max_dxi=float(np.max(np.abs(sf.xi - sa.xi))),
        rel_dy=float(np.max(np.abs(sf.y - sa.y)) / np.max(np.abs(sa.y))),
        pitch_amp_diff_pct=pct(amp_f.pitch, amp_a.pitch))


# ------------------------------------------------------------------ Fig. 15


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
    timings: list[Timing] = field(default_factory=list)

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
    ū/ū_L ∈ ORBIT_RANGE, and evaluates the cubic and quintic normal forms of `aerofoil`;
    `critical_pitch` (label → unstable branch, e.g. of Fig. 13) is carried along for the table
    and figure."""
    start = time.perf_counter()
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
        timings=[Timing("Fig. 15 continuation", labels[0], time.perf_counter() - start)],
    )


# ------------------------------------------------------------------ timings


@dataclass
class TimingGroup:
    """Calls of one category (time-history runs, sweeps, other) on one kind of model."""

    kind: str
    model: str  # "full order" or "ROM"
    calls: int
    total: float
    mean: float


@dataclass
class TimingRecord:
    """Wall times of a run: every timed call, grouped, and every ROM build."""

    total: float  # whole run (s)
    threads: int
    quick: bool
    timings: list[Timing]
    groups: list[TimingGroup]  # sorted by (kind, model)
    rom_over_fom: list[float]  # mean ROM call / mean full-order call: time-history runs, sweeps
    builds: list[RomBuild]


def timing_summary(timings: list[Timing], builds: list[RomBuild], total: float, threads: int,
                   quick: bool) -> TimingRecord:
    """Groups `timings` by category and model kind; ratio of mean ROM to mean full-order call."""
    groups: dict[tuple[str, str], list[float]] = {}
    for t in timings:
        kind = "time-history runs" if t.what.endswith(" run") else ("sweeps" if "sweep" in t.what else "other")
        groups.setdefault((kind, "full order" if t.model.startswith(FOM) else "ROM"), []).append(t.seconds)
    mean = {k: sum(v) / len(v) for k, v in groups.items()}
    ratio = [mean[(c, "ROM")] / mean[(c, "full order")] for c in ("time-history runs", "sweeps")
             if (c, "ROM") in mean and (c, "full order") in mean]
    rows = [TimingGroup(k[0], k[1], len(v), float(sum(v)), float(sum(v) / len(v))) for k, v in sorted(groups.items())]
    return TimingRecord(total, threads, quick, list(timings), rows, ratio, list(builds))
