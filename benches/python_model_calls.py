"""Residual calls and time of the analyses of a small Python model, scalar and vectorised:
the two-state Hopf normal form x' = (u − 1)x − y − r²x, y' = x + (u − 1)y − r²y written
as a function, without a Jacobian, so that every derivative comes from evaluations.

Run: python benches/python_model_calls.py
"""

from __future__ import annotations

import time

import numpy as np

import lcorom


class Counted:
    """The residual, counting Python calls and the points they evaluated."""

    def __init__(self, vectorized: bool):
        self.vectorized, self.calls, self.points = vectorized, 0, 0

    def __call__(self, w, u, wg):
        self.calls += 1
        self.points += w.shape[1] if self.vectorized else 1
        x, y = w[0], w[1]
        r2 = x * x + y * y
        return np.array([(u - 1.0) * x - y - r2 * x, x + (u - 1.0) * y - r2 * y])


def measure(vectorized: bool) -> list[tuple[str, int, int, float]]:
    f = Counted(vectorized)
    m = lcorom.Model.from_function(f, 2, positive=False, vectorized=vectorized, u_range=(0.5, 1.5))
    rows = []
    for name, call in [
        ("flutter", lambda: m.flutter()),
        ("hopf_normal_form", lambda: lcorom.hopf_normal_form(m, 1.0)),
        ("Rom.build (fd, K=5, p=3)", lambda: lcorom.Rom.build(m, 1.0, ["critical"], method="fd")),
        ("simulate (u=1.1, t=100)", lambda: m.simulate(1.1, 100.0, w0=[0.1, 0.0])),
        ("continue_orbits (u 1–1.2)", lambda: lcorom.continue_orbits(m, 1.0, 1.2, max_points=20)),
    ]:
        f.calls = f.points = 0
        t = time.perf_counter()
        call()
        rows.append((name, f.calls, f.points, time.perf_counter() - t))
    return rows


def main() -> None:
    scalar, vector = measure(False), measure(True)
    print("| analysis | scalar: calls | time (s) | vectorised: calls (points) | time (s) |")
    print("|---|---|---|---|---|")
    for (name, c, _, t), (_, cv, pv, tv) in zip(scalar, vector):
        print(f"| {name} | {c} | {t:.3g} | {cv} ({pv}) | {tv:.3g} |")


if __name__ == "__main__":
    main()
