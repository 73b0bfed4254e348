"""Large models from Python: the Goland wing as a black box (its descriptor residual F,
its mass matrix E and the pattern of Â, wrapped by Model.from_function) against the
native wing, on the same analyses (the black box also vectorised: one call for many
states): flutter, six eigenpairs nearest 70i rad/s, and an FD
ROM on the three rightmost complex modes (order 5, parameter order 3).

Each (N, kind) runs in a fresh process, so that its peak memory (ru_maxrss) is its own.

Run: python benches/large_models.py [N ...]        (default N = 30 100 1000)
"""

from __future__ import annotations

import resource
import sys
import time

from fresh_process import answer_case, run_case

U = 120.0  # m/s, for the eigenpairs


def case(kind: str, n_el: int) -> dict:
    import lcorom

    wing = lcorom.Wing(n_elements=n_el)
    calls = {"residual": 0, "points": 0}
    if kind == "native":
        model = wing
    else:
        e, a = wing.sparse_descriptor(U)
        vectorized = kind == "black box, vectorised"

        def residual(w, u, wg):
            calls["residual"] += 1
            calls["points"] += w.shape[1] if vectorized else 1
            return wing.descriptor_residual(w, u, wg)

        model = lcorom.Model.from_function(residual, wing.n, mass=e, jac_sparsity=(a != 0),
                                           u_range=(10.0, 400.0), vectorized=vectorized)
    out = {"kind": kind, "N": n_el, "n": wing.n}

    def timed(key, f):
        before, before_calls = calls["points"], calls["residual"]
        t = time.perf_counter()
        r = f()
        out[key + "_s"] = time.perf_counter() - t
        if kind != "native":
            out[key + "_evals"] = calls["points"] - before
            out[key + "_calls"] = calls["residual"] - before_calls
        return r

    fl = timed("flutter", model.flutter)
    out["u_f"], out["omega_f"] = fl.u, fl.frequency
    timed("eigen", lambda: model.eigen(U, k=6, sigma=70j))
    modes = model.eigen(fl.u, k=3)
    rom = timed("rom", lambda: lcorom.Rom.build(model, fl.u, list(modes.values), order=5,
                                                param_order=3, method="fd"))
    out["rom_terms"] = int(sum(rom.term_counts))
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv: list[str]) -> None:
    if answer_case(argv, case):
        return
    ns = [int(a) for a in argv] or [30, 100, 1000]
    rows = []
    for n_el in ns:
        for kind in ("native", "black box", "black box, vectorised"):
            row = run_case(__file__, kind, str(n_el))
            if row is not None:
                rows.append(row)
    print("| N | n | model | flutter (s) | U_F (m/s) | eigen k=6 (s) | FD ROM build (s) | "
          "residual evaluations (flutter / eigen / ROM) | Python calls | peak (MB) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        native = r["kind"] == "native"
        evals = "–" if native else f"{r['flutter_evals']} / {r['eigen_evals']} / {r['rom_evals']}"
        calls = "–" if native else f"{r['flutter_calls']} / {r['eigen_calls']} / {r['rom_calls']}"
        print(f"| {r['N']} | {r['n']} | {r['kind']} | {r['flutter_s']:.3g} | {r['u_f']:.6f} | "
              f"{r['eigen_s']:.3g} | {r['rom_s']:.3g} | {evals} | {calls} | "
              f"{r['peak_mb']:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
