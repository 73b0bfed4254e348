"""The finite-difference panel-flutter model of examples/panel_flutter.py against its
Galerkin reference, the published flutter point and lcorom."""

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import lcorom

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))

import panel_flutter as pf  # noqa: E402


def test_jacobian_is_the_central_difference_of_the_residual():
    panel, lam, eps = pf.Panel(16, mu_m=0.01, rx=-3.0), 350.0, 1e-5
    n = panel.n
    # All n perturbations ±εe_j as one batch. The cubic stretching leaves an O(ε²) error.
    lams, wg = np.full(n, lam), np.zeros(n)
    plus, minus = panel.residual(eps * np.eye(n), lams, wg), panel.residual(-eps * np.eye(n), lams, wg)
    fd = (plus - minus) / (2 * eps)
    jac = panel.jacobian(lam)
    assert isinstance(jac, sp.csc_array)
    jac = jac.toarray()
    scale = np.abs(jac).max()
    assert np.abs(fd - jac).max() < 1e-9 * scale
    # The pattern covers every entry, and the difference quotient has no entry outside it.
    pattern = panel.jac_sparsity.toarray()
    assert pattern.shape == (n, n) and pattern.dtype == bool
    assert not np.any(jac[~pattern]) and np.abs(fd[~pattern]).max() < 1e-9 * scale


def test_gust_is_a_uniform_pressure_load():
    panel, lam, wg = pf.Panel(8), 300.0, 0.02
    rdot = panel.residual(np.zeros(panel.n), lam, wg)
    assert np.array_equal(rdot, np.concatenate([np.zeros(2 * panel.m), np.full(panel.m, lam * wg)]))


def test_banded_jacobian_away_from_zero_misses_only_the_rank_one_part():
    panel, lam = pf.Panel(12, mu_m=0.01), 400.0
    rng = np.random.default_rng(1)
    state = rng.normal(size=panel.n)
    eps = 1e-6
    fd = np.column_stack([
        (panel.residual(state + eps * e, lam) - panel.residual(state - eps * e, lam)) / (2 * eps)
        for e in np.eye(panel.n)
    ])
    # ∂(T κ)/∂w with T = 6(1−ν²)∫(w')² = −6(1−ν²)h wᵀD2w: the outer product κ (−2h D2w)ᵀ.
    m = panel.m
    d2w, kappa = panel.second_difference(state[:m]), state[m : 2 * m]
    rank_one = np.zeros((panel.n, panel.n))
    rank_one[2 * m :, :m] = -2 * panel.h * panel.stretch * np.outer(kappa, d2w)
    banded = panel.jacobian(lam, state=state).toarray()
    assert np.abs(banded + rank_one - fd).max() < 1e-6 * np.abs(fd).max()
    # The part is not negligible beside the rows it sits in (those of v̇).
    assert np.abs(banded - fd)[2 * m :].max() > 1e-2 * np.abs(fd[2 * m :]).max()


def test_vectorised_residual_equals_column_by_column_bit_for_bit():
    panel = pf.Panel(20, mu_m=0.01, rx=1.5)
    rng = np.random.default_rng(0)
    k = 7
    W = rng.normal(size=(panel.n, k))  # O(1) deflections: the stretching term matters
    lam, wg = rng.uniform(100, 600, size=k), rng.normal(size=k)
    batch = panel.residual(W, lam, wg)
    assert batch.shape == (panel.n, k)
    for j in range(k):
        assert np.array_equal(batch[:, j], panel.residual(W[:, j], lam[j], wg[j]))


def test_output_interpolates_linearly_between_nodes():
    panel = pf.Panel(10)  # x = 0.75 lies midway between nodes 7 and 8
    W = np.concatenate([panel.x**2, np.zeros(2 * panel.m)])
    assert panel.outputs["w_0.75"] @ W == pytest.approx(0.5 * (0.7**2 + 0.8**2), rel=1e-14)
    assert np.count_nonzero(pf.Panel(16).outputs["w_0.75"]) == 1  # a node of N = 16


