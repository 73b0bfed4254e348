"""Models written in Python: the cost of FD builds from `Model.from_function`.

1. Per-point cost of an FD build's residual evaluations: built-in aerofoil vs the same
   equations in numpy (python/tests/reference.py), scalar and vectorised.
2. Build time of the paper's three-mode ROM (K = 5, p = 3; modes "critical",
   −0.0438+0.0759j, −0.1393 of Aerofoil(beta3=−3, beta5=20) at its flutter speed) from
   the Python model: in-process, vectorised, a 2-process pool, a 2-worker Dask cluster.
3. An expensive residual (20 ms, time.sleep stand-in, vectorized=False): speed-up of the
   2-worker Dask build over a serial one.
4. Peak memory of an FD build from given modes (`Rom.from_modes`) of a model with n = 10⁵:
   the aerofoil driving 10⁵ − 10 stable first-order states (one-way coupling).

Usage: python benches/own_models.py [section ...]   (sections 1-4, default all)
"""

import concurrent.futures as cf
import multiprocessing
import os
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "python", "tests"))

import lcorom  # noqa: E402
import own_models as om  # noqa: E402

SUB = dict(beta3=-3.0, beta5=20.0)
MODES = ["critical", -0.0438 + 0.0759j, -0.1393]
BATCH = int(os.environ["BATCH"]) if "BATCH" in os.environ else None


def timed(fn, *args, repeats=1, **kwargs):
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t)
    return best, out


def spawn_pool(n):
    return cf.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"))


def dask_client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None)
    return Client(cluster), cluster


def section_builds():
    af = lcorom.Aerofoil(**SUB)
    uf = af.flutter_speed()
    pym, pyv = om.reference_model(**SUB), om.reference_model(vectorized=True, **SUB)
    build = lambda m, **kw: lcorom.Rom.build(  # noqa: E731
        m, uf, MODES, order=5, param_order=3, method="fd", progress=False, **kw
    )
    rows = []
    t_b, r_b = timed(build, af, repeats=3)
    t_s, r_s = timed(build, pym, repeats=2)
    t_v, r_v = timed(build, pyv, repeats=2)
    n = r_b.residual_evals
    print(f"\n1. FD build of the three-mode K=5 p=3 ROM: {n} residual evaluations")
    print("| model | build (s) | per evaluation (µs) |")
    print("|---|---|---|")
    for name, t in [("built-in Aerofoil (Rust)", t_b), ("Python, scalar", t_s), ("Python, vectorized", t_v)]:
        print(f"| {name} | {t:.3f} | {1e6 * t / n:.1f} |")
    assert om_same(r_s, r_v, exact=False)

    print("\n2. The same build from the Python (scalar) model on executors")
    with spawn_pool(2) as pool:
        pool.submit(int, 0).result()  # start the workers outside the timing
        t_p, r_p = timed(build, pym, executor=pool, repeats=2)
        t_pv, _ = timed(build, pyv, executor=pool, repeats=2)
    client, cluster = dask_client()
    try:
        t_d, r_d = timed(build, pym, executor=client, repeats=2)
        t_dv, _ = timed(build, pyv, executor=client, repeats=2)
    finally:
        client.close()
        cluster.close()
    assert om_same(r_p, r_s) and om_same(r_d, r_s)
    print("| executor | scalar (s) | vectorized (s) |")
    print("|---|---|---|")
    for name, a, b in [
        ("none (in-process, 2 rayon threads)", t_s, t_v),
        ("ProcessPoolExecutor(2)", t_p, t_pv),
        ("Dask LocalCluster, 2 workers", t_d, t_dv),
    ]:
        print(f"| {name} | {a:.3f} | {b:.3f} |")


def om_same(a, b, exact=True):
    ta, tb = a.terms, b.terms
    if len(ta) != len(tb):
        return False
    if exact:
        return all(np.array_equal(x[1], y[1]) for x, y in zip(ta, tb))
    return all(np.allclose(x[1], y[1], rtol=1e-6, atol=1e-9) for x, y in zip(ta, tb))


def section_sleepy():
    af = lcorom.Aerofoil(**SUB)
    uf = af.flutter_speed()
    slow = lcorom.Model.from_function(om.Sleepy(om.RefResidual(**SUB), 0.020), 10)
    kw = dict(order=3, param_order=1, method="fd", progress=False)
    build = lambda **e: lcorom.Rom.build(slow, uf, MODES, **kw, **e)  # noqa: E731
    with cf.ThreadPoolExecutor(1) as one:
        t_1, r_1 = timed(build, executor=one)
    t_in, _ = timed(build)
    client, cluster = dask_client()
    try:
        client.submit(int, 0).result()
        t_d, r_d = timed(build, executor=client)
        t_d16, _ = timed(build, executor=client, batch_size=16)
        t_d256, _ = timed(build, executor=client, batch_size=256)
    finally:
        client.close()
        cluster.close()
    assert om_same(r_1, r_d)
    n = r_1.residual_evals
    print(f"\n3. 20 ms residual, three modes, K=3 p=1: {n} evaluations ({0.02 * n:.1f} s of sleep)")
    print("| build | time (s) | speed-up over serial |")
    print("|---|---|---|")
    for name, t in [
        ("serial (ThreadPoolExecutor(1))", t_1),
        ("in-process (2 rayon threads; sleep releases the GIL)", t_in),
        ("Dask LocalCluster, 2 workers, default batches", t_d),
        ("Dask LocalCluster, 2 workers, batch_size=16", t_d16),
        ("Dask LocalCluster, 2 workers, batch_size=256 (2 batches)", t_d256),
    ]:
        print(f"| {name} | {t:.2f} | {t_1 / t:.2f}× |")


