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
