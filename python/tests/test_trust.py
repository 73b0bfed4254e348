"""Answers that a check inside lcorom can show to be wrong are errors, not results."""

import numpy as np
import pytest

import lcorom


def merging(w, u, wg):
    """A 2 × 2 block whose real eigenvalues 0.2 ± √(1 − u) merge at u = 1 into the complex
    pair 0.2 ± i√(u − 1), born unstable (no Hopf crossing), beside a stable oscillator
    −0.1 ± i, so that a complex pair exists at every u."""
    a, b, x, y = w
    return np.array([0.2 * a + b, -(u - 1.0) * a + 0.2 * b,
                     -0.1 * x - y, x - 0.1 * y])


def test_a_range_that_starts_above_flutter_says_so():
    # The aerofoil flutters at 6.2851: over (7, 10) its pair is unstable throughout. The
    # error used to say that no complex pair becomes unstable, as for a stable range.
    with pytest.raises(RuntimeError, match="unstable already at u_min") as info:
        lcorom.Aerofoil().flutter(u_min=7.0, u_max=10.0)
    assert "lies below u_min" in str(info.value)
    with pytest.raises(RuntimeError, match="no complex pair becomes unstable"):
        lcorom.Aerofoil().flutter(u_min=1.0, u_max=5.0)


def test_two_real_eigenvalues_merging_into_an_unstable_pair_are_no_flutter_point():
    m = lcorom.Model.from_function(merging, 4)
    with pytest.raises(RuntimeError, match="no Hopf point in"):
        m.flutter(u_min=0.5, u_max=2.0)


def test_a_genuine_crossing_next_to_it_is_still_found():
    # The same block with the oscillator's damping −0.1 replaced by u − 1.5: a Hopf
    # crossing at u = 1.5 (frequency 1) after the merge at u = 1 is skipped over.
    def crossing(w, u, wg):
        a, b, x, y = w
        return np.array([-0.2 * a + b, -(u - 1.0) * a - 0.2 * b,
                         (u - 1.5) * x - y, x + (u - 1.5) * y])

    f = lcorom.Model.from_function(crossing, 4).flutter(u_min=0.5, u_max=2.0)
    assert f.u == pytest.approx(1.5, abs=1e-10)
    assert f.frequency == pytest.approx(1.0, abs=1e-10)


def test_modes_handed_in_must_be_eigenpairs_of_the_model():
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    e = af.eigen(uf)
    k = int(np.argmax(np.where(e.values.imag > 0, e.values.real, -np.inf)))
    lam, right, left = e.values[[k]], e.right[:, [k]], e.left[:, [k]]
    # Three times the true eigenvalue with the true vectors: refused, naming the mode.
    with pytest.raises(ValueError, match=r"eigenvalues: mode 0 .* is not an eigenpair"):
        lcorom.Rom.from_modes(af, uf, 3.0 * lam, right, left, order=3, param_order=1)
    with pytest.raises(ValueError, match=r"eigenvalues: mode 0"):
        lcorom.Rom.from_modes(af, uf, 3.0 * lam, right, left, order=3, param_order=1, method="fd")
    # The true pair builds the same ROM as Rom.build on "critical".
    a = lcorom.Rom.from_modes(af, uf, lam, right, left, order=3, param_order=1)
    b = lcorom.Rom.build(af, uf, ["critical"], order=3, param_order=1)
    for (xa, ca), (xb, cb) in zip(a.terms, b.terms):
        assert np.array_equal(xa, xb) and np.allclose(ca, cb, rtol=1e-12, atol=1e-14)


def test_booleans_and_negative_counts_are_not_sizes():
    f = lambda w, u, wg: -w  # noqa: E731
    with pytest.raises(ValueError, match="n: must be an integer, not a bool"):
        lcorom.Model.from_function(f, True)
    m = lcorom.Model.from_function(f, 2)
    for k, match in ((-1, "k: must be an integer of at least 1, got -1"),
                     (True, "k: must be an integer, not a bool")):
        with pytest.raises(ValueError, match=match):
            m.eigen(1.0, k=k)
    with pytest.raises(ValueError, match="n_elements: must be an integer, not a bool"):
        lcorom.Wing(n_elements=True)


def offset_oscillator(offset):
    """A damped oscillator about W = 0 (unit-state residual ‖A v‖∞ = 1.1 for v = ±1)
    whose residual at W = 0 is `offset`."""
    def f(w, u, wg):
        x, y = w
        return np.array([(u - 1.0) * x - y + offset, x + (u - 1.0) * y])
    return f


