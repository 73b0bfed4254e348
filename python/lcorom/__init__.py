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
    NormalForm,
    Rom,
    Gust,
    IntegrationError,
    OneMinusCosine,
    OrbitBranch,
    SharpEdgedGust,
    Solution,
    TabulatedGust,
    Wing,
    TaylorForms,
    __version__,
    continue_orbits,
    critical_alpha0,
    hopf_normal_form,
    lco_amplitude,
    stable_branch,
    taylor_forms,
    unstable_branch,
)
from ._cases import CaseResults, simulate_many

__all__ = [
    "Aerofoil",
    "Amplitude",
    "Branch",
    "Eigen",
    "Flutter",
    "HopfNormalForm",
    "Model",
    "NormalForm",
    "Rom",
    "Gust",
    "IntegrationError",
    "OneMinusCosine",
    "OrbitBranch",
    "SharpEdgedGust",
    "Solution",
    "TabulatedGust",
    "Wing",
    "__version__",
    "continue_orbits",
    "critical_alpha0",
    "hopf_normal_form",
    "lco_amplitude",
    "stable_branch",
    "unstable_branch",
    "TaylorForms",
    "taylor_forms",
    "CaseResults",
    "simulate_many",
]
