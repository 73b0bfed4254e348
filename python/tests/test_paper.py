"""`lcorom paper --quick`: the result records against independent sources.

One quick run (module fixture) supplies the records (``paper.PaperResults``); every expected
value comes from the paper / DESIGN.md, from the independent numpy reference model
(reference.py), from a symmetry of the equations, from an independent algorithm on the same
model (periodic-orbit continuation against time-integration sweeps), or from a direct library
call made here, as noted at each assertion. The tests read numbers from the records, not from
report.md (only the last test opens the report, for its figure links)."""

import math
import os

import numpy as np
import pytest

import lcorom
from lcorom import paper
from lcorom.paper.cases import FOM, GUST, STRUCT2, SUB, SUB_ROM, WAGNER
from reference import RefAerofoil

FIGURES = [1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]
ROM3 = f"ROM {SUB_ROM}"  # the subcritical three-mode ROM (2 structural + Wagner)
SETTLE_TOL = 1e-3  # lco_amplitude's default settle_tol: a settled amplitude is this close to its limit
BISECTION_TOL = 1e-4  # unstable_branch's default tol (rad, on the critical initial pitch)


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    pytest.importorskip("matplotlib")
    return paper.compute(str(tmp_path_factory.mktemp("paper")), quick=True)


@pytest.fixture(scope="module")
def ref_flutter():
    """ū_L and the spectrum of A(ū_L) from the independent reference model (FD Jacobian of a
    separate transcription of Eqs. 13–25, bisection on the largest real part)."""
    ref = RefAerofoil()
    u = ref.flutter_speed(lo=5.0, hi=7.0, tol=1e-9)
    return u, np.linalg.eigvals(ref.jacobian_fd(u))


def _rel(v, ref):
    """|v − ref| / ref at the points where both are finite and > 0 (no LCO: 0 or NaN)."""
    v, ref = np.asarray(v, dtype=float), np.asarray(ref, dtype=float)
    both = np.isfinite(v) & (v > 0) & np.isfinite(ref) & (ref > 0)
    return np.abs(v[both] - ref[both]) / ref[both], both


# ----------------------------------------------------------------- Sect. 4.1, Table 1


def test_flutter_speed_and_frequency(res, ref_flutter):
    u_ref, vals = ref_flutter
    fl = res.flutter
    # Paper / Lee et al. (1999): ū_L = 6.2851 (4 decimals).
    assert abs(fl.u - 6.2851) < 5e-5
    # The reference model's bisection, and the library's own call outside the report code.
    assert abs(fl.u - u_ref) < 1e-6
    assert abs(fl.u - lcorom.Aerofoil().flutter_speed()) < 1e-9
    # Frequency: imaginary part of the reference model's critical eigenvalue; paper ≈ 0.0840.
    crit = vals[np.argmax(vals.real)]
    assert abs(fl.frequency - abs(crit.imag)) < 1e-6
    assert abs(fl.frequency - 0.0840) < 5e-5


@pytest.mark.parametrize(
    "paper_value, tol",
    [(0.0840j, 5e-5), (STRUCT2, 5e-5), (GUST, 5e-5), (WAGNER, 5e-6)],
    ids=["critical", "second structural", "gust", "Wagner"],
)
def test_eigenvalues_match_design_values(res, ref_flutter, paper_value, tol):
    # DESIGN.md / paper Sect. 4, to the digits stated there (half a unit of the last digit).
    m = res.flutter.match(complex(paper_value))
    assert abs(m.computed.real - complex(paper_value).real) < tol
    assert abs(abs(m.computed.imag) - abs(complex(paper_value).imag)) < tol
    # The same eigenvalue of the independent reference Jacobian.
    _, vals = ref_flutter
    assert np.min(np.abs(vals - m.computed)) < 1e-5


def test_term_counts_follow_table_1(res):
    # Table 1: an m-mode ROM has 2m variables; its order-K form has (2m)^K direct and
    # C(2m + K − 1, K) symmetric terms (computed here from the formulas, K = 2 … 5, m = 1 … 4).
    rows = res.term_counts.rows
    assert sorted((r.m, r.form) for r in rows) == sorted((m, f) for m in range(1, 5) for f in "BCDE")
    for r in rows:
        k = "BCDE".index(r.form) + 2
        assert (r.rom_direct, r.rom_symmetric) == ((2 * r.m) ** k, math.comb(2 * r.m + k - 1, k))
        # B and D vanish at the trivial equilibrium of the odd spring (no even powers of α).
        # C and E keep every monomial of the ROM's q real variables, C(q + K − 1, K), where
        # q = 2 per complex mode and 1 per real one: the sets critical, 2-mode, +gust
        # (λ = −0.1393), +Wagner (λ = −0.03178) have q = 2, 4, 5, 6 (measured, not a theorem:
        # no odd-order term happens to vanish).
        q = [2, 4, 5, 6][r.m - 1]
        assert r.rom_stored == (0 if r.form in "BD" else math.comb(q + k - 1, k))
    assert res.term_counts.agree


