"""Flutter boundaries in two parameters (`lcorom.flutter_boundary`): the aerofoil's
flutter speed versus elastic-axis position a_h and mass ratio μ, its Bautin point in β₃
with β₅ > 0, and the Goland wing (with a nonlinear root spring) versus air density from
10 km to sea level (ISA). Times, points, and the check of each point against the
one-parameter flutter search at that p. Figures into DIR when given.

Run: python benches/flutter_boundary.py [DIR]
     python benches/flutter_boundary.py --wing N    (the wing's curve alone at N elements:
                                                    points, time, peak memory)
"""

from __future__ import annotations

import sys
import time

import numpy as np

import lcorom

# ISA density (kg/m³) at 10 km and at sea level.
RHO_10KM, RHO_SL = 0.4135, 1.225


def isa_altitude(rho: float) -> float:
    """Altitude (km) of the ISA troposphere at density ρ: ρ/ρ₀ = (1 − 0.0065h/288.15)^4.2559."""
    return 288.15 / 6.5 * (1.0 - (rho / RHO_SL) ** (1.0 / 4.2559))


def run(name, model, p, p_range, check, **kw):
    t = time.perf_counter()
    fb = lcorom.flutter_boundary(model, p, p_range, **kw)
    dt = time.perf_counter() - t
    worst = max(abs(u / check(q).u - 1.0) for q, u in zip(fb.p, fb.u))
    print(f"\n{name}: {len(fb)} points in {dt:.3g} s; {fb.end}; "
          f"max |u/u_search − 1| = {worst:.1e}")
    print(f"| {p} | u_F | frequency | l1 | criticality |")
    print("|---|---|---|---|---|")
    step = max(1, len(fb) // 6)
    for i in list(range(0, len(fb) - 1, step)) + [len(fb) - 1]:
        print(f"| {fb.p[i]:.4g} | {fb.u[i]:.6f} | {fb.frequency[i]:.6f} | {fb.l1[i]:.4e} | "
              f"{fb.criticality[i]} |")
    for sp in fb.special_points:
        print(f"special: {sp['kind']} at {p} = {sp['p']:.6e}, u = {sp['u']:.6f}, "
              f"l1 = {sp['l1']:.2e}, l2 = {sp['l2']:.6e}")
    return fb


ROOT = dict(root_stiffness=3e5, damping_stiffness=1e-4, beta3=-3.0, beta5=20.0)


def wing_only(n):
    import resource

    wing = lcorom.Wing(n_elements=n, **ROOT)
    t = time.perf_counter()
    fb = lcorom.flutter_boundary(wing, "rho", (RHO_10KM, RHO_SL), u_min=40.0, u_max=400.0)
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"N = {n} (n = {wing.n}): {len(fb)} points in {dt:.1f} s, {fb.end}; U_F from "
          f"{fb.u[0]:.4f} to {fb.u[-1]:.4f} m/s, {sorted(set(fb.criticality))}; "
          f"peak {peak:.0f} MB")


def main(argv):
    if argv[:1] == ["--wing"]:
        wing_only(int(argv[1]))
        return
    out = argv[0] if argv else None
    spring = dict(beta3=3.0)
    boundaries = {
        "a_h": run("Aerofoil (β₃ = 3), elastic axis", lcorom.Aerofoil(**spring), "a_h",
                   (-0.6, -0.2), lambda v: lcorom.Aerofoil(a_h=v, **spring).flutter()),
        "mu": run("Aerofoil (β₃ = 3), mass ratio", lcorom.Aerofoil(**spring), "mu",
                  (50.0, 200.0), lambda v: lcorom.Aerofoil(mu=v, **spring).flutter()),
        "beta3": run("Aerofoil (β₅ = 20), cubic spring", lcorom.Aerofoil(beta5=20.0), "beta3",
                     (-1.0, 1.0), lambda v: lcorom.Aerofoil(beta3=v, beta5=20.0).flutter()),
    }
    root = ROOT
    for n in (8, 100):
        wing = lcorom.Wing(n_elements=n, **root)
        fb = run(f"Goland wing N = {n} (n = {wing.n}), softening root spring, air density",
                 wing, "rho", (RHO_10KM, RHO_SL),
                 lambda v, n=n: lcorom.Wing(n_elements=n, rho=v, **root).flutter(40.0, 400.0),
                 u_min=40.0, u_max=400.0)
        print("altitude (km):", np.round([isa_altitude(r) for r in fb.p[:: max(1, len(fb) // 6)]], 2))
        boundaries[f"wing{n}"] = fb
    if out:
        import os

        import matplotlib

        matplotlib.use("Agg")
        from lcorom import plot

        os.makedirs(out, exist_ok=True)
        for key, fb in boundaries.items():
            plot.flutter_boundary(fb, title=key).savefig(os.path.join(out, f"boundary_{key}.png"),
                                                         dpi=110)
        print("figures in", out)


if __name__ == "__main__":
    main(sys.argv[1:])
