"""`lcorom paper --quick` reproduces every figure and writes the report."""

import os
import subprocess
import sys

FIGURES = [1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]


def test_paper_quick_writes_all_figures_and_the_report(tmp_path):
    out = tmp_path / "paper"
    r = subprocess.run(
        [sys.executable, "-m", "lcorom", "paper", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    names = os.listdir(out)
    for k in FIGURES:
        pngs = [n for n in names if n.startswith(f"fig{k:02d}") and n.endswith(".png")]
        assert pngs, f"figure {k} missing from {sorted(names)}"
        assert all(os.path.getsize(out / n) > 10_000 for n in pngs)
    report = (out / "report.md").read_text()
    for needle in ("6.285", "-0.1393", "-1.802", "-0.03178", "residual"):
        assert needle in report, needle
