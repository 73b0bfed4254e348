"""Cost of the wing's analyses versus its size: runs crates/rom-core/examples/wing_scaling.rs in a fresh
process per N, fits the exponent of each cost against n (least squares on log-log), and
prints a Markdown table.

Run: python3 benches/wing_scaling.py [N ...]   (default N = 10 30 100 300 1000 3000 10000)
     python3 benches/wing_scaling.py --from FILE ...   (tabulate saved JSON lines)
The example is built first (cargo build --release --example wing_scaling).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
EXE = os.path.join(ROOT, "target", "release", "examples", "wing_scaling")

# (key in the example's JSON, label, unit scale, unit)
COLUMNS = [
    ("eigen_s", "(a) 6 pairs, shift_invert::nearest", 1.0, "s"),
    ("flutter_s", "(b) stability::flutter", 1.0, "s"),
    ("lu_s", "pencil LU", 1.0, "s"),
    ("solve_s", "pencil solve", 1e3, "ms"),
    ("modes_s", "(c′) 3 ROM modes, stability::rightmost", 1.0, "s"),
    ("rom_s", "(c) FD ROM build", 1.0, "s"),
    ("rom_mb", "(c) peak memory", 1.0, "MB"),
    ("residual_s", "(d) residual", 1e6, "µs"),
    ("rom_rhs_s", "(d) ROM rhs", 1e6, "µs"),
    ("rom_lco_s", "(e) ROM LCO run", 1.0, "s"),
    ("full_lco_s", "(e) full-order BDF", 1.0, "s"),
]


def run(n_el: int) -> dict:
    out = subprocess.run([EXE, str(n_el)], capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def slope(xs: list[float], ys: list[float]) -> float | None:
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if y and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx


def main(argv: list[str]) -> None:
    if argv[:1] == ["--from"]:
        # Tabulate JSON lines saved from earlier runs (one file or more).
        rows = []
        for path in argv[1:]:
            with open(path, encoding="utf-8") as fh:
                rows += [json.loads(line) for line in fh if line.startswith("{")]
        rows.sort(key=lambda r: r["n"])
    else:
        ns = [int(a) for a in argv] or [10, 30, 100, 300, 1000, 3000, 10000]
        subprocess.run(["cargo", "build", "--release", "-p", "rom-core", "--example", "wing_scaling"], cwd=ROOT, check=True)
        rows = []
        for n_el in ns:
            r = run(n_el)
            print(json.dumps(r), file=sys.stderr, flush=True)
            rows.append(r)
    cols = [c for c in COLUMNS if any(c[0] in r for r in rows)]
    print("| N | n | " + " | ".join(f"{c[1]} ({c[3]})" for c in cols) + " |")
    print("|---" * (2 + len(cols)) + "|")
    for r in rows:
        cells = [f"{r[c[0]] * c[2]:.3g}" if r.get(c[0]) is not None and c[0] in r else "–" for c in cols]
        print(f"| {r['N']} | {r['n']} | " + " | ".join(cells) + " |")
    fit = []
    for c in cols:
        xs = [r["n"] for r in rows if c[0] in r]
        ys = [r[c[0]] for r in rows if c[0] in r]
        s = slope(xs, ys)
        fit.append("–" if s is None else f"n^{s:.2f}")
    print("| exponent | | " + " | ".join(fit) + " |")
    print()
    print("| N | U_F (m/s) | ω_F (rad/s) | biorthonormal defect | FD evaluations | stored terms | "
          "ROM tip twist | full tip twist | speed-up | error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        def g(k, fmt="{}"):
            v = r.get(k)
            return "–" if v is None else fmt.format(v)
        errors = "; ".join(f"{k}: {r[k]}" for k in r if k == "error" or k.endswith("_error")) or "–"
        print(
            f"| {r['N']} | {g('flutter_u', '{:.6f}')} | {g('flutter_omega', '{:.6f}')} | "
            f"{g('biorthonormal_defect', '{:.1e}')} | {g('rom_evals')} | {g('rom_terms')} | "
            f"{g('rom_lco_tip_twist', '{:.5f}')} | {g('full_lco_tip_twist', '{:.5f}')} | {g('speedup', '{:.0f}×')} | "
            f"{errors} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
