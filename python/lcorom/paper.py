"""Reproduce the figures and numbers of Gai & Timme (2016), Sect. 4, on the built-in aerofoil.

``compute(out, quick)`` writes ``fig01_term_counts.png`` … ``fig15_subcritical_orbits.png``
and ``report.md`` into `out` and returns the result records (``PaperResults``); ``run`` is the
command-line entry. Layout: ``paper_cases`` (parameter sets, mode sets, grids, settings),
``paper_compute`` (computations returning records), ``paper_report`` (records → Markdown),
``paper_figures`` (records → figures); the sections here drive them. All reduced models are built once at the flutter point ū_L and
compared with the full-order model (FOM) at other ū and under a gust, as in the paper. The
command line is ``python -m lcorom paper --out DIR [--quick]``.

Numerical choices made here (the paper does not state them) are written into the report:
time grid, transient window of the error tables, initial conditions of the branch sweeps.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

import lcorom

from . import paper_cases, paper_compute, paper_figures, paper_report
from .paper_cases import (
    CRIT,
    FIG9_SOFT,
    FIG9_SUPER,
    FIG14_EXTRA,
    FOM,
    GUST,
    MODESETS,
    PAPER_REAL_EIGENVALUES,
    STRUCT2,
    SUB,
    SUB_QUICK,
    SUB_ROM,
    SUPER,
    TRANSIENT,
    WAGNER,
    Config,
)
from .paper_cases import key as _key
from .paper_compute import FdBuildRecord, FlutterRecord, SubcriticalOrbitsRecord
from .paper_report import table as _table

__all__ = ["CRIT", "GUST", "STRUCT2", "WAGNER", "PAPER_REAL_EIGENVALUES", "Config", "PaperResults", "compute", "run"]


@dataclass
class PaperResults:
    """Result records of one ``lcorom paper`` run (numbers, not Markdown) and the files written."""

    config: Config
    flutter: FlutterRecord
    fd_builds: list[FdBuildRecord]
    orbits: SubcriticalOrbitsRecord
    figures: list[str]
    report: str  # path of report.md
    seconds: float


@dataclass
class SimpleBranch:
    """A Branch-like record (u, plunge, pitch in rad, status) assembled in Python."""

    u: np.ndarray
    plunge: np.ndarray
    pitch: np.ndarray
    status: list[str]


class Paper:
    def __init__(self, out: str, cfg: Config):
        self.out = out
        self.cfg = cfg
        self.lines: list[str] = []
        self.timings: list[list[Any]] = []
        self.roms: dict[tuple, Any] = {}
        self.build_time: dict[tuple, float] = {}
        self.models: dict[str, Any] = {}
        self.figures: list[str] = []
        self.sub_p3: dict[str, Any] = {}  # Fig. 13 branches (stable, unstable) by model label
        self.threads = max(1, os.cpu_count() or 1)
        base = lcorom.Aerofoil()
        self.flutter = base.flutter()
        self.uL = float(self.flutter.u)

    # ----------------------------------------------------------------- helpers
    def say(self, msg: str) -> None:
        print(msg, flush=True)

    def md(self, *lines: str) -> None:
        self.lines.extend(lines)

    def aerofoil(self, params: dict[str, float]):
        k = _key(params)
        if k not in self.models:
            self.models[k] = lcorom.Aerofoil(**params)
        return self.models[k]

    def rom(self, params: dict[str, float], modes: str, p: int, method: str = "analytic"):
        key = (_key(params), modes, p, method)
        if key not in self.roms:
            t0 = time.perf_counter()
            self.roms[key] = lcorom.Rom.build(
                self.aerofoil(params), self.uL, MODESETS[modes], order=5, param_order=p, method=method
            )
            self.build_time[key] = time.perf_counter() - t0
        return self.roms[key]

    def timed(self, what: str, model: str, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        r = fn()
        self.timings.append([what, model, time.perf_counter() - t0])
        return r

    def save(self, fig, name: str, link: bool = True) -> None:
        import matplotlib.pyplot as plt

        path = os.path.join(self.out, name)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        self.figures.append(name)
        if link:
            self.md(f"![{name}]({name})", "")

    # ------------------------------------------------------------ sections
    def flutter_section(self) -> FlutterRecord:
        self.say("[flutter] flutter point and eigenvalues")
        rec = paper_compute.flutter_point(self.aerofoil({}))
        self.md(*paper_report.flutter(rec))
        return rec

    def fig1(self) -> None:
        from . import plot

        self.say("[fig 1] number of terms per order (Table 1)")
        self.md("## Fig. 1 — terms per order of expansion (Table 1)", "")
        self.save(plot.term_counts(range(1, 9)), "fig01_term_counts.png")
        af = self.aerofoil(SUB)
        rows, ok = [], True
        for m, name in enumerate(["critical", "2-mode", "3-mode (+gust)", "4-mode (+gust, Wagner)"], 1):
            tc = lcorom.Rom.build(af, self.uL, MODESETS[name], order=5, param_order=0).term_counts
            for k in range(2, 6):
                d, s = (2 * m) ** k, math.comb(2 * m + k - 1, k)
                ok &= tc[k]["direct"] == d and tc[k]["symmetric"] == s
                rows.append([m, "BCDE"[k - 2], d, s, tc[k]["direct"], tc[k]["symmetric"], tc[k]["stored"]])
        self.md(
            "Direct (2m)^K and symmetric C(2m+K−1, K) counts from Table 1's formulas against "
            f"`Rom.term_counts` of the subcritical ROMs (agree: **{ok}**); `stored` is the number of "
            "non-zero monomials the ROM keeps (B and D vanish at the trivial equilibrium; a real mode "
            "adds one real variable instead of a conjugate pair).",
            "",
        )
        self.md(*_table(["m", "form", "direct", "symmetric", "Rom direct", "Rom symmetric", "Rom stored"], rows))

    def fig3(self) -> None:
        from . import plot

        self.say("[fig 3] torsional spring")
        self.md("## Fig. 3 — torsional spring f_α", "")
        fig = plot.spring({"supercritical, β3 = 3": self.aerofoil(SUPER),
                           "subcritical, β3 = −3, β5 = 20": self.aerofoil(SUB)})
        self.save(fig, "fig03_spring.png")

    def fig4(self) -> None:
        from . import plot

        self.say("[fig 4] eigenvalue tracing")
        us = np.linspace(1.0, 10.0, self.cfg.n_trace)
        self.md("## Fig. 4 — eigenvalue tracing", "",
                f"Structural branches over ū ∈ [1, 10] ({us.size} points; a coarse grid lets the "
                "tracer swap the two branches at their near-crossing near ū ≈ 6).", "")
        fig = self.timed("eigenvalue trace", "full order",
                         lambda: plot.eigenvalue_traces(self.aerofoil({}), us, flutter_speed=self.uL))
        self.save(fig, "fig04_eigenvalue_traces.png")

    # ---------------------------------------------------------- time histories
    def transient(self, fig_no: int, title: str, params: dict, u: float, modesets: list[str],
                  alpha0: float = 0.0, gust: Any = None, p: int = 3) -> None:
        from . import plot

        cfg = self.cfg
        self.say(f"[fig {fig_no}] {title}")
        kw: dict[str, Any] = dict(t_eval=cfg.t_eval)
        if gust is not None:
            kw["gust"] = gust
        else:
            kw["alpha0"] = alpha0
        af = self.aerofoil(params)
        sols: dict[str, Any] = {}
        sols[FOM] = self.timed(f"Fig. {fig_no} run", FOM, lambda: af.simulate(u, cfg.t_end, **kw))
        roms = {}
        for name in modesets:
            rom = roms[name] = self.rom(params, name, p)
            try:
                sols[name] = self.timed(f"Fig. {fig_no} run", f"ROM {name}",
                                        lambda: rom.simulate(u, cfg.t_end, **kw))
            except lcorom.IntegrationError as e:
                self.md(f"- ROM {name} failed: {e}")
        ref = sols[FOM]
        tr = ref.t <= TRANSIENT
        a_ref = lcorom.lco_amplitude(ref)
        rows = []
        w0 = np.zeros(af.n)
        w0[1] = alpha0
        for name, sol in sols.items():
            a = lcorom.lco_amplitude(sol)
            if name == FOM:
                rows.append([name, "", "", "", "", np.degrees(a.pitch), a.plunge, a.status, "", ""])
                continue
            rec = roms[name].reconstruct(roms[name].project(w0))
            rows.append([
                f"ROM {name}",
                float(np.degrees(np.max(np.abs(sol.alpha[tr] - ref.alpha[tr])))),
                float(np.max(np.abs(sol.xi[tr] - ref.xi[tr]))),
                float(np.degrees(rec[1])) if gust is None else 0.0,
                float(rec[0]) if gust is None else 0.0,
                np.degrees(a.pitch), a.plunge, a.status,
                _pct(a.pitch, a_ref.pitch), _pct(a.plunge, a_ref.plunge),
            ])
        disturbance = (f"initial pitch α(0) = {np.degrees(alpha0):g}°" if gust is None
                       else "1−cos gust W0 = 0.1, L_g = 20, τ0 = 10")
        self.md(
            f"## Fig. {fig_no} — {title}",
            "",
            f"{_key(params)}, ū = {u} (= {u / self.uL:.3f} ū_L), {disturbance}; ROMs built at ū_L with "
            f"K = 5, p = {p}. Record τ ∈ [0, {cfg.t_end:g}] sampled every {cfg.dt}; transient errors are the "
            f"maximum absolute differences from the full-order response over τ ∈ [0, {TRANSIENT:g}]; LCO "
            "amplitudes (half peak-to-peak, `lco_amplitude`) over the settled end of the record. "
            "α(0), ξ(0) of a ROM are its initial state after projection and reconstruction, w = Φ Ψᴴ w₀ + c.c.",
            "",
        )
        self.md(*_table(
            ["model", "max |Δα| (deg), τ≤%g" % TRANSIENT, "max |Δξ|, τ≤%g" % TRANSIENT, "ROM α(0) (deg)",
             "ROM ξ(0)", "LCO pitch (deg)", "LCO plunge", "status", "pitch amp. err %", "plunge amp. err %"],
            rows))
        window = cfg.t_eval[cfg.t_eval <= min(cfg.plot_window, cfg.t_end)]
        labels = {FOM: FOM, **{n: f"ROM {n}" for n in sols if n != FOM}}
        fig = plot.time_histories(window, {labels[n]: s for n, s in sols.items()},
                                  title=f"Fig. {fig_no}: {title}", zoom=cfg.zoom)
        self.save(fig, f"fig{fig_no:02d}_{'gust' if gust else 'pitch'}_{'super' if params is SUPER else 'sub'}.png")

    # ------------------------------------------------------------- branches
    def stable(self, model, us, alpha0s: list[float], what: str, label: str):
        """Stable branch; with several initial pitches, the largest settled LCO at each ū (near the
        fold the basin of the large LCO is thin and not an interval in α(0))."""

        def go():
            bs = [lcorom.stable_branch(model, us, alpha0=a, t_end=self.cfg.t_end) for a in alpha0s]
            if len(bs) == 1:
                return bs[0]
            pitch = np.vstack([np.where(np.isfinite(b.pitch), b.pitch, -1.0) for b in bs])
            k = np.argmax(pitch, axis=0)
            j = np.arange(len(us))
            return SimpleBranch(
                u=np.asarray(bs[0].u),
                plunge=np.vstack([b.plunge for b in bs])[k, j],
                pitch=np.vstack([b.pitch for b in bs])[k, j],
                status=[bs[kk].status[jj] for jj, kk in zip(j, k)],
            )

        return self.timed(what, label, go)

    def unstable(self, model, us, what: str, label: str, hi_alpha=0.5, hi_xi=3.0):
        def go():
            b = lcorom.unstable_branch(model, us, hi_alpha=hi_alpha, hi_xi=hi_xi, t_end=self.cfg.t_end)
            u = np.asarray(b.u)
            pitch, plunge = np.array(b.pitch), np.array(b.plunge)
            above = u >= self.uL * (1.0 - 1e-9)  # no unstable LCO above flutter: the equilibrium itself is unstable
            pitch[above] = np.nan
            plunge[above] = np.nan
            return SimpleBranch(u=u, plunge=plunge, pitch=pitch, status=list(b.status))

        return self.timed(what, label, go)

    def amplitude_tables(self, fig_no: int, branches: dict[str, tuple[Any, Any]], ref_label: str) -> None:
        ref_s, ref_u = branches[ref_label]
        rows = []
        for label, (s, un) in branches.items():
            if label == ref_label:
                continue
            row = [label]
            for which in ("pitch", "plunge"):
                e, mis = _rel_errors(getattr(s, which), getattr(ref_s, which))
                row += [_max(e), _mean(e)]
            row.append(mis)
            row.append(_fold(s))
            row.append(sum(st == "unsettled" for st in s.status))
            if un is not None and ref_u is not None:
                for which in ("pitch", "plunge"):
                    e, _ = _rel_errors(getattr(un, which), getattr(ref_u, which))
                    row += [_max(e), _mean(e)]
            else:
                row += ["", "", "", ""]
            rows.append(row)
        self.md(
            f"LCO amplitude errors against the full-order model, Fig. {fig_no}, in % of the full-order "
            "amplitude at the ū where both have an LCO; 'status mismatches' counts ū where only one of "
            "them has an LCO; 'unsettled points' counts ROM points whose amplitude had not settled by t_end "
            "(`lco_amplitude` status); 'lowest ū/ū_L with LCO' locates the turning point on the grid "
            f"(full order: {_ratio(_fold(ref_s), self.uL):.4g}). Unstable branch: errors of the critical initial pitch and plunge.",
            "",
        )
        self.md(*_table(
            ["model", "pitch max %", "pitch mean %", "plunge max %", "plunge mean %", "status mismatches",
             "lowest ū/ū_L with LCO", "unsettled points", "unstable α(0) max %", "unstable α(0) mean %",
             "unstable ξ(0) max %", "unstable ξ(0) mean %"],
            [[r[0], *r[1:5], r[5], _ratio(r[6], self.uL), *r[7:]] for r in rows]))

    def fig7_8(self) -> None:
        from . import plot

        cfg = self.cfg
        us = self.uL * cfg.grid(0.95, 1.2, (0.95, 1.02, 1.05, 1.1, 1.2))
        a0 = [np.radians(5.0)]
        self.say("[fig 7/8] supercritical branch, full order")
        fom = self.stable(self.aerofoil(SUPER), us, a0, "Figs. 7–8 stable sweep", FOM)
        for fig_no, p in ((7, 1), (8, 3)):
            self.say(f"[fig {fig_no}] supercritical LCO amplitude, p = {p}")
            branches = {FOM: (fom, None)}
            for name in ("critical", "2-mode"):
                rom = self.rom(SUPER, name, p)
                branches[f"ROM {name}"] = (self.stable(rom, us, a0, f"Fig. {fig_no} stable sweep", f"ROM {name}"), None)
            self.md(
                f"## Fig. {fig_no} — supercritical LCO amplitude, p = {p}",
                "",
                f"β3 = 3; {us.size} points ū/ū_L ∈ [0.95, 1.2]; α(0) = 5°, t_end = {cfg.t_end:g}; "
                f"ROMs K = 5, p = {p}.",
                "",
            )
            self.save(plot.amplitude_diagram(branches, flutter_speed=self.uL,
                                             title=f"Fig. {fig_no}: supercritical LCO amplitude, p = {p}"),
                      f"fig{fig_no:02d}_super_branch_p{p}.png")
            self.amplitude_tables(fig_no, branches, FOM)

    def fig9(self) -> None:
        from . import plot

        cfg = self.cfg
        self.say("[fig 9] amplitudes and flutter onset for several β3")
        us = self.uL * cfg.grid(0.8, 1.2, (0.8, 0.9, 0.97, 1.05, 1.2))
        branches: dict[str, tuple[Any, Any]] = {}
        styles: dict[str, dict[str, Any]] = {}
        cmap = ["tab:blue", "tab:green", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:olive"]
        tables = []
        for i, b3 in enumerate(FIG9_SUPER + FIG9_SOFT):
            params = dict(beta3=b3)
            af = self.aerofoil(params)
            rom = self.rom(params, "2-mode", 3)
            entry = {}
            for label, model in ((FOM, af), ("ROM 2-mode", rom)):
                if b3 > 0:
                    s = self.stable(model, us, [np.radians(5.0)], "Fig. 9 stable sweep", f"{label} β3={b3:g}")
                    entry[label] = (s, None)
                else:
                    un = self.unstable(model, us, "Fig. 9 unstable sweep", f"{label} β3={b3:g}")
                    empty = SimpleBranch(us, np.full(us.size, np.nan), np.full(us.size, np.nan), [""] * us.size)
                    entry[label] = (empty, un)
                lab = f"β3 = {b3:g}, {label}"
                branches[lab] = entry[label]
                styles[lab] = dict(color=cmap[i], marker=None if label == FOM else "o",
                                   linewidth=1.6 if label == FOM else 0.9)
            tables.append((b3, entry))
        self.md(
            "## Fig. 9 — supercritical LCO amplitudes (β3 > 0) and subcritical flutter onset (β3 < 0)",
            "",
            f"β5 = 0; {us.size} points ū/ū_L ∈ [{us[0] / self.uL:.3g}, {us[-1] / self.uL:.3g}]; FOM against the 2-structural-mode ROM (K = 5, "
            "p = 3, built at ū_L for each β3). β3 > 0: stable LCO amplitude from α(0) = 5° (solid). β3 < 0: "
            "below flutter, the critical initial pitch (and, separately, plunge) above which the response "
            "diverges (dashed; divergence counts as the 'large' response); above ū_L every disturbance grows. "
            "β3 = 0 (linear): onset at ū/ū_L = 1 for any disturbance (dotted line), no LCO. With β5 = 0, "
            "α → sα maps β3 to s²β3 in an otherwise linear model, so the curves for different β3 are one "
            "curve scaled by |β3|^(−1/2), and the ROM's relative errors must agree between the β3 > 0 rows "
            "(a check of the sweeps).",
            "",
        )
        self.save(plot.amplitude_diagram(branches, flutter_speed=self.uL, styles=styles,
                                         title="Fig. 9: LCO amplitude (β3 > 0) and onset α(0) (β3 < 0)"),
                  "fig09_beta3_study.png")
        rows = []
        for b3, entry in tables:
            s, un = entry["ROM 2-mode"]
            rs, ru = entry[FOM]
            if b3 > 0:
                ep, mis = _rel_errors(s.pitch, rs.pitch)
                ex, _ = _rel_errors(s.plunge, rs.plunge)
                kind = "stable LCO amplitude"
            else:
                ep, mis = _rel_errors(un.pitch, ru.pitch)
                ex, _ = _rel_errors(un.plunge, ru.plunge)
                kind = "critical α(0), ξ(0)"
            rows.append([f"{b3:g}", kind, _max(ep), _mean(ep), _max(ex), _mean(ex), mis])
        self.md("2-mode ROM against full order, % of the full-order value:", "")
        self.md(*_table(["β3", "quantity", "pitch max %", "pitch mean %", "plunge max %", "plunge mean %",
                         "status mismatches"], rows))

    def sub_branches(self, params, modesets: list[str], p: int, us, what: str):
        a0s = [np.radians(a) for a in (20.0, 25.0, 28.6)]
        af = self.aerofoil(params)
        out = {}
        key = ("fom", _key(params))
        if key not in self.__dict__.setdefault("_fom_cache", {}):
            s = self.stable(af, us, a0s, f"{what} stable sweep", f"{FOM} {_key(params)}")
            un = self.unstable(af, us, f"{what} unstable sweep", f"{FOM} {_key(params)}")
            self._fom_cache[key] = (s, un)
        out[FOM] = self._fom_cache[key]
        for name in modesets:
            rom = self.rom(params, name, p)
            s = self.stable(rom, us, a0s, f"{what} stable sweep", f"ROM {name} {_key(params)}")
            un = self.unstable(rom, us, f"{what} unstable sweep", f"ROM {name} {_key(params)}")
            out[f"ROM {name}"] = (s, un)
        return out

    def fig12_13(self) -> None:
        from . import plot

        us = self.uL * self.cfg.grid(0.85, 1.2, SUB_QUICK)
        for fig_no, p in ((12, 1), (13, 3)):
            self.say(f"[fig {fig_no}] subcritical stable and unstable branches, p = {p}")
            branches = self.sub_branches(SUB, ["critical", "2-mode", SUB_ROM], p, us, f"Fig. {fig_no}")
            if p == 3:
                self.sub_p3 = branches
            self.md(
                f"## Fig. {fig_no} — subcritical LCO amplitude, p = {p}",
                "",
                f"β3 = −3, β5 = 20; {us.size} points ū/ū_L ∈ [{us[0] / self.uL:.3g}, {us[-1] / self.uL:.3g}]; ROMs K = 5, p = {p}. Stable branch: "
                "the largest LCO reached from α(0) ∈ {20°, 25°, 28.6°} (near the turning point a single "
                "α(0) can miss the thin basin of the large LCO). Unstable branch (dashed): critical initial "
                "pitch in (0, 0.5 rad] and plunge in (0, 3], all other states zero, for ū ≤ ū_L.",
                "",
            )
            self.save(plot.amplitude_diagram(branches, flutter_speed=self.uL, show_zero=False,
                                             title=f"Fig. {fig_no}: subcritical LCO amplitude, p = {p}"),
                      f"fig{fig_no:02d}_sub_branch_p{p}.png")
            self.amplitude_tables(fig_no, branches, FOM)

    def fig14(self) -> None:
        from . import plot

        self.say("[fig 14] fifth-order spring configurations")
        us = self.uL * self.cfg.grid(0.85, 1.2, SUB_QUICK)
        branches, styles = {}, {}
        colours = ["tab:blue", "tab:red", "tab:green"]
        per_config = []
        for i, params in enumerate((SUB, *FIG14_EXTRA)):
            b = self.sub_branches(params, ["3-mode (+Wagner)"], 3, us, "Fig. 14")
            per_config.append((params, b))
            for label, v in b.items():
                lab = f"{_key(params)}, {label}"
                branches[lab] = v
                styles[lab] = dict(color=colours[i], marker=None if label == FOM else "o",
                                   linewidth=1.6 if label == FOM else 0.9)
        self.md(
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
        )
        self.save(plot.amplitude_diagram(branches, flutter_speed=self.uL, show_zero=False, styles=styles,
                                         title="Fig. 14: subcritical LCO amplitude, three fifth-order springs"),
                  "fig14_fifth_order_configurations.png")
        for params, b in per_config:
            self.md(f"**{_key(params)}**", "")
            self.amplitude_tables(14, b, FOM)

    # --------------------------------------------------------------- FD builds
    def fd_section(self) -> list[FdBuildRecord]:
        cfg = self.cfg
        self.say("[fd] finite-difference ROM builds")
        cases = paper_cases.fd_cases()
        if not cfg.fd_all:
            cases = [c for c in cases if c.params is SUB and c.modes == "2-mode"][:1]
        rows = []
        for c in cases:
            pk = _key(c.params)
            an = self.rom(c.params, c.modes, c.p)
            fd = self.rom(c.params, c.modes, c.p, method="fd")
            kw: dict[str, Any] = dict(t_eval=cfg.t_eval)
            if c.kind == "gust":
                kw["gust"] = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
            else:
                kw["alpha0"] = np.radians(5.0 if c.params is SUPER else 13.0)
            sa = an.simulate(c.u, cfg.t_end, **kw)
            sf = fd.simulate(c.u, cfg.t_end, **kw)
            amp_a, amp_f = lcorom.lco_amplitude(sa), lcorom.lco_amplitude(sf)
            rows.append(FdBuildRecord(
                configuration=pk, modes=c.modes, p=c.p, m=an.m, residual_evals=fd.residual_evals,
                analytic_ms=self.build_time[(pk, c.modes, c.p, "analytic")] * 1e3,
                fd_ms=self.build_time[(pk, c.modes, c.p, "fd")] * 1e3, case=f"{c.kind} at ū = {c.u}",
                max_dalpha_deg=float(np.degrees(np.max(np.abs(sf.alpha - sa.alpha)))),
                max_dxi=float(np.max(np.abs(sf.xi - sa.xi))),
                rel_dy=float(np.max(np.abs(sf.y - sa.y)) / np.max(np.abs(sa.y))),
                pitch_amp_diff_pct=_pct(amp_f.pitch, amp_a.pitch)))
        self.md(*paper_report.fd_builds(rows, cfg.t_end, cfg.fd_all))
        return rows

    def orbits_section(self, critical_pitch: dict[str, Any]) -> SubcriticalOrbitsRecord:
        self.say("[fig 15] subcritical periodic orbits by continuation")
        rec = self.timed("Fig. 15 continuation", FOM, lambda: paper_compute.subcritical_orbits(
            self.aerofoil(SUB), self.rom(SUB, SUB_ROM, 3), (FOM, f"ROM {SUB_ROM}"), critical_pitch))
        name = "fig15_subcritical_orbits.png"
        self.md(*paper_report.subcritical_orbits(rec, name))
        self.save(paper_figures.subcritical_orbits(rec), name, link=False)
        return rec

    def timing_section(self, total: float) -> None:
        self.md("## Timings (time.perf_counter, wall clock)", "")
        self.md(f"Whole run: **{total:.1f} s** ({'--quick' if self.cfg.quick else 'full'}; {self.threads} "
                "threads; sweeps run in parallel over ū inside the library).", "")
        groups: dict[tuple[str, str], list[float]] = {}
        for what, model, dt in self.timings:
            kind = "time-history runs" if what.endswith(" run") else ("sweeps" if "sweep" in what else "other")
            groups.setdefault((kind, "full order" if model.startswith(FOM) else "ROM"), []).append(dt)
        mean = {k: sum(v) / len(v) for k, v in groups.items()}
        ratio = [mean[(c, "ROM")] / mean[(c, "full order")] for c in ("time-history runs", "sweeps")
                 if (c, "ROM") in mean and (c, "full order") in mean]
        self.md("Totals (sweep times include the bisections of the unstable branches and, for Figs. 12–14, "
                "three stable sweeps from different α(0)). On average a ROM call took "
                + " and ".join(f"{r:.1f}×" for r in ratio)
                + " the time of the corresponding full-order call (time histories, sweeps): the built-in FOM "
                "has only n = 10 states with a cheap linear-plus-quintic residual, while a ROM evaluates "
                "hundreds of monomials and takes more RK45 steps at the same tolerances; the ROM pays off "
                "only for a large FOM.", "")
        self.md(*_table(["category", "model", "calls", "total (s)", "mean per call (s)"],
                        [[k[0], k[1], len(v), float(sum(v)), float(sum(v) / len(v))]
                         for k, v in sorted(groups.items())]))
        self.md(*_table(["what", "model", "wall time (s)"], [[a, b, float(c)] for a, b, c in self.timings]))
        rows = [[k[0], k[1], k[2], k[3], v * 1e3] for k, v in self.build_time.items()]
        self.md("ROM builds:", "")
        self.md(*_table(["configuration", "modes", "p", "method", "build (ms)"], rows))

    def report(self, total: float) -> str:
        cfg = self.cfg
        head = [
            "# lcorom — reproduction of Gai & Timme (2016)",
            "",
            f"Generated by `python -m lcorom paper{' --quick' if cfg.quick else ''}` (lcorom {lcorom.__version__}). "
            f"All ROMs are built once at ū_L = {self.uL:.5f} with Taylor order K = 5. "
            f"Sweeps: {cfg.n_grid} points per branch, t_end = {cfg.t_end:g}. Pitch in degrees, plunge ξ in "
            "semi-chords, time τ nondimensional.",
            "",
        ]
        return "\n".join(head + self.lines) + "\n"


def _pct(a: float, ref: float) -> float:
    if not (math.isfinite(a) and math.isfinite(ref)) or ref == 0.0:
        return math.nan
    return 100.0 * (a - ref) / ref


def _rel_errors(v, ref) -> tuple[np.ndarray, int]:
    v, ref = np.asarray(v, dtype=float), np.asarray(ref, dtype=float)
    has_v = np.isfinite(v) & (v > 0)
    has_r = np.isfinite(ref) & (ref > 0)
    both = has_v & has_r
    return 100.0 * np.abs(v[both] - ref[both]) / ref[both], int(np.sum(has_v != has_r))


def _max(e: np.ndarray) -> float:
    return float(np.max(e)) if e.size else math.nan


def _mean(e: np.ndarray) -> float:
    return float(np.mean(e)) if e.size else math.nan


def _fold(branch) -> float:
    p = np.asarray(branch.pitch, dtype=float)
    ok = np.isfinite(p) & (p > 0)
    return float(np.min(np.asarray(branch.u)[ok])) if ok.any() else math.nan


def _ratio(u: Any, uL: float) -> Any:
    return u / uL if isinstance(u, float) and math.isfinite(u) else u


def compute(out: str, quick: bool) -> PaperResults:
    """Computes every figure and table, writes the figures (PNG) and report.md into `out`, and
    returns the result records."""
    import matplotlib

    matplotlib.use("Agg")
    start = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    cfg = Config.make(quick)
    p = Paper(out, cfg)
    gust = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    all_modes = paper_cases.ALL_MODES
    flutter = p.flutter_section()
    p.fig1()
    p.fig3()
    p.fig4()
    p.transient(5, "supercritical LCO from initial pitch 5°, ū = 6.599", SUPER, 6.599,
                ["critical", "2-mode"], alpha0=np.radians(5.0))
    p.transient(6, "supercritical LCO from a 1−cos gust, ū = 6.599", SUPER, 6.599, all_modes, gust=gust)
    p.fig7_8()
    p.fig9()
    p.transient(10, "subcritical LCO from initial pitch 13°, ū = 6.097", SUB, 6.097,
                ["critical", "2-mode"], alpha0=np.radians(13.0))
    p.transient(11, "subcritical LCO from a 1−cos gust, ū = 6.097", SUB, 6.097, all_modes, gust=gust)
    p.fig12_13()
    p.fig14()
    orbits = p.orbits_section({lab: p.sub_p3[lab][1] for lab in (FOM, f"ROM {SUB_ROM}")})
    fd = p.fd_section()
    total = time.perf_counter() - start
    p.timing_section(total)
    path = os.path.join(out, "report.md")
    with open(path, "w", encoding="utf-8") as f:
        f.write(p.report(total))
    print(f"wrote {path} and {len(p.figures)} figures in {total:.1f} s", flush=True)
    return PaperResults(cfg, flutter, fd, orbits, list(p.figures), path, total)


def run(out: str, quick: bool) -> int:
    """Writes the paper's figures (PNG) and report.md into `out`; returns an exit status."""
    compute(out, quick)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(sys.argv[1] if len(sys.argv) > 1 else "paper-out", "--quick" in sys.argv))
