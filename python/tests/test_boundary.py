"""Flutter boundaries in two parameters (`lcorom.flutter_boundary`) on families with known
answers: the Bautin normal form, a Hopf curve with a fold in p, and the aerofoil against
its own one-parameter flutter search at each p."""

import numpy as np
import pytest
from scipy.optimize import fsolve

import lcorom

OMEGA, S = 2.0, -0.5


def bautin(mu2):
    """ż = (μ₁ + iω)z + μ₂ z|z|² + s z|z|⁴ with μ₁ = u − 1, in x = Re z, y = Im z."""

    def f(w, u, wg):
        x, y = w
        r2 = x * x + y * y
        g = (u - 1.0) + mu2 * r2 + S * r2 * r2
        return np.array([g * x - OMEGA * y, OMEGA * x + g * y])

    # Vectorised (W of shape (2, k)): the normal form's difference stencils are one call.
    return lcorom.Model.from_function(f, 2, u_range=(0.5, 1.5), vectorized=True)


def test_the_bautin_normal_form_has_its_exact_hopf_line_and_bautin_point():
    fb = lcorom.flutter_boundary(bautin, "mu2", (-0.4, 0.6))
    assert fb.end == "reached p_max" and fb.p[0] == -0.4 and fb.p[-1] == 0.6
    assert np.all(np.diff(fb.p) > 0)
    # Exact: the Hopf line μ₁ = 0 (u = 1) at frequency ω for every μ₂.
    np.testing.assert_allclose(fb.u, 1.0, atol=1e-12)
    np.testing.assert_allclose(fb.frequency, OMEGA, rtol=1e-12)
    # Exact: with ‖q‖₂ = 1, q = (1, −i)/√2, so z = √2 ζ and ζ̇ = iωζ + 2μ₂ζ|ζ|² + 4sζ|ζ|⁴:
    # l₁ = 2μ₂/ω and l₂ = 4s/ω.
    np.testing.assert_allclose(fb.l1, 2.0 * fb.p / OMEGA, atol=1e-9)
    np.testing.assert_allclose(fb.l2, 4.0 * S / OMEGA, rtol=1e-8)
    assert [c for c, p in zip(fb.criticality, fb.p) if p < 0] == ["supercritical"] * int(np.sum(fb.p < 0))
    assert all(c == "subcritical" for c, p in zip(fb.criticality, fb.p) if p > 0)
    # One Bautin point, at μ₂ = 0 exactly.
    (b,) = fb.special_points
    assert b["kind"] == "bautin"
    assert abs(b["p"]) < 1e-9 and b["u"] == pytest.approx(1.0, abs=1e-12)
    assert b["l2"] == pytest.approx(4.0 * S / OMEGA, rel=1e-8)


def fold(p):
    """Re λ = (u − 1)² + p − 1: the Hopf curve p = 1 − (u − 1)², with a fold at (1, 1)."""

    def f(w, u, wg):
        x, y = w
        r2 = x * x + y * y
        a = (u - 1.0) ** 2 + p - 1.0
        return np.array([a * x - OMEGA * y - r2 * x, OMEGA * x + a * y - r2 * y])

    return lcorom.Model.from_function(f, 2, u_range=(1.5, 3.0), positive=False, vectorized=True)


def test_a_hopf_curve_is_followed_through_its_fold_in_p():
    fb = lcorom.flutter_boundary(fold, "p", (0.0, 2.0))
    # From (p, u) = (0, 2) up to the fold and back down, out of the range at p = 0.
    assert fb.u[0] == pytest.approx(2.0, abs=1e-12) and fb.p[0] == 0.0
    assert "left the p range" in fb.end and fb.u[-1] < 0.5
    np.testing.assert_allclose(fb.p, 1.0 - (fb.u - 1.0) ** 2, atol=1e-10)
    (f,) = fb.special_points
    assert f["kind"] == "fold"
    assert f["p"] == pytest.approx(1.0, abs=1e-10) and f["u"] == pytest.approx(1.0, abs=1e-6)
    # Every point supercritical: the cubic −z|z|² gives l₁ = −2/ω.
    np.testing.assert_allclose(fb.l1, -2.0 / OMEGA, rtol=1e-8)


