"""LCO amplitudes and branches (Sects. 4.2–4.3)."""

import numpy as np
import pytest

import lcorom

SUB = dict(beta3=-3.0, beta5=20.0)
MODES3 = ["critical", -0.0438 + 0.0759j, -0.03178]


@pytest.fixture(scope="module")
def sub():
    af = lcorom.Aerofoil(**SUB)
    return af, af.flutter_speed()


def test_amplitude_of_a_linear_response():
    """Below flutter the linear aerofoil decays (amplitude 0); at flutter the critical
    mode is undamped and the response settles on a cycle of the critical frequency."""
    af = lcorom.Aerofoil()
    flutter = af.flutter()
    t = np.linspace(0.0, 3000.0, 30001)
    a = lcorom.lco_amplitude(af.simulate(0.8 * flutter.u, 3000.0, alpha0=0.1, t_eval=t))
    assert (a.status, a.pitch, a.plunge) == ("decayed", 0.0, 0.0)
    a = lcorom.lco_amplitude(af.simulate(flutter.u, 3000.0, alpha0=0.1, t_eval=t))
    assert a.status == "settled" and a.pitch > 0.0
    assert a.period == pytest.approx(2 * np.pi / flutter.frequency, rel=1e-3)


@pytest.mark.parametrize("h", [0.5, 2.0, 5.0, 10.0])
def test_amplitude_of_a_plain_signal_at_coarse_sampling(h):
    # An analytic cycle A sin(w t + phi) + c at the aerofoil's LCO frequency (period ~75):
    # settled at every output step, amplitude within the parabolic sampling bound
    # 0.0235 A (w h)^4 of the exact A (see lcorom's amplitude docs), period 2 pi / w.
    amp, w = 0.2, 0.084
    t = np.arange(0.0, 3000.0 + h / 2, h)
    y = amp * np.sin(w * t + 0.3) + 0.05
    a = lcorom.lco_amplitude((t, y))
    assert a.status == "settled"
    assert abs(a.value - amp) <= 0.0235 * amp * (w * h) ** 4
    assert a.plunge is None and a.pitch is None and a.values == [a.value]
    assert a.period == pytest.approx(2 * np.pi / w, rel=1e-2)
    # Growth by 1 % per two cycles is not mistaken for a limit cycle (5 % at h = 10, where
    # the sampling allowance 4 * (H/2) (w h)^4 / 40 is 2.5 % of the height H).
    growth = 1.05 if h == 10.0 else 1.01
    g = np.exp(np.log(growth) / (2 * 2 * np.pi / w) * t) * np.sin(w * t)
    assert lcorom.lco_amplitude((t, g)).status == "unsettled"
    # Rows of a 2-D y are separate signals; the first decides the status.
    two = lcorom.lco_amplitude((t, np.vstack([y, 2 * y])))
    assert two.value is None and two.values[1] == pytest.approx(2 * two.values[0], rel=1e-12)


def test_settled_aerofoil_cycle_from_coarse_output_matches_fine_output():
    # The same run sampled every 0.1 and every 2 time units: both settled, same pitch
    # amplitude to the sampling bound (period ~ 75.6 at u = 6.599, w h = 0.166).
    af = lcorom.Aerofoil(beta3=3.0)
    fine = af.simulate(6.599, 4000.0, alpha0=np.radians(5.0), t_eval=np.linspace(0, 4000, 40001))
    coarse = af.simulate(6.599, 4000.0, alpha0=np.radians(5.0), t_eval=np.arange(0, 4001, 2.0))
    a, b = lcorom.lco_amplitude(fine), lcorom.lco_amplitude(coarse)
    assert a.status == b.status == "settled"
    assert abs(a.pitch - b.pitch) <= 0.0235 * a.pitch * (2 * np.pi / a.period * 2.0) ** 4 + 1e-9
    # state= analyses one named state: the same numbers as the aerofoil pair.
    s = lcorom.lco_amplitude(coarse, state="alpha")
    assert s.value == b.pitch and s.plunge is None
    x = lcorom.lco_amplitude((coarse.t, coarse.xi))
    assert x.value == pytest.approx(b.plunge, rel=1e-12)