# ----------------------------------------------------------------- time histories


@pytest.mark.parametrize("pitch_fig, gust_fig", [(5, 6), (10, 11)], ids=["supercritical", "subcritical"])
def test_lco_is_the_same_from_pitch_and_from_gust(res, pitch_fig, gust_fig):
    # The stable LCO at ū is an attractor: the initial pitch (Figs. 5, 10) and the gust
    # (Figs. 6, 11) end on the same cycle, for the full-order model and for each ROM run in
    # both, to lco_amplitude's settle tolerance.
    a, b = res.transients[pitch_fig], res.transients[gust_fig]
    for m in a.models:
        assert m.status == "settled"
        other = b.model(m.label)
        assert abs(other.lco_pitch / m.lco_pitch - 1) < SETTLE_TOL
        assert abs(other.lco_plunge / m.lco_plunge - 1) < SETTLE_TOL


@pytest.mark.parametrize("fig_no", [5, 10])
def test_structural_modes_fix_the_transient_after_initial_pitch(res, fig_no):
    # Paper, Figs. 5 and 10: the two-structural-mode ROM agrees with the full order
    # throughout; the critical-mode ROM shows amplitude differences in the transient but
    # predicts the LCO well. Measured (quick run): max |Δα| over τ ≤ 200 of 4.0° and 9.1° for
    # the critical ROM against 0.46° and 1.2° for the 2-mode ROM.
    rec = res.transients[fig_no]
    crit, two = rec.model("ROM critical"), rec.model("ROM 2-mode")
    assert two.max_dalpha_deg < 0.25 * crit.max_dalpha_deg
    assert two.max_dxi < 0.25 * crit.max_dxi
    # "Predicts the steady-state response well": LCO pitch within 2 % for both ROMs (measured
    # −1.2 %, −1.1 % critical; 0.1 % 2-mode).
    for m in (crit, two):
        assert abs(m.pitch_err_pct) < 2.0
    # The reported errors are the record's own solutions compared over τ ≤ 200.
    ref = rec.model(FOM).solution
    window = ref.t <= 200.0
    assert two.max_dalpha_deg == pytest.approx(
        np.degrees(np.max(np.abs(two.solution.alpha[window] - ref.alpha[window]))), rel=1e-12)


@pytest.mark.parametrize("fig_no", [6, 11])
def test_gust_transient_improves_with_each_added_mode(res, fig_no):
    # Paper, Figs. 6 and 11: the structural modes alone do not capture the gust response; adding
    # the gust-lag mode λ = −0.1393 gives good agreement and the Wagner mode λ = −0.03178 the
    # best. The transient pitch error falls with every mode added (measured 11.7° → 3.8° →
    # 0.60° → 0.061° for Fig. 6, 14.2° → 3.4° → 0.92° → 0.20° for Fig. 11).
    rec = res.transients[fig_no]
    errs = [rec.model(f"ROM {n}").max_dalpha_deg
            for n in ("critical", "2-mode", "3-mode (+gust)", "4-mode (+gust, Wagner)")]
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 0.3  # degrees, against an LCO pitch amplitude of 11.5° / 22.6°
    assert not rec.failures


# ----------------------------------------------------------------- LCO branches


def test_third_order_parameter_terms_beat_first_order(res):
    # Paper, Figs. 7–8 and 12–13: p = 3 improves on p = 1, clearly at the higher ū.
    # Measured (quick run) pitch max errors p = 1 → p = 3: Figs. 7/8 critical 18.5 → 2.1 %,
    # 2-mode 24.8 → 1.9 %; Figs. 12/13 three-mode 7.6 → 0.61 %. (The three-mode ROM's plunge
    # error is not smaller at p = 3: 3.2 → 6.8 %, at ū/ū_L = 1.2.)
    for p1, p3, labels in ((7, 8, ["ROM critical", "ROM 2-mode"]), (12, 13, [ROM3])):
        for lab in labels:
            e1, e3 = res.amplitudes[p1].error(lab), res.amplitudes[p3].error(lab)
            assert e3.pitch_max < 0.5 * e1.pitch_max
            if p1 == 7:
                assert e3.plunge_max < 0.5 * e1.plunge_max


