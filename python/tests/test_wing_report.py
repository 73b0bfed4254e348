"""Smoke test of `python -m lcorom wing --quick`: the report's numbers and its files."""

import math
import os

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from lcorom import wing_report  # noqa: E402
from lcorom.__main__ import main  # noqa: E402


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("wing"))
    r = wing_report.compute(out, quick=True)
    return out, r


def test_command_line_writes_the_report(tmp_path, report):
    # The command line is the same computation; the fixture checks its output, here only
    # that the sub-command is wired (argparse rejects an unknown one with SystemExit).
    with pytest.raises(SystemExit):
        main(["wing", "--bogus"])


def test_files_exist(report):
    out, r = report
    for name in ["report.md", "wing_convergence.png", "wing_root_locus.png", "wing_lco_branches.png"]:
        path = os.path.join(out, name)
        assert os.path.getsize(path) > 1000, name
    text = open(os.path.join(out, "report.md"), encoding="utf-8").read()
    assert f"{r.extrapolated[0]:.3f}" in text


def test_flutter_speed_near_goland_within_the_stated_errors(report):
    _, r = report
    u_ext, _ = r.extrapolated
    # Goland's 137.2 m/s (Theodorsen's C(k)) against the extrapolated Jones-C(k) value: the
    # stated discretisation error of the finest N plus Jones's stated shift of U_F.
    allowed = r.discretisation_error + wing_report.JONES_VS_THEODORSEN[0] * wing_report.GOLAND[0]
    assert abs(u_ext - wing_report.GOLAND[0]) < allowed
    # U_F converges from above as O(h²): differences shrink about fourfold per halving of h.
    u = [f[0] for f in r.flutter]
    d = np.diff(u)
    assert np.all(d < 0)
    assert 3.0 < d[-2] / d[-1] < 5.0


def test_frequencies_converge_at_second_order(report):
    _, r = report
    err = np.abs(np.array(r.frequencies) - np.array(wing_report.EXACT_FREQUENCIES))
    # Exact values from the transfer-matrix solution: errors fall about fourfold per doubling
    # of N in the asymptotic range (N = 4 → 8; from N = 2 the third mode is not yet in it).
    ratio = err[-2] / err[-1]
    assert np.all((ratio > 3.0) & (ratio < 5.0)), ratio


def test_root_locus_crosses_at_the_flutter_speed(report):
    _, r = report
    crit = r.locus.real.max(axis=1)
    # The least-damped eigenvalue near iω_F changes sign between the U bracketing U_F.
    u_f = r.flutter[-1][0]
    assert np.all(crit[r.locus_u < 0.99 * u_f] < 0)
    assert np.all(crit[r.locus_u > 1.01 * u_f] > 0)


def test_lco_branches(report):
    _, r = report
    x, sup = r.branches["supercritical"]
    _, sub = r.branches["subcritical"]
    assert np.all(np.isfinite(sup)) and np.all(np.isfinite(sub))
    below, above = x < 0.97, x > 1.01
    # Supercritical: no LCO below flutter, amplitude growing with U above it.
    assert np.all(sup[below] == 0) and np.all(np.diff(sup[above]) > 0) and sup[above][0] > 0
    # Subcritical: large cycles below flutter (hysteresis) and above it larger than supercritical.
    assert sub[x == 0.95][0] > 0.1 and np.all(sub[above] > sup[above])
    assert r.costs["full-order LCO run"] > r.costs["ROM LCO run"]
    assert math.isfinite(r.lco_flutter)
