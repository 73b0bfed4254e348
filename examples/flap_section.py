"""A three-degree-of-freedom aerofoil section with a trailing-edge flap and a cubic hinge
spring, written as a numpy residual and handed to lcorom as a model of one's own.

States W = (ξ, α, β, ξ', α', β', z₁, z₂): plunge ξ = h/b (positive down), pitch α about the
elastic axis at x = ab (nose up), flap deflection β about the hinge at x = cb (trailing
edge down), their rates in the time τ = Ut/b, and two aerodynamic lag states. The
reduced velocity is ū = U/(bω_α), as for the paper's aerofoil.

Structure (Theodorsen's typical section, per unit span, divided by mU² with the
dimensionless parameters below):

    [1        x_α              x_β            ] [ξ'']   [(ω̄/ū)² ξ                     ]
    [x_α      r_α²             r_β² + (c−a)x_β] [α''] + [(1/ū)² r_α² α                  ] = F,
    [x_β      r_β² + (c−a)x_β  r_β²           ] [β'']   [(ω̄_β/ū)² r_β² (β + κ₃β³)      ]

Aerodynamics: Theodorsen's unsteady thin-aerofoil theory with the flap (NACA Report 496),
its functions T₁…T₁₃ of the hinge position c, and the circulatory part through Wagner's
function by R. T. Jones' approximation φ(τ) = 1 − A₁e^{−b₁τ} − A₂e^{−b₂τ}, the paper's
(A₁, b₁, A₂, b₂) = (0.165, 0.0455, 0.335, 0.3). With the 3/4-chord downwash

    q = α + ξ' + (½ − a)α' + T₁₀β/π + T₁₁β'/(2π),

Duhamel's integral of φ gives the effective downwash q_e = ½q + A₁b₁z₁ + A₂b₂z₂ with
z_i' = q − b_i z_i (z_i(0) = 0), and the generalised forces, −lift, pitching moment and
hinge moment over mU², are F = (N_acc W'' + N_vel W' + N_pos W)/μ + C q_e/μ with

    −lift:   −[ξ'' + α' − aα'' − T₄β'/π − T₁β''/π] − 2q_e,
    moment:  aξ'' − (½ − a)α' − (⅛ + a²)α'' − (T₄ + T₁₀)β/π
             + (−T₁ + T₈ + (c − a)T₄ − ½T₁₁)β'/π + (T₇ + (c − a)T₁)β''/π + (1 + 2a)q_e,
    hinge:   T₁ξ''/π + (2T₉ + T₁ − (a − ½)T₄)α'/π − 2T₁₃α''/π − (T₅ − T₄T₁₀)β/π²
             + T₄T₁₁β'/(2π²) + T₃β''/π² − T₁₂q_e/π.

The apparent-mass (acceleration) terms form a symmetric matrix, as they must (the
kinetic energy of the fluid); with the flap locked the model is the paper's two-degree-
of-freedom aerofoil. Both are checked in python/tests/test_flap_section.py, with the
static lift, moment and hinge-moment derivatives against thin-aerofoil theory by
quadrature.

Run: python examples/flap_section.py   (flutter point, eigenvalues, mode ranking; the
ranking's estimates against the full model's limit cycles are in
`python benches/rom_check.py flap_modes`)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import lcorom

A1, B1, A2, B2 = 0.165, 0.0455, 0.335, 0.3


def theodorsen_t(c: float) -> dict[int, float]:
    """Theodorsen's flap functions T₁…T₁₄ for the hinge at x = cb (−1 < c < 1)."""
    s, ac = np.sqrt(1.0 - c * c), np.arccos(c)
    t = {
        1: -s * (2.0 + c * c) / 3.0 + c * ac,
        3: -(1.0 / 8.0 + c * c) * ac**2 + c * s * ac * (7.0 + 2.0 * c * c) / 4.0
        - (1.0 - c * c) * (5.0 * c * c + 4.0) / 8.0,
        4: -ac + c * s,
        5: -(1.0 - c * c) - ac**2 + 2.0 * c * s * ac,
        7: -(1.0 / 8.0 + c * c) * ac + c * s * (7.0 + 2.0 * c * c) / 8.0,
        8: -s * (2.0 * c * c + 1.0) / 3.0 + c * ac,
        10: s + ac,
        11: ac * (1.0 - 2.0 * c) + s * (2.0 - c),
        12: s * (2.0 + c) - ac * (2.0 * c + 1.0),
    }
    t[2] = c * (1.0 - c * c) - s * (1.0 + c * c) * ac + c * ac**2
    return t


