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
    for _ in range(repeats):
        for name, te in grids.items():
            t0 = time.perf_counter()
            sol = af.simulate(6.599, 3000.0, alpha0=0.0873, t_eval=te)
            _ = sol.y
            times[name].append(time.perf_counter() - t0)
            del sol
    # The floor: allocating and writing the same number of doubles in fresh memory.
    floor = {}
    for n_out in (60_001, 600_001):
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            a = np.ones((n_out, af.n))
            ts.append(time.perf_counter() - t0)
            del a
        floor[n_out] = statistics.median(ts)
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["t_eval=[3000]"]
    print(f"{'output':<16} {'median':>10} {'ratio to every step':>20} {'ns per value':>13}")
    for name, te in grids.items():
        per = ""
        if te is not None and te.size > 1:
            per = f"{(med[name] - base) / (te.size * af.n) * 1e9:13.2f}"
        print(f"{name:<16} {med[name] * 1e3:8.2f} ms {med[name] / med['every step']:20.1f} {per:>13}")
    for n_out, f in floor.items():
        print(f"floor: numpy.ones(({n_out}, {af.n})) {f * 1e3:8.2f} ms = {f / (n_out * af.n) * 1e9:.2f} ns per value")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 9)
