"""`simulate(..., outputs=..., method=...)`: recording chosen outputs instead of the state,
and the implicit BDF integrator for full-order models."""

import numpy as np
import pytest

import lcorom


@pytest.fixture(scope="module")
def aerofoil():
    return lcorom.Aerofoil(beta3=3.0)


def test_recorded_outputs_are_the_rows_of_the_full_state(aerofoil):
    # Recording a subset must give the same numbers as picking rows from the full run
    # (same steps, same continuous extension): equality to the last bit.
    t = np.linspace(0.0, 200.0, 401)
    full = aerofoil.simulate(6.599, 200.0, alpha0=0.05, t_eval=t)
    part = aerofoil.simulate(6.599, 200.0, alpha0=0.05, t_eval=t, outputs=["alpha", "xi"])
    assert part.y.shape == (2, t.size)
    assert part.state_names == ["alpha", "xi"]
    np.testing.assert_array_equal(part.alpha, full.alpha)
    np.testing.assert_array_equal(part.xi, full.xi)


def test_rom_outputs_are_computed_from_the_modal_amplitudes(aerofoil):
    # c·w = 2 Re((cᵀΦ) z) without reconstructing w: equal to the reconstructed rows to
    # rounding (a different summation order).
    uf = aerofoil.flutter_speed()
    rom = lcorom.Rom.build(aerofoil, uf, "critical", order=5, param_order=3)
    t = np.linspace(0.0, 300.0, 601)
    full = rom.simulate(6.599, 300.0, alpha0=0.05, t_eval=t)
    part = rom.simulate(6.599, 300.0, alpha0=0.05, t_eval=t, outputs=["alpha"])
    assert part.y.shape == (1, t.size)
    np.testing.assert_array_equal(part.z, full.z)
    np.testing.assert_allclose(part.alpha, full.alpha, rtol=0, atol=1e-15)


def test_wing_rom_records_a_named_output():
    # The ROM's tip twist computed from z alone, against the wing's own output evaluated
    # on the reconstructed state w = Φz + Φ̄z̄ (a run of zero length returns c·w(0)).
    w = lcorom.Wing(n_elements=4, root_stiffness=5e5, beta3=10.0)
    f = w.flutter(50.0, 300.0)
    rom = lcorom.Rom.build(w, f.u, "critical", order=3, param_order=1)
    w0 = np.zeros(w.n)
    w0[0] = 1e-3  # root pitch
    t = np.linspace(0.0, 0.5, 51)
    part = rom.simulate(1.02 * f.u, 0.5, w0=w0, t_eval=t, outputs=["tip_twist"])
    assert part.y.shape == (1, t.size)
    for k in (0, 25, 50):
        wk = rom.reconstruct(part.z[:, k])
        ref = w.simulate(f.u, 0.0, w0=wk, outputs=["tip_twist"]).y[0, 0]
        assert abs(part.y[0, k] - ref) <= 1e-12 * max(abs(ref), 1e-12)
    assert np.max(np.abs(part.y[0])) > 0.0


def test_bdf_agrees_with_rk45_on_the_aerofoil(aerofoil):
    # Two independent integrators on the same equations: they agree to their tolerances.
    t = np.linspace(0.0, 300.0, 301)
    a = aerofoil.simulate(6.599, 300.0, alpha0=0.05, t_eval=t, rtol=1e-10, atol=1e-12)
    b = aerofoil.simulate(
        6.599, 300.0, alpha0=0.05, t_eval=t, rtol=1e-9, atol=1e-12, method="BDF", outputs=["alpha"]
    )
    assert np.max(np.abs(b.alpha - a.alpha)) < 1e-6


def test_bad_outputs_and_method_raise_value_error(aerofoil):
    with pytest.raises(ValueError, match="outputs"):
        aerofoil.simulate(6.0, 1.0, alpha0=0.01, outputs=["nope"])
    with pytest.raises(ValueError, match="outputs"):
        aerofoil.simulate(6.0, 1.0, alpha0=0.01, outputs=[])
    with pytest.raises(ValueError, match="method"):
        aerofoil.simulate(6.0, 1.0, alpha0=0.01, method="euler")


def test_bdf_runs_gusts_and_honours_max_step(aerofoil):
    """BDF takes a gust and `max_step` as RK45 does. Expected: RK45 at tight tolerance on
    the same equations (the 1-cosine gust from rest below flutter)."""
    gust = lcorom.OneMinusCosine(w0=0.05, length=20.0, t0=10.0)
    t = np.linspace(0.0, 80.0, 81)
    a = aerofoil.simulate(6.0, 80.0, gust=gust, t_eval=t, rtol=1e-11, atol=1e-13)
    b = aerofoil.simulate(6.0, 80.0, gust=gust, t_eval=t, rtol=1e-9, atol=1e-12, method="BDF")
    assert np.max(np.abs(a.alpha)) > 1e-3
    assert np.max(np.abs(b.y - a.y)) < 1e-7
    steps = aerofoil.simulate(6.0, 80.0, gust=gust, rtol=1e-9, atol=1e-12, method="BDF",
                              max_step=0.25)
    assert np.max(np.diff(steps.t)) <= 0.25 * (1 + 1e-12)
    assert {10.0, 30.0} <= set(steps.t.tolist())
