"""Independent references for the cantilever wing, for testing only (numpy/scipy).

1. ``exact_frequencies``: the natural frequencies of the uniform cantilever with inertially
   coupled Euler-Bernoulli bending and St-Venant torsion, from the exact solution of its
   ordinary differential equations (no discretisation). With w up, theta nose up and the
   c.g. x_theta aft of the elastic axis, free vibration at frequency omega obeys

       EI w'''' - m omega^2 w + m x_theta omega^2 theta = 0,
       GJ theta'' + I_theta omega^2 theta - m x_theta omega^2 w = 0,

   i.e. y' = A(omega) y for y = [w, w', w'', w''', theta, theta']. The transfer matrix
   T = expm(A L) maps the root state to the tip state. Clamped root: w = w' = theta = 0, so
   y(0) spans the unit vectors e2, e3, e5; free tip: w'' = w''' = theta' = 0. A natural
   frequency is a root of D(omega) = det T[[2, 3, 5]][:, [2, 3, 5]]. With a root torsion
   spring k the root condition on theta is GJ theta'(0) = k theta(0) (from the variation of
   1/2 int GJ theta'^2 + 1/2 k theta(0)^2): y(0) spans e2, e3 and e4 + (k/GJ) e5.

2. ``flutter``: the frequency-domain flutter point of Theodorsen strip theory on the
   finite-element discretisation, by the p-k method. The aerodynamic matrices are built here
   by Gauss quadrature of the element shape functions directly from Theodorsen's loads per
   unit span (lift up L, moment about the elastic axis nose up M; h = -w in Theodorsen's
   notation):

       L = pi rho b^2 (-w'' + U theta' - b a theta'') + 2 pi rho U b C(k) Q,
       M = pi rho b^2 (-b a w'' - U b (1/2 - a) theta' - b^2 (1/8 + a^2) theta'')
           + 2 pi rho U b^2 (a + 1/2) C(k) Q,
       Q = -w' + U theta + b (1/2 - a) theta'          (dots are time derivatives)

   with Theodorsen's C(k) = H1(k) / (H1(k) + i H0(k)) (Hankel functions of the second kind)
   or Jones's rational approximation. Only the structural M_s and K_s come from lcorom.
"""

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.special

GOLAND = dict(
    semi_span=6.096,
    chord=1.8288,
    elastic_axis=0.33,
    centre_of_gravity=0.43,
    mass=35.71,
    inertia=8.64,
    ei=9.77e6,
    gj=0.987e6,
    rho=1.225,
)


def _x_theta(p):
    return (p["centre_of_gravity"] - p["elastic_axis"]) * p["chord"]


def characteristic(omega, p, root_stiffness=None):
    """D(omega) of the exact coupled bending-torsion cantilever (see the module doc)."""
    m, it, ei, gj, length = p["mass"], p["inertia"], p["ei"], p["gj"], p["semi_span"]
    xt = _x_theta(p)
    w2 = omega * omega
    a = np.zeros((6, 6))
    a[0, 1] = a[1, 2] = a[2, 3] = a[4, 5] = 1.0
    a[3, 0] = m * w2 / ei
    a[3, 4] = -m * xt * w2 / ei
    a[5, 0] = m * xt * w2 / gj
    a[5, 4] = -it * w2 / gj
    t = scipy.linalg.expm(a * length)
    if root_stiffness is None:
        cols = t[:, [2, 3, 5]]
    else:
        cols = np.column_stack([t[:, 2], t[:, 3], t[:, 4] + root_stiffness / gj * t[:, 5]])
    return np.linalg.det(cols[[2, 3, 5], :])


def exact_frequencies(k, p=GOLAND, root_stiffness=None, omega_max=2000.0, step=1.0):
    """The k lowest roots of D(omega), by a scan for sign changes and Brent's method."""
    roots = []
    lo, d_lo = step, characteristic(step, p, root_stiffness)
    while lo < omega_max and len(roots) < k:
        hi = lo + step
        d_hi = characteristic(hi, p, root_stiffness)
        if np.sign(d_lo) != np.sign(d_hi):
            roots.append(
                scipy.optimize.brentq(
                    characteristic, lo, hi, args=(p, root_stiffness), xtol=1e-13, rtol=1e-15
                )
            )
        lo, d_lo = hi, d_hi
    if len(roots) == k:
        return np.array(roots)
    raise RuntimeError(f"found only {len(roots)} roots below {omega_max}")


def theodorsen(k):
    """Theodorsen's C(k) = H1(k) / (H1(k) + i H0(k)), Hankel functions of the second kind."""
    h1 = scipy.special.hankel2(1, k)
    h0 = scipy.special.hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def jones(k):
    """Jones's rational approximation C(k) = 1 - 0.165 ik/(ik + 0.0455) - 0.335 ik/(ik + 0.3)."""
    ik = 1j * k
    return 1.0 - 0.165 * ik / (ik + 0.0455) - 0.335 * ik / (ik + 0.3)


