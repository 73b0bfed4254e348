"""Bring your own model: a pitch–plunge aerofoil with a cubic plunge spring, in numpy.

The built-in `lcorom.Aerofoil` has a polynomial pitch spring only. Here the plunge spring
is hardened too, ξ + γ ξ³, and the model is written in plain numpy (Gai & Timme 2016,
Eqs. 13–25: Wagner and Küssner aerodynamics in ten states), then

1. its flutter point is found (eigenvalues of the finite-difference Jacobian),
2. a reduced model is built by finite differences of the residual on a process pool,
3. the reduced model is saved, and loaded in a fresh process that needs none of this
   file's code: it computes the stable LCO branch and plots it to a PNG.

    python examples/own_model.py [--quick] [--out DIR]

`--quick` builds a smaller model (K = 3, p = 1) and a coarser branch (a few seconds).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import os
import subprocess
import sys

import numpy as np

import lcorom

# Parameters (the paper's, Sect. 4) and the Wagner/Küssner constants (Eqs. 19, 23).
OMEGA_BAR, MU, A_H, X_ALPHA, R_ALPHA = 0.2, 100.0, -0.5, 0.25, 0.5
BETA3, BETA5 = 3.0, 0.0  # pitch spring f_α = α + β₃α³ + β₅α⁵ (supercritical)
GAMMA3 = 2.0  # the new plunge spring: ξ + γ₃ξ³
PSI1, PSI2, EPS1, EPS2 = 0.165, 0.335, 0.0455, 0.3
PSI3, PSI4, EPS3, EPS4 = 0.5792, 0.4208, 0.1393, 1.802
STATES = ["xi", "alpha", "xi_dot", "alpha_dot", "w1", "w2", "w3", "w4", "w5", "w6"]

# The structural equations are linear in the accelerations (ξ'', α''): M acc = −f, with
# the mass matrix including the non-circulatory aerodynamic terms of C_L and C_M.
MASS = np.array(
    [
        [1.0 + 1.0 / MU, X_ALPHA - A_H / MU],
        [X_ALPHA - A_H / MU, R_ALPHA**2 + (A_H**2 + 0.125) / MU],
    ]
)
MASS_INV = np.linalg.inv(MASS)


def residual(W, u, wg, gamma3=GAMMA3):
    """dW/dτ for W (10, k), u (k,), wg (k,): vectorised over the k columns."""
    xi, alpha, xi_d, alpha_d, w1, w2, w3, w4, w5, w6 = W
    b = 0.5 - A_H
    # Wagner part of the circulation (Duhamel integral in the states w1..w4), Eq. (18)
    g = 0.5 * (alpha + xi_d + b * alpha_d)
    for psi, eps, wx, wa in ((PSI1, EPS1, w1, w3), (PSI2, EPS2, w2, w4)):
        g = g + psi * eps * (wa + xi - eps * wx + b * (alpha - eps * wa))
    gg = PSI3 * EPS3 * w5 + PSI4 * EPS4 * w6  # Küssner part, Eq. (21); Ψ_k(0) = 0
    f_alpha = alpha + BETA3 * alpha**3 + BETA5 * alpha**5
    f_xi = xi + gamma3 * xi**3
    # Everything but the accelerations in Eqs. (13) and (14):
    f13 = (OMEGA_BAR / u) ** 2 * f_xi + (alpha_d + 2.0 * (g + gg)) / MU
    f14 = (R_ALPHA / u) ** 2 * f_alpha + (b * alpha_d - 2.0 * (A_H + 0.5) * (g + gg)) / MU
    acc = -(MASS_INV @ np.stack([f13, f14]))
    return np.stack(
        [
            xi_d,
            alpha_d,
            acc[0],
            acc[1],
            xi - EPS1 * w1,
            xi - EPS2 * w2,
            alpha - EPS1 * w3,
            alpha - EPS2 * w4,
            wg - EPS3 * w5,
            wg - EPS4 * w6,
        ]
    )


def model():
    """The aerofoil with the cubic plunge spring as an lcorom model."""
    return lcorom.Model.from_function(residual, 10, state_names=STATES, vectorized=True)


def check_against_builtin():
    """With γ₃ = 0 the model is the built-in aerofoil: compare residuals."""
    af = lcorom.Aerofoil(beta3=BETA3, beta5=BETA5)
    rng = np.random.default_rng(0)
    W = rng.normal(scale=0.2, size=(10, 5))
    u, wg = np.full(5, 6.0), rng.normal(scale=0.1, size=5)
    mine = residual(W, u, wg, gamma3=0.0)
    for p in range(5):
        np.testing.assert_allclose(mine[:, p], af.residual(W[:, p], 6.0, wg[p]), rtol=1e-10, atol=1e-12)


def branch(rom_path, png, us, t_end):
    """Runs in a fresh process: needs only the saved reduced model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rom = lcorom.Rom.load(rom_path)
    b = lcorom.stable_branch(rom, us, alpha0=np.radians(2.0), t_end=t_end, progress=False)
    pitch, plunge = np.degrees(b.pitch), b.plunge
    for u, a, x, s in zip(us, pitch, plunge, b.status):
        print(f"  ū = {u:.4f}: LCO pitch {a:.3f}°, plunge {x:.4f} ({s})")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(us, pitch, "o-", label=f"pitch (ROM m={rom.m}, K={rom.order}, p={rom.param_order})")
    ax.set_xlabel("reduced velocity ū")
    ax.set_ylabel("pitch LCO amplitude (deg)")
    ax2 = ax.twinx()
    ax2.plot(us, plunge, "s--", color="C1", label="plunge")
    ax2.set_ylabel("plunge LCO amplitude")
    ax.set_title(f"aerofoil with cubic plunge spring γ₃ = {GAMMA3}")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper left")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small build and branch")
    ap.add_argument("--out", default="own-model-out", help="output directory")
    ap.add_argument("--branch", nargs=2, metavar=("ROM", "PNG"), help=argparse.SUPPRESS)
    ap.add_argument("--us", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--t-end", type=float, default=3000.0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.branch:  # the fresh process
        branch(*args.branch, np.array([float(x) for x in args.us.split(",")]), args.t_end)
        return

    check_against_builtin()
    m = model()
    f = m.flutter()
    print(f"flutter: ū_L = {f.u:.6f}, frequency {f.frequency:.6f} per unit τ")
    order, param_order = (3, 1) if args.quick else (5, 3)
    # Spawned workers import this file as a module (hence the __main__ guard below) and
    # unpickle the model, whose residual is this module's `residual`.
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        rom = lcorom.Rom.build(
            m, f.u, ["critical", -0.0438 + 0.0759j], order=order, param_order=param_order,
            method="fd", executor=pool, progress=False,
        )
    print(f"built {rom!r} from {rom.residual_evals} residual evaluations on 2 processes")
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "own_model_rom.npz")
    rom.save(path)
    print(f"saved {path}")
    us = np.linspace(f.u, 1.06 * f.u, 3 if args.quick else 7)
    t_end = 1500.0 if args.quick else 3000.0
    # One point of the branch from the full-order model itself, for comparison.
    t = np.arange(0.0, t_end, 0.1)
    full = lcorom.lco_amplitude(m.simulate(us[-1], t_end, alpha0=np.radians(2.0), t_eval=t))
    print(f"full-order model at ū = {us[-1]:.4f}: LCO pitch {np.degrees(full.pitch):.3f}°, "
          f"plunge {full.plunge:.4f} ({full.status})")
    png = os.path.join(args.out, "own_model_branch.png")
    cmd = [sys.executable, os.path.abspath(__file__), "--branch", path, png,
           "--us", ",".join(repr(float(u)) for u in us[1:]), "--t-end", str(t_end)]
    subprocess.run(cmd, check=True)


if __name__ == "__main__":
    main()
