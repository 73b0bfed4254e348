"""The Hopf normal form at a flutter point (`lcorom.hopf_normal_form`)."""

import numpy as np
import pytest

import lcorom

SUP = dict(beta3=3.0)
SUB = dict(beta3=-3.0, beta5=20.0)


@pytest.mark.parametrize("method", ["analytic", "fd"])
@pytest.mark.parametrize("a,b", [(-0.7, 0.4), (0.5, -1.2)])
def test_hopf_model_exact_coefficients(method, a, b):
    """ż = (μ + iω)Z + aZ|Z|² + bZ|Z|⁴ with unit-norm q = (1, −i)/√2 gives Z = √2 z (up to a
    phase), hence c₁ = 2a, c₂ = 4b, l₁ = 2a/ω, l₂ = 4b/ω, dλ/dū = 1; the x-amplitudes are
    the model's own radii (b A⁴ + a A² + μ = 0) and the fold is at μ = a²/(4b)."""
    omega, u_c = 1.3, 2.0
    hopf = lcorom.HopfNormalForm(omega=omega, a=a, b=b, u_c=u_c)
    nf = lcorom.hopf_normal_form(hopf, u_min=0.5, u_max=5.0, method=method)
    assert nf.method == method
    tol = 1e-12 if method == "analytic" else 1e-8
    assert nf.u == pytest.approx(u_c, abs=1e-12)
    assert nf.omega == pytest.approx(omega, rel=1e-12)
    assert abs(nf.c1 - 2 * a) < tol * 4 * abs(b)
    assert abs(nf.c2 - 4 * b) < tol * 4 * abs(b)
    assert nf.l1 == pytest.approx(2 * a / omega, rel=tol)
    assert nf.l2 == pytest.approx(4 * b / omega, rel=tol)
    assert nf.dlambda_du == pytest.approx(1.0, abs=1e-8)
    assert nf.criticality == ("supercritical" if a < 0 else "subcritical")
    for du in [-0.04, -0.01, 0.005, 0.03]:
        u = u_c + du
        assert nf.amplitude(u, "x", order=5) == pytest.approx(hopf.lco_radii(u), rel=tol)
        cubic = nf.amplitude(u, "y", order=3)
        assert cubic == ([pytest.approx(np.sqrt(-du / a), rel=tol)] if -du / a > 0 else [])
    fold = nf.fold("x")
    if a * b < 0:
        assert fold[0] == pytest.approx(u_c + a * a / (4 * b), rel=tol)
        assert fold[1] == pytest.approx(np.sqrt(-a / (2 * b)), rel=tol)
    else:
        assert fold is None


def test_aerofoil_first_lyapunov_coefficient_against_numpy():
    """Independent computation with numpy: the aerofoil's only nonlinearity is the cubic
    pitch spring, R(W) = AW + β₃ g α³ (g from two residual evaluations), so B = 0 and
    c₁ = ½pᴴC(q,q,q̄) = 3β₃ (pᴴg) |q_α|² q_α with q, p from numpy's eig of A and Aᴴ."""
    af = lcorom.Aerofoil(**SUP)
    nf = lcorom.hopf_normal_form(af)
    u = af.flutter_speed()
    assert nf.u == pytest.approx(u, rel=1e-12)
    a = af.jacobian(u)
    lam, vr = np.linalg.eig(a)
    k = np.argmax(np.where(lam.imag > 0, lam.real, -np.inf))
    q = vr[:, k] / np.linalg.norm(vr[:, k])
    mu, vl = np.linalg.eig(a.conj().T)
    p = vl[:, np.argmin(abs(mu - lam[k].conj()))]
    p = p / np.vdot(p, q).conj()  # pᴴq = 1
    s = 0.1
    e = np.zeros(10)
    e[1] = s
    g = (af.residual(e, u) - a @ e) / (SUP["beta3"] * s**3)
    c1 = 3 * SUP["beta3"] * np.vdot(p, g) * abs(q[1]) ** 2 * q[1]
    assert nf.omega == pytest.approx(lam[k].imag, rel=1e-10)
    assert nf.c1 == pytest.approx(c1, rel=1e-8)
    assert nf.l1 == pytest.approx(c1.real / lam[k].imag, rel=1e-8)
    assert nf.criticality == "supercritical"


