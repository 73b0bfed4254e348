"""Full-order simulation from Python: lcorom against scipy.integrate.solve_ivp.

The scipy right-hand side is the same model in its fastest numpy form: the Jacobian
A(ū) from lcorom (Eq. 32) times W, plus the pitch-spring nonlinearity and the
initial-condition forcing of Eq. (41) read off the residual. Runs alternate in one process;
medians and ratios are reported. Usage: python benches/python_vs_scipy.py [repeats]
"""

import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import lcorom

U, T_END, RTOL, ATOL = 0.97 * 6.285092, 3000.0, 1e-8, 1e-10


def numpy_rhs(af, u, w0):
    a = af.jacobian(u)
    # The nonlinear spring enters rows 2, 3 through −M⁻¹[0, r_α²](β₃α³ + β₅α⁵)/ū²: recover
    # that column from the residual at a unit pitch with the linear part removed.
    e = np.zeros(10)
    e[1] = 1.0
    p = af.params
    col = (af.residual(e, u) - a @ e) / (p["beta3"] + p["beta5"])
    # Initial-condition forcing b_a(τ) = Σ exp(−ε_i τ) d_i: sample it at two times.
    f0 = af.residual(np.zeros(10), u, t=0.0, w0=w0)
    eps1, eps2 = 0.0455, 0.3
    f1 = af.residual(np.zeros(10), u, t=1.0, w0=w0)
    # Solve f(τ) = d1 e^{−ε1 τ} + d2 e^{−ε2 τ} for d1, d2 componentwise.
    m = np.array([[1.0, 1.0], [np.exp(-eps1), np.exp(-eps2)]])
    d = np.linalg.solve(m, np.vstack([f0, f1]))
    b3, b5 = p["beta3"], p["beta5"]

    def rhs(t, w):
        al = w[1]
        al3 = al * al * al
        return a @ w + col * (b3 * al3 + b5 * al3 * al * al) + d[0] * np.exp(-eps1 * t) + d[1] * np.exp(-eps2 * t)

    return rhs


def main(repeats=7):
    af = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
    w0 = np.zeros(10)
    w0[1] = np.radians(13.0)
    rhs = numpy_rhs(af, U, w0)
    # Same model: the numpy RHS reproduces the residual.
    w = np.random.default_rng(0).normal(size=10) * 0.2
    assert np.allclose(rhs(3.0, w), af.residual(w, U, t=3.0, w0=w0), rtol=1e-10, atol=1e-13)

    runs = {
        "lcorom RK45": lambda: af.simulate(U, T_END, w0=w0, rtol=RTOL, atol=ATOL),
        "scipy RK45": lambda: solve_ivp(rhs, (0, T_END), w0, method="RK45", rtol=RTOL, atol=ATOL),
        "scipy DOP853": lambda: solve_ivp(rhs, (0, T_END), w0, method="DOP853", rtol=RTOL, atol=ATOL),
    }
    times = {k: [] for k in runs}
    evals = {}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            res = run()
            times[name].append(time.perf_counter() - t0)
            evals[name] = res.stats["nfev"] if hasattr(res, "stats") else res.nfev
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"full-order aerofoil, u = {U:.4f}, {T_END:.0f} time units, rtol {RTOL}, atol {ATOL}")
    print(f"{'run':<14} {'median':>10} {'nfev':>8} {'ratio to lcorom':>16}")
    for name in runs:
        print(f"{name:<14} {med[name] * 1e3:8.2f} ms {evals[name]:8d} {med[name] / med['lcorom RK45']:16.1f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
