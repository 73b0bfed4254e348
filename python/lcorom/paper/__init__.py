"""Reproduce the figures and numbers of Gai & Timme (2016), Sect. 4, on the built-in aerofoil.

``compute(out, quick)`` writes ``fig01_term_counts.png`` … ``fig15_subcritical_orbits.png``
and ``report.md`` into `out` and returns the result records (``PaperResults``); ``run`` is the
command-line entry. Layout: ``lcorom.paper.cases`` (parameter sets, mode sets, grids,
settings), ``.computations`` (computations returning records), ``.report`` (records → Markdown),
``.figures`` (records → figures); this module only orchestrates: which cases, in which
order, progress messages, saving. All reduced models are built once at the flutter point ū_L
and compared with the full-order model (FOM) at other ū and under a gust, as in the paper. The
command line is ``python -m lcorom paper --out DIR [--quick]``.

Numerical choices made here (the paper does not state them) are written into the report:
time grid, transient window of the error tables, initial conditions of the branch sweeps.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import numpy as np

import lcorom

from . import cases as paper_cases
from . import computations as paper_compute
from . import figures as paper_figures
from . import report as paper_report
from .cases import (
    CRIT,
    FIG9_SOFT,
    FIG9_SUPER,
    FIG14_EXTRA,
    FOM,
    GUST,
    PAPER_REAL_EIGENVALUES,
    STRUCT2,
    SUB,
    SUB_ROM,
    SUPER,
    WAGNER,
    Config,
)
from .computations import (
    AmplitudeRecord,
    Beta3Record,
    EigenTraceRecord,
    FdBuildRecord,
    FlutterRecord,
    SubcriticalOrbitsRecord,
    TermCountRecord,
    TimingRecord,
    TransientRecord,
)

__all__ = ["CRIT", "GUST", "STRUCT2", "WAGNER", "PAPER_REAL_EIGENVALUES", "Config", "PaperResults", "compute", "run"]


@dataclass
class PaperResults:
    """Result records of one ``lcorom paper`` run (numbers, not Markdown) and the files written.
    ``transients`` and ``amplitudes`` are keyed by figure number (5, 6, 10, 11 and 7, 8, 12, 13);
    ``springs`` holds the three configurations of Fig. 14 (baseline first)."""

    config: Config
    flutter: FlutterRecord
    term_counts: TermCountRecord
    traces: EigenTraceRecord
    transients: dict[int, TransientRecord]
    amplitudes: dict[int, AmplitudeRecord]
    beta3: Beta3Record
    springs: list[AmplitudeRecord]
    orbits: SubcriticalOrbitsRecord
    fd_builds: list[FdBuildRecord]
    timing: TimingRecord
    figures: list[str]
    report: str  # path of report.md
    seconds: float


class _Output:
    """The report's lines and the figure files written so far, in order."""

    def __init__(self, out: str):
        self.out = out
        self.lines: list[str] = []
        self.figures: list[str] = []

    def md(self, lines: list[str]) -> None:
        self.lines.extend(lines)

    def save(self, fig, name: str) -> None:
        import matplotlib.pyplot as plt

        fig.savefig(os.path.join(self.out, name), dpi=110)
        plt.close(fig)
        self.figures.append(name)


def _say(msg: str) -> None:
    print(msg, flush=True)