def test_the_aerofoils_boundary_in_a_h_is_its_flutter_speed_at_each_a_h():
    # Reference: Aerofoil(a_h=p).flutter(), the one-parameter search (a scan of full
    # decompositions and Newton), run independently at each p of the curve.
    fb = lcorom.flutter_boundary(lcorom.Aerofoil(beta3=3.0), "a_h", (-0.6, -0.2))
    assert fb.end == "reached p_max" and len(fb) >= 5
    for p, u, w in zip(fb.p, fb.u, fb.frequency):
        f = lcorom.Aerofoil(a_h=p, beta3=3.0).flutter()
        assert u == pytest.approx(f.u, rel=1e-9)
        assert w == pytest.approx(f.frequency, rel=1e-9)
    # A hardening cubic spring: supercritical all along.
    assert set(fb.criticality) == {"supercritical"}
    assert fb.u[0] > fb.u[-1]  # the flutter speed falls as the elastic axis moves aft


# R. T. Jones's approximation of the Wagner function, φ(τ) = 1 − Σ ψ_k e^(−ε_k τ), whose
# Laplace transform gives Theodorsen's function as C(s) = sΦ(s) = 1 − Σ ψ_k s/(s + ε_k).
JONES = ((0.165, 0.0455), (0.335, 0.3))


def theodorsen_determinant(s, u, a_h=-0.5, mu=100.0, omega_bar=0.2, x_alpha=0.25, r_alpha=0.5):
    """det M(s, ū) of the pitch–plunge aerofoil in the frequency domain (Lee et al. 1999,
    the paper's Eqs. 13–18 with the Duhamel integrals transformed): harmonic motion
    (ξ, α)e^(sτ), unsteady lift and moment through C(s), no structural damping."""
    c = 1.0 - sum(psi * s / (s + eps) for psi, eps in JONES)
    # Coefficients of (ξ, α) in Q = α + ξ' + (1/2 − a_h)α', the downwash at ¾ chord.
    q = np.array([s, 1.0 + (0.5 - a_h) * s])
    lift = np.pi * np.array([s * s, s - a_h * s * s]) + 2.0 * np.pi * c * q
    moment = (np.pi * (0.5 + a_h) * c * q + 0.5 * np.pi * a_h * np.array([s * s, -a_h * s * s])
              - np.array([0.0, 0.5 * np.pi * (0.5 - a_h) * s + np.pi / 16.0 * s * s]))
    plunge = np.array([s * s + (omega_bar / u) ** 2, x_alpha * s * s]) + lift / (np.pi * mu)
    pitch = (np.array([x_alpha / r_alpha**2 * s * s, s * s + 1.0 / u**2])
             - 2.0 * moment / (np.pi * mu * r_alpha**2))
    return plunge[0] * pitch[1] - plunge[1] * pitch[0]


def theodorsen_flutter(guess, **params):
    """(ū_F, Ω_F) with det M(iΩ, ū) = 0: its real and imaginary parts by Newton (fsolve)."""
    def parts(x):
        d = theodorsen_determinant(1j * x[1], x[0], **params)
        return [d.real, d.imag]

    x, _, ok, msg = fsolve(parts, guess, full_output=True, xtol=1e-14)
    # 1: converged; 3: no further improvement possible at this xtol (rounding level).
    assert ok in (1, 3), msg
    assert max(abs(v) for v in parts(x)) < 1e-12 * x[1] ** 4, msg  # |det| vs its Ω⁴ terms
    return x


def test_the_frequency_domain_solution_gives_the_published_flutter_speed():
    u, omega = theodorsen_flutter([6.0, 0.08])
    assert u == pytest.approx(6.285, abs=5e-4)  # ū_L ≈ 6.285 (paper, Sect. 4)
    f = lcorom.Aerofoil().flutter()
    assert u == pytest.approx(f.u, rel=1e-10) and omega == pytest.approx(f.frequency, rel=1e-10)


@pytest.mark.parametrize("p, p_range", [("a_h", (-0.6, -0.2)), ("mu", (50.0, 200.0))])
def test_the_aerofoils_boundary_equals_the_frequency_domain_solution(p, p_range):
    # Reference: the Theodorsen–Jones determinant solved at each p of the curve, each
    # solve started from the previous one's root (the first from ū = 6, Ω = 0.08 at the
    # paper's case), so no lcorom value enters it.
    fb = lcorom.flutter_boundary(lcorom.Aerofoil(), p, p_range)
    params = {"a_h": -0.5, "mu": 100.0}
    guess = theodorsen_flutter([6.0, 0.08])
    order = np.argsort(np.abs(fb.p - params[p]))  # from the paper's value outwards
    roots = {}
    for side in (fb.p >= params[p], fb.p < params[p]):
        g = guess
        for i in [i for i in order if side[i]]:
            g = roots[i] = theodorsen_flutter(g, **{**params, p: fb.p[i]})
    for i, (u, omega) in roots.items():
        assert fb.u[i] == pytest.approx(u, rel=1e-9), (p, fb.p[i])
        assert fb.frequency[i] == pytest.approx(omega, rel=1e-9)


