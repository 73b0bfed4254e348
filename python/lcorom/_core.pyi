"""Type stubs of the compiled extension `lcorom._core`."""

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

class IntegrationError(RuntimeError):
    """Numerical failure of a time integration."""

class Gust:
    """A gust velocity profile W_g(τ); call it to evaluate."""

    def __call__(self, t: float | ArrayLike) -> Any: ...
    def breakpoints(self) -> list[float]: ...

class OneMinusCosine(Gust):
    def __init__(self, w0: float = 0.1, length: float = 20.0, t0: float = 10.0) -> None: ...

class SharpEdgedGust(Gust):
    def __init__(self, w0: float = 0.1, t0: float = 0.0) -> None: ...

class TabulatedGust(Gust):
    def __init__(self, t: ArrayLike, w: ArrayLike) -> None: ...

class Solution:
    @property
    def t(self) -> FloatArray: ...
    @property
    def y(self) -> FloatArray: ...
    @property
    def z(self) -> ComplexArray | None: ...
    @property
    def xi(self) -> FloatArray: ...
    @property
    def alpha(self) -> FloatArray: ...
    @property
    def stats(self) -> dict[str, int]: ...
    @property
    def state_names(self) -> list[str]: ...

class Model:
    """A full-order model Ẇ = R(W, Θ) + b_a(τ); base class of the built-in models."""

    @property
    def n(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    def residual(
        self, w: ArrayLike, u: float, wg: float = 0.0, t: float = 0.0, w0: ArrayLike | None = None
    ) -> FloatArray: ...
    def jacobian(self, u: float) -> FloatArray: ...
    def eigen(self, u: float) -> Eigen: ...
    def flutter(self, u_min: float = 0.5, u_max: float = 20.0) -> Flutter: ...
    def flutter_speed(self, u_min: float = 0.5, u_max: float = 20.0) -> float: ...
    def trace_eigenvalues(self, us: ArrayLike) -> ComplexArray: ...
    def simulate(
        self,
        u: float,
        t_end: float,
        alpha0: float = 0.0,
        xi0: float = 0.0,
        w0: ArrayLike | None = None,
        gust: Gust | None = None,
        t_eval: ArrayLike | None = None,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        max_step: float | None = None,
    ) -> Solution: ...

class Aerofoil(Model):
    """The pitch–plunge aerofoil of Gai & Timme (2016), Sect. 3."""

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
    ) -> None: ...
    @property
    def params(self) -> dict[str, float]: ...
    def spring(self, alpha: float) -> float: ...

class Eigen:
    """Eigenpairs of A(ū); unpacks as ``values, right, left``."""

    values: ComplexArray
    right: ComplexArray
    left: ComplexArray
    overlap: FloatArray
    def __iter__(self) -> Any: ...

class Flutter:
    u: float
    frequency: float
    eigenvalue: complex
