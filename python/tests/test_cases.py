"""simulate_many: a grid of responses in parallel, against a loop of single simulations."""

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import lcorom

AF = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
U = 0.95 * AF.flutter_speed()
T_END = 150.0


def grid():
    cases = []
    for length in (10.0, 30.0):
        for w0 in (0.02, 0.05):
            cases.append(dict(u=U, gust=lcorom.OneMinusCosine(w0=w0, length=length, t0=5.0)))
    cases.append(dict(u=U, alpha0=0.05))
    cases.append(dict(u=1.1 * U, xi0=0.1, t_end=80.0))
    return cases


def loop_peak(model, case, state):
    # The reference: the same case through `simulate`, output at every step; the batch's
    # running maximum is over the same steps.
    kw = {k: v for k, v in case.items() if k not in ("u", "t_end")}
    sol = model.simulate(case["u"], case.get("t_end", T_END), **kw)
    return np.max(np.abs(getattr(sol, state)))


@pytest.mark.parametrize("which", ["model", "rom"])
def test_batch_equals_a_loop_of_simulate(which):
    model = AF
    if which == "rom":
        model = lcorom.Rom.build(AF, U, ["critical", -0.1393], order=3, param_order=1)
    cases = grid()
    res = lcorom.simulate_many(model, cases, T_END)
    assert len(res) == len(cases)
    assert res.status == ["ok"] * len(cases)
    for state in ("alpha", "xi"):
        expected = np.array([loop_peak(model, c, state) for c in cases])
        np.testing.assert_allclose(res.peak(state), expected, rtol=1e-12, atol=0)
    # Below the flutter speed the gust responses decay; the amplitude is 0 there
    # (lco_amplitude of a single run sampled every 0.1 says the same).
    sol = model.simulate(U, T_END, gust=cases[0]["gust"], t_eval=np.arange(0, T_END + 1e-9, 0.1))
    assert lcorom.lco_amplitude(sol).status == res.lco_status[0]
    # (the sample times agree to round-off, so the readings agree to round-off).
    assert res.amplitude("alpha")[0] == pytest.approx(lcorom.lco_amplitude(sol).pitch, rel=1e-12)


def test_a_diverging_case_fails_alone():
    # A model whose cubic term drives every response beyond the divergence guard above
    # its Hopf point: ẋ = (u - 1) x - y + x³... (written as a Hopf form with a > 0, b = 0).
    hopf = lcorom.HopfNormalForm(omega=1.0, a=1.0, b=0.0, u_c=1.0)
    cases = [dict(u=0.5, w0=[0.1, 0.0]), dict(u=1.5, w0=[0.1, 0.0]), dict(u=0.5, w0=[0.2, 0.0])]
    res = lcorom.simulate_many(hopf, cases, 200.0)
    assert res.status[0] == "ok" and res.status[2] == "ok"
    assert "diverged" in res.status[1]
    assert np.isnan(res.peak("x")[1]) and np.isnan(res.amplitude("x")[1])
    assert list(res.ok) == [True, False, True]
    with pytest.raises(lcorom.IntegrationError):
        hopf.simulate(1.5, 200.0, w0=[0.1, 0.0])
    # The good cases decay (u below u_c): amplitude 0, peak the initial radius.
    assert res.amplitude("x")[0] == 0.0
    assert res.peak("x")[2] == pytest.approx(0.2, rel=1e-12)


def test_histories_are_the_solutions_of_simulate():
    cases = grid()[:2] + [dict(u=U, alpha0=0.05, t_end=60.0)]
    t_eval = np.linspace(0.0, 60.0, 121)
    res = lcorom.simulate_many(AF, cases, 60.0, t_eval=t_eval, keep="histories")
    assert len(res.solutions) == 3
    for c, sol in zip(cases, res.solutions):
        kw = {k: v for k, v in c.items() if k not in ("u", "t_end")}
        ref = AF.simulate(c["u"], 60.0, t_eval=t_eval, **kw)
        np.testing.assert_array_equal(sol.t, ref.t)
        np.testing.assert_allclose(sol.y, ref.y, rtol=0, atol=1e-15)
    summary = lcorom.simulate_many(AF, cases, 60.0)
    assert summary.solutions is None
    np.testing.assert_array_equal(summary.peak("alpha"), res.peak("alpha"))


def test_invalid_cases_name_the_key_and_case():
    with pytest.raises(ValueError, match=r"cases\[1\].*unknown key `alpha`"):
        lcorom.simulate_many(AF, [dict(u=U), dict(u=U, alpha=0.1)], 10.0)
    with pytest.raises(ValueError, match=r"cases\[0\].*missing key `u`"):
        lcorom.simulate_many(AF, [dict(alpha0=0.1)], 10.0)
    with pytest.raises(ValueError, match=r"cases\[2\]\.t_end"):
        lcorom.simulate_many(AF, [dict(u=U)] * 2 + [dict(u=U, t_end=-1.0)], 10.0)
    with pytest.raises(ValueError, match="keep"):
        lcorom.simulate_many(AF, [dict(u=U)], 10.0, keep="all")
    with pytest.raises(ValueError, match=r"cases\[0\].gust"):
        lcorom.simulate_many(AF, [dict(u=U, gust=0.1)], 10.0)


def test_executor_run_equals_the_plain_run():
    cases = grid()
    plain = lcorom.simulate_many(AF, cases, T_END)
    with ThreadPoolExecutor(max_workers=2) as ex:
        split = lcorom.simulate_many(AF, cases, T_END, executor=ex, chunks=3)
        with pytest.raises(ValueError, match=r"cases\[5\]"):
            lcorom.simulate_many(AF, cases[:5] + [dict(u=U, beta=1)], T_END, executor=ex, chunks=3)
    assert split.status == plain.status
    np.testing.assert_array_equal(split.peak("alpha"), plain.peak("alpha"))
    np.testing.assert_array_equal(split.amplitude("xi"), plain.amplitude("xi"))


def test_rom_pickles_through_its_file_format():
    rom = lcorom.Rom.build(AF, U, ["critical"], order=3, param_order=1)
    back = pickle.loads(pickle.dumps(rom))
    np.testing.assert_array_equal(back.eigenvalues, rom.eigenvalues)
    a = rom.simulate(U, 20.0, alpha0=0.05)
    b = back.simulate(U, 20.0, alpha0=0.05)
    np.testing.assert_array_equal(a.y, b.y)


def test_a_python_model_runs_in_the_batch():
    # ẋ = s x − y, ẏ = x + s y with s = (u − 1) − 2r²: in polar form ṙ = (u − 1) r − 2r³,
    # a cycle of radius √((u − 1)/2) = 0.5 at u = 1.5 and decay at u = 0.5.
    def residual(w, u, wg):
        x, y = w
        s = (u - 1.0) - 2.0 * (x * x + y * y)
        return np.array([s * x - y, x + s * y])

    m = lcorom.Model.from_function(residual, 2, state_names=["x", "y"])
    res = lcorom.simulate_many(m, [dict(u=1.5, w0=[0.1, 0.0]), dict(u=0.5, w0=[0.1, 0.0])], 100.0)
    assert res.status == ["ok", "ok"]
    assert res.lco_status == ["settled", "decayed"]
    assert res.amplitude("x")[0] == pytest.approx(0.5, rel=1e-3)
    assert res.amplitude("x")[1] == 0.0