@dataclass(frozen=True)
class FlapSection:
    """The section's dimensionless parameters (the first five are the paper's aerofoil)."""

    mu: float = 100.0
    a: float = -0.5
    x_alpha: float = 0.25
    r_alpha2: float = 0.25
    omega_bar: float = 0.2
    c: float = 0.5
    x_beta: float = 0.0125
    r_beta2: float = 0.00625
    omega_beta: float = 1.5
    kappa3: float = 40.0

    n = 8
    state_names = ["xi", "alpha", "beta", "xi_dot", "alpha_dot", "beta_dot", "z1", "z2"]

    def t9(self, t: dict[int, float]) -> float:
        return 0.5 * ((1.0 - self.c**2) ** 1.5 / 3.0 + self.a * t[4])

    def matrices(self):
        """(M, N_acc, N_vel, N_pos, C, d): structure M, aerodynamic acceleration, velocity
        and position terms (3 × 3, before the factor 1/μ), the circulatory column C and
        the downwash row d (q = d·(ξ, α, β, ξ', α', β'))."""
        a, c, pi = self.a, self.c, np.pi
        t = theodorsen_t(c)
        t9, t13 = self.t9(t), 0.5 * (-t[7] - (c - a) * t[1])
        cross = self.r_beta2 + (c - a) * self.x_beta
        m = np.array([[1.0, self.x_alpha, self.x_beta],
                      [self.x_alpha, self.r_alpha2, cross],
                      [self.x_beta, cross, self.r_beta2]])
        n_acc = np.array([[-1.0, a, t[1] / pi],
                          [a, -(1.0 / 8.0 + a * a), (t[7] + (c - a) * t[1]) / pi],
                          [t[1] / pi, -2.0 * t13 / pi, t[3] / pi**2]])
        n_vel = np.array([[0.0, -1.0, t[4] / pi],
                          [0.0, -(0.5 - a), (-t[1] + t[8] + (c - a) * t[4] - 0.5 * t[11]) / pi],
                          [0.0, (2.0 * t9 + t[1] - (a - 0.5) * t[4]) / pi, t[4] * t[11] / (2 * pi**2)]])
        n_pos = np.array([[0.0, 0.0, 0.0],
                          [0.0, 0.0, -(t[4] + t[10]) / pi],
                          [0.0, 0.0, -(t[5] - t[4] * t[10]) / pi**2]])
        col = np.array([-2.0, 1.0 + 2.0 * a, -t[12] / pi])
        d = np.array([0.0, 1.0, t[10] / pi, 1.0, 0.5 - a, t[11] / (2 * pi)])
        return m, n_acc, n_vel, n_pos, col, d

    def __post_init__(self):
        m, n_acc, n_vel, n_pos, col, d = self.matrices()
        # Accelerations: (M − N_acc/μ) W'' = rest.
        object.__setattr__(self, "_inv", np.linalg.inv(m - n_acc / self.mu))
        object.__setattr__(self, "_parts", (n_vel, n_pos, col, d))

    def residual(self, w, u, wg):
        """W' = R(W, ū) for W of shape (8, k) and ū of shape (k,) (vectorised)."""
        n_vel, n_pos, col, d = self._parts
        x, v, z = w[0:3], w[3:6], w[6:8]
        q = d @ w[0:6]
        qe = 0.5 * q + A1 * B1 * z[0] + A2 * B2 * z[1]
        k = 1.0 / (u * u)
        spring = np.stack([self.omega_bar**2 * k * x[0], self.r_alpha2 * k * x[1],
                           self.r_beta2 * self.omega_beta**2 * k * (x[2] + self.kappa3 * x[2] ** 3)])
        rhs = (n_vel @ v + n_pos @ x + np.outer(col, qe)) / self.mu - spring
        acc = self._inv @ rhs
        return np.concatenate([v, acc, [q - B1 * z[0]], [q - B2 * z[1]]])

    def jacobian(self, u):
        """The exact Jacobian at W = 0 (the hinge spring's cubic term drops out)."""
        n_vel, n_pos, col, d = self._parts
        k = 1.0 / (u * u)
        a = np.zeros((8, 8))
        a[0:3, 3:6] = np.eye(3)
        stiff = np.diag([self.omega_bar**2 * k, self.r_alpha2 * k, self.r_beta2 * self.omega_beta**2 * k])
        dqe = 0.5 * d  # ∂q_e/∂(x, v)
        force = np.zeros((3, 8))
        force[:, 0:3] = n_pos / self.mu - stiff
        force[:, 3:6] = n_vel / self.mu
        force[:, 0:6] += np.outer(col, dqe) / self.mu
        force[:, 6] += col * A1 * B1 / self.mu
        force[:, 7] += col * A2 * B2 / self.mu
        a[3:6] = self._inv @ force
        a[6, 0:6], a[6, 6] = d, -B1
        a[7, 0:6], a[7, 7] = d, -B2
        return a

    def model(self) -> lcorom.Model:
        return lcorom.Model.from_function(
            self.residual, self.n, vectorized=True, jacobian=self.jacobian,
            state_names=self.state_names, u_range=(0.5, 20.0))


def main() -> None:
    section = FlapSection()
    model = section.model()
    fl = model.flutter()
    print(f"flutter: ū_F = {fl.u:.6f}, ω = {fl.frequency:.6f}")
    e = model.eigen(fl.u)
    for lam in e.values:
        print(f"  λ = {lam:.5f}")
    ranked = lcorom.rank_modes(model, fl.u, u=[1.02 * fl.u, 1.05 * fl.u], state="beta")
    for r in ranked:
        print(f"  modes {np.round(r.modes, 4)}: estimated amplitude error {r.amplitude_error:+.3e}")


if __name__ == "__main__":
    main()
