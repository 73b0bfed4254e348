"""A grid of 1-cosine gusts (length 5–50 × intensity 0.005–0.05, t0 = 5): a serial loop of `simulate` calls against
one `simulate_many` call, for the full aerofoil and a four-mode ROM.

Usage: .venv/bin/python benches/gust_grid.py [points per axis, default 100]
"""

import sys
import time

import numpy as np

import lcorom


def main(k=100):
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    u_l = af.flutter_speed()
    u = 0.95 * u_l
    t_end = 300.0
    # The paper's four modes, selected at the flutter speed (where their eigenvalues are
    # quoted); the parameter terms carry the ROM to 0.95 u_L.
    rom = lcorom.Rom.build(af, u_l, ["critical", -0.0438 + 0.0759j, -0.1393, -0.03178])
    lengths = np.linspace(5.0, 50.0, k)
    intensities = np.linspace(0.005, 0.05, k)
    cases = [
        dict(u=u, gust=lcorom.OneMinusCosine(w0=w0, length=lg, t0=5.0))
        for lg in lengths
        for w0 in intensities
    ]
    print(f"{k} x {k} = {len(cases)} gusts, u = {u:.4f}, t_end = {t_end}")
    for name, model in (("full order (n = 10)", af), ("ROM (m = 4)", rom)):
        t0 = time.perf_counter()
        loop = np.array(
            [np.max(np.abs(model.simulate(u, t_end, gust=c["gust"]).alpha)) for c in cases]
        )
        t_loop = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = lcorom.simulate_many(model, cases, t_end, progress=False)
        t_batch = time.perf_counter() - t0
        err = np.max(np.abs(res.peak("alpha") - loop) / loop)
        print(
            f"{name:20s} loop {t_loop:7.2f} s  simulate_many {t_batch:7.2f} s  "
            f"speed-up {t_loop / t_batch:5.2f}  max rel. peak difference {err:.1e}  "
            f"largest peak {np.degrees(loop.max()):.3f} deg"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
