"""`lcorom paper --quick`: the result records against independent sources, and the report.

One quick run (module fixture) supplies the records; every expected value comes from the
paper / DESIGN.md, from the independent numpy reference model (reference.py), or from a direct
library call made here, as noted at each assertion."""

import math
import os

import numpy as np
import pytest

import lcorom
from lcorom import paper
from lcorom.paper_cases import FOM, GUST, STRUCT2, SUB, SUB_ROM, WAGNER
from reference import RefAerofoil

FIGURES = [1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    pytest.importorskip("matplotlib")
    return paper.compute(str(tmp_path_factory.mktemp("paper")), quick=True)


@pytest.fixture(scope="module")
def ref_flutter():
    """ū_L and the spectrum of A(ū_L) from the independent reference model (FD Jacobian of a
    separate transcription of Eqs. 13–25, bisection on the largest real part)."""
    ref = RefAerofoil()
    u = ref.flutter_speed(lo=5.0, hi=7.0, tol=1e-9)
    return u, np.linalg.eigvals(ref.jacobian_fd(u))


def test_flutter_speed_and_frequency(res, ref_flutter):
    u_ref, vals = ref_flutter
    fl = res.flutter
    # Paper / Lee et al. (1999): ū_L = 6.2851 (4 decimals).
    assert abs(fl.u - 6.2851) < 5e-5
    # The reference model's bisection, and the library's own call outside the report code.
    assert abs(fl.u - u_ref) < 1e-6
    assert abs(fl.u - lcorom.Aerofoil().flutter_speed()) < 1e-9
    # Frequency: imaginary part of the reference model's critical eigenvalue; paper ≈ 0.0840.
    crit = vals[np.argmax(vals.real)]
    assert abs(fl.frequency - abs(crit.imag)) < 1e-6
    assert abs(fl.frequency - 0.0840) < 5e-5


@pytest.mark.parametrize(
    "paper_value, tol",
    [(0.0840j, 5e-5), (STRUCT2, 5e-5), (GUST, 5e-5), (WAGNER, 5e-6)],
    ids=["critical", "second structural", "gust", "Wagner"],
)
def test_eigenvalues_match_design_values(res, ref_flutter, paper_value, tol):
    # DESIGN.md / paper Sect. 4, to the digits stated there (half a unit of the last digit).
    m = res.flutter.match(complex(paper_value))
    assert abs(m.computed.real - complex(paper_value).real) < tol
    assert abs(abs(m.computed.imag) - abs(complex(paper_value).imag)) < tol
    # The same eigenvalue of the independent reference Jacobian.
    _, vals = ref_flutter
    assert np.min(np.abs(vals - m.computed)) < 1e-5


def test_subcritical_fold_against_direct_continuation(res):
    rec = res.orbits
    ul = rec.u_flutter
    u_f, a_f = rec.model(FOM).fold
    assert 0.93 < u_f / ul < 0.95
    # A direct continuation of the full-order model, independent of the report code.
    af = lcorom.Aerofoil(**SUB)
    direct = lcorom.continue_orbits(af, 0.8 * ul, 1.2 * ul)
    (u_d, a_d), = direct.folds
    assert abs(u_f - u_d) < 1e-6 * ul and abs(a_f - a_d) < 1e-6 * a_d
    # The 3-mode ROM's fold within 1 % in ū and 3 % in amplitude of the full order's.
    u_r, a_r = rec.model(f"ROM {SUB_ROM}").fold
    assert abs(u_r / u_f - 1) < 0.01 and abs(a_r / a_f - 1) < 0.03
    # Normal form: subcritical cubic coefficient, stabilising quintic one.
    assert rec.l1 > 0 and rec.l2 < 0


def test_critical_pitch_lies_between_the_cycles(res):
    # The critical initial pitch is a point of the unstable cycle's stable manifold on the pitch
    # axis: between the fold and ū_L it lies below the large stable cycle's amplitude and (for
    # this case; measured, not a theorem) above the unstable cycle's.
    rec = res.orbits
    fom = rec.model(FOM)
    u_f = fom.fold[0]
    b = rec.critical_pitch[FOM]
    checked = 0
    for u, a0 in zip(np.asarray(b.u), np.asarray(b.pitch, dtype=float)):
        if not (u_f < u < rec.u_flutter and math.isfinite(a0)):
            continue
        unstable, stable = fom.cycles_at(u)
        assert unstable < a0 < stable
        checked += 1
    assert checked >= 2


def test_report_contains_every_figure(res):
    report = open(res.report, encoding="utf-8").read()
    out = os.path.dirname(res.report)
    for k in FIGURES:
        names = [n for n in res.figures if n.startswith(f"fig{k:02d}")]
        assert names, f"figure {k} missing from {res.figures}"
        for n in names:
            assert f"]({n})" in report
            assert os.path.getsize(os.path.join(out, n)) > 10_000
    assert sorted(n for n in os.listdir(out) if n.endswith(".png")) == sorted(res.figures)