def test_amplitude_window_is_the_older_spelling_of_one_minus_tail():
    t = np.linspace(0.0, 2000.0, 20001)
    y = np.where(t < 1000.0, 0.3, 0.1) * np.sin(0.5 * t)
    assert lcorom.lco_amplitude((t, y)).value == pytest.approx(0.1, abs=1e-6)
    assert lcorom.lco_amplitude((t, y), tail=0.9).value == pytest.approx(0.3, abs=1e-6)
    assert lcorom.lco_amplitude((t, y), window=0.1).value == lcorom.lco_amplitude((t, y), tail=0.9).value
    for kw, name in [
        (dict(tail=0.5, window=0.5), "window"),
        (dict(tail=0.0), "tail"),
        (dict(window=1.0), "window"),
        (dict(settle_tol=-1.0), "settle_tol"),
        (dict(state="alpha"), "state"),
    ]:
        with pytest.raises(ValueError, match=name):
            lcorom.lco_amplitude((t, y), **kw)
    with pytest.raises(ValueError, match="sol"):
        lcorom.lco_amplitude((t, y[:-1]))
    with pytest.raises(ValueError, match="sol"):
        lcorom.lco_amplitude(3.0)
    h = lcorom.HopfNormalForm().simulate(1.5, 50.0, w0=[0.1, 0.0])
    with pytest.raises(ValueError, match="state"):
        lcorom.lco_amplitude(h)
    with pytest.raises(ValueError, match="state"):
        lcorom.lco_amplitude(h, state="z")


def test_growing_response_is_unsettled():
    af = lcorom.Aerofoil(beta3=3.0)  # slow growth towards the LCO from a tiny pitch
    sol = af.simulate(6.4, 1000.0, alpha0=1e-3, t_eval=np.linspace(0, 1000, 10001))
    assert lcorom.lco_amplitude(sol).status == "unsettled"


def test_subcritical_split_below_flutter(sub):
    """Sect. 4.3: below the fold every response decays; at 0.97 ū_L a response from 13°
    ends on the large LCO, one from 2° decays, and critical_alpha0 separates them."""
    af, u_l = sub
    t = np.linspace(0.0, 3000.0, 30001)
    for a0 in (2.0, 13.0, 25.0):
        sol = af.simulate(0.90 * u_l, 3000.0, alpha0=np.radians(a0), t_eval=t)
        assert lcorom.lco_amplitude(sol).status == "decayed"
    u = 0.97 * u_l
    big = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=np.radians(13.0), t_eval=t))
    small = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=np.radians(2.0), t_eval=t))
    # The large LCO against the independent transcription (reference.py, scipy DOP853):
    # half peak-to-peak of pitch over the last quarter on the same grid (lcorom refines
    # the peaks, which moves them by at most (w h)^2 / 8 ~ 1e-5 relative at h = 0.1).
    from reference import RefAerofoil

    w0 = np.zeros(10)
    w0[1] = np.radians(13.0)
    ref = RefAerofoil(**SUB).simulate(u, 3000.0, w0, t_eval=t, rtol=1e-8, atol=1e-10)
    lco_pitch = 0.5 * np.ptp(ref.y[1][t >= 2250.0])
    assert big.status == "settled" and big.pitch == pytest.approx(lco_pitch, rel=1e-4)
    assert small.status == "decayed"
    c = lcorom.critical_alpha0(af, u, tol=1e-4)
    assert np.radians(2.0) < c < np.radians(13.0)
    above = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=c + 5e-3, t_eval=t))
    below = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=c - 5e-3, t_eval=t))
    assert above.status == "settled" and above.pitch == pytest.approx(lco_pitch, rel=1e-4)
    assert below.status == "decayed"
    with pytest.raises(RuntimeError, match="decays"):
        lcorom.critical_alpha0(af, 0.90 * u_l)  # no large LCO to reach below the fold


def test_stable_branch_matches_long_direct_integrations(sub):
    af, u_l = sub
    us = np.array([0.96, 1.05, 1.15]) * u_l
    br = lcorom.stable_branch(af, us, alpha0=np.radians(20.0), t_end=3000.0)
    t = np.linspace(0.0, 6000.0, 60001)
    for u, pitch, plunge, status in zip(br.u, br.pitch, br.plunge, br.status):
        ref = lcorom.lco_amplitude(af.simulate(u, 6000.0, alpha0=np.radians(20.0), t_eval=t))
        assert status == "settled" == ref.status
        assert pitch == pytest.approx(ref.pitch, rel=1e-4)
        assert plunge == pytest.approx(ref.plunge, rel=1e-4)