def test_the_aerofoils_bautin_point_in_beta3_is_at_zero_with_l2_from_beta5():
    # β₃ does not enter the linear part, so the curve is ū = ū_L for every β₃; c₁ is
    # linear in β₃ (l₁ ∝ β₃), so the Bautin point is β₃ = 0, where the quintic β₅ decides.
    fb = lcorom.flutter_boundary(lcorom.Aerofoil(beta5=20.0), "beta3", (-1.0, 1.0))
    u_l = lcorom.Aerofoil().flutter_speed()
    np.testing.assert_allclose(fb.u, u_l, rtol=1e-10)
    inner = np.abs(fb.p) > 1e-3
    ratio = fb.l1[inner] / fb.p[inner]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-7)
    (b,) = fb.special_points
    assert b["kind"] == "bautin" and abs(b["p"]) < 1e-9
    direct = lcorom.hopf_normal_form(lcorom.Aerofoil(beta3=0.0, beta5=20.0))
    assert b["l2"] == pytest.approx(direct.l2, rel=1e-8)
    assert b["l2"] < 0  # the hardening quintic stabilises the cycles at the Bautin point
    assert fb.criticality[0] == "subcritical" and fb.criticality[-1] == "supercritical"



def test_the_aerofoils_fold_curve_leaves_its_bautin_point_as_the_normal_form_predicts():
    # Near the Bautin point (β₃ = 0, β₅ = 20) the cycles' fold is small: in the truncated
    # normal form ṙ = r(μ + l₁r² + l₂r⁴), μ = Re λ'(ū − ū_H), it sits at r² = −l₁/(2l₂),
    # ū_H − ū = l₁²/(4l₂ Re λ') (`NormalForm.fold`, from the Taylor forms at the Hopf
    # point). `fold_curve` computes the fold itself, by orbit continuation and shooting
    # on the full model. Expected: agreement of the fold's distance below flutter and of
    # its pitch amplitude, better the nearer β₃ is to 0 (the neglected terms are of
    # higher order in β₃).
    values = [-0.05, -0.1, -0.2]
    fc = lcorom.fold_curve(lcorom.Aerofoil(beta5=20.0), "beta3", values, (5.0, 6.4))
    assert fc.continued[1:].all()  # followed from the first, the branch computed once
    errors = []
    for b, u, amp, u_h in zip(values, fc.u, fc.amplitude, fc.u_hopf):
        nf = lcorom.hopf_normal_form(lcorom.Aerofoil(beta3=b, beta5=20.0))
        u_nf, amp_nf = nf.fold("alpha")
        assert nf.u == pytest.approx(u_h, rel=1e-12)
        errors.append((abs((u_h - u) / (u_h - u_nf) - 1.0), abs(amp / amp_nf - 1.0)))
    errors = np.array(errors)
    assert np.all(errors[:2] < 1e-2), errors
    # The normal form's error falls with β₃, about as β₃² (1.4e-3, 5.6e-3, 2.2e-2).
    assert np.all(errors[1:] > 2.0 * errors[:-1]), errors

def test_bad_arguments_are_value_errors():
    af = lcorom.Aerofoil()
    with pytest.raises(ValueError, match="p: must be one of"):
        lcorom.flutter_boundary(af, "nope", (0.0, 1.0))
    with pytest.raises(ValueError, match="p_range"):
        lcorom.flutter_boundary(af, "a_h", (-0.2, -0.6))
    with pytest.raises(ValueError, match="p_range"):
        lcorom.flutter_boundary(af, "a_h", -0.2)
    with pytest.raises(ValueError, match="no named parameters"):
        lcorom.flutter_boundary(bautin(0.0), "mu2", (0.0, 1.0))
    with pytest.raises(ValueError, match="must return an lcorom model"):
        lcorom.flutter_boundary(lambda p: 3, "x", (0.0, 1.0))


