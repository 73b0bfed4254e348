"""Branch and critical-disturbance functions on models other than the aerofoil.

Expected values: the Hopf normal form ṙ = μr + a r³ + b r⁵, φ̇ = ω (lcorom.HopfNormalForm) has
limit cycles of radius r with a r² + b r⁴ = −μ, μ = u − u_c, exactly; in Cartesian states the
half peak-to-peak of x (and of y) on a cycle is r, and of s = x + y it is √2·r. Its flow is
rotationally symmetric, so a start at (a, 0) ends on the large cycle exactly when a exceeds the
unstable radius: the critical disturbance is that radius.
"""

import numpy as np
import pytest

import lcorom


def hopf_residual(w, u, wg, a=1.0, b=-1.0):
    r2 = w[0] ** 2 + w[1] ** 2
    s = u - 1.0 + r2 * (a + b * r2)
    return np.array([s * w[0] - w[1] + wg, s * w[1] + w[0]])


def test_stable_branch_of_the_hopf_model_has_the_exact_radius():
    h = lcorom.HopfNormalForm(omega=1.0, a=-1.0, b=0.0, u_c=1.0)
    us = np.array([1.04, 1.09])
    br = lcorom.stable_branch(h, us, w0=[0.5, 0.0], t_end=600.0, dt=0.05, rtol=1e-10, atol=1e-12)
    assert br.names == ["x", "y"]
    exact = np.sqrt(us - 1.0)
    np.testing.assert_allclose(br.amplitude("x"), exact, rtol=1e-4)
    np.testing.assert_allclose(br.amplitude("y"), exact, rtol=1e-4)
    assert br.status == ["settled", "settled"]
    with pytest.raises(ValueError, match="alpha"):
        br.pitch


def test_named_outputs_of_a_python_model_are_measured():
    m = lcorom.Model.from_function(
        hopf_residual, 2, state_names=["x", "y"], outputs={"s": [1.0, 1.0]}, positive=False
    )
    assert m.outputs == ["s"]
    u = 0.9  # μ = −0.1: stable cycle of the subcritical form at r² = (1 + √(1 − 4·0.1))/2
    r_big = np.sqrt((1 + np.sqrt(1 - 0.4)) / 2)
    br = lcorom.stable_branch(m, [u], w0=[1.2, 0.0], t_end=400.0, dt=0.05, states=["s", "x"],
                              rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(br.amplitude("s"), np.sqrt(2) * r_big, rtol=1e-4)
    np.testing.assert_allclose(br.amplitude("x"), r_big, rtol=1e-4)
    with pytest.raises(ValueError, match="states"):
        lcorom.stable_branch(m, [u], w0=[1.2, 0.0], states=["nope"])


def test_critical_disturbance_is_the_unstable_radius():
    h = lcorom.HopfNormalForm(omega=1.0, a=1.0, b=-1.0, u_c=1.0)
    u = 0.9
    r_small, r_big = h.lco_radii(u)
    a = lcorom.critical_disturbance(h, u, state="x", hi=1.2, tol=1e-5, t_end=400.0)
    assert abs(a - r_small) < 2e-5
    # The aerofoil-named shorthand is the same search.
    assert lcorom.critical_alpha0(h, u, hi=1.2, tol=1e-5, component="x", t_end=400.0) == a
    # The same along a general direction, measured by an output.
    m = lcorom.Model.from_function(
        hopf_residual, 2, state_names=["x", "y"], outputs={"s": [1.0, 1.0]}, positive=False
    )
    d = np.array([1.0, 1.0]) / np.sqrt(2.0)
    a = lcorom.critical_disturbance(m, u, direction=d, probe="s", hi=1.2, tol=1e-5, t_end=400.0)
    assert abs(a - r_small) < 2e-5
    for kwargs in ({}, {"state": "x", "direction": d}):
        with pytest.raises(ValueError, match="state: give the name"):
            lcorom.critical_disturbance(m, u, **kwargs)
    with pytest.raises(ValueError, match="state: the model has no state `z`"):
        lcorom.critical_disturbance(m, u, state="z")
    br = lcorom.unstable_branch(h, [u], states=["y"], hi=[1.2], tol=1e-5, t_end=400.0)
    assert br.status == ["found"]
    assert abs(br.amplitude("y")[0] - r_small) < 2e-5
    with pytest.raises(ValueError, match="probe"):
        lcorom.critical_alpha0(m, u, hi=1.2, direction=d)
    with pytest.raises(ValueError, match="hi"):
        lcorom.unstable_branch(h, [u], states=["y"])


def test_initial_states_by_name_and_histories_by_name():
    # initial={"name": value} sets those states and leaves the others zero: the same run as
    # the full w0, bit for bit; sol["name"] and sol.state("name") are that row of sol.y.
    m = lcorom.Model.from_function(
        hopf_residual, 2, state_names=["x", "y"], outputs={"s": [1.0, 1.0]}, positive=False
    )
    t = np.linspace(0.0, 5.0, 11)
    by_name = m.simulate(1.1, 5.0, initial={"y": 0.3}, t_eval=t)
    full = m.simulate(1.1, 5.0, w0=[0.0, 0.3], t_eval=t)
    assert np.array_equal(by_name.y, full.y)
    assert np.array_equal(by_name["y"], full.y[1]) and np.array_equal(by_name.state("x"), full.y[0])
    rec = m.simulate(1.1, 5.0, initial={"y": 0.3}, t_eval=t, outputs=["s"])
    np.testing.assert_allclose(rec["s"], full.y[0] + full.y[1], rtol=1e-12, atol=1e-15)
    with pytest.raises(KeyError, match="no state or output `z`"):
        by_name["z"]
    with pytest.raises(ValueError, match="name: no state or output `z`"):
        by_name.state("z")
    with pytest.raises(ValueError, match="initial: this model has no state `z`"):
        m.simulate(1.1, 5.0, initial={"z": 0.1})
    with pytest.raises(ValueError, match="initial: give one of w0, initial or alpha0/xi0"):
        m.simulate(1.1, 5.0, initial={"y": 0.1}, w0=[0.0, 0.1])
    with pytest.raises(ValueError, match="initial"):
        m.simulate(1.1, 5.0, initial=[("y", 0.1)])
    # The same keyword in branches and case grids.
    h = lcorom.HopfNormalForm(omega=1.0, a=-1.0, b=0.0, u_c=1.0)
    kw = dict(t_end=600.0, dt=0.05, rtol=1e-10, atol=1e-12)
    a = lcorom.stable_branch(h, [1.04], initial={"x": 0.5}, **kw)
    b = lcorom.stable_branch(h, [1.04], w0=[0.5, 0.0], **kw)
    assert np.array_equal(a.amplitude("x"), b.amplitude("x"))
    res = lcorom.simulate_many(m, [{"u": 1.1, "initial": {"y": 0.3}}], 5.0, t_eval=t, keep="histories")
    assert np.array_equal(res.solutions[0].y, full.y)
    # On a ROM, by the full-order state names.
    af = lcorom.Aerofoil(beta3=3.0)
    rom = lcorom.Rom.build(af, 6.2851, ["critical"], order=3, param_order=1)
    r1 = rom.simulate(6.3, 20.0, initial={"alpha": 0.01}, t_eval=t)
    r2 = rom.simulate(6.3, 20.0, alpha0=0.01, t_eval=t)
    assert np.array_equal(r1.y, r2.y) and np.array_equal(r1["alpha"], r2.alpha)
