"""The Goland wing's two large analyses from Python, alone and one after the other: six
eigenpairs nearest σ = 70i rad/s at U = 120 m/s (`Wing.eigen(120, k=6, sigma=70j)`), the
flutter point (`Wing.flutter()`), and both on one wing (the flutter search then reuses the
sparsity analysis the eigen-analysis made).

Each (case, repeat) runs in a fresh process, so that its peak memory (ru_maxrss) is its own;
the cases alternate within each repeat.

Run: python benches/wing_eigen_flutter.py [N] [repeats]        (default N = 10000, 3)
"""

from __future__ import annotations

import resource
import sys
import time

from fresh_process import answer_case, run_case

CASES = ("eigen", "flutter", "both")


def case(what: str, n_el: int) -> dict:
    import lcorom

    wing = lcorom.Wing(n_elements=n_el)
    out = {"case": what, "N": n_el}
    w0, c0 = time.perf_counter(), time.process_time()
    if what in ("eigen", "both"):
        wing.eigen(120.0, k=6, sigma=70j)
        out["eigen_s"] = time.perf_counter() - w0
    if what in ("flutter", "both"):
        t = time.perf_counter()
        f = wing.flutter()
        out["flutter_s"] = time.perf_counter() - t
        out["u_f"] = f.u
    out["total_s"] = time.perf_counter() - w0
    out["cpu_s"] = time.process_time() - c0
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv: list[str]) -> None:
    if answer_case(argv, case):
        return
    n_el = int(argv[0]) if argv else 10000
    repeats = int(argv[1]) if len(argv) > 1 else 3
    rows = [r for _ in range(repeats) for what in CASES
            if (r := run_case(__file__, what, str(n_el))) is not None]
    print(f"N = {n_el}")
    print("| case | eigen (s) | flutter (s) | total wall (s) | CPU (s) | peak RSS (MB) | U_F (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        cell = lambda k, f: format(r[k], f) if k in r else "–"  # noqa: E731
        print(f"| {r['case']} | {cell('eigen_s', '.2f')} | {cell('flutter_s', '.2f')} | "
              f"{r['total_s']:.2f} | {r['cpu_s']:.1f} | {r['peak_mb']:.0f} | "
              f"{cell('u_f', '.11f')} |")


if __name__ == "__main__":
    main(sys.argv[1:])