def test_rom_branches_agree_with_the_full_order_model(sub):
    """Fig. 13: the three-mode ROM (two structural modes + Wagner mode, p = 3) follows the
    full-order stable branch (pitch within 1 %) and the unstable branch near flutter."""
    af, u_l = sub
    rom = lcorom.Rom.build(af, u_l, MODES3, order=5, param_order=3)
    us = np.array([0.96, 0.98, 1.05, 1.15]) * u_l
    kw = dict(alpha0=np.radians(20.0), t_end=3000.0)
    fom, red = lcorom.stable_branch(af, us, **kw), lcorom.stable_branch(rom, us, **kw)
    np.testing.assert_allclose(red.pitch, fom.pitch, rtol=0.01)
    uu = np.array([0.97, 0.99]) * u_l
    fu, ru = lcorom.unstable_branch(af, uu, tol=1e-4), lcorom.unstable_branch(rom, uu, tol=1e-4)
    # The critical initial pitch depends on the states the ROM cannot represent (its
    # projected initial condition differs), so agreement is looser than on the LCO itself.
    np.testing.assert_allclose(ru.pitch, fu.pitch, rtol=0.1)
    assert list(fu.status) == ["found", "found"]


def test_sweep_reports_divergence_per_point():
    """Cubic softening without quintic hardening diverges above flutter; the sweep keeps
    the decaying points below it."""
    af = lcorom.Aerofoil(beta3=-3.0)
    u_l = af.flutter_speed()
    us = np.array([0.8, 0.9, 1.05, 1.1]) * u_l
    br = lcorom.stable_branch(af, us, alpha0=np.radians(3.0), t_end=2000.0)
    assert list(br.status) == ["decayed", "decayed", "diverged", "diverged"]
    assert np.all(br.pitch[:2] == 0.0) and np.all(np.isinf(br.pitch[2:]))


def test_branch_arguments_are_checked(sub):
    af, u_l = sub
    with pytest.raises(ValueError, match="model_or_rom"):
        lcorom.stable_branch("aerofoil", [6.0], alpha0=0.1)
    with pytest.raises(ValueError, match="alpha0"):
        lcorom.stable_branch(af, [6.0])
    with pytest.raises(ValueError, match="us"):
        lcorom.stable_branch(af, [6.0, float("nan")], alpha0=0.1)
    with pytest.raises(ValueError, match="hi"):
        lcorom.critical_alpha0(af, 6.0, lo=0.3, hi=0.1)
    with pytest.raises(ValueError, match="component"):
        lcorom.critical_alpha0(af, 6.0, component="theta")


def test_critical_pitch_near_the_fold_exceeds_half_the_lco(sub):
    """Near the fold (0.95 ū_L) the critical α(0) (about 16°) exceeds half the large LCO
    amplitude (about 10°): the bisection must classify by the response, not by the start."""
    af, u_l = sub
    u = 0.95 * u_l
    c = lcorom.critical_alpha0(af, u, tol=1e-4)
    t = np.linspace(0.0, 3000.0, 30001)
    lco = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=np.radians(25.0), t_eval=t))
    assert c > 0.5 * lco.pitch
    above = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=c + 5e-3, t_eval=t))
    below = lcorom.lco_amplitude(af.simulate(u, 3000.0, alpha0=c - 5e-3, t_eval=t))
    assert above.status == "settled" and above.pitch == pytest.approx(lco.pitch, rel=1e-3)
    assert below.status == "decayed"


def test_progress_callback_silence_and_stderr(sub, capsys):
    af, u_l = sub
    us = np.array([0.9, 1.1]) * u_l
    calls = []
    br = lcorom.stable_branch(af, us, alpha0=0.1, t_end=200.0, progress=lambda d, n: calls.append((d, n)))
    assert len(br) == 2
    # Reported on the calling thread as points finish; the last report is (total, total).
    assert calls and calls[-1] == (2, 2) and all(n == 2 for _, n in calls)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    capsys.readouterr()
    lcorom.stable_branch(af, us, alpha0=0.1, t_end=200.0, progress=False)
    assert capsys.readouterr().err == ""
    # Printed through sys.stderr (so Jupyter shows it), ending with the total and a newline.
    lcorom.stable_branch(af, us, alpha0=0.1, t_end=200.0, progress=True)
    err = capsys.readouterr().err
    assert "stable branch: 2/2 points" in err and err.endswith("\n")
    lcorom.unstable_branch(af, us[:1], t_end=200.0, progress=True)
    assert "unstable branch: 1/1 points" in capsys.readouterr().err
    # Not a terminal under pytest: automatic progress stays silent.
    lcorom.stable_branch(af, us, alpha0=0.1, t_end=200.0)
    assert capsys.readouterr().err == ""


def test_progress_callback_exception_stops_the_sweep(sub):
    af, u_l = sub

    def boom(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        lcorom.stable_branch(af, np.linspace(0.9, 1.1, 8) * u_l, alpha0=0.1, t_end=3000.0, progress=boom)
    with pytest.raises(ValueError, match="progress"):
        lcorom.stable_branch(af, [u_l], alpha0=0.1, progress="yes")