def test_an_equilibrium_offset_is_refused_and_an_exact_one_passes():
    # R(0) = 1e-3 of the residual of a unit state: flutter, eigen and the ROM refuse,
    # naming the residual and ū; the exact equilibrium gives the crossing at u = 1.
    bad = lcorom.Model.from_function(offset_oscillator(1.1e-3), 2)
    for call in (lambda: bad.flutter(u_min=0.5, u_max=2.0), lambda: bad.eigen(1.2),
                 lambda: bad.jacobian(1.2), lambda: lcorom.Rom.build(bad, 1.0, method="fd")):
        with pytest.raises(ValueError, match=r"model: W = 0 is not an equilibrium at u = "):
            call()
    good = lcorom.Model.from_function(offset_oscillator(0.0), 2)
    assert good.flutter(u_min=0.5, u_max=2.0).u == pytest.approx(1.0, abs=1e-10)


LORENZ = dict(sigma=10.0, b=8.0 / 3.0)


def lorenz_about_c_plus(w, r, wg):
    """Lorenz about its equilibrium C+ = (s, s, r − 1), s = √(b(r − 1)), which moves with
    r: W = X − C+(r), so that W = 0 is the equilibrium at every r."""
    sigma, b = LORENZ["sigma"], LORENZ["b"]
    s = np.sqrt(b * (r - 1.0))
    x, y, z = w[0] + s, w[1] + s, w[2] + r - 1.0
    return np.array([sigma * (y - x), x * (r - z) - y, x * y - b * z])


def lorenz_dlambda_dr(r):
    """dλ/dr of the critical eigenvalue at C+ from the analytic A(r) and A'(r):
    λ' = pᴴA'q / pᴴq with A = [[−σ, σ, 0], [1, −1, −s], [s, s, −b]], s' = b/(2s)."""
    sigma, b = LORENZ["sigma"], LORENZ["b"]
    s = np.sqrt(b * (r - 1.0))
    a = np.array([[-sigma, sigma, 0.0], [1.0, -1.0, -s], [s, s, -b]])
    ds = b / (2.0 * s)
    da = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -ds], [ds, ds, 0.0]])
    lam, right = np.linalg.eig(a)
    k = int(np.argmax(np.where(lam.imag > 0, lam.real, -np.inf)))
    laml, left = np.linalg.eig(a.conj().T)
    p = left[:, int(np.argmin(np.abs(laml - lam[k].conj())))]
    q = right[:, k]
    return (p.conj() @ da @ q) / (p.conj() @ q)


def test_eigenvalue_derivative_of_models_known_only_by_their_residual():
    # Lorenz at its subcritical Hopf point r_H = σ(σ + b + 3)/(σ − b − 1), against the
    # analytic derivative; the Brusselator ẋ = a − (b + 1)x + x²y, ẏ = bx − x²y about
    # (a, b/a), whose trace is b − 1 − a², at b_H = 1 + a²: dλ/db = 1/2 exactly.
    sigma, b = LORENZ["sigma"], LORENZ["b"]
    r_h = sigma * (sigma + b + 3.0) / (sigma - b - 1.0)
    lorenz = lcorom.Model.from_function(lorenz_about_c_plus, 3, parameter="r")
    nf = lcorom.hopf_normal_form(lorenz, u=r_h)
    exact = lorenz_dlambda_dr(r_h)
    assert exact.real == pytest.approx(0.030222, abs=5e-7)
    assert abs(nf.dlambda_du - exact) < 1e-6 * abs(exact)

    a = 1.5

    def brusselator(w, bb, wg):
        x, y = w[0] + a, w[1] + bb / a
        return np.array([a - (bb + 1.0) * x + x * x * y, bb * x - x * x * y])

    nf = lcorom.hopf_normal_form(lcorom.Model.from_function(brusselator, 2), u=1.0 + a * a)
    assert abs(nf.dlambda_du - 0.5) < 1e-6


