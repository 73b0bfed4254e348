"""Reduced-order models against the full-order model on the paper's cases (Sect. 4)."""

import math

import numpy as np
import pytest

import lcorom

CRIT, STRUCT2, GUST, WAGNER = "critical", -0.0438 + 0.0759j, -0.1393, -0.03178
WAGNER2 = -0.2656  # the other coupled Wagner-state eigenvalue at flutter
SUPER = dict(beta3=3.0)
SUB = dict(beta3=-3.0, beta5=20.0)


def amplitude(sol, t_from):
    """Half peak-to-peak of pitch (deg) and plunge after t_from."""
    m = sol.t >= t_from
    return np.degrees(0.5 * np.ptp(sol.alpha[m])), 0.5 * np.ptp(sol.xi[m])


@pytest.fixture(scope="module")
def flutter_speed():
    return lcorom.Aerofoil().flutter_speed()


def test_term_counts_match_table_1(flutter_speed):
    af = lcorom.Aerofoil(**SUB)
    modes = [CRIT, STRUCT2, GUST, WAGNER]
    for m in range(1, 5):
        rom = lcorom.Rom.build(af, flutter_speed, modes[:m], order=5, param_order=0)
        tc = rom.term_counts
        # Table 1 of the paper, direct and exploiting symmetry, for B, C, D, E.
        table = {
            2: (4 * m**2, m * (2 * m + 1)),
            3: (8 * m**3, m * (4 * m**2 + 6 * m + 2) // 3),
            4: (16 * m**4, m * (4 * m**3 + 12 * m**2 + 11 * m + 3) // 6),
            5: (32 * m**5, m * (4 * m**4 + 20 * m**3 + 35 * m**2 + 25 * m + 6) // 15),
        }
        for k, (direct, sym) in table.items():
            assert (tc[k]["direct"], tc[k]["symmetric"]) == (direct, sym)
        # B and D vanish at the trivial equilibrium (Sect. 4.2); C and E are full, over the
        # m + (complex modes) variables (a real mode's z̄ = z is not a separate variable).
        assert tc[2]["stored"] == tc[4]["stored"] == 0
        nv = m + min(m, 2)
        for k in (3, 5):
            assert tc[k]["stored"] == math.comb(nv + k - 1, k)
            assert tc[k]["stored"] <= tc[k]["symmetric"]


def test_project_and_reconstruct(flutter_speed):
    af = lcorom.Aerofoil(**SUB)
    values = af.eigen(flutter_speed).values
    every = [complex(v) for v in values if v.imag >= 0]
    rom = lcorom.Rom.build(af, flutter_speed, every, order=3, param_order=0)
    w = np.random.default_rng(0).normal(size=10)
    # ΦΨᴴ + Φ̄Ψ̄ᴴ = I with all modes (paper Sect. 4.2).
    np.testing.assert_allclose(rom.reconstruct(rom.project(w)), w, atol=1e-12)
    crit = lcorom.Rom.build(af, flutter_speed, "critical", order=3, param_order=0)
    w0 = np.zeros(10)
    w0[1] = np.radians(5.0)
    alpha = np.degrees(crit.reconstruct(crit.project(w0))[1])
    assert 2.5 < alpha < 3.5  # "about 3°" (Sect. 4.2)
    np.testing.assert_allclose(crit.eigenvalues, [values[np.argmax(values.real)]], atol=1e-15)


def test_all_modes_reproduce_the_full_order_model_at_u0(flutter_speed):
    """The aerofoil residual is exactly quintic in W: with all n modes and K = 5 the ROM at
    ū = ū₀ is the full-order model in other coordinates. The FD build keeps every term here
    (fd_drop_tolerance=0): dropping the terms at round-off level is the default and is tested
    on its own (crates/rom-core/tests/integration/rom.rs); with all ten modes and the large lag states their sum reaches
    ~1e-6 of the response."""
    af = lcorom.Aerofoil(**SUB)
    every = [complex(v) for v in af.eigen(flutter_speed).values if v.imag >= 0]
    t = np.linspace(0.0, 300.0, 301)
    kw = dict(t_eval=t, rtol=1e-10, atol=1e-12)
    gust = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    for method, extra in (("analytic", {}), ("fd", dict(fd_drop_tolerance=0.0))):
        rom = lcorom.Rom.build(
            af, flutter_speed, every, order=5, param_order=0, method=method, **extra
        )
        for args in (dict(alpha0=np.radians(13.0)), dict(gust=gust)):
            fom = af.simulate(flutter_speed, 300.0, **args, **kw)
            sol = rom.simulate(flutter_speed, 300.0, **args, **kw)
            assert sol.z.shape == (rom.m, t.size)
            err = np.max(np.abs(sol.y - fom.y)) / np.max(np.abs(fom.y))
            assert err < 1e-6, (method, args.keys(), err)


def test_supercritical_initial_pitch_fig5(flutter_speed):
    """Fig. 5: ū = 6.599, α(0) = 5°. Critical and two-mode ROMs reach the full-order LCO;
    the critical-mode ROM differs during the transient, the two-mode ROM much less."""
    af = lcorom.Aerofoil(**SUPER)
    t = np.linspace(0.0, 3000.0, 30001)
    a0 = np.radians(5.0)
    fom = af.simulate(6.599, 3000.0, alpha0=a0, t_eval=t)
    ref = amplitude(fom, 2500.0)
    early = t <= 100.0
    dev = {}
    for modes in ([CRIT], [CRIT, STRUCT2]):
        rom = lcorom.Rom.build(af, flutter_speed, modes, order=5, param_order=3)
        sol = rom.simulate(6.599, 3000.0, alpha0=a0, t_eval=t)
        pitch, plunge = amplitude(sol, 2500.0)
        assert pitch == pytest.approx(ref[0], rel=0.015)
        assert plunge == pytest.approx(ref[1], rel=0.015)
        dev[len(modes)] = np.degrees(np.max(np.abs(sol.alpha[early] - fom.alpha[early])))
    assert dev[1] > 2.0 and dev[2] < 0.5 * dev[1], dev


def test_subcritical_initial_pitch_fig10(flutter_speed):
    """Fig. 10: ū = 6.097 (3 % below flutter), α(0) = 13°: both ROMs predict the
    subcritical LCO, which a third-order ROM cannot: with K = 3 only the cubic softening
    remains and the response diverges."""
    af = lcorom.Aerofoil(**SUB)
    t = np.linspace(0.0, 3000.0, 30001)
    a0 = np.radians(13.0)
    ref = amplitude(af.simulate(6.097, 3000.0, alpha0=a0, t_eval=t), 2500.0)
    assert ref[0] > 20.0  # the large stable LCO (about 20–25°, Sect. 4.3)
    for modes, tol in (([CRIT], 0.02), ([CRIT, STRUCT2], 0.01)):
        rom = lcorom.Rom.build(af, flutter_speed, modes, order=5, param_order=3)
        pitch, plunge = amplitude(rom.simulate(6.097, 3000.0, alpha0=a0, t_eval=t), 2500.0)
        assert pitch == pytest.approx(ref[0], rel=tol)
    cubic = lcorom.Rom.build(af, flutter_speed, [CRIT, STRUCT2], order=3, param_order=3)
    with pytest.raises(lcorom.IntegrationError, match="diverged"):
        cubic.simulate(6.097, 3000.0, alpha0=a0, t_eval=t)


@pytest.mark.parametrize("params, u", [(SUPER, 6.599), (SUB, 6.097)])
def test_gust_response_improves_mode_by_mode_figs6_11(flutter_speed, params, u):
    """Figs. 6 and 11: adding the gust mode (−0.1393) and then the Wagner mode (−0.03178)
    to the structural modes improves the gust response step by step."""
    af = lcorom.Aerofoil(**params)
    gust = lcorom.OneMinusCosine(0.1, 20.0, 10.0)
    t = np.linspace(0.0, 150.0, 1501)
    fom = af.simulate(u, 150.0, gust=gust, t_eval=t)
    errs = []
    for modes in ([CRIT], [CRIT, STRUCT2], [CRIT, STRUCT2, GUST], [CRIT, STRUCT2, GUST, WAGNER]):
        rom = lcorom.Rom.build(af, flutter_speed, modes, order=5, param_order=3)
        sol = rom.simulate(u, 150.0, gust=gust, t_eval=t)
        errs.append(
            max(
                np.max(np.abs(sol.xi - fom.xi)) / np.max(np.abs(fom.xi)),
                np.max(np.abs(sol.alpha - fom.alpha)) / np.max(np.abs(fom.alpha)),
            )
        )
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    assert errs[0] > 0.5 and errs[-1] < 0.01, errs


def test_fd_and_analytic_roms_give_the_same_trajectories(flutter_speed):
    af = lcorom.Aerofoil(**SUB)
    t = np.linspace(0.0, 600.0, 601)
    kw = dict(alpha0=np.radians(13.0), t_eval=t, rtol=1e-10, atol=1e-12)
    a = lcorom.Rom.build(af, flutter_speed, [CRIT, STRUCT2, WAGNER], method="analytic")
    f = lcorom.Rom.build(af, flutter_speed, [CRIT, STRUCT2, WAGNER], method="fd")
    # q = 5 real basis vectors, K = 5 (L = 3), p = 3: 5 ū points × (1 + C(9,5)·6) + 2 (gust)
    # + 126 × 4 (the step check, ±h/2 and ±3h/2 along each direction; the quintic model
    # passes it).
    assert f.residual_evals == 5 * (1 + 126 * 6) + 2 + 126 * 4
    assert a.residual_evals == 0
    sa, sf = a.simulate(6.097, 600.0, **kw), f.simulate(6.097, 600.0, **kw)
    # The FD terms err by ~1e-4 relative in the third ū-derivative (O(h²) truncation) and
    # by round-off elsewhere; θ³/6 at θ = −0.19 scales that to ~1e-7 of the dynamics.
    assert np.max(np.abs(sa.y - sf.y)) / np.max(np.abs(sa.y)) < 1e-5


def _amplitudes(model, us, a0, t_end=4000.0):
    t = np.linspace(0.0, t_end, int(t_end * 10) + 1)
    return np.array([amplitude(model.simulate(u, t_end, alpha0=a0, t_eval=t), t_end - 600.0) for u in us])


def test_third_order_parameter_terms_beat_first_order_figs7_8_12_13(flutter_speed):
    """Across ū/ū_L ∈ [1.05, 1.2] (below, responses decay for these initial pitches),
    p = 3 gives LCO amplitudes closer to the full-order ones than p = 1."""
    ratios = np.array([1.05, 1.1, 1.15, 1.2])
    cases = [
        (SUPER, [CRIT, STRUCT2], np.radians(5.0), (0, 1)),  # pitch and plunge
        (SUB, [CRIT, STRUCT2, WAGNER], np.radians(13.0), (0,)),  # pitch
        (SUB, [CRIT, STRUCT2, WAGNER, WAGNER2], np.radians(13.0), (0, 1)),
    ]
    for params, modes, a0, cols in cases:
        af = lcorom.Aerofoil(**params)
        us = ratios * flutter_speed
        ref = _amplitudes(af, us, a0)
        err = {}
        for p in (1, 3):
            rom = lcorom.Rom.build(af, flutter_speed, modes, order=5, param_order=p)
            err[p] = np.abs(_amplitudes(rom, us, a0) - ref) / ref
        for c in cols:
            assert np.all(err[3][:, c] < err[1][:, c]), (params, len(modes), err)
        if params is SUB and len(modes) == 3:
            # The three-mode subcritical ROM: pitch within 1 % of the full-order amplitude.
            assert np.all(err[3][:, 0] < 0.01), err[3]


def test_hopf_normal_form_rom_finds_the_exact_limit_cycle():
    """ṙ = μr + r³ − r⁵ (subcritical): the stable cycle radius solves r² − r⁴ = −μ."""
    h = lcorom.HopfNormalForm(omega=1.0, a=1.0, b=-1.0, u_c=1.0)
    rom = lcorom.Rom.build(h, 1.0, "critical", method="fd")
    for u in (0.9, 1.0, 1.2):
        sol = rom.simulate(u, 200.0, w0=[1.2, 0.0], rtol=1e-10, atol=1e-12)
        r = np.hypot(sol.y[0, -1], sol.y[1, -1])
        assert r == pytest.approx(max(h.lco_radii(u)), rel=1e-7)
    with pytest.raises(ValueError, match="analytic"):
        # The Hopf model exposes analytic forms; an arbitrary model may not.
        lcorom.Rom.build(h, 1.0, "critical", method="exact")


def test_the_default_method_is_analytic_where_the_model_has_forms_and_fd_otherwise():
    # The Hopf normal form as a built-in model has analytic forms; the same equations as a
    # function model have only a residual. An explicit "analytic" on the latter is refused
    # with a message in Python's terms.
    h = lcorom.HopfNormalForm(omega=1.0, a=1.0, b=-1.0, u_c=1.0)

    def residual(w, u, wg):
        x, y = w
        r2 = x * x + y * y
        g = (u - 1.0) + r2 - r2 * r2
        return np.array([g * x - y, x + g * y])

    f = lcorom.Model.from_function(residual, 2)
    assert lcorom.Rom.build(h, 1.0, order=3).provenance["method"] == "analytic"
    assert lcorom.Rom.build(f, 1.0, order=3).provenance["method"] == "fd"
    with pytest.raises(ValueError, match='^method: "analytic" needs') as info:
        lcorom.Rom.build(f, 1.0, order=3, method="analytic")
    assert "::" not in str(info.value)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(order=0), "order"),
        (dict(order=6), "order"),
        (dict(param_order=4), "param_order"),
        (dict(modes=[]), "modes"),
        (dict(modes=[CRIT, 0.084j]), "modes"),
        (dict(modes=["fastest"]), "modes"),
        (dict(modes=[5.0]), "modes"),
        (dict(modes=[None]), "modes"),
        (dict(method="exact"), "method"),
        (dict(u0=-1.0), "u0"),
        (dict(method="fd", fd_step=0.0), "fd_step"),
    ],
)
def test_invalid_rom_arguments_raise_value_error(kwargs, name):
    af = lcorom.Aerofoil(**SUB)
    args = dict(model=af, u0=6.2851, modes=[CRIT])
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        lcorom.Rom.build(**args)
