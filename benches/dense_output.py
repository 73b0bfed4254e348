"""Cost of dense output from Python: the supercritical aerofoil (β₃ = 3) at ū = 6.599 from
α(0) = 0.0873 rad over 3000 time units, without `t_eval` (output at every step), with one
output time, and with N equally spaced output times. The cost per output value is the
extra time over the one-output run divided by N·n. Medians of alternating repetitions.
Usage: python benches/dense_output.py [repeats]
"""

import statistics
import sys
import time

import numpy as np

import lcorom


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
        print(f"floor numpy.ones(({n_out}, {af.n})): wall {f * 1e3:.2f} ms, cpu {c * 1e3:.2f} ms"
              f" = {f / (n_out * af.n) * 1e9:.2f} / {c / (n_out * af.n) * 1e9:.2f} ns per value")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 9)