def test_a_users_exception_in_the_family_passes_through():
    def family(p):
        if p > 0.3:
            raise KeyError("no model there")
        return bautin(p)

    with pytest.raises(KeyError, match="no model there"):
        lcorom.flutter_boundary(family, "mu2", (0.0, 1.0))


def test_the_plot_colours_the_boundary_by_criticality_and_marks_the_bautin_point():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    from lcorom import plot

    fb = lcorom.flutter_boundary(lcorom.Aerofoil(beta5=20.0), "beta3", (-1.0, 1.0))
    fig = plot.flutter_boundary(fb)
    ax = fig.axes[0]
    colours = {ln.get_color() for ln in ax.lines if len(ln.get_xdata()) == 2}
    assert colours == {"tab:red", "tab:blue"}  # subcritical for β₃ < 0, supercritical above
    # Each segment left of the Bautin point red, right of it blue.
    for ln in ax.lines:
        x = ln.get_xdata()
        if len(x) == 2 and max(x) < -1e-9:
            assert ln.get_color() == "tab:red"
        elif len(x) == 2 and min(x) > 1e-9:
            assert ln.get_color() == "tab:blue"
    (mark,) = [ln for ln in ax.lines if ln.get_marker() == "o"]
    assert abs(mark.get_xdata()[0]) < 1e-9
    assert ax.get_xlabel() == "beta3"
    matplotlib.pyplot.close(fig)


def test_the_fold_of_cycles_of_the_bautin_normal_form_is_exact():
    # ṙ = μr + a r³ + s r⁵ (HopfNormalForm, μ = u − 1): cycles where μ + aρ + sρ² = 0,
    # ρ = r²; the two meet where a² = 4sμ, so the fold is at u = 1 + a²/(4s) with r = √ρ,
    # ρ = −a/(2s). With s = −0.5: u = 1 − a²/2, amplitude √a.
    fc = lcorom.fold_curve(lambda a: lcorom.HopfNormalForm(omega=2.0, a=a, b=S), "a",
                           [0.2, 0.4, 0.6], (0.5, 1.5))
    assert isinstance(fc, lcorom.FoldCurve) and fc.state == "x"
    np.testing.assert_allclose(fc.u_hopf, 1.0, atol=1e-12)
    np.testing.assert_allclose(fc.u, 1.0 + fc.p**2 / (4.0 * S), atol=1e-7)
    np.testing.assert_allclose(fc.amplitude, np.sqrt(-fc.p / (2.0 * S)), rtol=1e-6)


def test_the_aerofoils_fold_speed_from_its_rom_matches_full_order_continuation():
    # The subcritical aerofoil (β₃ = −3) at two quintic springs: the fold of cycles of
    # the paper's four-mode set's ROM (K = 5, p = 3, rebuilt at each β₅) against
    # continue_orbits on the full model. Measured 1.4e-4 (β₅ = 15) and 1.4e-5 (β₅ = 30)
    # apart in ū, 2.7e-4 and 1.3e-4 in the pitch amplitude.
    kw = dict(state="alpha")
    af = lcorom.Aerofoil(beta3=-3.0)
    rom = lcorom.fold_curve(af, "beta5", [15.0, 30.0], (5.0, 7.0),
                            rom_modes=["critical", -0.0438 + 0.0759j, -0.03178], **kw)
    full = lcorom.fold_curve(af, "beta5", [15.0, 30.0], (5.0, 7.0), **kw)
    assert np.all(full.u < full.u_hopf)  # subcritical: cycles below the flutter speed
    assert full.u[0] < full.u[1]  # a stiffer quintic spring keeps the cycles nearer flutter
    np.testing.assert_allclose(rom.u, full.u, rtol=5e-4)
    np.testing.assert_allclose(rom.amplitude, full.amplitude, rtol=1e-3)


def test_fold_curve_arguments_are_checked():
    af = lcorom.Aerofoil(beta3=-3.0)
    with pytest.raises(ValueError, match="u_range"):
        lcorom.fold_curve(af, "beta5", [20.0], 5.0)
    with pytest.raises(ValueError, match="values"):
        lcorom.fold_curve(af, "beta5", [], (5.0, 7.0))
    with pytest.raises(ValueError, match="p: must be one of"):
        lcorom.fold_curve(af, "nope", [1.0], (5.0, 7.0))