def test_growth_from_stiffness_equals_jacobian_eigenvalues():
    # The bisection uses the eigenvalues κ of K and s² + cs + κ = 0; check against eig(J).
    # Below flutter every mode has Re s = −c/2 (a tie): compare the real part only.
    panel = pf.Panel(16, mu_m=0.01)
    for lam, unstable in ((200.0, False), (338.0, False), (345.0, True), (500.0, True)):
        mine, numpy_eig = panel.growth(lam), panel.jacobian_growth(lam)
        assert mine.real == pytest.approx(numpy_eig.real, abs=1e-8)
        assert (mine.real > 0) == unstable
        if unstable:
            assert mine == pytest.approx(numpy_eig, abs=1e-8)
    for lam in (400.0, 500.0):
        s = np.linalg.eigvals(pf.galerkin_first_order(lam, 6, 0.01))
        s = s[np.argmax(s.real)]
        critical = pf.max_growth(pf.galerkin_stiffness(lam, 6), np.sqrt(lam * 0.01))
        assert critical == pytest.approx(complex(s.real, abs(s.imag)), abs=1e-8)


@pytest.mark.parametrize("mu_m", [0.0, 0.01])
def test_fd_flutter_converges_at_second_order_to_the_galerkin_value(mu_m):
    # Reference: the Galerkin value with 64 modes, converged to ~1e-6 (it changes by 4e-6
    # from 48 to 64 modes). The finite-difference error is O(h²): at N = 64 it is about
    # -0.35 (from the N = 16..256 sequence), and Richardson extrapolation from N = 32, 64
    # must remove all but a small fraction of it.
    galerkin = pf.galerkin_flutter(64, mu_m)[0]
    lam32, lam64 = pf.Panel(32, mu_m).flutter()[0], pf.Panel(64, mu_m).flutter()[0]
    error64 = lam64 - galerkin
    assert 0.2 < -error64 < 0.5
    richardson = lam64 + (lam64 - lam32) / 3.0
    assert abs(richardson - galerkin) < 0.01 * abs(error64)


def test_galerkin_flutter_points():
    # Two modes: the coalescence of ω² = π⁴ and 16π⁴ under the coupling ±8λ/3 is at
    # (8λ/3)² = (15π⁴/2)², λ = 45π⁴/16 ≈ 273.96, well below the converged value.
    assert pf.galerkin_flutter(2, 0.0)[0] == pytest.approx(45 * np.pi**4 / 16, rel=1e-10)
    # Six modes and more: the published λ_cr ≈ 343.3 at μ/M = 0 (Dowell).
    for modes in (6, 12):
        assert pf.galerkin_flutter(modes, 0.0)[0] == pytest.approx(343.3, abs=0.5)


def test_lcorom_flutter_equals_the_bisection_on_numpy_eigenvalues():
    panel = pf.Panel(16, mu_m=0.01)
    mine, omega = pf.bisect_flutter(panel.jacobian_growth, 0.0, 1000.0)
    model = panel.model()
    assert isinstance(model, lcorom.Model) and model.outputs == ["w_0.75"]
    f = model.flutter(u_min=100.0, u_max=600.0)
    assert f.u == pytest.approx(mine, rel=1e-6)
    assert f.frequency == pytest.approx(omega, rel=1e-6)


@pytest.mark.parametrize("linear_part", ["jacobian", "jac_sparsity"])
def test_a_larger_panel_takes_the_sparse_path_to_the_same_flutter_point(linear_part):
    # N = 64 (126 states): shift-invert on the sparse Jacobian (given, or by coloured
    # differences of the vectorised residual), against the bisection on K(λ)'s eigenvalues.
    panel = pf.Panel(64, mu_m=0.01)
    mine, omega = panel.flutter()
    kw = {} if linear_part == "jacobian" else {"jacobian": None, "jac_sparsity": panel.jac_sparsity}
    f = panel.model(**kw).flutter()
    # The given Jacobian is exact; the coloured difference carries rounding of order
    # ε·|D2²|/h_c ≈ 1e-10 relative in A, which moved λ_cr by 1.4e-9 here.
    tol = 1e-9 if linear_part == "jacobian" else 1e-8
    assert f.u == pytest.approx(mine, rel=tol)
    assert f.frequency == pytest.approx(omega, rel=tol)


