"""Convergence of the wing model with the number of elements N (prints Markdown tables).

In-vacuo frequencies against the exact coupled bending-torsion solution, and the flutter
point of the time-domain model (Jones's Wagner approximation) against the frequency-domain
p-k solution with Jones's and with Theodorsen's exact C(k) on the same discretisation.
Run: .venv/bin/python benches/wing_convergence.py [N ...]   (N = 64 takes a few minutes)
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "python", "tests"))

import lcorom  # noqa: E402
import numpy as np  # noqa: E402
import wing_reference as ref  # noqa: E402

ns = [int(a) for a in sys.argv[1:]] or [2, 4, 8, 16, 32, 64]
exact = ref.exact_frequencies(3)
print("exact:", ", ".join(f"{w:.6f}" for w in exact), "rad/s")
print("| N | ω1 | ω2 | ω3 | err ω1 | err ω2 | err ω3 |")
print("|---|---|---|---|---|---|---|")
for n in ns:
    f = np.array(lcorom.Wing(n_elements=n).natural_frequencies(3))
    e = (f - exact) / exact
    print(f"| {n} | {f[0]:.5f} | {f[1]:.5f} | {f[2]:.4f} | {e[0]:.2e} | {e[1]:.2e} | {e[2]:.2e} |", flush=True)
print()
print("| N | n | U_F time domain | ω_F | U_F p-k Jones | rel. diff U, ω | U_F p-k Theodorsen | ω_F |")
print("|---|---|---|---|---|---|---|---|")
for n in ns:
    w = lcorom.Wing(n_elements=n)
    fl = w.flutter(125.0, 155.0)
    uj, oj = ref.flutter(w, ref.jones, 120.0, 160.0)
    ut, ot = ref.flutter(w, ref.theodorsen, 120.0, 160.0)
    print(
        f"| {n} | {w.n} | {fl.u:.6f} | {fl.frequency:.6f} | {uj:.6f} | "
        f"{abs(uj - fl.u) / fl.u:.1e}, {abs(oj - fl.frequency) / oj:.1e} | {ut:.6f} | {ot:.6f} |",
        flush=True,
    )
