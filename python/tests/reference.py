"""Independent pure-numpy reference model of the pitch-plunge aerofoil, for testing only.

This module is an independent transcription of the full-order model of Gai & Timme (2016),
"Nonlinear reduced-order modelling for limit-cycle oscillation analysis", Section 3,
Eqs. (13)-(25). It is used by pytest to cross-check the Rust implementation (``lcorom``) and
deliberately does *not* use the coefficient tables of Appendix 1 (Eqs. 35-45): at every call the
aerodynamic coefficients C_L and C_M are computed from the current state, the structural
equations (13)-(14) are written as a 2x2 linear system in the accelerations [xi'', alpha'']
(C_L and C_M contain the accelerations through their non-circulatory parts) and that system is
solved with ``numpy.linalg.solve``.

Conventions (as in lcorom): state
``W = [xi, alpha, xi_dot, alpha_dot, w1, w2, w3, w4, w5, w6]`` (n = 10), nondimensional time
tau, reduced velocity u, pitch in radians.

Elimination of the convolution integrals (derived here, not copied from Eq. 41)
-------------------------------------------------------------------------------
Write the Duhamel term of Eqs. (18) and (20) as, with w = w_0.75 of Eq. (17),

    G(tau) = w(0) Phi_w(tau) + int_0^tau w'(s) Phi_w(tau - s) ds.

Integrating by parts once,

    int_0^tau w'(s) Phi_w(tau - s) ds = w(tau) Phi_w(0) - w(0) Phi_w(tau)
                                        + int_0^tau w(s) Phi_w'(tau - s) ds,

so the w(0) Phi_w(tau) term cancels exactly and

    G(tau) = Phi_w(0) w(tau) + sum_i Psi_i eps_i int_0^tau w(s) e^{-eps_i (tau - s)} ds,

because Phi_w'(s) = Psi_1 eps_1 e^{-eps_1 s} + Psi_2 eps_2 e^{-eps_2 s}. The alpha part of w is
directly an augmented state (w3, w4 of Eq. 24). The xi_dot and alpha_dot parts need a second
integration by parts,

    int_0^tau x'(s) e^{-eps (tau - s)} ds = x(tau) - x(0) e^{-eps tau} - eps int_0^tau x(s) e^{-eps (tau - s)} ds,

which is where the initial state enters:

    G(tau) = Phi_w(0) w(tau)
             + sum_i Psi_i eps_i [ alpha-state_i + xi(tau) - eps_i xi-state_i
                                   + (1/2 - a_h) (alpha(tau) - eps_i alpha-state_i) ]
             - (xi(0) + (1/2 - a_h) alpha(0)) sum_i Psi_i eps_i e^{-eps_i tau}.

The last line carries a MINUS sign inside G. Since C_L = ... + 2 pi G and Eq. (13) has
-C_L / (pi mu) on its right-hand side, the initial-condition forcing on the right-hand side of
the plunge equation is

    + (2 / mu) (xi(0) + (1/2 - a_h) alpha(0)) (Psi_1 eps_1 e^{-eps_1 tau} + Psi_2 eps_2 e^{-eps_2 tau}),

i.e. exactly +f(tau) of Eq. (41) on the right-hand side of Eq. (28); in the (un-normalised) pitch
equation (14) it is -(a_h + 1/2) f(tau) (Eq. 41 divides by r_alpha^2 because Appendix 1
normalises the pitch row). Consequently the state-space forcing is b_a = +M^{-1} f_a, not
-M^{-1} f_a as printed in Eq. (33). Initial velocities xi_dot(0), alpha_dot(0) do not appear.

The same manipulation of the Kuessner terms, Eqs. (21)-(23), gives
Psi_k(0) W_g(tau) + sum_j Psi_j eps_j w_{4+j}; Psi_k(0) = 1 - Psi_3 - Psi_4 = 0, and W_g(0)
cancels exactly, so no initial-condition term remains for the gust (cf. Eq. 42).
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np
from scipy.integrate import solve_ivp

N_STATES = 10
STATE_NAMES = ("xi", "alpha", "xi_dot", "alpha_dot", "w1", "w2", "w3", "w4", "w5", "w6")


class RefAerofoil:
    """Pitch-plunge aerofoil with Wagner/Kuessner aerodynamics, Eqs. (13)-(25)."""

    n = N_STATES
    state_names = STATE_NAMES

    def __init__(
        self,
        omega_bar: float = 0.2,
        mu: float = 100.0,
        a_h: float = -0.5,
        x_alpha: float = 0.25,
        r_alpha: float = 0.5,
        zeta_xi: float = 0.0,
        zeta_alpha: float = 0.0,
        beta3: float = 0.0,
        beta5: float = 0.0,
        pitch_damping: str = "derived",
        # Wagner function constants, Eq. (19)
        psi1: float = 0.165,
        psi2: float = 0.335,
        eps1: float = 0.0455,
        eps2: float = 0.3,
        # Kuessner function constants, Eq. (23)
        psi3: float = 0.5792,
        psi4: float = 0.4208,
        eps3: float = 0.1393,
        eps4: float = 1.802,
    ) -> None:
        self.omega_bar = float(omega_bar)
        self.mu = float(mu)
        self.a_h = float(a_h)
        self.x_alpha = float(x_alpha)
        self.r_alpha = float(r_alpha)
        self.zeta_xi = float(zeta_xi)
        self.zeta_alpha = float(zeta_alpha)
        self.beta3 = float(beta3)
        self.beta5 = float(beta5)
        if pitch_damping not in ("derived", "as-printed"):
            raise ValueError("pitch_damping must be 'derived' or 'as-printed'")
        self.pitch_damping = pitch_damping
        self.psi1, self.psi2, self.eps1, self.eps2 = map(float, (psi1, psi2, eps1, eps2))
        self.psi3, self.psi4, self.eps3, self.eps4 = map(float, (psi3, psi4, eps3, eps4))

    # ----------------------------------------------------------------- indicial functions
    def wagner(self, tau):
        """Phi_w(tau), Eq. (19)."""
        return 1.0 - self.psi1 * np.exp(-self.eps1 * tau) - self.psi2 * np.exp(-self.eps2 * tau)

    def kussner(self, tau):
        """Psi_k(tau), Eq. (23)."""
        return 1.0 - self.psi3 * np.exp(-self.eps3 * tau) - self.psi4 * np.exp(-self.eps4 * tau)

    # ----------------------------------------------------------------- pieces of the model
    def pitch_spring(self, alpha):
        """f_alpha, Eq. (15)."""
        return alpha + self.beta3 * alpha**3 + self.beta5 * alpha**5

    def downwash(self, alpha, xi_dot, alpha_dot):
        """Three-quarter-chord downwash w_0.75, Eq. (17)."""
        return alpha + xi_dot + (0.5 - self.a_h) * alpha_dot

    def wagner_duhamel(self, W, t, W0):
        """Duhamel term G = w(0) Phi_w(t) + int_0^t w'(s) Phi_w(t-s) ds of Eqs. (18), (20),
        rewritten with the augmented states of Eq. (24) by integration by parts (module doc)."""
        xi, alpha, xi_dot, alpha_dot = W[0], W[1], W[2], W[3]
        w1, w2, w3, w4 = W[4], W[5], W[6], W[7]
        b = 0.5 - self.a_h
        phi0 = self.wagner(0.0)  # Phi_w(0) = 1 - Psi1 - Psi2 = 0.5
        g = phi0 * self.downwash(alpha, xi_dot, alpha_dot)
        # int_0^t w(s) Phi_w'(t-s) ds, one exponential per Wagner lag (Eq. 19 derivative)
        for psi, eps, wxi, walpha in ((self.psi1, self.eps1, w1, w3), (self.psi2, self.eps2, w2, w4)):
            conv_alpha = walpha  # int alpha e^{-eps(t-s)} ds, Eq. (24)
            conv_xidot = xi - eps * wxi  # int xi' e^{-eps(t-s)} ds, minus its IC part
            conv_alphadot = alpha - eps * walpha  # int alpha' e^{-eps(t-s)} ds, minus IC part
            g += psi * eps * (conv_alpha + conv_xidot + b * conv_alphadot)
        # initial-condition part left by the second integration by parts (the f(tau) of Eq. 41)
        xi0, alpha0 = W0[0], W0[1]
        decay = self.psi1 * self.eps1 * math.exp(-self.eps1 * t) + self.psi2 * self.eps2 * math.exp(
            -self.eps2 * t
        )
        g -= (xi0 + b * alpha0) * decay
        return g

    def kussner_duhamel(self, W, wg):
        """Duhamel term W_g(0) Psi_k(t) + int_0^t W_g'(s) Psi_k(t-s) ds of Eqs. (21)-(22),
        rewritten with w5, w6 of Eq. (24): Psi_k(0) W_g(t) + sum_j Psi_j eps_j w_{4+j}."""
        return (
            self.kussner(0.0) * wg
            + self.psi3 * self.eps3 * W[8]
            + self.psi4 * self.eps4 * W[9]
        )

    def aero_coefficients(self, W, acc, wg=0.0, t=0.0, W0=None):
        """(C_L, C_M) of Eq. (16) for given state W and accelerations acc = [xi'', alpha'']."""
        if W0 is None:
            W0 = np.zeros(N_STATES)
        a = self.a_h
        xi_dd, alpha_dd = acc[0], acc[1]
        alpha_dot = W[3]
        G = self.wagner_duhamel(W, t, W0)
        Gg = self.kussner_duhamel(W, wg)
        # Eq. (18): motion-induced lift
        cl_m = math.pi * (xi_dd - a * alpha_dd) + math.pi * alpha_dot + 2.0 * math.pi * G
        # Eq. (20): motion-induced moment about the elastic axis
        cm_m = (
            0.5 * math.pi * a * (xi_dd - a * alpha_dd)
            - 0.5 * math.pi * (0.5 - a) * alpha_dot
            - math.pi / 16.0 * alpha_dd
            + math.pi * (a + 0.5) * G
        )
        # Eqs. (21), (22): gust-induced lift and moment
        cl_g = 2.0 * math.pi * Gg
        cm_g = math.pi * (a + 0.5) * Gg
        return cl_m + cl_g, cm_m + cm_g  # Eq. (16)

    def _eom_defect(self, W, acc, u, wg, t, W0):
        """LHS - RHS of Eqs. (13) and (14) for trial accelerations acc."""
        xi, alpha, xi_dot, alpha_dot = W[0], W[1], W[2], W[3]
        cl, cm = self.aero_coefficients(W, acc, wg, t, W0)
        wb = self.omega_bar
        # Eq. (13), plunge
        e13 = (
            acc[0]
            + self.x_alpha * acc[1]
            + 2.0 * self.zeta_xi * (wb / u) * xi_dot
            + (wb / u) ** 2 * xi
            + cl / (math.pi * self.mu)
        )
        # Eq. (14), pitch. Damping: with the dimensional c_alpha = 2 zeta_alpha I_alpha
        # omega_alpha, tau = U t / b, u = U / (b omega_alpha) and division by m U^2
        # (I_alpha = m b^2 r_alpha^2) the term is 2 zeta_alpha (r_alpha^2 / u) alpha_dot
        # ("derived"); Eq. (14) prints 2 zeta_alpha (r_alpha / u) alpha_dot ("as-printed").
        # The plunge term of Eq. (13) follows the same way from c_h = 2 zeta_xi m omega_h.
        r_damp = self.r_alpha**2 if self.pitch_damping == "derived" else self.r_alpha
        e14 = (
            self.x_alpha * acc[0]
            + self.r_alpha**2 * acc[1]
            + 2.0 * self.zeta_alpha * (r_damp / u) * alpha_dot
            + (self.r_alpha**2 / u**2) * self.pitch_spring(alpha)
            - 2.0 * cm / (math.pi * self.mu)
        )
        return np.array([e13, e14])

    def accelerations(self, W, u, wg=0.0, t=0.0, W0=None):
        """Solve Eqs. (13)-(14) for [xi'', alpha'']. The defect is affine in the accelerations,
        so the 2x2 system matrix is read off by probing with unit accelerations."""
        W = np.asarray(W, dtype=float)
        if W0 is None:
            W0 = np.zeros(N_STATES)
        r0 = self._eom_defect(W, (0.0, 0.0), u, wg, t, W0)
        m = np.column_stack(
            [
                self._eom_defect(W, (1.0, 0.0), u, wg, t, W0) - r0,
                self._eom_defect(W, (0.0, 1.0), u, wg, t, W0) - r0,
            ]
        )
        return np.linalg.solve(m, -r0)

    def residual(self, W, u, wg=0.0, t=0.0, W0=None):
        """dW/dtau = R(W; u, W_g, tau, W(0)) for the 10-state model."""
        W = np.asarray(W, dtype=float)
        if W0 is None:
            W0 = np.zeros(N_STATES)
        W0 = np.asarray(W0, dtype=float)
        acc = self.accelerations(W, u, wg, t, W0)
        xi, alpha = W[0], W[1]
        dW = np.empty(N_STATES)
        dW[0] = W[2]
        dW[1] = W[3]
        dW[2] = acc[0]
        dW[3] = acc[1]
        # Eq. (25): augmented aerodynamic states
        dW[4] = xi - self.eps1 * W[4]
        dW[5] = xi - self.eps2 * W[5]
        dW[6] = alpha - self.eps1 * W[6]
        dW[7] = alpha - self.eps2 * W[7]
        dW[8] = wg - self.eps3 * W[8]
        dW[9] = wg - self.eps4 * W[9]
        return dW

    # ----------------------------------------------------------------- linearisation
    def jacobian_fd(self, u, h=1e-6):
        """Central finite-difference Jacobian of the residual at W = 0, W_g = 0, W(0) = 0."""
        J = np.empty((N_STATES, N_STATES))
        zero = np.zeros(N_STATES)
        for j in range(N_STATES):
            e = np.zeros(N_STATES)
            e[j] = h
            J[:, j] = (self.residual(e, u, 0.0, 0.0, zero) - self.residual(-e, u, 0.0, 0.0, zero)) / (
                2.0 * h
            )
        return J

    def max_real_eig(self, u):
        return float(np.max(np.linalg.eigvals(self.jacobian_fd(u)).real))

    def flutter_speed(self, lo=1.0, hi=20.0, tol=1e-10):
        """Bisection on the largest real part of the eigenvalues of jacobian_fd(u)."""
        flo, fhi = self.max_real_eig(lo), self.max_real_eig(hi)
        if not (flo < 0.0 < fhi):
            raise ValueError("flutter speed not bracketed by [lo, hi]")
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if self.max_real_eig(mid) < 0.0:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    # ----------------------------------------------------------------- time integration
    def simulate(
        self,
        u,
        t_end,
        W0,
        gust: Optional[Callable[[float], float]] = None,
        rtol=1e-9,
        atol=1e-12,
        t_eval=None,
        max_step=None,
    ):
        """Integrate the full-order model with scipy's DOP853 from tau = 0 to t_end.

        ``gust(t)`` returns W_g(t). When a gust is given, max_step is limited so that the
        solver cannot step over it: to length/20 for gusts made by ``one_minus_cosine``
        (which carry ``length``), else to 1.0. Returns scipy's OdeResult.
        """
        W0 = np.asarray(W0, dtype=float).copy()
        if W0.shape != (N_STATES,):
            raise ValueError("W0 must have shape (10,)")
        if max_step is None:
            if gust is None:
                max_step = np.inf
            else:
                max_step = getattr(gust, "length", 20.0) / 20.0
        gfun = gust if gust is not None else (lambda t: 0.0)

        def rhs(t, y):
            return self.residual(y, u, float(gfun(t)), t, W0)

        return solve_ivp(
            rhs,
            (0.0, float(t_end)),
            W0,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            t_eval=t_eval,
            max_step=max_step,
        )


def one_minus_cosine(w0, length, t0):
    """1-cosine gust of Eq. (34): W_g = W0/2 (1 - cos(2 pi (t - t0)/L_g)) for t0 <= t <= t0+L_g,
    zero outside. Returns a callable with attributes w0, length, t0."""

    def gust(t):
        if t < t0 or t > t0 + length:
            return 0.0
        return 0.5 * w0 * (1.0 - math.cos(2.0 * math.pi * (t - t0) / length))

    gust.w0 = w0
    gust.length = length
    gust.t0 = t0
    return gust


def half_peak_to_peak(y, t, t_from):
    """Half the peak-to-peak value of samples y at times t >= t_from (LCO amplitude)."""
    y = np.asarray(y)[np.asarray(t) >= t_from]
    return 0.5 * (float(np.max(y)) - float(np.min(y)))
