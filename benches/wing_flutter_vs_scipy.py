"""The Goland wing's flutter point: lcorom's Wing.flutter() against what a scipy user
would write on the same sparse pencil (Â(U), E) from Wing.sparse_descriptor, E·dW/dt = Â W.

scipy: eigenvalues near a shift σ by ARPACK (`eigs`) on the shift-invert operator
(Â − σE)⁻¹E with one SuperLU factorisation per call (λ = σ + 1/ν). Given the wing's three
lowest natural frequencies ω_j (the hint lcorom uses too), the structural modes are found
at U_min near iω_j; each is then followed from speed to speed with the shift at its last
eigenvalue, on a grid of step STEP, until the largest Re λ changes sign; then the secant
method (Illinois variant, keeping the bracket) on Re λ of that mode, the shift again at
its last eigenvalue, until |ΔU| ≤ 10⁻¹⁰ U. Every eigs call counts one LU.

Each (N, library) runs in a fresh process, so that its peak memory (ru_maxrss) is its own.

Run: python benches/wing_flutter_vs_scipy.py [N ...]        (default N = 3000 10000)
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

from fresh_process import answer_case, run_case

U_MIN, U_MAX, STEP = 10.0, 400.0, 30.0


def case(lib: str, n_el: int) -> dict:
    import lcorom

    wing = lcorom.Wing(n_elements=n_el)
    out = {"lib": lib, "N": n_el, "n": wing.n}
    if lib == "lcorom":
        w0, c0 = time.perf_counter(), time.process_time()
        f = wing.flutter()
        u, lam = f.u, complex(f.eigenvalue)
    else:
        omegas = wing.natural_frequencies(3)  # the same hint, outside the timing
        w0, c0 = time.perf_counter(), time.process_time()
        u, lam, lus = scipy_flutter(wing, omegas)
        out["lus"] = lus
    out["wall_s"] = time.perf_counter() - w0
    out["cpu_s"] = time.process_time() - c0
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["u"], out["lam"] = u, [lam.real, lam.imag]
    return out


def scipy_flutter(wing, omegas):
    import scipy.sparse.linalg as spla

    lus = 0

    def near(u, sigma, k):
        """The k eigenvalues of the pencil at u nearest sigma."""
        nonlocal lus
        e, a = wing.sparse_descriptor(u)
        lu = spla.splu((a - sigma * e).tocsc().astype(np.complex128))
        lus += 1
        op = spla.LinearOperator(a.shape, matvec=lambda x: lu.solve(e @ x),
                                 dtype=np.complex128)
        nu = spla.eigs(op, k=k, which="LM", tol=1e-12, return_eigenvectors=False)
        return sigma + 1.0 / nu

    def follow(u, lam):
        """The eigenvalue at u of the mode whose eigenvalue was lam (nearest to it)."""
        vals = near(u, lam, 1)
        return vals[0]

    # The structural modes at U_MIN: the complex eigenvalue nearest each iω.
    modes = []
    for om in omegas:
        vals = near(U_MIN, 1j * om, 3)
        vals = vals[vals.imag > 0]
        modes.append(vals[np.argmin(abs(vals - 1j * om))])
    # March until the largest Re λ changes sign.
    u_prev, prev = U_MIN, list(modes)
    while True:
        u_next = min(u_prev + STEP, U_MAX)
        cur = [follow(u_next, l) for l in prev]
        c = int(np.argmax([l.real for l in cur]))
        if cur[c].real > 0.0:
            break
        if u_next >= U_MAX:
            raise RuntimeError("no flutter point in the range")
        u_prev, prev = u_next, cur
    # Illinois secant on Re λ of mode c between (u_prev, prev[c]) and (u_next, cur[c]).
    (ua, la), (ub, lb) = (u_prev, prev[c]), (u_next, cur[c])
    fa, fb = la.real, lb.real
    lam = lb
    for _ in range(60):
        u = ub - fb * (ub - ua) / (fb - fa)
        lam = follow(u, lb if abs(u - ub) < abs(u - ua) else la)
        f = lam.real
        if abs(u - ub) <= 1e-10 * u or f == 0.0:
            break
        if f * fb < 0.0:
            ua, la, fa = ub, lb, fb
        else:
            fa /= 2.0  # the end kept twice in a row: its weight halved (Illinois)
        ub, lb, fb = u, lam, f
    return u, lam, lus


def main(argv: list[str]) -> None:
    if answer_case(argv, case):
        return
    ns = [int(a) for a in argv] or [3000, 10000]
    print("| N | n | library | U_F (m/s) | ω_F (rad/s) | wall (s) | CPU (s) | LUs | "
          "peak RSS (MB) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n_el in ns:
        for lib in ("lcorom", "scipy"):
            r = run_case(__file__, lib, str(n_el))
            if r is None:
                continue
            print(f"| {r['N']} | {r['n']} | {lib} | {r['u']:.9f} | {r['lam'][1]:.6f} | "
                  f"{r['wall_s']:.3g} | {r['cpu_s']:.3g} | {r.get('lus', '–')} | "
                  f"{r['peak_mb']:.0f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