def test_an_fd_rom_built_at_zero_parameter_is_accurate():
    # ẍ − (μ − x²)ẋ + x = 0, a Hopf point at μ = 0: x = √μ y turns it into van der Pol
    # with parameter μ, whose cycle has amplitude 2(1 + μ²/192 + O(μ⁴)) in y, so the
    # amplitude in x at μ = 0.2 is 2√μ(1 + μ²/192). The ROM on the critical pair of this
    # 2-state model is the model itself (cubic, linear in μ): only its ū-step matters.
    def vdp(w, mu, wg):
        x, v = w
        return np.array([v, -x + (mu - x * x) * v])

    m = lcorom.Model.from_function(vdp, 2, state_names=["x", "v"], parameter="mu",
                                   positive=False)
    rom = lcorom.Rom.build(m, 0.0, "critical", method="fd")
    mu = 0.2
    sol = rom.simulate(mu, 300.0, w0=[0.9, 0.0], rtol=1e-10, atol=1e-12)
    amp = lcorom.lco_amplitude(sol, "x")
    assert amp.settled
    assert amp.value == pytest.approx(2.0 * np.sqrt(mu) * (1.0 + mu**2 / 192.0), abs=1e-4)


def branch_amplitude(branch, u, state):
    """The amplitude of `state` at `u` on the last segment of a continued branch that
    crosses u, by the cubic through the four nearest orbits there."""
    us, amp = np.asarray(branch.u), np.asarray(branch.amplitude(state))
    k = max(i for i in range(len(us) - 1) if (us[i] - u) * (us[i + 1] - u) <= 0.0)
    lo = max(0, min(k - 1, len(us) - 4))
    sl = slice(lo, lo + 4)
    return float(np.polyval(np.polyfit(us[sl] - u, amp[sl], 3), 0.0))


def test_a_rom_estimates_its_own_amplitude_error():
    # Expected: the true relative error of the ROM's amplitude of α against the full
    # model's limit cycle (supercritical aerofoil, 1.05 U_F; its branch continued and
    # interpolated to 1.05 U_F by a cubic through four orbits): the critical mode alone is
    # about 1.2 % low, the paper's three modes 0.1 % high. The corrections stop when the
    # amplitude has settled to 1 % of its error (rtol), so the estimate must lie within 3 %
    # of the true error, the corrected amplitude within 5e-4 of the true one, and rank the
    # two ROMs the same way.
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    u = 1.05 * uf
    # The full model's own limit cycles, continued from its Hopf point past u.
    full = lcorom.continue_orbits(af, 0.5 * uf, 1.08 * uf, state="alpha", ds_max=0.01,
                                  max_points=1000)
    truth = branch_amplitude(full, u, "alpha")
    found = []
    for modes in (["critical"], ["critical", complex(-0.0438, 0.0759), -0.1393]):
        rom = lcorom.Rom.build(af, uf, modes)
        chk = rom.check(af, u, state="alpha")
        true_error = (chk.amplitude - truth) / truth
        assert chk.amplitude_error == pytest.approx(true_error, rel=0.03)
        assert chk.state == "alpha" and chk.u == u
        assert chk.corrected_amplitude == pytest.approx(truth, rel=5e-4)
        assert chk.defect > chk.defect_inside >= 0.0
        assert chk.defect > chk.corrected_defect
        # R(W_r), then two batches per correction, and R(0) for the equilibrium check.
        assert chk.corrections >= 1
        assert chk.evaluations == (2 * chk.corrections + 1) * 64 + 1
        found.append((abs(true_error), abs(chk.amplitude_error)))
    assert found[1][0] < found[0][0] and found[1][1] < found[0][1]


def test_the_check_of_a_model_known_by_evaluations_runs_anywhere():
    # The aerofoil as a black box: the check spends (2·corrections + 1)·samples
    # evaluations plus the dense difference Jacobian's 2n + 1, the same numbers in-process
    # and on an executor, and a residual's own exception comes back as itself.
    import concurrent.futures as cf

    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    calls = []

    def residual(w, u, wg):
        calls.append(1)
        return af.residual(w, u, wg)

    m = lcorom.Model.from_function(residual, af.n, state_names=af.state_names)
    rom = lcorom.Rom.build(m, uf, "critical", method="fd")
    calls.clear()
    serial = rom.check(m, 1.05 * uf, state="alpha", samples=32)
    k = serial.corrections
    assert serial.evaluations == len(calls) == (2 * k + 1) * 32 + 2 * af.n + 1
    with cf.ThreadPoolExecutor(2) as ex:
        spread = rom.check(m, 1.05 * uf, state="alpha", samples=32, executor=ex)
    assert spread.amplitude_error == serial.amplitude_error
    assert spread.defect == serial.defect

    class Broken(Exception):
        pass

    def broken(w, u, wg):
        if abs(w).max() > 1e-3:
            raise Broken("no")
        return af.residual(w, u, wg)

    with pytest.raises(Broken):
        rom.check(lcorom.Model.from_function(broken, af.n), 1.05 * uf)
    with pytest.raises(ValueError, match="samples: must be even and between 16 and 4096"):
        rom.check(m, 1.05 * uf, samples=8)
    with pytest.raises(ValueError, match="samples: must be even"):
        rom.check(m, 1.05 * uf, samples=65)  # the spectral rate needs an even N
    with pytest.raises(ValueError, match="state"):
        rom.check(m, 1.05 * uf, state="nope")
    with pytest.raises(ValueError, match="rtol"):
        rom.check(m, 1.05 * uf, rtol=0.0)
    with pytest.raises(ValueError, match="max_corrections: must be at least 1, got -1"):
        rom.check(m, 1.05 * uf, max_corrections=-1)


