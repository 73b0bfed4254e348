"""Eigen-analysis against scipy.linalg.eig and the independent reference model."""

import numpy as np
import pytest
import scipy.linalg

import lcorom
from reference import RefAerofoil


def test_eigenpairs_satisfy_the_eigenproblems_and_biorthonormality():
    af = lcorom.Aerofoil(a_h=-0.2, beta3=3.0)
    a = af.jacobian(4.0)
    values, right, left = af.eigen(4.0)
    np.testing.assert_allclose(a @ right, right * values, atol=1e-13)
    np.testing.assert_allclose(a.T @ left, left * values.conj(), atol=1e-12)
    real = values.imag == 0
    expected = np.diag(np.where(real, 0.5, 1.0))
    np.testing.assert_allclose(left.conj().T @ right, expected, atol=1e-12)
    # Ψᴴ Φ̄ = O for the complex modes, taking one member of each pair.
    upper = np.flatnonzero(values.imag > 0)
    np.testing.assert_allclose(left[:, upper].conj().T @ right[:, upper].conj(), 0.0, atol=1e-12)
    assert np.all(right[:, real].imag == 0) and np.all(left[:, real].imag == 0)
    # Same spectrum as scipy's (LAPACK) eigensolver.
    ref = scipy.linalg.eigvals(a)
    np.testing.assert_allclose(np.sort_complex(values), np.sort_complex(ref), atol=1e-12)
    # Sorted by decreasing real part.
    assert np.all(np.diff(values.real) <= 0)


def test_flutter_speed_matches_lee_and_the_paper():
    af = lcorom.Aerofoil()
    f = af.flutter()
    assert f.u == pytest.approx(6.2851, abs=5e-5)  # paper 6.285, Lee et al. 1999 6.2851
    assert abs(f.eigenvalue.real) < 1e-12
    assert f.frequency == pytest.approx(f.eigenvalue.imag)
    assert af.flutter_speed() == f.u


@pytest.mark.parametrize("a_h", [-0.2, 0.0, 0.3])
def test_flutter_speed_matches_the_reference_model_off_mid_chord(a_h):
    """At a_h = −1/2 the circulatory moment vanishes; other a_h test those terms. The
    reference Jacobian is assembled independently (reference.py) and differentiated
    numerically; its flutter speed is found by bisection on numpy eigenvalues."""
    af, ref = lcorom.Aerofoil(a_h=a_h), RefAerofoil(a_h=a_h)
    u = af.flutter_speed()
    assert u == pytest.approx(ref.flutter_speed(), abs=1e-6)
    if a_h == -0.2:
        assert u == pytest.approx(4.5396, abs=5e-5)
    np.testing.assert_allclose(
        np.sort_complex(af.eigen(u).values),
        np.sort_complex(np.linalg.eigvals(ref.jacobian_fd(u))),
        atol=1e-7,
    )


def test_spectrum_at_flutter_holds_the_papers_eigenvalues():
    af = lcorom.Aerofoil()
    v = af.eigen(af.flutter_speed()).values
    real = np.sort(v[v.imag == 0].real)
    for x in (-0.1393, -1.802, -0.0455, -0.3):  # Küssner and Wagner rates, exact
        assert np.min(np.abs(real - x)) < 1e-12
    assert np.min(np.abs(real + 0.03178)) < 5e-6  # the Wagner mode, paper Sect. 4.2


def test_traced_branches_are_continuous():
    af = lcorom.Aerofoil()
    us = np.linspace(3.0, 9.0, 121)
    tr = af.trace_eigenvalues(us)
    assert tr.shape == (121, 10)
    jumps = np.max(np.abs(np.diff(tr, axis=0)), axis=0)
    # A step of 0.05 in u moves an eigenvalue by at most ~2e-3 here; a branch swap would
    # jump by the gap between eigenvalues (≥ 0.03).
    assert np.all(jumps < 0.01), jumps
    # Each row is the spectrum at that u.
    for i in (0, 60, 120):
        np.testing.assert_allclose(
            np.sort_complex(tr[i]), np.sort_complex(af.eigen(us[i]).values), atol=1e-14
        )
    # The critical branch crosses the imaginary axis at the flutter speed.
    crit = np.argmax(tr[-1].real)
    assert tr[0, crit].real < 0 < tr[-1, crit].real and tr[-1, crit].imag != 0


def test_modal_round_trip_of_five_degrees_pitch():
    """Paper Sect. 4.2: 5° projected on the critical mode comes back as about 3°."""
    af = lcorom.Aerofoil()
    u = af.flutter_speed()
    values, right, left = af.eigen(u)
    w0 = np.zeros(10)
    w0[1] = np.radians(5.0)

    def round_trip(idx):
        z = left[:, idx].conj().T @ w0
        return 2.0 * np.real(right[:, idx] @ z)

    crit = [int(np.argmin(np.abs(values - 0.084044j)))]
    two = crit + [int(np.argmin(np.abs(values - (-0.0438 + 0.0759j))))]
    a1, a2 = np.degrees(round_trip(crit)[1]), np.degrees(round_trip(two)[1])
    assert 2.5 < a1 < 3.5
    assert abs(a2 - 5.0) < 0.5 * abs(a1 - 5.0)
    # With all modes, one member per pair, the round trip is the identity.
    upper = np.flatnonzero(values.imag >= 0)
    w = np.real(right[:, upper] @ (left[:, upper].conj().T @ w0)) * 2.0
    np.testing.assert_allclose(w, w0, atol=1e-14)


def test_coarse_trace_follows_the_fine_one():
    """With the first-order eigenvalue prediction a grid of 13 points over [3, 9] (Δū = 0.5)
    follows the same branches as a fine grid of 481 points (Δū = 0.0125, containing it)."""
    af = lcorom.Aerofoil()
    fine_us = np.linspace(3.0, 9.0, 481)
    fine = af.trace_eigenvalues(fine_us)
    us = np.linspace(3.0, 9.0, 13)
    coarse = af.trace_eigenvalues(us)
    idx = [int(np.argmin(np.abs(fine_us - u))) for u in us]
    np.testing.assert_allclose(coarse, fine[idx], atol=1e-12)


def test_tracing_k_modes_on_the_dense_path_keeps_their_columns_of_the_full_trace():
    # The aerofoil (10 states) takes the dense path: the k complex modes of largest real
    # part at us[0], as the matching columns of the full trace.
    af = lcorom.Aerofoil()
    us = np.linspace(3.0, 9.0, 13)
    full = af.trace_eigenvalues(us)
    upper = np.flatnonzero(full[0].imag > 0)
    columns = upper[np.argsort(-full[0, upper].real)][:2]
    np.testing.assert_array_equal(af.trace_eigenvalues(us, k=2), full[:, columns])
    for bad in (0, 11):
        with pytest.raises(ValueError, match="k"):
            af.trace_eigenvalues(us, k=bad)


def test_eigen_rejects_invalid_velocity():
    af = lcorom.Aerofoil()
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="u"):
            af.eigen(bad)
    with pytest.raises(ValueError, match="us"):
        af.trace_eigenvalues([1.0, -2.0])
