"""lcorom: nonlinear reduced-order models for limit-cycle oscillation.

An implementation of Gai & Timme, "Nonlinear reduced-order modelling for limit-cycle
oscillation analysis", Nonlinear Dynamics 84 (2016). Time is nondimensional (τ), velocity
is the reduced velocity ū, and pitch is in radians throughout.
"""

from ._core import (
    Aerofoil,
    Amplitude,
    Branch,
    Eigen,
    Flutter,
    HopfNormalForm,
    Model,
    Rom,
    Gust,
    IntegrationError,
    OneMinusCosine,
    SharpEdgedGust,
    Solution,
    TabulatedGust,
    Wing,
    __version__,
    critical_alpha0,
    lco_amplitude,
    stable_branch,
    unstable_branch,
)

__all__ = [
    "Aerofoil",
    "Amplitude",
    "Branch",
    "Eigen",
    "Flutter",
    "HopfNormalForm",
    "Model",
    "Rom",
    "Gust",
    "IntegrationError",
    "OneMinusCosine",
    "SharpEdgedGust",
    "Solution",
    "TabulatedGust",
    "Wing",
    "__version__",
    "critical_alpha0",
    "lco_amplitude",
    "stable_branch",
    "unstable_branch",
]