def test_the_fold_of_cycles_is_followed_along_the_exact_curve():
    # ṙ = μr + ar³ + br⁵ (μ = u − u_c, a > 0 > b) has its fold of cycles at
    # r² = −a/(2b), u = u_c + a²/(4b), period 2π/ω: with b = −1, u_c = 1,
    # u = 1 − a²/4 and amplitude of x = r = √(a/2).
    values = np.array([0.8, 0.9, 1.0, 1.1, 1.2])
    fc = lcorom.fold_curve(
        lambda a: lcorom.HopfNormalForm(omega=1.0, a=a, b=-1.0, u_c=1.0), "a", values,
        (0.2, 1.5), state="x",
    )
    # The first from a branch, the rest followed by cycle_fold from the previous fold.
    assert fc.continued.tolist() == [False, True, True, True, True]
    np.testing.assert_allclose(fc.u, 1.0 - values**2 / 4.0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fc.amplitude, np.sqrt(values / 2.0), rtol=1e-6)
    np.testing.assert_allclose(fc.period, 2.0 * np.pi, rtol=1e-8)
    np.testing.assert_allclose(fc.u_hopf, 1.0, atol=1e-8)


def test_cycle_fold_finds_the_fold_from_a_branchs_located_one_and_refuses_no_fold():
    hnf = lcorom.HopfNormalForm(omega=2.0, a=0.5, b=-2.0, u_c=1.0)
    branch = lcorom.continue_orbits(hnf, 0.5, 1.5, state="x")
    (located,) = [b for b in branch.bifurcations if b["kind"] == "fold"]
    fold = lcorom.cycle_fold(hnf, located["u"], located["y0"], located["period"])
    assert fold["u"] == pytest.approx(1.0 + 0.25 / (4.0 * -2.0), abs=1e-9)
    assert fold["amplitude"]["x"] == pytest.approx((0.5 / 4.0) ** 0.5, rel=1e-6)
    # The fold's second multiplier at 1, beside the trivial one.
    assert np.all(np.abs(fold["multipliers"] - 1.0) < 1e-5)
    # A supercritical branch has no fold: Newton finds none near an orbit of it.
    sup = lcorom.HopfNormalForm(omega=1.0, a=-1.0, b=0.0, u_c=1.0)
    with pytest.raises(RuntimeError, match="fold"):
        lcorom.cycle_fold(sup, 1.2, [0.2 ** 0.5, 0.0], 2.0 * np.pi)


def test_a_fold_followed_across_roms_equals_the_fold_of_each_roms_own_branch():
    # Each value of β₅ has its own ROM (built at its flutter point); the fold passes from
    # one ROM to the next through the full-order state. Expected: the fold located on a
    # branch computed afresh on the same ROM (fold_curve at that value alone).
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    values = [20.0, 24.0, 28.0]
    kw = dict(rom_modes=["critical"], order=5, param_order=3, state="alpha")
    fc = lcorom.fold_curve(af, "beta5", values, (5.0, 6.5), **kw)
    assert fc.continued.tolist() == [False, True, True]
    for v, u, a in zip(values, fc.u, fc.amplitude):
        alone = lcorom.fold_curve(af, "beta5", [v], (5.0, 6.5), **kw)
        assert not alone.continued[0]
        assert u == pytest.approx(alone.u[0], rel=1e-7)
        assert a == pytest.approx(alone.amplitude[0], rel=1e-5)


def test_the_roms_fold_curve_agrees_with_the_full_order_one():
    # The subcritical aerofoil's fold of cycles followed over β₅ on the full order (n = 10)
    # and on a two-mode ROM rebuilt at each value. Expected: the full order's; measured
    # 0.01 % in ū and 0.05 % in amplitude.
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    values = [20.0, 28.0]
    full = lcorom.fold_curve(af, "beta5", values, (5.0, 6.5), state="alpha")
    rom = lcorom.fold_curve(af, "beta5", values, (5.0, 6.5), state="alpha",
                            rom_modes=["critical", -0.0438 + 0.0759j], order=5, param_order=3)
    assert full.continued.tolist() == rom.continued.tolist() == [False, True]
    np.testing.assert_allclose(rom.u, full.u, rtol=1e-3)
    np.testing.assert_allclose(rom.amplitude, full.amplitude, rtol=5e-3)