@pytest.mark.parametrize("params", [SUP, SUB])
def test_aerofoil_analytic_and_fd_forms_agree(params):
    """The aerofoil residual is a polynomial of degree 5, so finite-difference forms differ
    from the analytic ones only by round-off."""
    af = lcorom.Aerofoil(**params)
    exact = lcorom.hopf_normal_form(af)
    approx = lcorom.hopf_normal_form(af, method="fd")
    assert exact.method == "analytic" and approx.method == "fd"
    assert approx.residual_evals > 0 and approx.fd_error is not None
    assert approx.c1 == pytest.approx(exact.c1, rel=1e-9)
    assert approx.c2 == pytest.approx(exact.c2, rel=1e-6)
    assert approx.criticality == exact.criticality
    expected = "supercritical" if params["beta3"] > 0 else "subcritical"
    assert exact.criticality == expected
    # With B = D = 0, c₁ is linear in β₃: the two cases are mirror images.
    other = lcorom.hopf_normal_form(lcorom.Aerofoil(beta3=-params["beta3"]))
    assert other.c1 == pytest.approx(-exact.c1, rel=1e-12)


def test_subcritical_fold_and_rom():
    """The quintic truncation of the subcritical aerofoil has a fold below ū_L; a ROM on
    the critical mode gives the same c₁ and l₁ (reported in the model's normalisation)
    and the same cubic amplitudes, found from its own flutter point."""
    af = lcorom.Aerofoil(**SUB)
    nf = lcorom.hopf_normal_form(af)
    uf, amp = nf.fold()
    assert uf < nf.u and amp > 0
    assert nf.amplitude(nf.u * 1.01, order=3) == []
    two = nf.amplitude(0.5 * (uf + nf.u), order=5)
    assert len(two) == 2 and two[0] < amp < two[1]
    rom = lcorom.Rom.build(af, nf.u, "critical")
    nr = lcorom.hopf_normal_form(rom)
    assert nr.method == "fd"
    assert nr.u == pytest.approx(nf.u, rel=1e-10)
    assert nr.gain("alpha") == pytest.approx(nf.gain("alpha"), rel=1e-9)
    assert nr.c1 == pytest.approx(nf.c1, rel=1e-9)
    assert nr.l1 == pytest.approx(nf.l1, rel=1e-8)
    assert nr.amplitude(0.995 * nf.u, "xi") == pytest.approx(nf.amplitude(0.995 * nf.u, "xi"), rel=1e-8)


def test_cubic_amplitude_against_simulation():
    """Expected: the settled half peak-to-peak of α from integrating the full-order model
    at ū/ū_L = 1.004, started on the prediction (the Rust tests check that the error
    shrinks like O(ū − ū_L); here it is 1.6e-3)."""
    af = lcorom.Aerofoil(**SUP)
    nf = lcorom.hopf_normal_form(af)
    u = 1.004 * nf.u
    (pred,) = nf.amplitude(u, "alpha")
    t_end = 12.0 / (nf.dlambda_du.real * (u - nf.u))
    period = 2 * np.pi / nf.omega
    t = np.arange(t_end - 6 * period, t_end, 0.1)
    sol = af.simulate(u, t_end, alpha0=pred, t_eval=t, rtol=1e-10, atol=1e-12)
    half = 0.5 * (sol.alpha.max() - sol.alpha.min())
    assert abs(pred - half) / half < 2.5e-3


def test_bad_arguments():
    af = lcorom.Aerofoil(**SUP)
    with pytest.raises(ValueError, match="method"):
        lcorom.hopf_normal_form(af, method="exact")
    with pytest.raises(ValueError, match="fd_step"):
        lcorom.hopf_normal_form(af, method="fd", fd_step=-1.0)
    with pytest.raises(ValueError, match="u"):
        lcorom.hopf_normal_form(af, u=5.0)  # not a Hopf point
    with pytest.raises(ValueError, match="model_or_rom"):
        lcorom.hopf_normal_form("aerofoil")
    nf = lcorom.hopf_normal_form(af)
    with pytest.raises(ValueError, match="order"):
        nf.amplitude(7.0, order=4)
    with pytest.raises(ValueError, match="state"):
        nf.amplitude(7.0, state="theta")
    assert "supercritical" in repr(nf)
    linear = lcorom.HopfNormalForm(omega=1.0, a=0.0, b=0.0, u_c=1.0)
    assert lcorom.hopf_normal_form(linear, u=1.0).criticality == "degenerate"