def test_a_check_whose_corrections_do_not_settle_is_refused():
    # On the subcritical aerofoil's upper branch the critical-pair ROM's orbit is far from
    # the full one (frequency 6-11 % off; true pitch errors -2.5 % and -3.7 % at 1.01 and
    # 1.05 U_F, BENCHMARKS): corrected towards the full model's orbit, its defect stops
    # falling (a single first-order correction there had given -0.45 % and -1.3 %), and
    # the check says so instead of answering. The paper's three-mode ROM at 1.01 U_F (true
    # +0.20 %) is refused too: its defect falls from 0.5 to 7e-4 in three corrections, then
    # grows seventeenfold at the fourth, so the iteration has not shown that it converges.
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    uf = af.flutter_speed()
    rom = lcorom.Rom.build(af, uf, ["critical"])
    for ratio in (1.01, 1.05):
        with pytest.raises(RuntimeError, match="does not settle|still moving"):
            rom.check(af, ratio * uf, state="alpha")
    three = lcorom.Rom.build(af, uf, ["critical", complex(-0.0438, 0.0759), -0.1393])
    with pytest.raises(RuntimeError, match=r"correction 4 took its defect from 7\.\d+e-4 to 1\.\d+e-2"):
        three.check(af, 1.01 * uf, state="alpha")
    # With the corrections capped where they were still falling, the refusal says so.
    with pytest.raises(RuntimeError, match="still moving after 3 correction.*max_corrections"):
        three.check(af, 1.01 * uf, state="alpha", max_corrections=3)


def test_modes_chosen_by_evidence_are_the_papers():
    # On the supercritical aerofoil the critical pair with the second structural mode
    # (≈ −0.0438 + 0.0759i) checks best of the two-mode sets judged by the pitch, the
    # quantity the paper shows, and the greedy choice of three modes keeps that pair and
    # adds a lag mode (the paper's third, the gust mode −0.1393, serves the gust input,
    # which the check of the limit cycle does not judge). Judged by the default, the state
    # of largest amplitude (the lag state w1), that set's estimate is its true w1 error,
    # −1.39 % against the full model's continued branch (a single first-order correction
    # had said +0.23 %), to 3 %.
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    ranked = lcorom.rank_modes(af, uf, state="alpha")
    assert len(ranked) == 7 and all(r.failure is None for r in ranked)
    errors = [abs(r.amplitude_error) for r in ranked]
    assert errors == sorted(errors)
    best = ranked[0].modes
    assert len(best) == 2 and abs(best[1] - complex(-0.0438, 0.0759)) < 1e-3
    rom = lcorom.Rom.build(af, uf, "auto", n_modes=3, state="alpha")
    e = rom.eigenvalues
    assert all(min(abs(e - z)) < 1e-3 for z in best)
    third = [z for z in e if min(abs(np.asarray(best) - z)) > 1e-3]
    assert len(third) == 1 and third[0].imag == 0.0 and third[0].real < 0.0
    by_default = lcorom.rank_modes(af, uf)
    paper = [r for r in by_default if min(abs(np.asarray(r.modes) - best[1])) < 1e-3]
    assert len(paper) == 1 and paper[0].failure is None
    (c,) = paper[0].checks
    full = lcorom.continue_orbits(af, 0.5 * uf, 1.08 * uf, state="alpha", ds_max=0.01,
                                  max_points=1000)
    true_error = c.amplitude / branch_amplitude(full, 1.05 * uf, "w1") - 1.0
    assert c.state == "w1" and -0.015 < true_error < -0.013
    assert c.amplitude_error == pytest.approx(true_error, rel=0.03)
    with pytest.raises(ValueError, match="n_modes: applies to modes=\"auto\" only"):
        lcorom.Rom.build(af, uf, "critical", n_modes=2)
    with pytest.raises(ValueError, match="candidates"):
        lcorom.rank_modes(af, uf, candidates=-1)


