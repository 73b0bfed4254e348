"""Cost of dense output from Python: the supercritical aerofoil (β₃ = 3) at ū = 6.599 from
α(0) = 0.0873 rad over 3000 time units, without `t_eval` (output at every step), with one
output time, and with N equally spaced output times. The cost per output value is the
extra time over the one-output run divided by N·n. Medians of alternating repetitions.
The floor is numpy.ones of the output's shape (allocating and writing that much fresh
memory); the peer is scipy's solve_ivp (RK45, same tolerances) on the same model in its
numpy form (benches/python_vs_scipy.py) with the same t_eval.
Usage: python benches/dense_output.py [repeats]
"""

import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import lcorom
from python_vs_scipy import numpy_rhs


def main(repeats=9):
    af = lcorom.Aerofoil(beta3=3.0)
    grids = {"every step": None, "t_eval=[3000]": np.array([3000.0])}
    for n_out in (60_001, 600_001):
        grids[f"t_eval: {n_out}"] = np.linspace(0.0, 3000.0, n_out)
    times = {k: [] for k in grids}
    cpu = {k: [] for k in grids}
    for _ in range(repeats):
        for name, te in grids.items():
            c0, t0 = time.process_time(), time.perf_counter()
            sol = af.simulate(6.599, 3000.0, alpha0=0.0873, t_eval=te)
            _ = sol.y
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
            del sol
    # The floor: allocating and writing the same number of doubles in fresh memory.
    floor = {}
    for n_out in (60_001, 600_001):
        ts, cs = [], []
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            a = np.ones((n_out, af.n))
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
            del a
        floor[n_out] = (statistics.median(ts), statistics.median(cs))
    med = {k: statistics.median(v) for k, v in times.items()}
    mcpu = {k: statistics.median(v) for k, v in cpu.items()}
    base, cbase = med["t_eval=[3000]"], mcpu["t_eval=[3000]"]
    print(f"{'output':<16} {'wall':>10} {'cpu':>10} {'wall / every step':>18} {'ns/value wall':>14} {'ns/value cpu':>13}")
    for name, te in grids.items():
        per = cper = ""
        if te is not None and te.size > 1:
            per = f"{(med[name] - base) / (te.size * af.n) * 1e9:.2f}"
            cper = f"{(mcpu[name] - cbase) / (te.size * af.n) * 1e9:.2f}"
        print(f"{name:<16} {med[name] * 1e3:7.2f} ms {mcpu[name] * 1e3:7.2f} ms "
              f"{med[name] / med['every step']:18.1f} {per:>14} {cper:>13}")
    for n_out, (f, c) in floor.items():
        name = f"t_eval: {n_out}"
        print(f"floor numpy.ones(({n_out}, {af.n})): wall {f * 1e3:.2f} ms, cpu {c * 1e3:.2f} ms"
              f" = {f / (n_out * af.n) * 1e9:.2f} / {c / (n_out * af.n) * 1e9:.2f} ns per value;"
              f" lcorom / floor: wall {med[name] / f:.2f}, cpu {mcpu[name] / c:.2f}")
    # The peer on the longest grid (fewer repetitions: it is slow).
    w0 = np.zeros(af.n)
    w0[1] = 0.0873
    rhs = numpy_rhs(af, 6.599, w0)
    te = grids["t_eval: 600001"]
    peer = []
    for _ in range(max(3, repeats // 3)):
        t0 = time.perf_counter()
        solve_ivp(rhs, (0.0, 3000.0), w0, method="RK45", rtol=1e-8, atol=1e-10, t_eval=te)
        peer.append(time.perf_counter() - t0)
    sp = statistics.median(peer)
    print(f"scipy solve_ivp RK45, t_eval: 600001: {sp * 1e3:.1f} ms wall = "
          f"{sp / med['t_eval: 600001']:.1f}x lcorom")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 9)
