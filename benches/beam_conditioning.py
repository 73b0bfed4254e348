"""Why the wing's states are strains: the first bending frequency of a uniform cantilever
(Goland EI, m, L; Hermite cubic elements) by shift-invert on the first-order pencil, with nodal
deflections and slopes as states, E = diag(I, M), A = [0, I; -K, 0], against the end
curvatures q = D d of the elements as states, A = [0, D; -D^T EI G, 0] (the lcorom wing's
formulation; K = D^T EI G D).
scipy only, independent of lcorom. Exact: 1.8751^2 sqrt(EI/m) / L^2.

Run: python3 benches/beam_conditioning.py [N ...]   (default 100 1000 10000)
"""

import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

EI, M, L = 9.77e6, 35.71, 6.096
EXACT = 1.8751040687119611**2 * np.sqrt(EI / (M * L**4))


def pencil(n_el, form):
    h = L / n_el
    me = M * h / 420 * np.array(
        [[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
         [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]
    )
    ke = EI / h**3 * np.array(
        [[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
         [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]
    )
    de = np.array([[-6, -4 * h, 6, -2 * h], [6, 2 * h, -6, 4 * h]]) / h**2  # end curvatures
    gk = EI * h / 6 * np.array([[2, 1], [1, 2]])  # EI int w''^2 in end curvatures
    nq = 2 * n_el
    mt, kt, dt = [], [], []
    for e in range(n_el):
        idx = [2 * (e - 1), 2 * (e - 1) + 1, 2 * e, 2 * e + 1]  # node 0 clamped
        for i in range(4):
            if idx[i] < 0:
                continue
            for j in range(4):
                if idx[j] >= 0:
                    mt.append((idx[i], idx[j], me[i, j]))
                    kt.append((idx[i], idx[j], ke[i, j]))
            for r in range(2):
                dt.append((2 * e + r, idx[i], de[r, i]))
    coo = lambda t: sp.csc_matrix(([v for *_, v in t], ([r for r, *_ in t], [c for _, c, _ in t])), (nq, nq))
    mass, stiff, d = coo(mt), coo(kt), coo(dt)
    eye, zero = sp.eye(nq), sp.csc_matrix((nq, nq))
    e_mat = sp.bmat([[eye, None], [None, mass]]).tocsc()
    if form == "nodal":
        a = sp.bmat([[zero, eye], [-stiff, zero]]).tocsc()
    else:
        a = sp.bmat([[zero, d], [-(d.T @ sp.kron(sp.eye(n_el), gk)), zero]]).tocsc()
    return a, e_mat


def first_frequency(n_el, form):
    a, e = pencil(n_el, form)
    sigma = 1.02j * EXACT
    lu = sla.splu((a - sigma * e).astype(complex).tocsc())
    op = sla.LinearOperator(a.shape, matvec=lambda x: lu.solve(e @ x), dtype=complex)
    theta, _ = sla.eigs(op, k=1, which="LM")
    return (sigma + 1 / theta[0]).imag


if __name__ == "__main__":
    for n_el in [int(x) for x in sys.argv[1:]] or [100, 1000, 10000]:
        errs = [(first_frequency(n_el, f) - EXACT) / EXACT for f in ("nodal", "strains")]
        print(f"N = {n_el}: relative error, nodal states {errs[0]:.1e}, strain states {errs[1]:.1e}")