def test_the_automatic_choice_checks_where_and_what_it_is_told():
    # Rom.build(modes="auto") ranks its trial models as rank_modes does with the same `u`
    # and `state`. On the supercritical aerofoil the two-mode choice depends on both
    # (measured by rank_modes): judged by the state of largest amplitude (w1), it is the
    # lag mode −0.0455 at the default 1.05 U_F (estimated +0.36 % against −1.37 % for the
    # next); judged by alpha, the second structural mode −0.0438 + 0.0759i at 1.05 U_F
    # and at 1.02 and 1.1 U_F (0.1 % and 0.3 % against 1.1 % and 2.0 %). Judged by w1 at
    # 1.02 and 1.1 U_F only the agreement with rank_modes is asserted.
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    us = [1.02 * uf, 1.1 * uf]
    cases = [({}, -0.0455), ({"u": us}, None), ({"state": "alpha"}, complex(-0.0438, 0.0759)),
             ({"u": us, "state": "alpha"}, complex(-0.0438, 0.0759))]
    for kw, expected in cases:
        rom = lcorom.Rom.build(af, uf, "auto", n_modes=2, **kw)
        if expected is not None:
            second = min(rom.eigenvalues, key=lambda z: abs(z - expected))
            assert abs(second - expected) < 1e-3, kw
        top = lcorom.rank_modes(af, uf, **kw)[0].modes
        assert np.allclose(np.sort_complex(rom.eigenvalues), np.sort_complex(top), atol=1e-9), kw
    for kw in ({"u": us}, {"state": "alpha"}):
        with pytest.raises(ValueError, match=f"{next(iter(kw))}: applies to modes=\"auto\" only"):
            lcorom.Rom.build(af, uf, "critical", **kw)


def test_long_calls_report_progress():
    # A serial FD build, the normal form's candidate steps, the orbit continuation and the
    # mode ranking's sets call progress(done, total) as they go, ending at done == total.
    hopf = lcorom.HopfNormalForm(omega=1.0, a=-1.0, b=0.0, u_c=1.0)
    m = lcorom.Model.from_function(lambda w, u, wg: hopf.residual(w, u, wg), 2, positive=False)
    af = lcorom.Aerofoil(beta3=3.0)
    for call in (
        lambda p: lcorom.Rom.build(m, 1.0, "critical", method="fd", progress=p),
        lambda p: lcorom.hopf_normal_form(m, u=1.0, progress=p),
        lambda p: lcorom.continue_orbits(m, 0.5, 1.5, max_points=8, progress=p),
        lambda p: lcorom.rank_modes(af, af.flutter_speed(), candidates=2, progress=p),
    ):
        seen = []
        call(lambda done, total: seen.append((done, total)))
        assert seen and seen[-1][0] == seen[-1][1]
        assert all(d <= t for d, t in seen)
        assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_the_subcritical_lorenz_branch_is_unstable_throughout():
    # Expected: the cycles born in Lorenz's subcritical Hopf bifurcation at r_H (on the
    # side r < r_H where C+ is stable) are all unstable; none is a fold or a branch point
    # (the family is smooth from r_H down towards the homoclinic orbit near r ≈ 13.93).
    # Next to r_H one multiplier tends to 1, so the first orbits' flags are those of the
    # first orbit whose multipliers decide them.
    m = lcorom.Model.from_function(lorenz_about_c_plus, 3, parameter="r",
                                   state_names=["x", "y", "z"])
    br = lcorom.continue_orbits(m, 20.0, 30.0, max_points=16)
    r_h = 10.0 * (10.0 + 8.0 / 3.0 + 3.0) / (10.0 - 8.0 / 3.0 - 1.0)
    assert br.u.max() <= r_h + 1e-6 and br.u[-1] < r_h - 0.01
    assert not br.stable.any()
    assert br.folds == [] and br.bifurcations == []
    # Beyond the first orbits the largest multiplier is outside the unit circle by more
    # than ten times the orbit's own accuracy (the trivial multiplier's error).
    lead = np.abs(br.multipliers[5:, 1:]).max(axis=1)
    assert (lead - 1.0 > 10.0 * br.trivial_error[5:]).all()


