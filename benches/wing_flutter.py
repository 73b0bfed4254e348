"""Flutter point and in-vacuo frequencies of the Goland wing versus N, from Python.

Run: .venv/bin/python benches/wing_flutter.py [N ...]   (default N = 64 500 1000 3000 10000)
Prints N, n, U_F (m/s), omega_F (rad/s), Re lambda at U_F, the time of Wing.flutter() over its
default range with the process's peak memory after it (run one N per process for that N's
own peak), the three lowest natural frequencies and their time.
"""

import resource
import sys
import time

import lcorom


def main(ns):
    for n_el in ns:
        w = lcorom.Wing(n_elements=n_el)
        t = time.perf_counter()
        f = w.flutter()
        dt = time.perf_counter() - t
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t = time.perf_counter()
        om = w.natural_frequencies(3)
        dn = time.perf_counter() - t
        print(
            f"{n_el} {w.n} {f.u:.6f} {f.frequency:.6f} {f.eigenvalue.real:.2e} {dt:.2f} s"
            f" peak {peak:.0f} MB"
            f"  natural {om} {dn:.2f} s",
            flush=True,
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [64, 500, 1000, 3000, 10000])