def compute(out: str, quick: bool) -> PaperResults:
    """Computes every figure and table, writes the figures (PNG) and report.md into `out`, and
    returns the result records."""
    import matplotlib

    matplotlib.use("Agg")
    start = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    cfg = Config.make(quick)
    o = _Output(out)
    pc, pr, pf = paper_compute, paper_report, paper_figures
    models = pc.Models(lcorom.Aerofoil().flutter().u)
    ul = models.u_flutter

    _say("[flutter] flutter point and eigenvalues")
    flutter = pc.flutter_point(models.aerofoil({}))
    o.md(pr.flutter(flutter))

    _say("[fig 1] number of terms per order (Table 1)")
    counts = pc.term_counts(models.aerofoil(SUB), ul)
    name = "fig01_term_counts.png"
    o.save(pf.term_counts(), name)
    o.md(pr.term_counts(counts, name))

    _say("[fig 3] torsional spring")
    name = "fig03_spring.png"
    o.save(pf.spring({"supercritical, β3 = 3": models.aerofoil(SUPER),
                      "subcritical, β3 = −3, β5 = 20": models.aerofoil(SUB)}), name)
    o.md(pr.spring(name))

    _say("[fig 4] eigenvalue tracing")
    traces = pc.eigenvalue_trace(models.aerofoil({}), np.linspace(1.0, 10.0, cfg.n_trace))
    name = "fig04_eigenvalue_traces.png"
    o.save(pf.eigenvalue_traces(traces, models.aerofoil({}), ul), name)
    o.md(pr.eigenvalue_traces(traces.us.size, name))

    gust = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    transients: dict[int, TransientRecord] = {}

    def transient(fig_no: int, title: str, params: dict, u: float, modesets: list[str], **kw) -> None:
        _say(f"[fig {fig_no}] {title}")
        rec = transients[fig_no] = pc.transient(models, cfg, fig_no, title, params, u, modesets, **kw)
        name = f"fig{fig_no:02d}_{'gust' if rec.gust else 'pitch'}_{'super' if params is SUPER else 'sub'}.png"
        o.md(pr.transient(rec, name))
        o.save(pf.transient(rec, cfg.plot_window, cfg.zoom), name)

    amplitudes: dict[int, AmplitudeRecord] = {}
    all_modes = paper_cases.ALL_MODES
    transient(5, "supercritical LCO from initial pitch 5°, ū = 6.599", SUPER, 6.599,
              ["critical", "2-mode"], alpha0=np.radians(5.0))
    transient(6, "supercritical LCO from a 1−cos gust, ū = 6.599", SUPER, 6.599, all_modes, gust=gust)

    _say("[fig 7/8] supercritical branch, full order")
    fom_super = pc.supercritical_reference(models, cfg)
    for fig_no, p in ((7, 1), (8, 3)):
        _say(f"[fig {fig_no}] supercritical LCO amplitude, p = {p}")
        rec = amplitudes[fig_no] = pc.supercritical_amplitudes(models, cfg, fig_no, p, fom_super)
        name = f"fig{fig_no:02d}_super_branch_p{p}.png"
        o.save(pf.supercritical_amplitudes(rec), name)
        o.md(pr.supercritical_amplitudes(rec, name))

    _say("[fig 9] amplitudes and flutter onset for several β3")
    beta3 = pc.beta3_study(models, cfg, FIG9_SUPER + FIG9_SOFT)
    name = "fig09_beta3_study.png"
    o.save(pf.beta3_study(beta3), name)
    o.md(pr.beta3_study(beta3, name))

    transient(10, "subcritical LCO from initial pitch 13°, ū = 6.097", SUB, 6.097,
              ["critical", "2-mode"], alpha0=np.radians(13.0))
    transient(11, "subcritical LCO from a 1−cos gust, ū = 6.097", SUB, 6.097, all_modes, gust=gust)

    # The full-order subcritical branches are shared by Figs. 12, 13 and 14 (baseline).
    fom_sub = None
    for fig_no, p in ((12, 1), (13, 3)):
        _say(f"[fig {fig_no}] subcritical stable and unstable branches, p = {p}")
        if fom_sub is None:
            fom_sub = pc.subcritical_reference(models, cfg, SUB, f"Fig. {fig_no}")
        rec = amplitudes[fig_no] = pc.subcritical_amplitudes(
            models, cfg, fig_no, SUB, ["critical", "2-mode", SUB_ROM], p, fom_sub)
        name = f"fig{fig_no:02d}_sub_branch_p{p}.png"
        o.save(pf.subcritical_amplitudes(rec), name)
        o.md(pr.subcritical_amplitudes(rec, name))

    _say("[fig 14] fifth-order spring configurations")
    # The baseline's branches are those of Fig. 13 (same three-mode ROM, p = 3, same grid).
    springs = [pc.amplitude_record(14, SUB, 3, cfg, ul, [fom_sub, amplitudes[13].pair(f"ROM {SUB_ROM}")])]
    for params in FIG14_EXTRA:
        fom = pc.subcritical_reference(models, cfg, params, "Fig. 14")
        springs.append(pc.subcritical_amplitudes(models, cfg, 14, params, [SUB_ROM], 3, fom))
    name = "fig14_fifth_order_configurations.png"
    o.save(pf.fifth_order_springs(springs), name)
    o.md(pr.fifth_order_springs(springs, name))

    _say("[fig 15] subcritical periodic orbits by continuation")
    rom_label = f"ROM {SUB_ROM}"
    orbits = pc.subcritical_orbits(models.aerofoil(SUB), models.rom(SUB, SUB_ROM, 3), (FOM, rom_label),
                                   {lab: amplitudes[13].pair(lab).unstable for lab in (FOM, rom_label)})
    name = "fig15_subcritical_orbits.png"
    o.md(pr.subcritical_orbits(orbits, name))
    o.save(pf.subcritical_orbits(orbits), name)

    _say("[fd] finite-difference ROM builds")
    cases = paper_cases.fd_cases()
    if not cfg.fd_all:
        cases = [c for c in cases if c.params is SUB and c.modes == "2-mode"][:1]
    fd = [pc.fd_build(models, cfg, c) for c in cases]
    o.md(pr.fd_builds(fd, cfg.t_end, cfg.fd_all))

    # Timings in the order the calls ran (a figure's record times its ROM sweeps; the shared
    # full-order branches are timed in their own records).
    timed = [traces, transients[5], transients[6], fom_super, amplitudes[7], amplitudes[8], beta3,
             transients[10], transients[11], fom_sub, amplitudes[12], amplitudes[13]]
    for rec in springs[1:]:
        timed += [rec.reference, rec]
    timed.append(orbits)
    total = time.perf_counter() - start
    timing = pc.timing_summary([t for rec in timed for t in rec.timings], models.builds, total, max(1, os.cpu_count() or 1), cfg.quick)
    o.md(pr.timings(timing))

    path = os.path.join(out, "report.md")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(pr.head(cfg, ul, lcorom.__version__) + o.lines) + "\n")
    print(f"wrote {path} and {len(o.figures)} figures in {total:.1f} s", flush=True)
    return PaperResults(cfg, flutter, counts, traces, transients, amplitudes, beta3, springs, orbits, fd, timing,
                        list(o.figures), path, total)


def run(out: str, quick: bool) -> int:
    """Writes the paper's figures (PNG) and report.md into `out`; returns an exit status."""
    compute(out, quick)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(sys.argv[1] if len(sys.argv) > 1 else "paper-out", "--quick" in sys.argv))