def test_a_non_finite_residual_during_a_simulation_is_the_residuals_failure():
    # A residual that returns NaN once the state passes 0.5 (the state itself finite): the
    # error names the residual and the time, rather than a non-finite state.
    def f(w, u, wg):
        x, y = w
        r = np.array([0.1 * x - y, x + 0.1 * y])
        if abs(x) > 0.5:
            r[1] = np.nan
        return r

    m = lcorom.Model.from_function(f, 2, state_names=["x", "y"])
    for method in ("RK45", "BDF"):
        with pytest.raises(ValueError, match=r"the residual returned NaN in entry 1 at t = "):
            m.simulate(1.0, 100.0, w0=[0.1, 0.0], method=method)


def test_a_step_limit_ends_a_run_with_an_integration_error():
    af = lcorom.Aerofoil(beta3=3.0)
    rom = lcorom.Rom.build(af, af.flutter_speed(), "critical")
    for target in (af, rom):
        with pytest.raises(lcorom.IntegrationError, match="step limit of 50"):
            target.simulate(6.6, 3000.0, alpha0=0.1, max_steps=50)
        with pytest.raises(ValueError, match="max_steps: must be an integer, not a bool"):
            target.simulate(6.6, 10.0, alpha0=0.1, max_steps=True)
        with pytest.raises(ValueError, match="max_steps: must be an integer of at least 1"):
            target.simulate(6.6, 10.0, alpha0=0.1, max_steps=0)
    with pytest.raises(lcorom.IntegrationError, match="step limit of 20"):
        af.simulate(6.6, 3000.0, alpha0=0.1, max_steps=20, method="BDF")
    # The sweeps raise it; a case grid reports it as the case's status.
    for sweep in (lambda: lcorom.stable_branch(af, [6.6], alpha0=0.1, max_steps=50),
                  lambda: lcorom.critical_alpha0(af, 6.0, max_steps=50),
                  lambda: lcorom.unstable_branch(af, [6.0], max_steps=50)):
        with pytest.raises(lcorom.IntegrationError, match="step limit of 50"):
            sweep()
    res = lcorom.simulate_many(af, [dict(u=6.6, alpha0=0.1)], 3000.0, max_steps=50)
    assert "step limit of 50" in res.status[0]


def test_a_given_jacobian_is_checked_against_the_residual():
    # The merging block's true Jacobian passes; the same with one entry's sign flipped is
    # refused at its first use, naming jacobian; check_jacobian=False lets it through.
    def jac(u, flip=1.0):
        return np.array([[0.2, 1.0, 0, 0], [-(u - 1.0), 0.2, 0, 0],
                         [0, 0, -0.1, -1.0], [0, 0, flip * 1.0, -0.1]])

    good = lcorom.Model.from_function(merging, 4, jacobian=jac)
    assert np.array_equal(good.jacobian(1.5), jac(1.5))
    bad = lcorom.Model.from_function(merging, 4, jacobian=lambda u: jac(u, -1.0))
    with pytest.raises(ValueError, match="jacobian: does not match the residual at u = 1.5"):
        bad.jacobian(1.5)
    unchecked = lcorom.Model.from_function(merging, 4, jacobian=lambda u: jac(u, -1.0),
                                           check_jacobian=False)
    assert unchecked.jacobian(1.5)[3, 2] == -1.0