# ------------------------------------------------------------ a model with n = 10⁵ states
class Driven:
    """The reference aerofoil (states 0..9) driving N stable states y_i:
    ẏ_i = −d_i y_i + c_i α. Vectorised: W (n, k) -> (n, k)."""

    def __init__(self, extra, seed=0):
        rng = np.random.default_rng(seed)
        self.aero = om.RefResidualBatch(**SUB)
        self.d = rng.uniform(0.5, 2.0, extra)
        self.c = rng.normal(scale=0.1, size=extra)

    def __call__(self, W, u, wg):
        out = np.empty_like(W)
        out[:10] = self.aero(W[:10], u, wg)
        np.multiply(W[10:], -self.d[:, None], out=out[10:])
        out[10:] += self.c[:, None] * W[1]
        return out


def driven_modes(model_fn, af, uf):
    """Modes of the coupled model from the aerofoil's. A = [[A_a, 0], [C, D]], D = −diag(d),
    C = c e_αᵀ. Left: ψ = [ψ_a; 0] gives ψᴴA = [ψ_aᴴA_a, 0] = λψᴴ. Right: φ = [φ_a; φ_e]
    with C φ_a + D φ_e = λ φ_e, so φ_e = c φ_a[α] / (λ + d). Then ψᴴφ = ψ_aᴴφ_a: the
    aerofoil's scaling Ψᴴ Φ = I, Ψᴴ Φ̄ = O carries over unchanged. (Zero-padded right
    vectors would be exact for the opposite coupling, from the extra states to the
    aerofoil.)"""
    e = af.eigen(uf)
    idx = []
    for target in MODES:
        vals = e.values
        if target == "critical":
            idx.append(int(np.argmax(np.where(vals.imag > 0, vals.real, -np.inf))))
        else:
            idx.append(int(np.argmin(np.abs(vals - target))))
    lam = e.values[idx]
    pa, qa = e.right[:, idx], e.left[:, idx]
    extra = model_fn.d.size
    right = np.empty((10 + extra, 3), dtype=complex)
    left = np.zeros((10 + extra, 3), dtype=complex)
    right[:10], left[:10] = pa, qa
    right[10:] = model_fn.c[:, None] * pa[1][None, :] / (lam[None, :] + model_fn.d[:, None])
    # Real eigenvalue: the vectors must be real (they are: λ, φ_a real).
    right[:, 2] = right[:, 2].real
    left[:, 2] = left[:, 2].real
    return lam, right, left


def rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def section_memory_child():
    n = 100_000
    af = lcorom.Aerofoil(**SUB)
    uf = af.flutter_speed()
    fn = Driven(n - 10)
    names = list(om.STATE_NAMES) + [f"y{i}" for i in range(n - 10)]
    model = lcorom.Model.from_function(fn, n, state_names=names, vectorized=True)
    lam, right, left = driven_modes(fn, af, uf)
    # Check: the right vectors are eigenvectors of the coupled residual (central
    # difference along Re φ and Im φ), the left ones by construction.
    for j in range(3):
        h = 1e-6
        for part, ref in ((right[:, j].real, (lam[j] * right[:, j]).real),
                          (right[:, j].imag, (lam[j] * right[:, j]).imag)):
            if not part.any():
                continue
            d = (model.residual(h * part, uf) - model.residual(-h * part, uf)) / (2 * h)
            assert np.max(np.abs(d - ref)) < 1e-6 * np.max(np.abs(ref)), j
    base_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    base_rss = rss_mb()
    t = time.perf_counter()
    rom = lcorom.Rom.from_modes(model, uf, lam, right, left, order=5, param_order=3, method="fd", progress=False, batch_size=BATCH)
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"\n4. n = {n}: FD build from given modes, three modes, K=5 p=3, "
          f"{rom.residual_evals} evaluations in {dt:.1f} s")
    print(f"RSS before the build {base_rss:.0f} MB (peak so far {base_peak:.0f} MB); "
          f"peak after {peak:.0f} MB: the build adds at most {peak - max(base_peak, base_rss):.0f} MB "
          f"over the earlier peak and {peak - base_rss:.0f} MB over the RSS before it")
    sol = rom.simulate(1.02 * uf, 200.0, alpha0=0.01)
    print(f"ROM simulation: {sol.t.size} steps, final pitch {sol.alpha[-1]:.3e}")


def section_memory():
    # In a fresh process, so that ru_maxrss measures this build only.
    subprocess.run([sys.executable, os.path.abspath(__file__), "memory-child"], check=True)


def main():
    sections = sys.argv[1:] or ["1", "3", "4"]
    if sections == ["memory-child"]:
        section_memory_child()
        return
    print(f"lcorom {lcorom.__version__}, {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    if "1" in sections or "2" in sections:
        section_builds()
    if "3" in sections:
        section_sleepy()
    if "4" in sections:
        section_memory()


if __name__ == "__main__":
    main()
