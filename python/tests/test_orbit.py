"""Periodic orbits and their continuation from the Hopf point (lcorom.continue_orbits)."""

import math
import subprocess
import sys
import time
import signal

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lcorom
from reference import RefAerofoil

SUB = dict(beta3=-3.0, beta5=20.0)
MODES3 = ["critical", -0.0438 + 0.0759j, -0.03178]


@pytest.fixture(scope="module")
def sub():
    af = lcorom.Aerofoil(**SUB)
    ul = af.flutter_speed()
    return af, ul, lcorom.continue_orbits(af, 0.8 * ul, 1.2 * ul)


def test_normal_form_branch_fold_and_multipliers_are_exact():
    # r' = mu r + a r^3 + b r^5: cycles where a r^2 + b r^4 = -mu, period 2 pi / omega,
    # multipliers 1 and exp(T (mu + 3 a r^2 + 5 b r^4)); fold at mu = a^2 / (4 b).
    omega, a, b, u_c = 0.7, 2.0, -1.5, 0.4
    hnf = lcorom.HopfNormalForm(omega=omega, a=a, b=b, u_c=u_c)
    br = lcorom.continue_orbits(hnf, u_c - 1.0, u_c + 1.0, state="x")
    r = br.amplitude("x")
    mu = br.u - u_c
    np.testing.assert_allclose(br.u, u_c - a * r**2 - b * r**4, atol=1e-7)
    np.testing.assert_allclose(br.period, 2 * math.pi / omega, rtol=1e-7)
    m = br.multipliers
    assert m.shape == (len(br), 2)
    np.testing.assert_allclose(m[:, 0], 1.0, atol=1e-6)
    radial = np.exp(br.period * (mu + 3 * a * r**2 + 5 * b * r**4))
    np.testing.assert_allclose(m[:, 1].real, radial, rtol=1e-5, atol=1e-8)
    np.testing.assert_array_equal(br.stable, radial < 1.0)
    (u_f, r_f), = br.folds
    assert abs(u_f - (u_c + a * a / (4 * b))) < 1e-6
    assert abs(r_f - math.sqrt(-a / (2 * b))) < 1e-4
    (bif,) = br.bifurcations
    assert bif["kind"] == "fold" and bif["located"]
    assert br.hopf == pytest.approx((u_c, omega), abs=1e-10)


def test_a_vectorised_model_shoots_in_two_calls_per_stage_and_matches_the_scalar_one():
    # The variational equations need, at every stage, f, ∂f/∂ū (two more states) and the
    # difference Jacobian (2n more): 2n + 3 = 7 residual values for n = 2. A vectorised
    # model is asked for them in two calls; a scalar one in seven. The values, and so the
    # branch, are the same (the normal form's cycles: r² = u − 1, period 2π).
    class Counted:
        def __init__(self, vectorized):
            self.vectorized, self.calls, self.points = vectorized, 0, 0

        def __call__(self, w, u, wg):
            self.calls += 1
            self.points += w.shape[1] if self.vectorized else 1
            x, y = w[0], w[1]
            r2 = x * x + y * y
            return np.array([(u - 1.0) * x - y - r2 * x, x + (u - 1.0) * y - r2 * y])

    branches, counts = [], []
    for vectorized in (False, True):
        f = Counted(vectorized)
        m = lcorom.Model.from_function(f, 2, positive=False, vectorized=vectorized)
        branches.append(lcorom.continue_orbits(m, 1.0, 1.2, max_points=4))
        counts.append(f)
    scalar, vector = branches
    np.testing.assert_allclose(vector.u, scalar.u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vector.amplitude("w0") ** 2, vector.u - 1.0, atol=1e-6)
    np.testing.assert_allclose(vector.period, 2 * math.pi, rtol=1e-7)
    assert counts[1].points == counts[0].points
    assert counts[1].calls < 0.4 * counts[0].calls


def test_subcritical_branch_shape(sub):
    af, ul, br = sub
    assert br.state == "alpha"
    assert len(br) >= 40
    # Unstable small cycles below u_L, a fold, then stable large cycles up to 1.2 u_L.
    (u_f, a_f), = br.folds
    assert 0.9 * ul < u_f < ul and 0.2 < a_f < 0.4
    k = br.bifurcations[0]["after"]
    assert not br.stable[:k].any() and br.stable[k:].all()
    assert br.u[-1] == pytest.approx(1.2 * ul, rel=1e-12)
    assert (br.trivial_error < 1e-6).all()


