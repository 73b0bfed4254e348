"""`simulate(..., outputs=..., method=...)`: recording chosen outputs instead of the state,
and the implicit BDF integrator for full-order models."""

import threading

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


def test_events_are_located_at_the_exact_zeros_by_either_method():
    # x'' + 2ζx' + x = 0 from x = 1, x' = −ζ: x = e^{−ζt} cos(ω_d t), ω_d = √(1 − ζ²), so x
    # rises through zero exactly at t = (3π/2 + 2kπ)/ω_d.
    zeta = 0.05
    wd = np.sqrt(1.0 - zeta**2)
    m = lcorom.Model.from_function(
        lambda w, u, wg: np.array([w[1], -w[0] - 2.0 * zeta * w[1]]), 2, positive=False
    )

    def rising(t, w):
        return w[0]

    rising.direction = 1.0
    exact = (1.5 * np.pi + 2.0 * np.pi * np.arange(5)) / wd
    for method, tol in (("RK45", 1e-8), ("BDF", 1e-5)):
        sol = m.simulate(0.0, 30.0, w0=[1.0, -zeta], rtol=1e-10, atol=1e-12, method=method,
                         events=rising)
        assert len(sol.t_events) == 1 and len(sol.t_events[0]) == 5
        np.testing.assert_allclose(sol.t_events[0], exact, atol=tol)
        assert sol.y_events[0].shape == (5, 2)
        assert np.abs(sol.y_events[0][:, 0]).max() < 1e-10
    # A terminal event ends the run at its first zero; a falling one is not counted.
    def first(t, w):
        return w[0]

    first.terminal, first.direction = True, 1.0
    falling = lambda t, w: w[0]  # noqa: E731
    falling.direction = -1.0
    sol = m.simulate(0.0, 30.0, w0=[1.0, -zeta], rtol=1e-10, atol=1e-12,
                     events=[falling, first])
    assert sol.t[-1] == sol.t_events[1][0] and abs(sol.t[-1] - exact[0]) < 1e-8
    np.testing.assert_allclose(sol.t_events[0], [0.5 * np.pi / wd], atol=1e-8)
    # Without events there are none to report.
    assert m.simulate(0.0, 1.0, w0=[1.0, 0.0]).t_events is None


def test_events_of_a_reduced_model_see_its_reconstructed_state_and_errors_pass_through():
    af = lcorom.Aerofoil()
    rom = lcorom.Rom.build(af, af.flutter_speed(), ["critical"])
    t = np.linspace(0.0, 600.0, 60001)
    dense = rom.simulate(6.0, 600.0, alpha0=0.05, t_eval=t, rtol=1e-10, atol=1e-13)
    sol = rom.simulate(6.0, 600.0, alpha0=0.05, rtol=1e-10, atol=1e-13,
                       events=lambda t, w: w[1])
    # Expected: the sign changes of α on a 0.01 grid of the same run, and α ≈ 0 at each.
    crossings = np.flatnonzero(np.diff(np.sign(dense.alpha)) != 0)
    assert len(sol.t_events[0]) == len(crossings) > 10
    assert np.all(np.abs(sol.t_events[0] - t[crossings]) <= 0.01)
    assert sol.y_events[0].shape == (len(crossings), 10)
    assert np.abs(sol.y_events[0][:, 1]).max() < 1e-12

    class Boom(Exception):
        pass

    def bad(t, w):
        if t > 10.0:
            raise Boom("from the event")
        return w[1]

    with pytest.raises(Boom):
        af.simulate(6.0, 100.0, alpha0=0.05, events=bad)
    # The exception ends the run: a Python model is evaluated up to the step after it only.
    reached = []

    def residual(w, u, wg):
        x, y = w
        return np.array([y, -x])

    osc = lcorom.Model.from_function(residual, 2, state_names=["x", "y"])
    with pytest.raises(Boom):
        osc.simulate(1.0, 1e4, w0=[1.0, 0.0], events=lambda t, w: reached.append(t) or bad(t, w))
    assert 10.0 < max(reached) < 12.0
    with pytest.raises(ValueError, match="events"):
        af.simulate(6.0, 1.0, alpha0=0.05, events=5)
    with pytest.raises(ValueError, match=r"events\[0\]"):
        af.simulate(6.0, 1.0, alpha0=0.05, events=lambda t, w: float("nan"))


def test_an_rk45_run_evaluates_a_python_model_on_the_calling_thread():
    # Where a Python model's residual runs is visible to it: on the thread that called
    # simulate for RK45 (no hand-over to a worker), on lcorom's workers for BDF. The
    # values are the same either way (the same residual, integrated by the same method).
    seen = set()

    def residual(w, u, wg):
        seen.add(threading.get_ident())
        x, y = w
        s = (u - 1.0) - 2.0 * (x * x + y * y)
        return np.array([s * x - y, x + s * y])

    m = lcorom.Model.from_function(residual, 2, state_names=["x", "y"])
    here = m.simulate(1.5, 20.0, w0=[0.1, 0.0])
    assert seen == {threading.get_ident()}
    found = {}

    def other():
        seen.clear()
        found["y"] = m.simulate(1.5, 20.0, w0=[0.1, 0.0]).y
        found["seen"] = set(seen)
        found["me"] = threading.get_ident()

    t = threading.Thread(target=other)
    t.start()
    t.join()
    assert found["seen"] == {found["me"]}
    np.testing.assert_array_equal(found["y"], here.y)
    seen.clear()
    m.simulate(1.5, 20.0, w0=[0.1, 0.0], method="BDF")
    assert seen and threading.get_ident() not in seen


@pytest.mark.parametrize("how", ["RK45", "BDF", "ROM"])
def test_simulate_reports_progress_through_its_time_span_and_a_callback_can_stop_it(
    aerofoil, how
):
    # progress(done, 100) with the percent of [0, t_end] done, increasing, ending at the whole
    # span; the run is the one without progress; an exception from the callback stops the
    # run and is raised as it is (the callback runs on the waiting thread, every 20 ms).
    if how == "ROM":
        system, kw = lcorom.Rom.build(aerofoil, aerofoil.flutter_speed()), {}
    else:
        system, kw = aerofoil, {"method": how}
    seen = []
    sol = system.simulate(6.6, 300.0, alpha0=0.05, progress=lambda d, t: seen.append((d, t)),
                          **kw)
    assert seen and seen[-1] == (100, 100)
    assert all(t == 100 for _, t in seen)
    assert all(a < b for (a, _), (b, _) in zip(seen, seen[1:]))
    plain = system.simulate(6.6, 300.0, alpha0=0.05, **kw)
    np.testing.assert_array_equal(sol.y, plain.y)

    class Enough(Exception):
        pass

    def stop(done, total):
        raise Enough(done)

    # Long enough that the waiting thread polls it at least once (seconds for BDF).
    t_end = 2e6 if how != "BDF" else 2e5
    with pytest.raises(Enough):
        system.simulate(6.6, t_end, alpha0=0.05, t_eval=[0.0, t_end], max_steps=10**8,
                        progress=stop, **kw)
    with pytest.raises(ValueError, match="progress"):
        system.simulate(6.6, 1.0, alpha0=0.05, progress="yes", **kw)