def test_tracing_the_low_modes_of_a_large_panel_up_to_their_coalescence():
    # N = 64 (126 states, sparse path). Every structural mode is damped alike (Re λ = −c/2),
    # so "the k of largest real part" is decided among equals by frequency, lowest first:
    # the two that coalesce at flutter and the third, as numpy's eigenvalues of the same
    # Jacobian say. They are followed up to just below flutter; across the coalescence,
    # where two columns would meet and one mode would be lost, the trace is refused.
    panel = pf.Panel(64, mu_m=0.01)
    model = panel.model()
    uf = model.flutter().u
    us = np.linspace(0.9, 0.99, 4) * uf
    traced = model.trace_eigenvalues(us, k=3)
    for u, row in zip(us, traced):
        lam = np.linalg.eigvals(model.jacobian(u))
        upper = lam[lam.imag > 1e-8 * np.abs(lam).max()]  # the complex pairs
        low = upper[np.argsort(upper.imag)][:3]
        np.testing.assert_allclose(np.sort(row.imag), np.sort(low.imag), rtol=1e-8)
        np.testing.assert_allclose(row.real, low.real, rtol=1e-6)
    with pytest.raises(RuntimeError, match="lost|same eigenvalue"):
        model.trace_eigenvalues(np.linspace(0.9, 1.1, 3) * uf, k=3)


def test_rom_lco_amplitude_equals_the_full_order_bdf_run():
    # N = 16: the ROM on the critical pair built at the flutter point against lcorom's
    # BDF run of the full model (every grid mode, the stretching's full Jacobian
    # approximated by its band), both from w = 0.1 sin(πx), at λ 4.6 % above flutter. Both
    # have settled by t = 12: the full order's amplitude over 12..16 equals that over
    # 48..60 to 1e-6 (0.2843051 and 0.2843053), the ROM's to 2e-6.
    panel = pf.Panel(16, mu_m=0.01)
    m = panel.model()
    f = m.flutter()
    rom = lcorom.Rom.build(m, f.u, ["critical"], order=5, param_order=3, method="fd")
    w0 = panel.state(0.1 * np.sin(np.pi * panel.x))
    t = np.linspace(12.0, 16.0, 801)
    amp = {}
    for name, model, kw in (("rom", rom, {}), ("full", m, {"method": "BDF", "rtol": 1e-6, "atol": 1e-8})):
        sol = model.simulate(360.0, 16.0, w0=w0, outputs=["w_0.75"], t_eval=t, **kw)
        amp[name] = 0.5 * (sol.y[0].max() - sol.y[0].min())
    # Measured 0.2851 against 0.2843 (0.27 %); the ROM's truncation at order 5 grows as
    # (λ − λ_F)³, so a few tenths of a percent here.
    assert amp["full"] > 0.2
    assert abs(amp["rom"] / amp["full"] - 1.0) < 0.01


def test_the_undamped_panel_flutters_where_its_first_two_modes_coalesce():
    # μ/M = 0: every eigenvalue is on the imaginary axis (Re λ ≈ ±1e-13 from rounding)
    # until modes 1 and 2 coalesce; the crossing test allows for that rounding. Near the
    # coalescence the pair is nearly defective, so the dense eigenvalues carry rounding of
    # order √(ε‖A‖) ≈ 1e-7 in Re λ and the onset is found to about 1e-5 (measured 1.1e-5).
    panel = pf.Panel(16, mu_m=0.0)
    mine, omega = panel.flutter()
    f = panel.model().flutter()
    assert f.u == pytest.approx(mine, rel=3e-5)
    # Im λ of the merging pair also varies as √(λ_c − λ) there (measured 1.6e-3 apart).
    assert f.frequency == pytest.approx(omega, rel=5e-3)
