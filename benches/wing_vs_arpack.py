"""Six eigenpairs of the Goland wing nearest σ = 70i rad/s at u = 120 m/s, right and left
vectors: lcorom's Wing.eigen against scipy (SuperLU + ARPACK) on the same sparse pencil
(Â, E) from Wing.sparse_descriptor, E·dW/dt = Â W, eigenvalues Â φ = λ E φ.

scipy: factor M = Â − σE once (splu); right vectors from eigs on the shift-invert operator
M⁻¹E (eigenvalues ν = 1/(λ − σ), λ = σ + 1/ν); left vectors from eigs on its adjoint
M⁻ᴴEᴴ, whose eigenvectors are the pencil's left vectors χ (χᴴÂ = λχᴴE) with eigenvalues
conj(ν); the model's left vectors (ψᴴA = λψᴴ, A = E⁻¹Â) are ψ = Eᴴχ.

Each (N, library) runs in a fresh process, so that its peak memory (ru_maxrss, taken
before the checks) is its own.

Run: python benches/wing_vs_arpack.py [N ...]        (default N = 3000 10000)
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

from fresh_process import answer_case, run_case

U, SIGMA, K = 120.0, 70j, 6


def residuals(a, e, lam, phi, chi):
    """Largest relative residuals over the pairs: right ‖Âφ − λEφ‖ / (‖Âφ‖ + |λ|‖Eφ‖) and
    left ‖Âᴴχ − conj(λ)Eᴴχ‖ / (‖Âᴴχ‖ + |λ|‖Eᴴχ‖)."""
    def rel(a, e, lam, x):
        ax, ex = a @ x, e @ x
        return np.max(np.linalg.norm(ax - lam * ex, axis=0)
                      / (np.linalg.norm(ax, axis=0) + abs(lam) * np.linalg.norm(ex, axis=0)))
    return rel(a, e, lam, phi), rel(a.conj().T, e.conj().T, lam.conj(), chi)


def case(lib: str, n_el: int) -> dict:
    import lcorom
    import scipy.sparse.linalg as spla

    wing = lcorom.Wing(n_elements=n_el)
    out = {"lib": lib, "N": n_el, "n": wing.n}
    w0, c0 = time.perf_counter(), time.process_time()

    def lap(key, t):  # wall time of a phase since t; returns now
        now = time.perf_counter()
        out[key + "_s"] = now - t
        return now

    if lib == "lcorom":
        ev = wing.eigen(U, k=K, sigma=SIGMA)
        lap("total", w0)
        out["cpu_s"] = time.process_time() - c0
        out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        e, a = wing.sparse_descriptor(U)
        lam, phi = np.asarray(ev.values), np.asarray(ev.right)
        psi = np.asarray(ev.left, dtype=complex)
        chi = spla.splu(e.tocsc().astype(complex)).solve(psi, trans="H")  # χ = E⁻ᴴψ
    else:
        e, a = wing.sparse_descriptor(U)
        t = lap("assembly", w0)
        w0, c0 = t, time.process_time()
        lu = spla.splu((a - SIGMA * e).tocsc().astype(np.complex128))  # M = Â − σE
        t = lap("factor", t)
        eh = e.conj().T.tocsr()
        n_ops = {"right": 0, "left": 0}
        v0 = np.random.default_rng(0).normal(size=wing.n) + 0j  # same start for both runs

        def op(side, f):
            def mv(x):
                n_ops[side] += 1
                return f(np.asarray(x, dtype=np.complex128).ravel())
            return spla.LinearOperator((wing.n, wing.n), matvec=mv, dtype=np.complex128)

        # Right: M⁻¹E φ = ν φ with ν = 1/(λ − σ).
        nu, phi = spla.eigs(op("right", lambda x: lu.solve(e @ x)), k=K, ncv=48, which="LM",
                            tol=1e-12, v0=v0)
        lam = SIGMA + 1 / nu
        t = lap("right", t)
        # Left: χᴴÂ = λχᴴE ⇔ Mᴴχ = conj(λ − σ)Eᴴχ ⇔ M⁻ᴴEᴴχ = conj(ν)χ.
        mu, chi = spla.eigs(op("left", lambda y: lu.solve(eh @ y, trans="H")), k=K, ncv=48,
                            which="LM", tol=1e-12, v0=v0)
        psi = eh @ chi  # the model's left vectors ψ = Eᴴχ, as lcorom returns them
        lap("left", t)
        out["total_s"] = time.perf_counter() - w0
        out["cpu_s"] = time.process_time() - c0
        out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        out["ops"] = n_ops
        # Pair each right eigenvalue with the nearest left one, λ = σ + 1/conj(μ).
        lam_left = SIGMA + 1 / mu.conj()
        pick = [int(np.argmin(abs(lam_left - l))) for l in lam]
        out["left_right_gap"] = float(np.max(abs(lam_left[pick] - lam) / abs(lam)))
        chi = chi[:, pick]
        del psi  # formed only so the timing matches lcorom, which returns ψ; checks use χ
    out["res_right"], out["res_left"] = map(float, residuals(a, e, lam, phi, chi))
    out["values"] = [[float(l.real), float(l.imag)] for l in lam]
    return out


def agreement(x, y) -> float:
    """max over λ in either set of min |λ − μ| over μ in the other, relative to |λ|."""
    d = abs(x[:, None] - y[None, :])
    return float(max(np.max(d.min(1) / abs(x)), np.max(d.min(0) / abs(y))))


def main(argv: list[str]) -> None:
    if answer_case(argv, case):
        return
    ns = [int(a) for a in argv] or [3000, 10000]
    rows = []
    for n_el in ns:
        pair = [r for r in (run_case(__file__, lib, str(n_el)) for lib in ("lcorom", "scipy"))
                if r is not None]
        vals = [np.array([complex(*v) for v in r["values"]]) for r in pair]
        for r in pair:
            r["agree"] = agreement(*vals) if len(vals) == 2 else float("nan")
        rows += pair
    print("| N | n | library | total wall (s) | CPU (s) | factorisation (s) | right (s) | "
          "left (s) | operator applications (right / left) | max right residual | "
          "max left residual | eigenvalue agreement | peak RSS (MB) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["lib"] == "scipy":
            split = f"{r['factor_s']:.3g} | {r['right_s']:.3g} | {r['left_s']:.3g}"
            ops = f"{r['ops']['right']} / {r['ops']['left']}"
        else:
            split, ops = "– | – | –", "–"
        print(f"| {r['N']} | {r['n']} | {r['lib']} | {r['total_s']:.3g} | {r['cpu_s']:.3g} | "
              f"{split} | {ops} | {r['res_right']:.1e} | {r['res_left']:.1e} | "
              f"{r['agree']:.1e} | {r['peak_mb']:.0f} |")
    for r in rows:
        if r["lib"] == "scipy":
            print(f"\nN = {r['N']}: scipy assembly of (Â, E) {r['assembly_s']:.3g} s (not in "
                  f"its total; lcorom's includes its own); left/right eigenvalue sets differ "
                  f"by {r['left_right_gap']:.1e} relative.")


if __name__ == "__main__":
    main(sys.argv[1:])
