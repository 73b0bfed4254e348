"""The full-order aerofoil against an independent numpy transcription of the paper's
equations (reference.py) integrated by scipy's DOP853."""

import numpy as np
import pytest

import lcorom
from reference import RefAerofoil, one_minus_cosine

RTOL, ATOL = 1e-10, 1e-12

CASES = {
    # Sect. 4.2, Fig. 5: supercritical, 5° initial pitch, 5 % above flutter.
    "supercritical": dict(params=dict(beta3=3.0), u=6.599, alpha0=np.radians(5.0), gust=None),
    # Sect. 4.3, Fig. 10: subcritical, 13° initial pitch, 3 % below flutter.
    "subcritical": dict(
        params=dict(beta3=-3.0, beta5=20.0), u=6.097, alpha0=np.radians(13.0), gust=None
    ),
    # Sect. 4.2, Fig. 6: 1-cosine gust from rest, W0 = 0.1, L_g = 20, tau0 = 10.
    "gust": dict(params=dict(beta3=3.0), u=6.599, alpha0=0.0, gust=(0.1, 20.0, 10.0)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_simulate_matches_scipy_dop853(name):
    c = CASES[name]
    t_end = 400.0
    t_eval = np.linspace(0.0, t_end, 2001)
    af = lcorom.Aerofoil(**c["params"])
    ref = RefAerofoil(**c["params"])
    w0 = np.zeros(10)
    w0[1] = c["alpha0"]
    gust = lcorom.OneMinusCosine(*c["gust"]) if c["gust"] else None
    ref_gust = one_minus_cosine(*c["gust"]) if c["gust"] else None
    sol = af.simulate(c["u"], t_end, w0=w0, gust=gust, t_eval=t_eval, rtol=RTOL, atol=ATOL)
    exp = ref.simulate(c["u"], t_end, w0, gust=ref_gust, t_eval=t_eval, rtol=RTOL, atol=ATOL)
    assert exp.success
    assert sol.y.shape == (10, t_eval.size)
    np.testing.assert_array_equal(sol.t, t_eval)
    scale = np.max(np.abs(exp.y), axis=1, keepdims=True)
    scale[scale == 0.0] = 1.0  # gust states without a gust are exactly zero in both
    # Both integrators hold a local error of ~1e-10 relative; over ~5 periods the global
    # difference stays below 1e-7 of each state's range.
    err = np.max(np.abs(sol.y - exp.y) / scale)
    assert err < 1e-7, err
    assert np.max(np.abs(sol.alpha)) > 0.01  # the response is not trivially zero


def test_residual_matches_reference_including_initial_condition_terms():
    rng = np.random.default_rng(1)
    for a_h in (-0.5, -0.2, 0.0):
        kw = dict(a_h=a_h, beta3=-3.0, beta5=20.0, zeta_xi=0.01, zeta_alpha=0.02)
        af, ref = lcorom.Aerofoil(**kw), RefAerofoil(**kw)
        for _ in range(5):
            w, w0 = rng.normal(size=10) * 0.3, rng.normal(size=10) * 0.3
            u, wg, t = rng.uniform(2, 8), rng.normal() * 0.1, rng.uniform(0, 30)
            got = af.residual(w, u, wg=wg, t=t, w0=w0)
            exp = ref.residual(w, u, wg, t, w0)
            np.testing.assert_allclose(got, exp, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("pitch_damping", ["derived", "as-printed"])
def test_residual_matches_reference_for_both_pitch_damping_forms(pitch_damping):
    rng = np.random.default_rng(2)
    kw = dict(a_h=-0.3, r_alpha=0.6, zeta_xi=0.03, zeta_alpha=0.05, pitch_damping=pitch_damping)
    af, ref = lcorom.Aerofoil(**kw), RefAerofoil(**kw)
    assert af.params["pitch_damping"] == pitch_damping
    for _ in range(5):
        w = rng.normal(size=10) * 0.3
        u = rng.uniform(2, 8)
        np.testing.assert_allclose(af.residual(w, u), ref.residual(w, u), rtol=1e-12, atol=1e-13)
    # The two forms differ exactly in the pitch damping term (r_alpha^2 against r_alpha).
    other = "as-printed" if pitch_damping == "derived" else "derived"
    w = np.zeros(10)
    w[3] = 1.0
    d = af.residual(w, 4.0) - lcorom.Aerofoil(**{**kw, "pitch_damping": other}).residual(w, 4.0)
    assert np.max(np.abs(d)) > 1e-4


@pytest.mark.parametrize("state, zeta", [("alpha", 0.04), ("xi", 0.02)])
def test_free_oscillation_in_vacuo_decays_with_the_requested_damping_ratio(state, zeta):
    # mu = 1e12 switches the aerodynamics off (every aerodynamic term is O(1/mu)) and
    # x_alpha = 0 decouples the two degrees of freedom, leaving x'' + 2 zeta w x' + w^2 x = 0
    # with w = 1/u (pitch) or omega_bar/u (plunge). Expected, from that equation: the
    # eigenvalues -zeta w +- i w sqrt(1 - zeta^2) and the logarithmic decrement
    # 2 pi zeta / sqrt(1 - zeta^2) over one damped period.
    u, omega_bar = 3.0, 0.2
    af = lcorom.Aerofoil(mu=1e12, x_alpha=0.0, zeta_xi=0.02, zeta_alpha=0.04)
    w = 1.0 / u if state == "alpha" else omega_bar / u
    want = complex(-zeta * w, w * np.sqrt(1.0 - zeta**2))
    vals = af.eigen(u).values
    assert np.min(np.abs(vals - want)) < 1e-9
    period = 2.0 * np.pi / want.imag
    t = np.linspace(0.0, 3.0 * period, 301)
    t[-1] = 3.0 * period
    sol = af.simulate(u, t[-1], t_eval=t, **{f"{state}0": 0.1})
    x = getattr(sol, state)
    delta = np.log(x[0] / x[100])  # t[100] = one damped period: same phase
    assert abs(delta - 2.0 * np.pi * zeta / np.sqrt(1.0 - zeta**2)) < 1e-6
    # and the pitch form as printed damps at zeta_alpha / r_alpha instead
    if state == "alpha":
        printed = lcorom.Aerofoil(
            mu=1e12, x_alpha=0.0, zeta_alpha=0.04, pitch_damping="as-printed"
        ).eigen(u).values
        z = 0.04 / 0.5
        assert np.min(np.abs(printed - complex(-z * w, w * np.sqrt(1 - z * z)))) < 1e-9


def test_invalid_pitch_damping_names_the_argument():
    with pytest.raises(ValueError, match="pitch_damping"):
        lcorom.Aerofoil(pitch_damping="printed")


def test_jacobian_matches_reference_differences():
    for a_h in (-0.5, -0.2, 0.0):
        af, ref = lcorom.Aerofoil(a_h=a_h), RefAerofoil(a_h=a_h)
        for u in (3.0, 6.2851):
            np.testing.assert_allclose(af.jacobian(u), ref.jacobian_fd(u), rtol=1e-7, atol=1e-9)


def test_supercritical_response_settles_on_a_limit_cycle():
    af = lcorom.Aerofoil(beta3=3.0)
    t = np.linspace(0.0, 4000.0, 80001)
    sol = af.simulate(6.599, 4000.0, alpha0=np.radians(5.0), t_eval=t)
    a = sol.alpha
    peaks = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    amp = a[peaks]
    assert amp.size > 40
    # Successive peaks converge: the last ten agree to 1e-6 rad while the growth from 5°
    # to the limit cycle (~11.5°) is far larger.
    assert np.ptp(amp[-10:]) < 1e-6
    assert abs(np.degrees(amp[-1]) - np.degrees(amp[0])) > 3.0
    # The LCO amplitude against the independent transcription (reference.py) integrated by
    # scipy's DOP853 on the same output grid: half peak-to-peak of the last quarter.
    ref = RefAerofoil(beta3=3.0).simulate(6.599, 4000.0, sol.y[:, 0], t_eval=t, rtol=1e-8, atol=1e-10)
    assert ref.success
    want = 0.5 * np.ptp(ref.y[1][t >= 3000.0])
    got = 0.5 * np.ptp(a[t >= 3000.0])
    assert got == pytest.approx(want, rel=1e-5)
    assert lcorom.lco_amplitude(sol).pitch == pytest.approx(want, rel=1e-5)


def test_gust_breakpoints_are_honoured():
    """A short gust inside a long, smooth stretch is not stepped over."""
    af = lcorom.Aerofoil()
    gust = lcorom.OneMinusCosine(0.1, 0.5, 500.0)
    sol = af.simulate(3.0, 600.0, gust=gust)
    assert np.any((sol.t > 500.0) & (sol.t < 500.5))
    assert np.max(np.abs(sol.y[8])) > 0.0  # w5 responded to the gust


def test_sharp_edged_and_tabulated_gusts_agree_with_one_minus_cosine_samples():
    af = lcorom.Aerofoil(beta3=3.0)
    g = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    ts = np.linspace(0.0, 40.0, 4001)
    tab = lcorom.TabulatedGust(ts, g(ts))
    np.testing.assert_allclose(tab(ts), g(ts))
    a = af.simulate(6.0, 60.0, gust=g, t_eval=[60.0])
    b = af.simulate(6.0, 60.0, gust=tab, t_eval=[60.0])
    # Linear interpolation with spacing 0.01 errs by ~h²/8·W'' ≈ 1e-7 of the gust.
    np.testing.assert_allclose(a.y, b.y, rtol=1e-5, atol=1e-9)
    s = lcorom.SharpEdgedGust(0.05, 5.0)
    assert s(4.999) == 0.0 and s(5.0) == 0.05
    sol = af.simulate(6.0, 20.0, gust=s)
    assert np.all(sol.y[8][sol.t <= 5.0] == 0.0) and sol.y[8][-1] > 0.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(mu=0.0), "mu"),
        (dict(mu=-1.0), "mu"),
        (dict(r_alpha=0.0), "r_alpha"),
        (dict(omega_bar=-0.2), "omega_bar"),
        (dict(beta3=float("nan")), "beta3"),
        (dict(beta5=float("inf")), "beta5"),
        (dict(a_h=float("nan")), "a_h"),
        (dict(zeta_xi=-0.1), "zeta_xi"),
    ],
)
def test_invalid_parameters_raise_value_error(kwargs, name):
    with pytest.raises(ValueError, match=name):
        lcorom.Aerofoil(**kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(u=0.0), "u"),
        (dict(u=-1.0), "u"),
        (dict(u=float("nan")), "u"),
        (dict(w0=np.zeros(9)), "w0"),
        (dict(w0=np.full(10, np.nan)), "w0"),
        (dict(rtol=0.0), "rtol"),
        (dict(atol=-1.0), "atol"),
        (dict(t_eval=[0.0, 2.0, 1.0]), "t_eval"),
        (dict(t_eval=[0.0, 20.0]), "t_eval"),
        (dict(t_end=-1.0), "t_end"),
        (dict(alpha0=float("nan")), "alpha0"),
        (dict(max_step=0.0), "max_step"),
    ],
)
def test_invalid_simulate_arguments_raise_value_error(kwargs, name):
    af = lcorom.Aerofoil()
    args = dict(u=6.0, t_end=10.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        af.simulate(**args)


def test_invalid_gusts_raise_value_error():
    with pytest.raises(ValueError, match="length"):
        lcorom.OneMinusCosine(0.1, 0.0, 10.0)
    with pytest.raises(ValueError, match="w0"):
        lcorom.OneMinusCosine(float("nan"), 20.0, 10.0)
    with pytest.raises(ValueError, match="t"):
        lcorom.TabulatedGust([0.0, 0.0], [1.0, 2.0])


def test_divergence_is_an_integration_error():
    # Cubic softening without quintic hardening above flutter diverges.
    af = lcorom.Aerofoil(beta3=-3.0)
    with pytest.raises(lcorom.IntegrationError, match="diverged"):
        af.simulate(7.0, 5000.0, alpha0=np.radians(10.0))
    assert issubclass(lcorom.IntegrationError, RuntimeError)


def test_gusts_accept_lists_and_integer_arrays():
    g = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    want = g(np.array([0.0, 15.0, 20.0]))
    np.testing.assert_array_equal(g([0, 15, 20]), want)
    np.testing.assert_array_equal(g(np.array([0, 15, 20], dtype=np.int64)), want)
    assert g(20) == pytest.approx(0.1) and want[2] == pytest.approx(0.1)
    tab = lcorom.TabulatedGust([0, 1, 3], np.array([0, 2, 1]))
    np.testing.assert_array_equal(tab([0, 2, 9]), [0.0, 1.5, 1.0])
    with pytest.raises(ValueError, match="t"):
        g(["a"])


def test_solution_stats_count_the_steps_and_evaluations_as_scipy_does():
    # scipy's RK45 on the same right-hand side (the residual with the initial-condition
    # forcing) takes the same steps: same error norm, step control and first step.
    from scipy.integrate import solve_ivp

    af = lcorom.Aerofoil(beta3=3.0)
    w0 = np.zeros(10)
    w0[1] = 0.1
    sol = af.simulate(6.599, 200.0, w0=w0)
    exp = solve_ivp(lambda t, w: af.residual(w, 6.599, t=t, w0=w0), (0.0, 200.0), w0, rtol=1e-8, atol=1e-10)
    st = sol.stats
    assert set(st) == {"nfev", "accepted", "rejected"}
    assert st["nfev"] == exp.nfev
    assert st["accepted"] == len(exp.t) - 1 == len(sol.t) - 1
    # 1 evaluation at t0, 1 for the first-step estimate, 6 per attempted step (FSAL).
    assert st["nfev"] == 2 + 6 * (st["accepted"] + st["rejected"])
    np.testing.assert_allclose(sol.y[:, -1], exp.y[:, -1], rtol=1e-6, atol=1e-9)
    # Dense output costs no steps.
    assert af.simulate(6.599, 200.0, w0=w0, t_eval=np.linspace(0, 200, 999)).stats == st


def test_params_round_trip_and_spring_matches_the_reference():
    kw = dict(omega_bar=0.3, mu=50.0, a_h=-0.3, x_alpha=0.2, r_alpha=0.6, zeta_xi=0.01,
              zeta_alpha=0.02, beta3=-3.0, beta5=20.0, pitch_damping="as-printed")
    af = lcorom.Aerofoil(**kw)
    assert af.params == kw
    np.testing.assert_array_equal(lcorom.Aerofoil(**af.params).jacobian(5.0), af.jacobian(5.0))
    alpha = np.linspace(-0.5, 0.5, 11)
    np.testing.assert_allclose(af.spring(alpha), RefAerofoil(**kw).pitch_spring(alpha), rtol=1e-15)
    assert af.spring(0.2) == pytest.approx(0.2 - 3.0 * 0.2**3 + 20.0 * 0.2**5, rel=1e-15)
    with pytest.raises(ValueError, match="alpha"):
        af.spring([0.1, float("nan")])


def test_initial_state_from_both_w0_and_alpha0_is_rejected():
    af = lcorom.Aerofoil()
    with pytest.raises(ValueError, match="w0"):
        af.simulate(5.0, 10.0, alpha0=0.1, w0=np.zeros(10))
    with pytest.raises(ValueError, match="w0"):
        af.simulate(5.0, 10.0, xi0=0.1, w0=np.zeros(10))