def test_left_vectors_are_checked_for_every_kind_of_model():
    # Two coupled damped oscillators, Ẇ = A W with A = E⁻¹Â, given by the residual A W
    # with its sparsity pattern, as E Ẇ = Â W with a mass matrix, and by A W alone. Left vectors
    # changed along a direction orthogonal to φ and φ̄ keep Ψᴴ Φ = I and Ψᴴ Φ̄ = O, so only
    # the check Aᴴψ = λ̄ψ (on the coloured difference of the pattern, or as Âᴴ E⁻ᴴ ψ, or
    # along probe states for a model given by its residual alone) can refuse them; numpy's
    # own left vectors pass.
    k = np.array([[2.0, -1.0], [-1.0, 2.0]])
    z, i2 = np.zeros((2, 2)), np.eye(2)
    a_hat = np.block([[z, i2], [-k, -0.05 * i2]])
    e = np.block([[i2, z], [z, np.diag([1.0, 2.0])]])
    a = np.linalg.solve(e, a_hat)
    lam, right = np.linalg.eig(a)
    j = int(np.argmax(np.where(lam.imag > 0, lam.real, -np.inf)))
    laml, left = np.linalg.eig(a.conj().T)
    phi = right[:, j]
    psi = left[:, int(np.argmin(np.abs(laml - lam[j].conj())))]
    psi = psi / np.conj(psi.conj() @ phi)
    basis, _ = np.linalg.qr(np.column_stack([phi, phi.conj()]), mode="complete")
    wrong = psi + 0.3 * basis[:, 2]  # orthogonal to φ and φ̄
    assert abs(wrong.conj() @ phi - 1.0) < 1e-12 and abs(wrong.conj() @ phi.conj()) < 1e-12
    models = {
        "pattern": lcorom.Model.from_function(lambda w, u, wg: a @ w, 4, jac_sparsity=a != 0),
        "descriptor": lcorom.Model.from_function(lambda w, u, wg: a_hat @ w, 4, mass=e,
                                                 jac_sparsity=a_hat != 0),
        # Known by evaluations alone: ψᴴ(Av) = λψᴴv along two probe states v.
        "evaluations": lcorom.Model.from_function(lambda w, u, wg: a @ w, 4),
    }
    for name, m in models.items():
        build = lambda left_vector: lcorom.Rom.from_modes(
            m, 1.0, [lam[j]], phi[:, None], left_vector[:, None], order=2, param_order=0)
        with pytest.raises(ValueError, match="^left: mode 0"):
            build(wrong)
        rom = build(psi)
        np.testing.assert_allclose(rom.eigenvalues, [lam[j]], rtol=1e-12)


def test_harmonic_balance_gives_the_full_models_cycle_from_a_roms():
    # The subcritical aerofoil at 1.05 U_F: the paper's three-mode ROM is 5.3 % off the
    # full model's pitch amplitude (BENCHMARKS, from the full model's continued branch).
    # Harmonic balance from the ROM's cycle converges on the full model's own cycle: its
    # pitch amplitude equals the full model's continued branch (shooting) at that speed
    # (the cubic through the four nearest orbits) to 1e-5, and restarted from its own samples,
    # shifted in time and perturbed, it returns the same orbit; on a thread pool the
    # result is bit-identical. Bad starts are ValueErrors naming the argument before any
    # work (samples=10**12 used to allocate them and abort).
    from concurrent.futures import ThreadPoolExecutor

    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    uf = af.flutter_speed()
    u = 1.05 * uf
    rom = lcorom.Rom.build(af, uf, ["critical", complex(-0.0438, 0.0759), -0.1393])
    hb = lcorom.harmonic_balance(af, u, rom)
    assert hb["residual"] <= 1e-9 and hb["w"].shape == (64, af.n)
    # The branch turns at its fold below U_F; the cycle at u is on its upper part.
    branch = lcorom.continue_orbits(af, 0.5 * uf, 1.06 * uf, state="alpha", ds_max=0.01,
                                    max_points=1000)
    us, amp = np.asarray(branch.u), np.asarray(branch.amplitude("alpha"))
    upper = np.flatnonzero(amp > 0.3)
    near = upper[np.argsort(np.abs(us[upper] - u))[:4]]
    reference = np.polyval(np.polyfit(us[near] - u, amp[near], 3), 0.0)
    assert abs(hb["amplitude"]["alpha"] / reference - 1.0) < 1e-5
    # The ROM's own cycle (settled from a small disturbance) is 5.3 % low; its check,
    # whose corrections do not settle there, refuses to estimate that.
    rom_amplitude = lcorom.stable_branch(rom, [u], alpha0=0.01, t_end=20000.0).amplitude("alpha")[0]
    true_error = rom_amplitude / hb["amplitude"]["alpha"] - 1.0
    assert -0.06 < true_error < -0.05
    with pytest.raises(RuntimeError, match="does not settle|still moving"):
        rom.check(af, u, state="alpha")
    shifted = np.roll(hb["w"], 5, axis=0) * (1.0 + 1e-3)
    again = lcorom.harmonic_balance(af, u, shifted, period=hb["period"] * 1.001)
    # Each converged to a residual below 1e-9 of the orbit's rate: their periods agree
    # to a few times that (the period's sensitivity to the residual).
    assert abs(again["period"] / hb["period"] - 1.0) < 1e-8
    assert abs(again["amplitude"]["alpha"] / hb["amplitude"]["alpha"] - 1.0) < 1e-7
    with ThreadPoolExecutor(2) as ex:
        spread = lcorom.harmonic_balance(af, u, rom, executor=ex)
    assert np.array_equal(spread["w"], hb["w"]) and spread["evaluations"] == hb["evaluations"]
    with pytest.raises(ValueError, match="period"):
        lcorom.harmonic_balance(af, u, rom, period=75.0)
    with pytest.raises(ValueError, match="period"):
        lcorom.harmonic_balance(af, u, hb["w"])
    with pytest.raises(ValueError, match="start"):
        lcorom.harmonic_balance(af, u, hb["w"][:, :3], period=hb["period"])
    with pytest.raises(ValueError, match="start: must have an even number of rows"):
        lcorom.harmonic_balance(af, u, hb["w"][:63], period=hb["period"])
    with pytest.raises(ValueError, match="samples: the start has 64 rows"):
        lcorom.harmonic_balance(af, u, hb["w"], period=hb["period"], samples=32)
    for samples in (7, -4, 10**12):
        with pytest.raises(ValueError, match="samples: must be even"):
            lcorom.harmonic_balance(af, u, rom, samples=samples)
    with pytest.raises(ValueError, match="start: is constant"):
        lcorom.harmonic_balance(af, u, np.zeros((64, af.n)), period=hb["period"])


