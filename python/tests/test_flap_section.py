"""The three-degree-of-freedom section with a flap of examples/flap_section.py: its
aerodynamic terms against thin-aerofoil theory, its locked-flap limit against the paper's
aerofoil, and the mode ranking's error estimates against the full model's limit cycles."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

import lcorom

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))

import flap_section as fs  # noqa: E402


@pytest.mark.parametrize("c", [0.3, 0.5, 0.7])
def test_flap_terms_match_thin_aerofoil_theory(c):
    # Expected: Glauert's thin-aerofoil results with the hinge at x = −cos θ_h (x = ±1 at
    # the edges). Static lift of a flap deflection C_Lβ = 2(π − θ_h + sin θ_h) = 2T₁₀; its
    # moment about the quarter chord C_M = −sin θ_h (1 − cos θ_h)/2, the model's mid-chord
    # moment −T₄β/2 moved by C_L/4; the hinge moment of an incidence α from the flat plate's
    # loading Δp = 2ρU²α √((1 − x)/(1 + x)) over the flap, by quadrature: T₁₂ =
    # 2∫_c^1 √((1 − x)/(1 + x)) (x − c) dx.
    t = fs.theodorsen_t(c)
    th = np.arccos(-c)
    assert abs(2 * t[10] - 2 * (np.pi - th + np.sin(th))) < 1e-13
    assert abs((-t[4] / 2 - 2 * t[10] / 4) + np.sin(th) * (1 - np.cos(th)) / 2) < 1e-13
    hinge = 2 * quad(lambda x: np.sqrt((1 - x) / (1 + x)) * (x - c), c, 1, epsabs=1e-14)[0]
    assert abs(t[12] - hinge) < 1e-12
    # The fluid's apparent mass is symmetric (its kinetic energy is a quadratic form).
    _, n_acc, *_ = dataclasses.replace(fs.FlapSection(), c=c).matrices()
    assert np.array_equal(n_acc, n_acc.T)


def test_a_flap_of_no_chord_has_no_terms():
    # Expected: every flap function vanishes with the flap's chord (c → 1).
    t = fs.theodorsen_t(1.0 - 1e-12)
    assert max(abs(v) for v in t.values()) < 1e-5


def test_the_jacobian_is_the_derivative_of_the_residual():
    # Expected: central differences of the residual (the cubic hinge term leaves O(ε²)).
    s, u, eps = fs.FlapSection(), 3.0, 1e-6
    e = np.eye(s.n)
    us, wg = np.full(s.n, u), np.zeros(s.n)
    fd = (s.residual(eps * e, us, wg) - s.residual(-eps * e, us, wg)) / (2 * eps)
    a = s.jacobian(u)
    assert np.abs(fd - a).max() < 1e-9 * np.abs(a).max()


def test_a_locked_flap_is_the_papers_aerofoil():
    # Expected: with the flap spring 10³ times stiffer than pitch, the first two equations
    # are the paper's aerofoil (same μ, a, x_α, r_α², ω̄): its flutter speed, the published
    # ū_L ≈ 6.285, and lcorom's Aerofoil to the flap's residual coupling.
    locked = dataclasses.replace(fs.FlapSection(), omega_beta=1e3).model().flutter()
    paper = lcorom.Aerofoil().flutter()
    assert abs(locked.u - 6.285) < 1e-3
    assert abs(locked.u - paper.u) < 1e-6 * paper.u
    assert abs(locked.frequency - paper.frequency) < 1e-6 * paper.frequency


def test_the_mode_ranking_estimates_the_full_models_limit_cycle():
    # Expected: the flap's limit-cycle amplitude of the full model by orbit continuation
    # from its Hopf point, at 1.05 ū_F. The flap mode itself flutters here (ω_β = 1.5 ω_α);
    # the ranking's estimate of each ROM's amplitude error is compared with the error of
    # the same ROM's own continued branch.
    model = fs.FlapSection().model()
    uf = model.flutter().u
    u = 1.05 * uf
    full = lcorom.continue_orbits(model, uf, u, state="beta", progress=False)
    assert abs(full.u[-1] - u) < 1e-9 * u
    ranked = lcorom.rank_modes(model, uf, u=[u], state="beta")
    assert len(ranked) >= 3
    trues = []
    for r in ranked[:3]:
        rom = lcorom.Rom.build(model, uf, list(r.modes), order=5, param_order=3, method="fd")
        branch = lcorom.continue_orbits(rom, uf, u, state="beta", progress=False)
        true = branch.amplitude("beta")[-1] / full.amplitude("beta")[-1] - 1.0
        trues.append(true)
        # Within 5 % of the true error (errors of 2–3 % here; the corrections stop when
        # the amplitude has settled to 1 % of its error).
        assert 0.95 < r.amplitude_error / true < 1.05, (r.modes, r.amplitude_error, true)
    # The set ranked first is at least as good as the critical pair alone.
    alone = next(i for i, r in enumerate(ranked) if len(r.modes) == 1)
    assert alone < 3 and abs(trues[0]) <= abs(trues[alone])
