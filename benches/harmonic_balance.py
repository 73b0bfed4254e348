"""The full model's limit cycle by harmonic balance from a ROM's (`lcorom.harmonic_balance`):
cost, and agreement with the full model's own references.

- The aerofoil, super- and subcritical, from the ROMs of `benches/rom_check.py`: against
  the full model's continued branch (shooting), with each ROM's true error and its
  `Rom.check` estimate.
- The Goland wing with the root spring (N elements, β₃ = 100), from the FD ROM on the
  critical pair and its two nearest complex neighbours: against a BDF run settled over
  400 periods (`bdf` on the command line; slow beyond N = 10).

Run: python benches/harmonic_balance.py [aerofoil] [wing N ...] [bdf]
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

import lcorom
from rom_check import AEROFOIL_SETS, aerofoil_roms, branch_amplitude, wing_truth


def aerofoil():
    print("| model | modes | U/U_F | HB (s) | Newton | Krylov | evaluations | HB − branch | true error | check |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    sets = {k: v for k, v in AEROFOIL_SETS.items() if k != "critical + Wagner"}
    for label, af, uf, full, name, rom in aerofoil_roms(sets):
        for ratio in (1.01, 1.05, 1.1, 1.2):
            u = ratio * uf
            t = time.perf_counter()
            try:
                hb = lcorom.harmonic_balance(af, u, rom)
            except (RuntimeError, ValueError) as e:
                print(f"| aerofoil {label} | {name} | {ratio} | – | – | – | – | – | – | {str(e)[:50]} |")
                continue
            cost = time.perf_counter() - t
            a = hb["amplitude"]["alpha"]
            ref = branch_amplitude(full, u, "alpha")
            try:
                c = rom.check(af, u, state="alpha")
                est, true = f"{c.amplitude_error:+.2e}", f"{(c.amplitude - a) / a:+.2e}"
            except RuntimeError:
                est, true = "refused", "–"
            print(f"| aerofoil {label} | {name} | {ratio} | {cost:.3f} | {hb['newton_steps']} | "
                  f"{hb['krylov_iterations']} | {hb['evaluations']} | {(a - ref) / ref:+.1e} | "
                  f"{true} | {est} |", flush=True)


def wing(n_elements, bdf):
    spring = dict(root_stiffness=3e5, damping_stiffness=1e-4)
    lin = lcorom.Wing(n_elements=n_elements, **spring)
    f = lin.flutter(40.0, 200.0)
    values = np.asarray(lin.eigen(f.u, k=8, sigma=f.eigenvalue).values)
    values = values[(values.imag > 0) & (np.abs(values - f.eigenvalue) > 1e-6 * abs(f.eigenvalue))]
    near = [complex(v) for v in values[np.argsort(np.abs(values - f.eigenvalue))][:2]]
    w = lcorom.Wing(n_elements=n_elements, beta3=100.0, **spring)
    rom = lcorom.Rom.build(w, f.u, ["critical", *near], method="fd")
    for ratio in (1.02, 1.05, 1.1):
        u = ratio * f.u
        t = time.perf_counter()
        hb = lcorom.harmonic_balance(w, u, rom)
        cost = time.perf_counter() - t
        a = hb["amplitude"]["tip_twist"]
        # The ROM's own amplitude, and the check's estimate where it gives one.
        rom_amplitude = lcorom.stable_branch(rom, [u], w0=hb["w"][0], t_end=400.0 * hb["period"],
                                             states=["tip_twist"]).amplitude("tip_twist")[0]
        try:
            est = f"{rom.check(w, u, state='tip_twist').amplitude_error:+.3e}"
        except RuntimeError:
            est = "refused"
        row = (f"| wing N = {n_elements} (n = {w.n}) | {ratio} | {cost:.2f} | {hb['newton_steps']} | "
               f"{hb['krylov_iterations']} | {hb['evaluations']} | {rom_amplitude / a - 1.0:+.3e} | "
               f"{est}")
        if bdf:
            t = time.perf_counter()
            ref = wing_truth(w, u, hb["period"])
            row += f" | {(a - ref) / ref:+.1e} | {time.perf_counter() - t:.1f}"
        print(row + " |", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS of the process {peak:.0f} MB")


def main(argv):
    bdf = "bdf" in argv
    if "aerofoil" in argv or len(argv) == 0:
        aerofoil()
    if "wing" in argv:
        ns = [int(a) for a in argv if a.isdigit()] or [10]
        print("| model | U/U_F | HB (s) | Newton | Krylov | evaluations | true error (HB) | check | HB − BDF | BDF (s) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for n in ns:
            wing(n, bdf)


if __name__ == "__main__":
    main(sys.argv[1:])