def test_candidate_modes_come_from_the_checks_that_pass():
    # The root-spring Goland wing (N = 10, cubic root spring): at 1.1 U_F the critical
    # pair alone is too far from the full model for its check (the corrections do not
    # settle), at 1.02 U_F it is checked. The candidate modes then come from that check's
    # slaved response (modes near the harmonics 3ω, 5ω, 9ω the cubic spring drives), not
    # from the least damped ones (lag modes near −4, which change nothing), so the best
    # two-mode set has the mode nearest 3ω ≈ 170 rad/s (193.6i; BENCHMARKS, "Mode choice
    # by evidence": −5.1 % true tip-twist error at 1.1 U_F, the only two-mode set checked
    # there).
    w = lcorom.Wing(n_elements=10, beta3=100.0, root_stiffness=3e5, damping_stiffness=1e-4)
    f = lcorom.Wing(n_elements=10, root_stiffness=3e5, damping_stiffness=1e-4).flutter(40.0, 200.0)
    ranked = lcorom.rank_modes(w, f.u, u=[1.02 * f.u, 1.1 * f.u], candidates=4,
                               state="tip_twist")
    alone = next(r for r in ranked if len(r.modes) == 1)
    assert "does not settle" in alone.failure or "still moving" in alone.failure
    best = ranked[0]
    assert best.failure is None and len(best.modes) == 2
    assert abs(best.modes[1].imag - 193.6) < 1.0
    assert -0.06 < best.amplitude_error < -0.045


def test_outputs_that_do_not_oscillate_are_not_judged():
    # The aerofoil as a Python model with three outputs: the pitch, the pitch and plunge
    # together, and one that reads no state at all. By default the check judges the
    # outputs that oscillate (a relative error of a zero amplitude is 0/0) and reports the
    # one of largest estimated error; the quiet output named is a ValueError naming
    # `state`. The pitch's estimate is the one of `state="alpha"` (same orbit, same
    # corrections) to the corrections' tolerance.
    af = lcorom.Aerofoil(beta3=3.0)
    uf = af.flutter_speed()
    n = af.n
    pitch = np.zeros(n)
    pitch[af.state_names.index("alpha")] = 1.0
    both = pitch.copy()
    both[af.state_names.index("xi")] = 1.0
    m = lcorom.Model.from_function(lambda w, u, wg: af.residual(w, u, wg), n,
                                   state_names=af.state_names,
                                   outputs={"pitch": pitch, "both": both, "quiet": np.zeros(n)})
    rom = lcorom.Rom.build(m, uf, "critical", method="fd")
    u = 1.05 * uf
    c = rom.check(m, u)
    assert c.state in ("pitch", "both") and np.isfinite(c.amplitude_error)
    by_name = rom.check(m, u, state="pitch")
    assert by_name.amplitude_error == pytest.approx(rom.check(m, u, state="alpha").amplitude_error,
                                                    rel=0.02)
    with pytest.raises(ValueError, match="state: `quiet` does not oscillate"):
        rom.check(m, u, state="quiet")