def test_three_mode_rom_stable_branch_within_its_stated_error(res):
    """Fig. 13 (p = 3): the three-mode ROM's stable branch against the full-order one."""
    rec = res.amplitudes[13]
    fom, rom = rec.reference.stable, rec.pair(ROM3).stable
    e = rec.error(ROM3)
    # The stated (tabulated) errors are those of the branches: every ū with an LCO in both is
    # within the stated maximum, and their mean is the stated mean.
    for which, emax, emean in (("pitch", e.pitch_max, e.pitch_mean), ("plunge", e.plunge_max, e.plunge_mean)):
        rel, both = _rel(getattr(rom, which), getattr(fom, which))
        assert both.sum() == 5 and e.mismatches == 0  # LCO at ū/ū_L = 0.95 … 1.2, none at 0.86
        assert np.all(100 * rel <= emax * (1 + 1e-12))
        assert 100 * rel.mean() == pytest.approx(emean, rel=1e-12)
    # Paper, Fig. 13: "excellent agreement with the reference solution throughout" with the
    # third mode. Measured (quick run): pitch ≤ 0.61 %, plunge ≤ 6.8 % (at ū/ū_L = 1.2).
    assert e.pitch_max < 1.0 and e.plunge_max < 8.0 and e.unsettled == 0
    # Paper: the 2-structural-mode ROM fails at the higher ū and is beaten by the third mode
    # (measured pitch error 17 % at ū/ū_L = 1.2, with unsettled points).
    two = rec.error("ROM 2-mode")
    assert two.pitch_max > 10 * e.pitch_max and two.unsettled > 0
    # The unstable branch (critical α(0), ξ(0)) of the ROM: within 0.5 % (measured 0.22 %, 0.59 %).
    assert e.unstable_pitch_max < 0.5 and e.unstable_plunge_max < 1.0


@pytest.mark.parametrize("label", [FOM, ROM3])
def test_stable_branch_against_continued_stable_cycle(res, label):
    # Two independent algorithms on the same model: the stable branch of Fig. 13 (time
    # integration from α(0) ∈ {20°, 25°, 28.6°}, half peak-to-peak of the settled tail) and the
    # stable cycle of Fig. 15 (shooting continuation with Floquet multipliers, linearly
    # interpolated between its points). They agree within 0.2 %: the settle tolerance 0.1 %
    # plus the interpolation (measured ≤ 0.03 % full order, ≤ 0.08 % ROM).
    sweep = res.amplitudes[13].pair(label).stable
    cont = res.orbits.model(label)
    checked = 0
    for u, a in zip(sweep.u, sweep.pitch):
        stable = cont.cycles_at(u)[1]
        if a > 0 and math.isfinite(stable):
            assert abs(a / stable - 1) < 2 * SETTLE_TOL
            checked += 1
    assert checked >= 4
    # The grid's lowest ū with an LCO is the first grid point above the continued fold.
    u_fold = cont.fold[0]
    assert sweep.fold == min(u for u in sweep.u if u > u_fold)


@pytest.mark.parametrize("rec_of", [lambda r: r.amplitudes[13], lambda r: r.springs[1], lambda r: r.springs[2]],
                         ids=["beta5=20", "beta5=15", "beta5=30"])
def test_fifth_order_springs_three_mode_rom(res, rec_of):
    # Paper, Fig. 14: "overall good agreement with the reference solution for all cases" for
    # the three-mode ROM (p = 3). Measured (quick run): pitch ≤ 0.93 %, plunge ≤ 9.5 %,
    # unstable pitch ≤ 0.33 %; the baseline of Fig. 14 is the record of Fig. 13.
    rec = rec_of(res)
    e = rec.error(ROM3)
    assert e.pitch_max < 1.5 and e.plunge_max < 12.0 and e.unstable_pitch_max < 0.5
    assert [r.configuration for r in res.springs] == ["β3 = -3, β5 = 20", "β3 = -3, β5 = 15", "β3 = -3, β5 = 30"]
    assert res.springs[0].error(ROM3) == res.amplitudes[13].error(ROM3)


