"""Wall time of a full subcritical amplitude diagram: 40 values of ū, the stable branch
from α(0) = 20° and the bisected unstable branch (pitch and plunge), for the full-order
model and the three-mode ROM. Usage: python benches/lco_diagram.py"""

import time

import numpy as np

import lcorom


def diagram(model, us):
    t0 = time.perf_counter()
    lcorom.stable_branch(model, us, alpha0=np.radians(20.0), progress=False)
    t1 = time.perf_counter()
    lcorom.unstable_branch(model, us, progress=False)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1


def main():
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    u_l = af.flutter_speed()
    us = np.linspace(0.85, 1.2, 40) * u_l
    rom = lcorom.Rom.build(af, u_l, ["critical", -0.0438 + 0.0759j, -0.03178])
    print("40-point subcritical diagram, t_end = 3000, rtol 1e-8, atol 1e-10")
    for name, model in (("full order", af), ("three-mode ROM", rom)):
        s, u = diagram(model, us)
        print(f"{name:<15} stable {s:6.2f} s  unstable {u:6.2f} s  total {s + u:6.2f} s")


if __name__ == "__main__":
    main()
