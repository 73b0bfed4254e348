"""Nonlinear flutter of a simply supported plate strip in supersonic flow (Dowell 1966).

The equation (nondimensional; x ∈ [0, 1], ' = ∂/∂x, ˙ = ∂/∂t):

    w'''' − [R_x + 6(1−ν²) ∫₀¹ (w')² dx] w'' + λ (w' − w_g) + √(λ μ/M) ẇ + ẅ = 0,
    w = w'' = 0 at x = 0 and x = 1.

With plate length a, thickness h, bending stiffness D = Eh³/(12(1−ν²)), plate density
ρ_m, air density ρ, dynamic pressure q, Mach number M and β = √(M² − 1):
x = x*/a, w = w*/h, t = t*·√(D/(ρ_m h a⁴)), λ = 2qa³/(βD) (the bifurcation parameter),
μ = ρa/(ρ_m h), R_x = N_x^a a²/D (applied in-plane load, positive in tension; the
unloaded plate buckles at R_x = −π²). Mid-plane stretching N_x = (Eh/2a)∫(∂w*/∂x*)²dx*
gives the factor 6(1−ν²). The pressure is first-order piston theory,
p − p∞ = (2q/β)[∂w*/∂x* + (1/U)(∂w*/∂t* − W_g)], for M ≫ 1 (β ≈ M, the factor
(M²−2)/(M²−1) of the damping ≈ 1), hence √(λμ/M). The gust input w_g = (W_g/U)(a/h), a
uniform upwash, is a uniform pressure load λ·w_g.

Two discretisations:
- `Panel`: central finite differences on N intervals, first-order state W = [w, w'', ẇ] at
  the N − 1 interior nodes (curvature as a state keeps the Jacobian's entries O(1/h²)),
  with the analytic sparse Jacobian at W = 0.
- `galerkin_*`: w = Σ_{m=1..M} a_m(t) sin(mπx), the independent reference.

    python examples/panel_flutter.py      # convergence tables, LCO and lcorom checks (~7 min)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

X_OUT = 0.75  # the classic output point, w(0.75)


def max_growth(stiffness, damping):
    """The critical root s (largest Re s) of ẍ + c ẋ + K x = 0, K dense, c ≥ 0 a scalar.

    The first-order matrix [[0, I], [−K, −cI]] has, for each eigenvalue κ of K, the two
    roots of s² + cs + κ = 0, the larger in real part being s = (−c + √(c² − 4κ))/2
    (principal root). From κ (half the size) the real part is exactly 0 for real κ > 0
    at c = 0, so the undamped coalescence (μ/M = 0) needs no tolerance.
    """
    kappa = np.linalg.eigvals(np.asarray(stiffness, float)).astype(complex)
    s = 0.5 * (-damping + np.sqrt(damping**2 - 4.0 * kappa))
    s = s[np.argmax(s.real)]
    return complex(s.real, abs(s.imag))  # the member of a pair with Im s ≥ 0


def bisect_flutter(growth, lam_lo, lam_hi, n_scan=40, rtol=1e-12):
    """The first λ in (lam_lo, lam_hi] with Re growth(λ) > 0: a scan then bisection.

    `growth(λ)` is the critical eigenvalue; returns (λ_cr, ω_cr = |Im s| at λ_cr⁺).
    """
    grid = np.linspace(lam_lo, lam_hi, n_scan + 1)
    for lo, hi in zip(grid[:-1], grid[1:]):
        if growth(hi).real > 0.0:
            break
    else:
        raise ValueError(f"no flutter in ({lam_lo}, {lam_hi}]")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if growth(mid).real > 0.0 else (mid, hi)
    return hi, abs(growth(hi).imag)


def settled_times(t_end, settled=0.8, per_unit=2000):
    """A fine grid over the settled end [settled·t_end, t_end] for `t_eval`."""
    return np.linspace(settled * t_end, t_end, int(per_unit * (1 - settled) * t_end) + 1)


def half_peak_to_peak(y):
    """Half the peak-to-peak of a sampled signal."""
    return 0.5 * (np.max(y) - np.min(y))


class Panel:
    """Finite differences on N = `n_nodes` intervals, h = 1/N (nodes x_j = jh, j = 0..N).

    Simple support by antisymmetric ghost nodes w_{−j} = −w_j about each end, so that
    w = w'' = 0 there; then w'' ≈ D2·w with D2 the Dirichlet second difference
    (1, −2, 1)/h², w'''' ≈ D2·D2·w, w' ≈ D1·w = (w_{j+1} − w_{j−1})/(2h) and
    ∫(w')² ≈ Σ_{j=0..N−1} (w_{j+1} − w_j)²/h = −h wᵀD2w, all O(h²).

    Unknowns at the m = N − 1 interior nodes: deflection w, curvature κ = D2·w and
    velocity v = ẇ, W = [w, κ, v], n = 3m. The bending term is D2·κ rather than D2²·w:
    every entry of the Jacobian is O(1/h²), not O(1/h⁴), so its low eigenvalues carry
    rounding of order ε/h² rather than ε/h⁴ (≈ 0.1 at N = 5000 with [w, v] states alone).
    The curvature follows κ̇ = D2·v − γ(κ − D2·w): on κ = D2·w this is the derivative of
    the definition, and a departure z = κ − D2·w decays as ż = −γz (m eigenvalues −γ,
    real, far left of the flutter pair; the structural modes have z = 0 exactly). So

        ẇ = v,   κ̇ = D2v − γ(κ − D2w),
        v̇ = −D2κ + [R_x + 6(1−ν²)·(−h wᵀD2w)] κ − λ(D1w − w_g) − √(λμ/M) v.

    Start a run on the manifold κ = D2·w (`state`).
    """

    def __init__(self, n_nodes=32, mu_m=0.0, nu=0.3, rx=0.0, decay=1000.0):
        if n_nodes < 2:
            raise ValueError(f"n_nodes: need at least 2 intervals, got {n_nodes}")
        if not decay > 0.0:
            raise ValueError(f"decay: the curvature constraint's decay rate must be > 0, got {decay}")
        self.intervals = int(n_nodes)
        self.h = 1.0 / self.intervals
        self.m = self.intervals - 1  # interior nodes
        self.n = 3 * self.m
        self.x = self.h * np.arange(1, self.intervals)
        self.mu_m, self.nu, self.rx, self.decay = float(mu_m), float(nu), float(rx), float(decay)
        self.stretch = 6.0 * (1.0 - self.nu**2)
        m, h = self.m, self.h
        self.d1 = sp.diags_array([-np.ones(m - 1), np.ones(m - 1)], offsets=[-1, 1]) / (2 * h)
        self.d2 = sp.diags_array(
            [np.ones(m - 1), -2.0 * np.ones(m), np.ones(m - 1)], offsets=[-1, 0, 1]
        ) / h**2
        self.state_names = [f"{q}{j}" for q in "wkv" for j in range(1, m + 1)]
        self.outputs = {f"w_{X_OUT}": self.deflection_weights(X_OUT)}

    def state(self, w, v=None):
        """The state [w, D2·w, v] on the curvature manifold (v = 0 by default)."""
        w = np.asarray(w, dtype=float)
        v = np.zeros(self.m) if v is None else np.asarray(v, dtype=float)
        return np.concatenate([w, self.second_difference(w), v])

    def deflection_weights(self, x):
        """Weights c (n,) with c·W = w(x), linear between nodes (w = 0 at the ends)."""
        c = np.zeros(self.n)
        pos = x * self.intervals
        j = int(np.floor(pos))
        for node, weight in ((j, 1.0 - (pos - j)), (j + 1, pos - j)):
            if 1 <= node <= self.m and weight != 0.0:
                c[node - 1] = weight
        return c

    def second_difference(self, u):
        """D2·u along axis 0 by zero padding (w = 0 at the ends)."""
        pad = np.zeros((1,) + u.shape[1:])
        p = np.concatenate([pad, u, pad])
        return (p[2:] - 2.0 * p[1:-1] + p[:-2]) / self.h**2

    def stretching(self, w):
        """∫₀¹ (w')² dx ≈ Σ (w_{j+1} − w_j)²/h, per column of w (m,) or (m, k)."""
        pad = np.zeros((1,) + w.shape[1:])
        jumps = np.diff(np.concatenate([pad, w, pad]), axis=0)
        # Each column summed as one contiguous row: the same rounding for any k.
        return np.ascontiguousarray((jumps**2).T).sum(axis=-1) / self.h

    def residual(self, W, lam, wg=0.0):
        """Ẇ for W (n,) with scalars λ, w_g, or for W (n, k) with λ, w_g of shape (k,).

        w_g is the uniform upwash (W_g/U)(a/h): a uniform pressure load λ·w_g.
        """
        W = np.asarray(W, dtype=float)
        column = W.ndim == 1
        W = W[:, None] if column else W
        lam, wg = np.asarray(lam, dtype=float), np.asarray(wg, dtype=float)
        m = self.m
        w, kappa, v = W[:m], W[m : 2 * m], W[2 * m :]
        pad = np.zeros((1,) + w.shape[1:])
        p = np.concatenate([pad, w, pad])
        w_x = (p[2:] - p[:-2]) / (2.0 * self.h)
        tension = self.rx + self.stretch * self.stretching(w)
        damping = np.sqrt(lam * self.mu_m)
        kappa_dot = self.second_difference(v) - self.decay * (kappa - self.second_difference(w))
        v_dot = -self.second_difference(kappa) + tension * kappa - lam * (w_x - wg) - damping * v
        out = np.concatenate([v, kappa_dot, v_dot])
        return out[:, 0] if column else out

    def stiffness(self, lam):
        """K(λ) = D2² − R_x D2 + λ D1 (m, m), sparse: on the manifold ẅ = −Kw − cẇ."""
        return (self.d2 @ self.d2 - self.rx * self.d2 + lam * self.d1).tocsc()

    def jacobian(self, lam, state=None):
        """∂Ẇ/∂W as a csc_array: at W = 0 by default (exact, the stretching being cubic),

            [[0,     0,       I  ],
             [γD2,  −γI,      D2 ],
             [−λD1, T − D2,   −cI]],   T = R_x.

        At another `state` W the banded part only: T = R_x + 6(1−ν²)∫(w')² (included) and
        the dense rank-one 6(1−ν²)·κ·(2∫w'δw') = −12(1−ν²)h·κ(D2w)ᵀ (omitted). An implicit
        integrator given this matrix (or `jac_sparsity`, whose difference quotients alias
        the rank-one part onto the band) therefore runs a modified Newton iteration: the
        converged solution is unchanged, convergence is linear rather than quadratic.
        """
        tension = self.rx
        if state is not None:
            tension = tension + self.stretch * float(self.stretching(np.asarray(state)[: self.m]))
        eye, g = sp.eye_array(self.m), self.decay
        damp = np.sqrt(lam * self.mu_m) * eye
        return sp.block_array([[None, None, eye],
                               [g * self.d2, -g * eye, self.d2],
                               [-lam * self.d1, tension * eye - self.d2, -damp]], format="csc")

    def dense_jacobian(self, lam):
        """`jacobian(lam)` as a dense (n, n) array."""
        return self.jacobian(lam).toarray()

    @property
    def jac_sparsity(self):
        """The (n, n) boolean pattern of the Jacobian at W = 0: tridiagonal blocks."""
        m = self.m
        offsets = [k for k in range(-1, 2) if abs(k) < m]
        tri = sp.diags_array([np.ones(m - abs(k)) for k in offsets], offsets=offsets)
        eye = sp.eye_array(m)
        return sp.block_array([[None, None, eye], [tri, eye, tri], [tri, tri, eye]],
                              format="csc").astype(bool)

    def growth(self, lam):
        """The critical eigenvalue of `jacobian(lam)`, from the eigenvalues of K(λ)."""
        return max_growth(self.stiffness(lam).toarray(), np.sqrt(lam * self.mu_m))

    def jacobian_growth(self, lam):
        """The critical eigenvalue of `jacobian(lam)` from numpy's dense eigenvalues."""
        s = np.linalg.eigvals(self.dense_jacobian(lam))
        s = s[np.argmax(s.real)]
        return complex(s.real, abs(s.imag))

    def flutter(self, lam_lo=0.0, lam_hi=1000.0):
        """(λ_cr, ω_cr) by bisection on the largest Re of the eigenvalues of the Jacobian."""
        return bisect_flutter(self.growth, lam_lo, lam_hi)

    def model(self, **kw):
        """The panel as an lcorom model (parameter λ, searched in 100–600 by default), with
        its sparse Jacobian at W = 0; keywords go to `from_function` (for instance
        ``jacobian=None, jac_sparsity=panel.jac_sparsity`` to have lcorom find the
        Jacobian by coloured differences of the residual instead)."""
        import lcorom

        kw = {"state_names": self.state_names, "outputs": self.outputs,
              "parameter": "lambda", "positive": True, "u_range": (100.0, 600.0),
              "jacobian": self.jacobian} | kw
        return lcorom.Model.from_function(self.residual, self.n, vectorized=True, **kw)

    def lco(self, lam, t_end=30.0, a0=0.1, rtol=1e-8, atol=1e-10):
        """Half peak-to-peak of w(0.75) over the last 20 % of a BDF run from w = a0 sin(πx).

        The Newton matrix is the banded `jacobian(lam, state=W)`. Slow (minutes at N = 32):
        the grid modes up to ω ≈ 4/h² are damped only by c/2, and BDF orders 3–5 are not
        A-stable near the imaginary axis, so the steps stay near 0.5/ω_max.
        """
        y0 = self.state(a0 * np.sin(np.pi * self.x))
        sol = solve_ivp(lambda _, y: self.residual(y, lam), (0.0, t_end), y0, method="BDF",
                        t_eval=settled_times(t_end), rtol=rtol, atol=atol,
                        jac=lambda _, y: self.jacobian(lam, state=y))
        if not sol.success:
            raise RuntimeError(sol.message)
        return half_peak_to_peak(self.outputs[f"w_{X_OUT}"] @ sol.y)


# --- Galerkin reference --------------------------------------------------------------
#
# w = Σ a_m(t) sin(mπx) satisfies w = w'' = 0 at both ends. Multiplying the equation by
# 2 sin(iπx) and integrating (∫₀¹ sin(iπx) sin(jπx) dx = δ_ij/2):
#
#   ä_i + c ȧ_i + (iπ)⁴ a_i + [R_x + 6(1−ν²) Σ_m (mπ)² a_m²/2] (iπ)² a_i + λ Σ_j B_ij a_j = 0,
#
# c = √(λμ/M), ∫(w')² = Σ (mπ)² a_m²/2, and B_ij = 2jπ ∫₀¹ sin(iπx) cos(jπx) dx
# = 4ij/(i² − j²) for i + j odd, 0 otherwise.


def galerkin_coupling(n_modes):
    """B_ij = 4ij/(i² − j²) for i + j odd, else 0 (i, j = 1..M)."""
    i, j = np.meshgrid(np.arange(1, n_modes + 1), np.arange(1, n_modes + 1), indexing="ij")
    odd = (i + j) % 2 == 1
    return np.where(odd, 4.0 * i * j / np.where(odd, i**2 - j**2, 1), 0.0)


def galerkin_stiffness(lam, n_modes, rx=0.0):
    """K_ij = [(iπ)⁴ + R_x (iπ)²] δ_ij + λ B_ij."""
    k = np.pi * np.arange(1, n_modes + 1)
    return np.diag(k**4 + rx * k**2) + lam * galerkin_coupling(n_modes)


def galerkin_first_order(lam, n_modes, mu_m=0.0, rx=0.0):
    """The linear modal system [ȧ, ä] = [[0, I], [−K, −cI]] [a, ȧ]."""
    eye = np.eye(n_modes)
    return np.block([[0 * eye, eye],
                     [-galerkin_stiffness(lam, n_modes, rx), -np.sqrt(lam * mu_m) * eye]])


def galerkin_flutter(n_modes, mu_m=0.0, rx=0.0, lam_hi=1000.0):
    """(λ_cr, ω_cr): bisection on the largest Re of the modal system's eigenvalues."""
    growth = lambda lam: max_growth(galerkin_stiffness(lam, n_modes, rx), np.sqrt(lam * mu_m))
    return bisect_flutter(growth, 0.0, lam_hi)


def galerkin_lco(lam, n_modes=8, mu_m=0.01, nu=0.3, rx=0.0, t_end=30.0, a0=0.1,
                 method="DOP853", rtol=1e-9, atol=1e-11):
    """Half peak-to-peak of w(0.75) over the last 20 % of a run from w = a0 sin(πx)."""
    k = np.pi * np.arange(1, n_modes + 1)
    lin = galerkin_stiffness(lam, n_modes, rx)
    c, stretch = np.sqrt(lam * mu_m), 6.0 * (1.0 - nu**2)

    def rhs(_, y):
        a, da = y[:n_modes], y[n_modes:]
        tension = stretch * 0.5 * np.sum((k * a) ** 2)
        return np.concatenate([da, -c * da - lin @ a - tension * k**2 * a])

    y0 = np.zeros(2 * n_modes)
    y0[0] = a0
    sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=settled_times(t_end),
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    return half_peak_to_peak(np.sin(k * X_OUT) @ sol.y[:n_modes])


def _order(values, reference=None):
    """Observed orders log2(e_N/e_2N) of a sequence at halved spacings."""
    v = np.asarray(values)
    e = np.abs(v - reference) if reference is not None else np.abs(np.diff(v))
    return np.log2(e[:-1] / e[1:])


def main():
    for mu in (0.0, 0.01):
        gal = {M: galerkin_flutter(M, mu) for M in (2, 4, 6, 8, 12, 24, 48, 64)}
        print(f"\nμ/M = {mu}: Galerkin λ_cr (ω_cr) versus modes")
        for M, (lam, om) in gal.items():
            print(f"  M = {M:2d}: λ_cr = {lam:.6f}  ω_cr = {om:.5f}")
        ref = gal[64][0]
        Ns = (16, 32, 64, 128, 256)
        fd = [Panel(N, mu_m=mu).flutter() for N in Ns]
        print(f"μ/M = {mu}: finite differences λ_cr versus N (error against M = 64)")
        for N, (lam, om) in zip(Ns, fd):
            print(f"  N = {N:3d}: λ_cr = {lam:.6f}  ω_cr = {om:.5f}  error {lam - ref:+.3e}")
        lams = [f[0] for f in fd]
        print("  order (successive differences):", np.round(_order(lams), 3))
        print("  order (against Galerkin M = 64):", np.round(_order(lams, ref), 3))
        extrap = lams[-1] + (lams[-1] - lams[-2]) / 3.0
        print(f"  Richardson (N = 128, 256): {extrap:.6f}, minus Galerkin {extrap - ref:+.2e}")

    print("\nLCO half peak-to-peak of w(0.75), μ/M = 0.01 (each BDF run takes about 2 min)")
    for lam in (400.0, 450.0, 500.0):
        g8, g12 = galerkin_lco(lam, 8), galerkin_lco(lam, 12)
        f32 = Panel(32, mu_m=0.01).lco(lam)
        print(f"  λ = {lam:.0f}: Galerkin M=8 {g8:.6f}, M=12 {g12:.6f}; FD N=32 (BDF) "
              f"{f32:.6f} ({100 * (f32 / g12 - 1):+.2f} %)", flush=True)

    print("\nlcorom Model.flutter(100, 600) against the bisections (N = 16)")
    for mu in (0.0, 0.01):
        panel = Panel(16, mu_m=mu)
        from_k = panel.flutter()[0]
        if mu > 0.0:
            from_j = f"{bisect_flutter(panel.jacobian_growth, 0.0, 1000.0)[0]:.9f}"
        else:  # the undamped spectrum lies on the imaginary axis: Re s is rounding noise
            from_j = f"unusable (max Re s = {panel.jacobian_growth(100.0).real:+.0e} at λ = 100)"
        try:
            f = panel.model().flutter(u_min=100.0, u_max=600.0)
            found = f"{f.u:.9f} (ω {f.frequency:.6f}), relative {f.u / from_k - 1:+.1e}"
        except RuntimeError as exc:
            found = f"failed: {exc}"
        print(f"  μ/M = {mu}: bisection on eig(K) {from_k:.9f}, on eig(J) {from_j}; "
              f"lcorom {found}")


if __name__ == "__main__":
    main()