def test_beta3_study_scales_with_beta3(res):
    # With β5 = 0 the model is linear apart from β3 α³, so α → sα maps β3 to s²β3: amplitudes
    # (β3 > 0) and critical initial pitches (β3 < 0) scale as |β3|^(−1/2), for the full order
    # and for the ROM (whose Taylor forms inherit the symmetry). Up to the settle tolerance
    # (stable amplitudes) and the bisection tolerance (critical pitch).
    rec = res.beta3
    for sign in (1, -1):
        entries = [e for e in rec.entries if np.sign(e.beta3) == sign]
        for which in ("fom", "rom"):
            scaled = []
            for e in entries:
                pair = getattr(e, which)
                b = pair.stable if sign > 0 else pair.unstable
                scaled.append(np.asarray(b.pitch) * math.sqrt(abs(e.beta3)))
            scaled = np.array(scaled)
            for j in range(scaled.shape[1]):
                col = scaled[:, j][np.isfinite(scaled[:, j]) & (scaled[:, j] > 0)]
                if col.size < 2:
                    continue
                if sign > 0:
                    assert np.ptp(col) < SETTLE_TOL * col.max()
                else:
                    assert np.ptp(col) < 2 * BISECTION_TOL * math.sqrt(3.0)
    # The ROM's relative errors then agree between the β3 > 0 rows (the report's own check);
    # measured spread 3e-7 %-points, i.e. round-off of the scaled trajectories.
    pos = [e.errors for e in rec.entries if e.beta3 > 0]
    assert len(pos) == 4
    assert np.ptp([x.pitch_max for x in pos]) < 1e-3 and np.ptp([x.plunge_max for x in pos]) < 1e-3
    # Paper, Fig. 9: "excellent agreement throughout" (measured: pitch ≤ 1.95 %, critical α(0) ≤ 4.5 %).
    assert all(e.errors.pitch_max < 3.0 for e in rec.entries if e.beta3 > 0)
    assert all(e.errors.pitch_max < 6.0 for e in rec.entries if e.beta3 < 0)


# ----------------------------------------------------------------- Fig. 15


def test_subcritical_fold_against_direct_continuation(res):
    rec = res.orbits
    ul = rec.u_flutter
    u_f, a_f = rec.model(FOM).fold
    assert 0.93 < u_f / ul < 0.95
    # A direct continuation of the full-order model, independent of the report code.
    af = lcorom.Aerofoil(**SUB)
    direct = lcorom.continue_orbits(af, 0.8 * ul, 1.2 * ul)
    (u_d, a_d), = direct.folds
    assert abs(u_f - u_d) < 1e-6 * ul and abs(a_f - a_d) < 1e-6 * a_d
    # The 3-mode ROM's fold within 1 % in ū and 3 % in amplitude of the full order's.
    u_r, a_r = rec.model(ROM3).fold
    assert abs(u_r / u_f - 1) < 0.01 and abs(a_r / a_f - 1) < 0.03
    # Normal form: subcritical cubic coefficient, stabilising quintic one.
    assert rec.l1 > 0 and rec.l2 < 0


def test_critical_pitch_lies_between_the_cycles(res):
    # The critical initial pitch is a point of the unstable cycle's stable manifold on the pitch
    # axis: between the fold and ū_L it lies below the large stable cycle's amplitude and (for
    # this case; measured, not a theorem) above the unstable cycle's.
    rec = res.orbits
    fom = rec.model(FOM)
    u_f = fom.fold[0]
    b = rec.critical_pitch[FOM]
    assert b is res.amplitudes[13].reference.unstable  # the Fig. 13 branch, passed explicitly
    checked = 0
    for u, a0 in zip(np.asarray(b.u), np.asarray(b.pitch, dtype=float)):
        if not (u_f < u < rec.u_flutter and math.isfinite(a0)):
            continue
        unstable, stable = fom.cycles_at(u)
        assert unstable < a0 < stable
        checked += 1
    assert checked >= 2


# ----------------------------------------------------------------- builds, timings, files


def test_fd_build_reproduces_the_analytic_rom(res):
    # test_rom.py: FD terms err by ~1e-7 of the dynamics; here two RK45 runs at the default
    # rtol = 1e-8 over τ ≤ 1500 add their own error (measured max |Δy| / max |y| = 1.5e-6).
    (fd,) = res.fd_builds  # --quick: one build
    assert fd.residual_evals > 0
    assert fd.rel_dy < 1e-5 and abs(fd.pitch_amp_diff_pct) < 1e-3


def test_each_rom_is_built_once_and_every_call_is_timed(res):
    builds = res.timing.builds
    keys = [(b.configuration, b.modes, b.p, b.method) for b in builds]
    assert len(set(keys)) == len(keys)
    assert all(b.seconds > 0 for b in builds)
    t = res.timing
    assert sum(g.calls for g in t.groups) == len(t.timings)
    assert sum(g.total for g in t.groups) == pytest.approx(sum(x.seconds for x in t.timings))
    # Figs. 12 and 13 share one full-order sweep pair, timed once.
    fom_sweeps = [x for x in t.timings if x.what.startswith(("Fig. 12", "Fig. 13")) and x.model.startswith(FOM)]
    assert len(fom_sweeps) == 2


def test_report_contains_every_figure(res):
    report = open(res.report, encoding="utf-8").read()
    out = os.path.dirname(res.report)
    for k in FIGURES:
        names = [n for n in res.figures if n.startswith(f"fig{k:02d}")]
        assert names, f"figure {k} missing from {res.figures}"
        for n in names:
            assert f"]({n})" in report
            assert os.path.getsize(os.path.join(out, n)) > 10_000
    assert sorted(n for n in os.listdir(out) if n.endswith(".png")) == sorted(res.figures)
