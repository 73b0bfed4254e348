"""The panel-flutter model written in Python (examples/panel_flutter.py) at n ≈ 10³–10⁵:
flutter point (shift-invert on its sparse Jacobian), FD ROM build on the critical pair
(order 5, parameter order 3), and the ROM's LCO run at λ = 360 against the full-order
BDF run where that is affordable. Each N in a fresh process (peak memory its own).

Run: python benches/panel.py [N ...]          (default N = 500 5000 50000; n = 3(N − 1))
     python benches/panel.py --bdf N ...      (also the full-order BDF run at those N)
     python benches/panel.py --dask N         (the FD ROM build from a residual that takes
                                               20 ms per point: serial, in-process, Dask)
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time

from fresh_process import run_case

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PATHS = [os.path.join(HERE, "..", "examples"), os.path.join(HERE, "..", "python", "tests")]
sys.path[:0] = PATHS


def case(n_intervals: int, bdf: bool) -> dict:
    import lcorom
    from panel_flutter import Panel

    panel = Panel(n_intervals, mu_m=0.01)
    calls = {"n": 0}

    def residual(w, lam, wg):
        calls["n"] += w.shape[1]
        return panel.residual(w, lam, wg)

    m = lcorom.Model.from_function(residual, panel.n, vectorized=True, jacobian=panel.jacobian,
                                   outputs=panel.outputs, u_range=(100.0, 600.0))
    out = {"N": n_intervals, "n": panel.n}
    t = time.perf_counter()
    f = m.flutter()
    out["flutter_s"], out["lambda_f"], out["omega_f"] = time.perf_counter() - t, f.u, f.frequency
    calls["n"] = 0
    t = time.perf_counter()
    rom = lcorom.Rom.build(m, f.u, ["critical"], order=5, param_order=3, method="fd")
    out["rom_s"], out["rom_evals"] = time.perf_counter() - t, calls["n"]
    w0 = panel.state(0.1 * np.sin(np.pi * panel.x))
    te = np.linspace(48.0, 60.0, 2401)
    t = time.perf_counter()
    sol = rom.simulate(360.0, 60.0, w0=w0, outputs=["w_0.75"], t_eval=te)
    out["rom_lco_s"] = time.perf_counter() - t
    out["rom_amp"] = 0.5 * float(sol.y[0].max() - sol.y[0].min())
    if bdf:
        t = time.perf_counter()
        full = m.simulate(360.0, 60.0, w0=w0, outputs=["w_0.75"], t_eval=te, method="BDF",
                          rtol=1e-6, atol=1e-8)
        out["bdf_s"] = time.perf_counter() - t
        out["bdf_amp"] = 0.5 * float(full.y[0].max() - full.y[0].min())
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def dask_case(n_intervals: int, seconds: float = 0.020) -> None:
    """The FD ROM build of the panel from a scalar residual that sleeps `seconds` per point
    (a stand-in for an expensive model): one thread, lcorom's own threads, and a Dask
    LocalCluster of 2 worker processes. The three ROMs must be identical."""
    import concurrent.futures as cf

    import lcorom
    from distributed import Client, LocalCluster
    from own_models import Sleepy
    from panel_flutter import Panel

    panel = Panel(n_intervals, mu_m=0.01)
    lam_f = panel.model().flutter().u
    slow = lcorom.Model.from_function(Sleepy(panel.residual, seconds), panel.n,
                                      jacobian=panel.jacobian, outputs=panel.outputs)
    build = lambda **kw: lcorom.Rom.build(  # noqa: E731
        slow, lam_f, ["critical"], order=5, param_order=3, method="fd", progress=False, **kw)

    def timed(**kw):
        t = time.perf_counter()
        rom = build(**kw)
        return time.perf_counter() - t, rom

    with cf.ThreadPoolExecutor(1) as one:
        t_1, r_1 = timed(executor=one)
    t_in, r_in = timed()
    os.environ["PYTHONPATH"] = os.pathsep.join(PATHS + [os.environ.get("PYTHONPATH", "")])
    cluster = LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                           dashboard_address=None)
    client = Client(cluster)
    try:
        # Warm workers, as a standing cluster has them: lcorom and the model imported.
        client.run(lambda: [__import__(m) for m in ("lcorom", "panel_flutter", "own_models")])
        t_d, r_d = timed(executor=client)
    finally:
        client.close()
        cluster.close()
    same = all(np.array_equal(a[1], b[1]) and np.array_equal(a[1], c[1])
               for a, b, c in zip(r_1.terms, r_in.terms, r_d.terms))
    evals = r_1.residual_evals
    print(f"N = {n_intervals} (n = {panel.n}), λ_F = {lam_f:.6f}: {evals} evaluations "
          f"({seconds * evals:.2f} s of sleep); identical ROMs: {same}")
    print("| build | time (s) | speed-up over serial |")
    print("|---|---|---|")
    for name, t in [("serial (ThreadPoolExecutor(1))", t_1),
                    ("in-process (2 threads; the sleep releases the GIL)", t_in),
                    ("Dask LocalCluster, 2 worker processes", t_d)]:
        print(f"| {name} | {t:.2f} | {t_1 / t:.2f}× |")


def main(argv: list[str]) -> None:
    if argv[:1] == ["--case"]:
        print(json.dumps(case(int(argv[1]), argv[2] == "bdf")), flush=True)
        return
    if argv[:1] == ["--dask"]:
        dask_case(int(argv[1]) if len(argv) > 1 else 33334)
        return
    bdf = argv[:1] == ["--bdf"]
    ns = [int(a) for a in (argv[1:] if bdf else argv)] or [500, 5000, 50000]
    rows = []
    for n in ns:
        row = run_case(__file__, str(n), "bdf" if bdf else "-")
        if row is not None:
            rows.append(row)
    print("| N | n | flutter (s) | λ_F | FD ROM build (s) | residual points | ROM LCO (s) | "
          "ROM amplitude | BDF (s) | BDF amplitude | peak (MB) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b = (f"{r['bdf_s']:.3g} | {r['bdf_amp']:.5f}" if "bdf_s" in r else "– | –")
        print(f"| {r['N']} | {r['n']} | {r['flutter_s']:.3g} | {r['lambda_f']:.6f} | "
              f"{r['rom_s']:.3g} | {r['rom_evals']} | {r['rom_lco_s']:.3g} | "
              f"{r['rom_amp']:.5f} | {b} | {r['peak_mb']:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
