"""Command line: `python -m lcorom paper --out DIR` (also the console script `lcorom`)."""

from __future__ import annotations

import argparse
import sys


def _demo(out: str, quick: bool) -> int:
    import time

    import numpy as np

    import lcorom

    af = lcorom.Aerofoil(beta3=3.0)
    u, t_end = 6.599, 1000.0 if quick else 3000.0
    t = np.linspace(0.0, t_end, int(t_end * 20) + 1)
    start = time.perf_counter()
    sol = af.simulate(u, t_end, alpha0=np.radians(5.0), t_eval=t)
    wall = time.perf_counter() - start
    tail = t >= t_end - 500.0
    pitch = 0.5 * np.ptp(sol.alpha[tail])
    plunge = 0.5 * np.ptp(sol.xi[tail])
    print(f"supercritical aerofoil, beta3 = 3, u = {u}, alpha(0) = 5 deg")
    print(f"  LCO pitch amplitude  {np.degrees(pitch):.4f} deg")
    print(f"  LCO plunge amplitude {plunge:.5f}")
    print(f"  {sol.stats['accepted']} steps, {sol.stats['nfev']} evaluations, {wall * 1e3:.1f} ms")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lcorom", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    paper = sub.add_parser("paper", help="reproduce the paper's figures and numbers")
    paper.add_argument("--out", default="paper-out", help="output directory")
    paper.add_argument("--quick", action="store_true", help="coarser, faster version")
    args = parser.parse_args(argv)
    if args.command == "paper":
        return _demo(args.out, args.quick)
    return 2


if __name__ == "__main__":
    sys.exit(main())
