"""Validation of `Rom.check`: the estimated relative error of a ROM's LCO amplitude
against the true one, from the full model's own limit cycle, over models, speeds and
mode sets, with the estimate's cost.

- The aerofoil (supercritical β₃ = 3 and subcritical β₃ = −3, β₅ = 20): ROMs on the
  critical pair alone, with the Wagner lag mode, and the paper's three modes; true
  amplitude of α from the full model's own branch of limit cycles (orbit continuation
  from its Hopf point, interpolated to each speed).
- The Goland wing with the root spring (N = 10, β₃ = 100): the FD ROM on the critical
  pair and its two nearest complex neighbours; true tip twist from the full model's BDF
  run, settled.

Run: python benches/rom_check.py [aerofoil] [wing], or `wing_modes` (the greedy choice
of modes), `wing_sets` (mode sets chosen by hand) or `flap_modes` (the ranking on the
flap section of examples/flap_section.py) alone.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import lcorom


def branch_amplitude(branch, u, state):
    """The amplitude of `state` at `u` on the last segment of a continued branch that
    crosses u, by the cubic through the four nearest orbits there."""
    us, amp = np.asarray(branch.u), np.asarray(branch.amplitude(state))
    k = max(i for i in range(len(us) - 1) if (us[i] - u) * (us[i + 1] - u) <= 0.0)
    lo = max(0, min(k - 1, len(us) - 4))
    sl = slice(lo, lo + 4)
    return float(np.polyval(np.polyfit(us[sl] - u, amp[sl], 3), 0.0))


AEROFOIL_SETS = {
    "critical": ["critical"],
    "critical + Wagner": ["critical", -0.03178],
    "paper's three": ["critical", complex(-0.0438, 0.0759), -0.1393],
}


def aerofoil_roms(sets=AEROFOIL_SETS):
    """(label, model, U_F, the full model's continued branch, set name, ROM) for the super-
    and subcritical aerofoil and each mode set."""
    for label, params in (("supercritical", dict(beta3=3.0)),
                          ("subcritical", dict(beta3=-3.0, beta5=20.0))):
        af = lcorom.Aerofoil(**params)
        uf = af.flutter_speed()
        # The full model's own limit cycles, continued from its Hopf point.
        full = lcorom.continue_orbits(af, 0.5 * uf, 1.25 * uf, state="alpha", ds_max=0.01,
                                      max_points=3000)
        for name, modes in sets.items():
            yield label, af, uf, full, name, lcorom.Rom.build(af, uf, modes)


def aerofoil_rows():
    rows = []
    for label, af, uf, full, name, rom in aerofoil_roms():
        for ratio in (1.01, 1.05, 1.1, 1.2):
            u = ratio * uf
            for state in ("alpha", "xi"):
                truth = branch_amplitude(full, u, state)
                t = time.perf_counter()
                try:
                    c = rom.check(af, u, state=state)
                except (RuntimeError, ValueError) as e:
                    # The ROM's own cycle, settled from a small disturbance, where it has one
                    # (the check found it and refused its estimate).
                    true_err = None
                    if "does not settle" in str(e) or "still moving" in str(e):
                        b = lcorom.stable_branch(rom, [u], alpha0=0.01, t_end=20000.0)
                        true_err = b.amplitude(state)[0] / truth - 1.0
                    rows.append((f"aerofoil {label}", name, ratio, state, true_err, None,
                                 str(e)[:60], 0, 0.0))
                    continue
                cost = time.perf_counter() - t
                true_err = (c.amplitude - truth) / truth
                rows.append((f"aerofoil {label}", name, ratio, state, true_err,
                             c.amplitude_error, f"{c.corrections} corrections", c.evaluations,
                             cost))
    return rows


def wing_rows():
    rows = []
    spring = dict(root_stiffness=3e5, damping_stiffness=1e-4)
    lin = lcorom.Wing(n_elements=10, **spring)
    f = lin.flutter(40.0, 200.0)
    values = np.asarray(lin.eigen(f.u).values)
    values = values[(values.imag > 0) & (np.abs(values - f.eigenvalue) > 1e-6 * abs(f.eigenvalue))]
    near = [complex(v) for v in values[np.argsort(np.abs(values - f.eigenvalue))][:2]]
    w = lcorom.Wing(n_elements=10, beta3=100.0, **spring)
    rom = lcorom.Rom.build(w, f.u, ["critical", *near], method="fd")
    for ratio in (1.02, 1.05, 1.1):
        u = ratio * f.u
        t = time.perf_counter()
        c = rom.check(w, u, state="tip_twist")
        cost = time.perf_counter() - t
        w0 = np.zeros(w.n)
        for i, name in enumerate(w.state_names):
            if name.startswith("theta"):
                w0[i] = 0.02
        t_end = 400.0 * c.period
        sol = w.simulate(u, t_end, w0=w0, method="BDF", rtol=1e-7, atol=1e-10,
                         t_eval=np.linspace(0.8 * t_end, t_end, 8001), outputs=["tip_twist"])
        a = lcorom.lco_amplitude((sol.t, sol.y[0]), settle_tol=1e-3)
        true_err = (c.amplitude - a.value) / a.value
        rows.append(("wing N = 10, root spring", "critical + 2 nearest (FD)", ratio,
                     "tip_twist", true_err, c.amplitude_error,
                     f"{c.corrections} corrections; BDF {a.status}", c.evaluations, cost))
    return rows


def wing_truth(w, u, period):
    """The wing's full-order tip-twist LCO amplitude at u (BDF from a small rigid twist,
    settled over 400 periods)."""
    w0 = np.zeros(w.n)
    for i, name in enumerate(w.state_names):
        if name.startswith("theta"):
            w0[i] = 0.02
    t_end = 400.0 * period
    sol = w.simulate(u, t_end, w0=w0, method="BDF", rtol=1e-7, atol=1e-10,
                     t_eval=np.linspace(0.8 * t_end, t_end, 8001), outputs=["tip_twist"])
    return lcorom.lco_amplitude((sol.t, sol.y[0]), settle_tol=1e-3).value


def wing_modes():
    """Mode sets for the root-spring wing ranked by the check of the tip twist at 1.02,
    1.05, 1.1 U_F, the greedy choice of 2–6 modes by the same checks, and each chosen set
    against the full-order BDF run."""
    spring = dict(root_stiffness=3e5, damping_stiffness=1e-4)
    w = lcorom.Wing(n_elements=10, beta3=100.0, **spring)
    f = w.flutter(40.0, 200.0)
    ratios = (1.02, 1.05, 1.1)
    us = [r * f.u for r in ratios]
    t = time.perf_counter()
    ranked = lcorom.rank_modes(w, f.u, u=us, candidates=8, state="tip_twist")
    print(f"rank_modes: {time.perf_counter() - t:.1f} s")
    for r in ranked:
        print("  ", r)
    truths = {}
    print("| modes | U/U_F | true error | estimated |")
    print("|---|---|---|---|")
    for k in (2, 3, 4, 5, 6):
        t = time.perf_counter()
        rom = lcorom.Rom.build(w, f.u, "auto", n_modes=k, u=us, state="tip_twist")
        cost = time.perf_counter() - t
        label = ", ".join(f"{z.real:.2f}{z.imag:+.2f}i" for z in rom.eigenvalues)
        for ratio, u in zip(ratios, us):
            c = rom.check(w, u, state="tip_twist")
            if ratio not in truths:
                truths[ratio] = wing_truth(w, u, c.period)
            true_err = (c.amplitude - truths[ratio]) / truths[ratio]
            print(f"| auto {k} ({label}; chosen in {cost:.1f} s) | {ratio} | {true_err:+.2e} | "
                  f"{c.amplitude_error:+.2e} |")


def wing_sets():
    """The root-spring wing's mode sets chosen by hand (the modes nearest the odd harmonics
    that the cubic spring drives) against the full-order BDF run, and the estimate of
    every mode added to the first three (what a greedy step that tried them all would
    see)."""
    spring = dict(root_stiffness=3e5, damping_stiffness=1e-4)
    w = lcorom.Wing(n_elements=10, beta3=100.0, **spring)
    f = w.flutter(40.0, 200.0)
    ratios = (1.02, 1.05, 1.1)
    vals = np.asarray(w.eigen(f.u).values)
    upper = vals[vals.imag > 1.0]

    def near(x):
        return complex(upper[np.argmin(np.abs(upper.imag - x))])

    base = ["critical", near(193.6), near(291.1)]
    sets = {
        "critical, 193.6i, 291.1i, 716.1i": base + [near(716.1)],
        "+ 400.5i": base + [near(716.1), near(400.5)],
        "+ 400.5i, 519.1i": base + [near(716.1), near(400.5), near(519.1)],
    }
    truths = {}
    print("| modes (by hand) | U/U_F | true error | estimated |")
    print("|---|---|---|---|")
    for label, modes in sets.items():
        rom = lcorom.Rom.build(w, f.u, modes)
        for ratio in ratios:
            c = rom.check(w, ratio * f.u, state="tip_twist")
            if ratio not in truths:
                truths[ratio] = wing_truth(w, ratio * f.u, c.period)
            true_err = (c.amplitude - truths[ratio]) / truths[ratio]
            print(f"| {label} | {ratio} | {true_err:+.2e} | {c.amplitude_error:+.2e} |")
    print("| added to critical, 193.6i, 291.1i | worst estimated error over U/U_F |")
    print("|---|---|")
    rows = []
    for x in {complex(v) for v in vals if v.imag >= 0.0}:
        if abs(x - f.eigenvalue) < 1e-6 * abs(x) or any(abs(x - b) < 1e-6 for b in base[1:]):
            continue
        rom = lcorom.Rom.build(w, f.u, base + [x])
        errs = [rom.check(w, r * f.u, state="tip_twist").amplitude_error for r in ratios]
        rows.append((max(errs, key=abs), x))
    for worst, x in sorted(rows, key=lambda r: abs(r[0]))[:8]:
        print(f"| {x.real:.2f}{x.imag:+.2f}i | {worst:+.2e} |")


def flap_modes():
    """The mode ranking on the flap section of examples/flap_section.py, judged by the
    flap's amplitude at 1.02 and 1.05 ū_F, against the error of each ranked set's own ROM
    branch relative to the full model's branch."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import flap_section

    model = flap_section.FlapSection().model()
    uf = model.flutter().u
    us = [1.02 * uf, 1.05 * uf]
    full = lcorom.continue_orbits(model, uf, 1.06 * uf, state="beta", progress=False)
    truth = [branch_amplitude(full, u, "beta") for u in us]
    t = time.perf_counter()
    ranked = lcorom.rank_modes(model, uf, u=us, state="beta")
    took = time.perf_counter() - t
    print(f"ū_F = {uf:.6f}; rank_modes took {took:.2f} s")
    print("| modes | estimated (worst of the speeds) | true 1.02 ū_F | true 1.05 ū_F | ratio at 1.05 |")
    print("|---|---|---|---|---|")
    for r in ranked:
        rom = lcorom.Rom.build(model, uf, list(r.modes), order=5, param_order=3, method="fd")
        branch = lcorom.continue_orbits(rom, uf, 1.06 * uf, state="beta", progress=False)
        errs = [branch_amplitude(branch, u, "beta") / a - 1.0 for u, a in zip(us, truth)]
        modes = ", ".join(f"{m:.4f}" for m in r.modes)
        print(f"| {modes} | {r.amplitude_error:+.2%} | {errs[0]:+.2%} | {errs[1]:+.2%} | "
              f"{r.amplitude_error / errs[1]:.2f} |")


def main(argv):
    if argv == ["flap_modes"]:
        flap_modes()
        return
    if argv == ["wing_modes"]:
        wing_modes()
        return
    if argv == ["wing_sets"]:
        wing_sets()
        return
    which = argv or ["aerofoil", "wing"]
    rows = []
    if "aerofoil" in which:
        rows += aerofoil_rows()
    if "wing" in which:
        rows += wing_rows()
    print("| model | modes | U/U_F | judged | true error | estimated | ratio | evaluations | "
          "check (s) | note |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for model, modes, ratio, state, true_err, est, note, evals, cost in rows:
        true = "–" if true_err is None else f"{true_err:+.2e}"
        if est is None:
            print(f"| {model} | {modes} | {ratio} | {state} | {true} | refused | – | – | – | {note} |")
            continue
        print(f"| {model} | {modes} | {ratio} | {state} | {true} | {est:+.2e} | "
              f"{est / true_err:.2f} | {evals} | {cost:.3f} | {note} |")


if __name__ == "__main__":
    main(sys.argv[1:])