def _shape(s, h):
    """Hermite cubics (on w1, w1', w2, w2') and linear functions (on th1, th2) at s in [0, 1],
    placed in the element's local DOFs [w1, w1', th1, w2, w2', th2]."""
    nw = np.zeros(6)
    nt = np.zeros(6)
    nw[[0, 1, 3, 4]] = [1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, h * (s**3 - s**2)]
    nt[[2, 5]] = [1 - s, s]
    return nw, nt


def _local_map(dof_names, n_el):
    index = {name: i for i, name in enumerate(dof_names)}
    maps = []
    for e in range(n_el):
        names = [f"w{e}", f"slope{e}", f"theta{e}", f"w{e + 1}", f"slope{e + 1}", f"theta{e + 1}"]
        maps.append([index.get(nm) for nm in names])
    return maps


def aero_matrices(wing, ck, u):
    """Coefficient matrices (A2, A1, A0) of the generalized aerodynamic force
    F = (p^2 A2 + p A1 + A0) q for motion q e^{pt} with C(k) = ck frozen, assembled by
    5-point Gauss quadrature of the strip loads (see the module doc)."""
    p = wing.params
    n_el = p["n_elements"]
    h = p["semi_span"] / n_el
    b = 0.5 * p["chord"]
    a = 2.0 * p["elastic_axis"] - 1.0
    rho = p["rho"]
    nq = len(wing.dof_names)
    maps = _local_map(wing.dof_names, n_el)
    x, wts = np.polynomial.legendre.leggauss(5)
    s_pts, s_wts = 0.5 * (x + 1.0), 0.5 * wts * h
    mats = [np.zeros((nq, nq), dtype=complex) for _ in range(3)]
    nc = np.pi * rho * b * b
    circ = 2.0 * np.pi * rho * u * b * ck
    for s, wt in zip(s_pts, s_wts):
        nw, nt = _shape(s, h)
        # Loads as row vectors over the local DOFs, per power of p: L = sum_j p^j L_j q.
        # Q = -p w + U theta + b (1/2 - a) p theta.
        q1 = -nw + b * (0.5 - a) * nt
        q0 = u * nt
        lift = [circ * q0, nc * u * nt + circ * q1, nc * (-nw - b * a * nt)]
        mom = [
            b * (a + 0.5) * circ * q0,
            -nc * u * b * (0.5 - a) * nt + b * (a + 0.5) * circ * q1,
            nc * (-b * a * nw - b * b * (0.125 + a * a) * nt),
        ]
        for j in range(3):
            local = wt * (np.outer(nw, lift[j]) + np.outer(nt, mom[j]))
            for mp in maps:
                for r in range(6):
                    if mp[r] is None:
                        continue
                    for c in range(6):
                        if mp[c] is not None:
                            mats[j][mp[r], mp[c]] += local[r, c]
    return mats[2], mats[1], mats[0]


def _pk_eigenvalues(wing, ms, ks, cfun, u, omega):
    b = 0.5 * wing.params["chord"]
    a2, a1, a0 = aero_matrices(wing, cfun(omega * b / u), u)
    nq = ms.shape[0]
    mm = ms - a2
    cc = -a1
    kk = ks - a0
    # Companion linearisation of (p^2 mm + p cc + kk) q = 0.
    top = np.hstack([np.zeros((nq, nq)), np.eye(nq)])
    bot = np.linalg.solve(mm, np.hstack([-kk, -cc]))
    return np.linalg.eigvals(np.vstack([top, bot]))


def pk_root(wing, cfun, u, omega0, iterations=200):
    """The p-k eigenvalue p = sigma + i omega at speed u on the branch through omega0:
    C(k) is evaluated at k = omega b / u of the eigenvalue itself (fixed point)."""
    ms, ks = wing.mass_matrix(), wing.stiffness_matrix()
    omega = omega0
    for _ in range(iterations):
        lam = _pk_eigenvalues(wing, ms, ks, cfun, u, omega)
        lam = lam[lam.imag > 0]
        p = lam[np.argmin(abs(lam.imag - omega))]
        if abs(p.imag - omega) < 1e-10 * omega:
            return p
        omega = p.imag
    raise RuntimeError("p-k iteration did not converge")


def flutter(wing, cfun, u_lo, u_hi, omega0=70.0):
    """Flutter speed and frequency (m/s, rad/s): the speed in [u_lo, u_hi] where the p-k
    root through omega0 has zero real part, by Brent's method."""
    state = {"omega": omega0}

    def growth(u):
        p = pk_root(wing, cfun, u, state["omega"])
        return p.real

    uf = scipy.optimize.brentq(growth, u_lo, u_hi, xtol=1e-10, rtol=1e-12)
    return uf, pk_root(wing, cfun, uf, state["omega"]).imag