def test_orbit_closes_under_an_independent_model_and_integrator(sub):
    # The reference aerofoil (tests/reference.py, written from the paper's equations) with
    # scipy's DOP853: from the branch's y0 one period returns to y0, and its sampled pitch
    # amplitude equals the branch's.
    af, ul, br = sub
    ref = RefAerofoil(**SUB)
    for k in [len(br) // 4, len(br) - 5]:
        u, T, y0 = br.u[k], br.period[k], br.y0[k]
        t = np.linspace(0.0, T, 4001)
        sol = solve_ivp(lambda t, y: ref.residual(y, u), (0.0, T), y0, method="DOP853",
                        rtol=1e-11, atol=1e-13, t_eval=t)
        assert np.linalg.norm(sol.y[:, -1] - y0) < 1e-6 * np.linalg.norm(y0)
        amp = 0.5 * (sol.y[1].max() - sol.y[1].min())
        assert abs(amp - br.amplitude("alpha")[k]) < 1e-6


def test_multipliers_against_finite_differences_of_the_flow(sub):
    # The monodromy by central differences of scipy's flow map of the reference model at a
    # stable orbit, whose eigenvalues are the Floquet multipliers.
    af, ul, br = sub
    ref = RefAerofoil(**SUB)
    k = len(br) - 5
    u, T, y0 = br.u[k], br.period[k], br.y0[k]

    def flow(y):
        return solve_ivp(lambda t, y: ref.residual(y, u), (0.0, T), y, method="DOP853",
                         rtol=1e-12, atol=1e-14).y[:, -1]

    h = 1e-6
    M = np.column_stack([(flow(y0 + h * e) - flow(y0 - h * e)) / (2 * h) for e in np.eye(10)])
    mu = np.linalg.eigvals(M)
    got = br.multipliers[k]
    # Largest non-trivial ones (the rest are strongly damped aerodynamic modes).
    for m in got[1:3]:
        assert np.min(np.abs(mu - m)) < 1e-4
    assert br.stable[k]


def test_rom_branch_follows_the_full_order_branch(sub):
    af, ul, br = sub
    rom = lcorom.Rom.build(af, ul, MODES3)
    red = lcorom.continue_orbits(rom, 0.93 * ul, 1.01 * ul, ds_max=0.1)
    assert red.multipliers.shape[1] == 5  # two complex modes and one real one
    (u_f, a_f), = br.folds
    (u_r, a_r), = red.folds
    assert abs(u_r / u_f - 1) < 0.01 and abs(a_r / a_f - 1) < 0.03
    # On the stable part, compare at the ROM's points by interpolating the full branch.
    k = br.bifurcations[0]["after"]
    kr = red.bifurcations[0]["after"]
    us, amp = br.u[k:], br.amplitude("alpha")[k:]
    for u, a in zip(red.u[kr:], red.amplitude("alpha")[kr:]):
        assert abs(a / np.interp(u, us, amp) - 1) < 0.03


def test_arguments_are_checked(sub):
    af, ul, br = sub
    with pytest.raises(ValueError, match="state"):
        br.amplitude("beta")
    with pytest.raises(ValueError, match="state"):
        lcorom.continue_orbits(af, 5.0, 7.0, state="nope")
    with pytest.raises(ValueError, match="ds"):
        lcorom.continue_orbits(af, 5.0, 7.0, ds=1.0)
    with pytest.raises(ValueError, match="epsilon"):
        lcorom.continue_orbits(af, 5.0, 7.0, epsilon=0.0)
    with pytest.raises(ValueError, match="u_max"):
        lcorom.continue_orbits(af, 7.0, 5.0)
    with pytest.raises(ValueError, match="model_or_rom"):
        lcorom.continue_orbits("aerofoil", 5.0, 7.0)
    with pytest.raises(RuntimeError, match="no flutter point"):
        lcorom.continue_orbits(af, 2.0, 6.0)


def test_plot_marks_folds(sub):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    from lcorom import plot

    af, ul, br = sub
    fig = plot.orbit_branches({"full order": br}, flutter_speed=ul)
    ax = fig.axes[0]
    styles = {line.get_linestyle() for line in ax.lines}
    assert "-" in styles and "--" in styles
    (u_f, a_f), = br.folds
    fold_marks = [ln for ln in ax.lines if ln.get_marker() == "x" and len(ln.get_xdata()) == 1]
    assert any(abs(ln.get_xdata()[0] - u_f / ul) < 1e-12 and
               abs(ln.get_ydata()[0] - math.degrees(a_f)) < 1e-9 for ln in fold_marks)
    matplotlib.pyplot.close(fig)


def test_keyboard_interrupt_stops_a_long_continuation():
    code = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import lcorom\n"
        "af = lcorom.Aerofoil(beta3=3.0)\n"
        "try:\n"
        "    print('ready', flush=True)\n"
        "    lcorom.continue_orbits(af, 5.0, 7.5, ds=1e-5, ds_max=1e-5, max_points=10**7)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    start = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=20)
    assert "interrupted" in out
    assert time.perf_counter() - start < 5.0
