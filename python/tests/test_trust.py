"""Answers that a check inside lcorom can show to be wrong are errors, not results."""

import numpy as np
import pytest

import lcorom


def merging(w, u, wg):
    """A 2 × 2 block whose real eigenvalues 0.2 ± √(1 − u) merge at u = 1 into the complex
    pair 0.2 ± i√(u − 1), born unstable (no Hopf crossing), beside a stable oscillator
    −0.1 ± i, so that a complex pair exists at every u."""
    a, b, x, y = w
    return np.array([0.2 * a + b, -(u - 1.0) * a + 0.2 * b,
                     -0.1 * x - y, x - 0.1 * y])


def test_two_real_eigenvalues_merging_into_an_unstable_pair_are_no_flutter_point():
    m = lcorom.Model.from_function(merging, 4)
    with pytest.raises(RuntimeError, match="no Hopf point in"):
        m.flutter(u_min=0.5, u_max=2.0)


def test_a_genuine_crossing_next_to_it_is_still_found():
    # The same block with the oscillator's damping −0.1 replaced by u − 1.5: a Hopf
    # crossing at u = 1.5 (frequency 1) after the merge at u = 1 is skipped over.
    def crossing(w, u, wg):
        a, b, x, y = w
        return np.array([-0.2 * a + b, -(u - 1.0) * a - 0.2 * b,
                         (u - 1.5) * x - y, x + (u - 1.5) * y])

    f = lcorom.Model.from_function(crossing, 4).flutter(u_min=0.5, u_max=2.0)
    assert f.u == pytest.approx(1.5, abs=1e-10)
    assert f.frequency == pytest.approx(1.0, abs=1e-10)


def test_modes_handed_in_must_be_eigenpairs_of_the_model():
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    e = af.eigen(uf)
    k = int(np.argmax(np.where(e.values.imag > 0, e.values.real, -np.inf)))
    lam, right, left = e.values[[k]], e.right[:, [k]], e.left[:, [k]]
    # Three times the true eigenvalue with the true vectors: refused, naming the mode.
    with pytest.raises(ValueError, match=r"eigenvalues: mode 0 .* is not an eigenpair"):
        lcorom.Rom.from_modes(af, uf, 3.0 * lam, right, left, order=3, param_order=1)
    with pytest.raises(ValueError, match=r"eigenvalues: mode 0"):
        lcorom.Rom.from_modes(af, uf, 3.0 * lam, right, left, order=3, param_order=1, method="fd")
    # The true pair builds the same ROM as Rom.build on "critical".
    a = lcorom.Rom.from_modes(af, uf, lam, right, left, order=3, param_order=1)
    b = lcorom.Rom.build(af, uf, ["critical"], order=3, param_order=1)
    for (xa, ca), (xb, cb) in zip(a.terms, b.terms):
        assert np.array_equal(xa, xb) and np.allclose(ca, cb, rtol=1e-12, atol=1e-14)


def test_booleans_and_negative_counts_are_not_sizes():
    f = lambda w, u, wg: -w  # noqa: E731
    with pytest.raises(ValueError, match="n: must be an integer, not a bool"):
        lcorom.Model.from_function(f, True)
    m = lcorom.Model.from_function(f, 2)
    for k, match in ((-1, "k: must be an integer of at least 1, got -1"),
                     (True, "k: must be an integer, not a bool")):
        with pytest.raises(ValueError, match=match):
            m.eigen(1.0, k=k)
