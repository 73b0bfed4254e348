"""Type stubs of the compiled extension `lcorom._core`."""

import os
from typing import Any, Callable, Literal, Sequence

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
    def t_events(self) -> list[FloatArray] | None:
        """Per event function, the times of its located zeros (``None`` without ``events``)."""
    @property
    def y_events(self) -> list[FloatArray] | None:
        """Per event function, the full-order states at its zeros, shape (k, n)."""
    @property
    def state_names(self) -> list[str]: ...
    def __getitem__(self, name: str) -> FloatArray:
        """The history of a state or recorded output by name (``KeyError`` if absent)."""
    def state(self, name: str) -> FloatArray:
        """The history of a state or recorded output by name (``ValueError`` if absent)."""

class Model:
    """A full-order model Ẇ = R(W, Θ) + b_a(τ); base class of the built-in models."""

    @staticmethod
    def from_function(
        residual: Callable[..., Any],
        n: int,
        *,
        state_names: Sequence[str] | None = None,
        outputs: dict[str, ArrayLike] | None = None,
        parameter: str = "u",
        positive: bool = True,
        jacobian: Callable[[float], Any] | None = None,
        gust_input: ArrayLike | Callable[[float], ArrayLike] | None = None,
        vectorized: bool = False,
        jac_sparsity: Any | None = None,
        jvp: Callable[[FloatArray, float, FloatArray], ArrayLike] | None = None,
        mass: Any | None = None,
        u_range: tuple[float, float] | None = None,
        check_jacobian: bool = True,
    ) -> Model:
        """A model from ``residual(w, u, wg) -> (n,)``. The linear part, in the order used:
        ``jacobian(u)`` (a dense array or any scipy.sparse matrix); ``jac_sparsity`` (an
        (n, n) array-like or scipy.sparse pattern: the sparse Jacobian by coloured central
        differences, 2 evaluations per colour, batched); else dense differences (up to
        3000 states; larger models without a pattern are refused with ValueError naming
        ``jac_sparsity``). ``jvp(w, u, v)`` replaces the difference Jacobian-vector
        product. With ``mass`` (a constant (n, n) matrix E, dense or sparse) the model is
        E Ẇ = F(W, u): ``residual`` gives F, ``jacobian``/``jac_sparsity``/``jvp`` are of
        F, and the eigen-analysis factors Â − σE. ``u_range`` is the parameter interval
        searched by default (flutter). A given ``jacobian`` is checked once against
        central differences of the residual (``check_jacobian=False`` skips it).
        ``jac_sparsity``, ``mass`` and the sparse results
        (``sparse_jacobian``, ``sparse_descriptor``) need scipy; a dense model does not."""
    @property
    def n(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def outputs(self) -> list[str]: ...
    @property
    def parameter(self) -> str: ...
    def residual(
        self, w: ArrayLike, u: float, wg: float = 0.0, t: float = 0.0, w0: ArrayLike | None = None
    ) -> FloatArray: ...
    def jacobian(self, u: float) -> FloatArray: ...
    def sparse_jacobian(self, u: float) -> Any:
        """A(u) as a scipy.sparse.csc_array."""
    def sparse_descriptor(self, u: float) -> tuple[Any, Any] | None:
        """(E, A_hat) as scipy.sparse.csc_array for a model with a mass matrix, else None."""
    def eigen(self, u: float, k: int | None = None, sigma: complex | None = None) -> Eigen: ...
    def flutter(self, u_min: float | None = None, u_max: float | None = None) -> Flutter: ...
    def flutter_speed(self, u_min: float | None = None, u_max: float | None = None) -> float: ...
    def trace_eigenvalues(self, us: ArrayLike, k: int | None = None) -> ComplexArray: ...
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
        *,
        outputs: Sequence[str] | None = None,
        method: Literal["RK45", "BDF"] = "RK45",
        max_steps: int | None = None,
        initial: dict[str, float] | None = None,
        events: Callable[[float, FloatArray], float]
        | Sequence[Callable[[float, FloatArray], float]]
        | None = None,
        progress: bool | Callable[[int, int], Any] | None = None,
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
        pitch_damping: str = "derived",
    ) -> None: ...
    @property
    def params(self) -> dict[str, float | str]: ...
    def spring(self, alpha: float | ArrayLike) -> Any: ...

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

class HopfNormalForm(Model):
    """ṙ = μr + a r³ + b r⁵, φ̇ = ω with μ = ū − ū_c, in Cartesian states [x, y]."""

    def __init__(self, omega: float = 1.0, a: float = -1.0, b: float = 0.0, u_c: float = 1.0) -> None: ...
    def lco_radii(self, u: float) -> list[float]: ...

class Wing(Model):
    """A cantilever wing in SI units (time s, speed U m/s, frequencies rad/s); Goland by default."""

    def __init__(
        self,
        n_elements: int = 16,
        rho: float = 1.225,
        root_stiffness: float | None = None,
        beta3: float = 0.0,
        beta5: float = 0.0,
        semi_span: float = 6.096,
        chord: float = 1.8288,
        elastic_axis: float = 0.33,
        centre_of_gravity: float = 0.43,
        mass: float = 35.71,
        inertia: float = 8.64,
        ei: float = 9.77e6,
        gj: float = 0.987e6,
        damping_mass: float = 0.0,
        damping_stiffness: float = 0.0,
    ) -> None: ...
    def __reduce__(self) -> tuple[object, tuple[dict[str, float | int | None]]]: ...
    @property
    def params(self) -> dict[str, float | int | None]: ...
    @property
    def dof_names(self) -> list[str]: ...
    @property
    def strain_names(self) -> list[str]: ...
    def strains(self, dofs: ArrayLike) -> FloatArray: ...
    def displacements(self, q: ArrayLike) -> FloatArray: ...
    def natural_frequencies(self, k: int = 3) -> FloatArray: ...
    def descriptor_residual(
        self, w: ArrayLike, u: float | ArrayLike, wg: float | ArrayLike | None = None
    ) -> FloatArray:
        """F(W, u) of the descriptor form E dW/dt = F (E from sparse_descriptor); w of
        shape (n,) or (n, k) for k states at once, u and wg (None: 0) numbers or of shape
        (k,)."""
    def mass_matrix(self) -> FloatArray: ...
    def stiffness_matrix(self) -> FloatArray: ...

class FdOptions:
    """The settings of a finite-difference build as one value (``Rom.build(..., fd=...)``)."""

    def __init__(
        self,
        step: float | None = None,
        param_step: float | None = None,
        error: bool = False,
        drop_tolerance: float | None = None,
        step_tolerance: float | None = None,
    ) -> None: ...
    @property
    def step(self) -> float | None: ...
    @property
    def param_step(self) -> float | None: ...
    @property
    def error(self) -> bool: ...
    @property
    def drop_tolerance(self) -> float | None: ...
    @property
    def step_tolerance(self) -> float | None: ...

class Rom:
    """A nonlinear reduced-order model (Eq. 11) built once at ū₀ on a few eigenmodes."""

    def __reduce__(self) -> tuple[object, tuple[bytes]]: ...
    @staticmethod
    def build(
        model: Model,
        u0: float,
        modes: str | Sequence[str | complex] | None = None,
        order: int = 5,
        param_order: int = 3,
        method: str = "auto",
        fd_step: float | None = None,
        fd_param_step: float | None = None,
        fd_error: bool = False,
        fd_drop_tolerance: float | None = None,
        executor: Any | None = None,
        batch_size: int | None = None,
        progress: bool | Callable[[int, int], Any] | None = None,
        *,
        n_modes: int | None = None,
        fd: FdOptions | None = None,
        u: float | Sequence[float] | None = None,
        state: str | None = None,
    ) -> Rom: ...
    @staticmethod
    def from_modes(
        model: Model,
        u0: float,
        eigenvalues: ArrayLike,
        right: ArrayLike,
        left: ArrayLike,
        order: int = 5,
        param_order: int = 3,
        method: str = "auto",
        fd_step: float | None = None,
        fd_param_step: float | None = None,
        fd_error: bool = False,
        fd_drop_tolerance: float | None = None,
        executor: Any | None = None,
        batch_size: int | None = None,
        progress: bool | Callable[[int, int], Any] | None = None,
        *,
        fd: FdOptions | None = None,
    ) -> Rom: ...
    def save(self, path: str | os.PathLike[str]) -> None:
        """Saves the model to `path`, an ``.npz`` archive that ``numpy.load`` opens.

        Atomic: the archive goes to a new, randomly named ``.NAME.<hex>.tmp`` in the target's
        directory (created exclusively, never through an existing file or link), is fsynced
        and renamed over the target; a failure removes it and leaves the target as it was,
        and concurrent saves to one path leave one complete file (the last). The target must
        be absent or a regular file: a directory, device, FIFO or socket raises ValueError
        naming `path`, untouched. A symbolic link is written through (the regular file it
        names is replaced, keeping its permissions, and the link stays); a dangling link is
        refused. OSError when the directory cannot be written.
        """
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Rom:
        """Loads a model saved by `Rom.save`; the full-order model is not needed.

        A damaged, foreign or newer-version file, one over 4 GiB, one with compressed
        members (``numpy.savez_compressed``: re-save with ``numpy.savez``) or repeated
        members, or metadata out of range raises ValueError naming the file; a path that is
        not a regular file (directory, FIFO, device) raises ValueError naming `path` before
        it is opened; a missing file raises FileNotFoundError.
        """
    @property
    def terms(self) -> list[tuple[npt.NDArray[np.int64], ComplexArray]]: ...
    @property
    def provenance(self) -> dict[str, Any]: ...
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
        *,
        outputs: Sequence[str] | None = None,
        max_steps: int | None = None,
        initial: dict[str, float] | None = None,
        events: Callable[[float, FloatArray], float]
        | Sequence[Callable[[float, FloatArray], float]]
        | None = None,
        progress: bool | Callable[[int, int], Any] | None = None,
    ) -> Solution: ...
    def check(
        self,
        model: Model,
        u: float,
        *,
        state: str | None = None,
        executor: Any | None = None,
        samples: int = 64,
        rtol: float = 0.01,
        max_corrections: int = 16,
    ) -> RomCheck:
        """The estimated error of this ROM's limit-cycle amplitude at ``u``: its orbit
        (``samples`` times per period, even, 16..4096) corrected towards the full model's
        until the amplitude settles to ``rtol`` of its error, at least once and at most
        ``max_corrections`` times ((2·corrections + 1)·samples + 1 full-order residual
        evaluations, and 2n + 1 for a differenced linear part). RuntimeError where the
        corrections do not settle; ValueError for a named state that does not oscillate."""
    def project(self, w: ArrayLike) -> ComplexArray: ...
    def reconstruct(self, z: ArrayLike) -> FloatArray: ...
    @property
    def eigenvalues(self) -> ComplexArray: ...
    @property
    def phi(self) -> ComplexArray: ...
    @property
    def psi(self) -> ComplexArray: ...
    @property
    def term_counts(self) -> dict[int, dict[str, int]]: ...
    @property
    def residual_evals(self) -> int: ...
    @property
    def fd_error(self) -> FloatArray | None: ...
    @property
    def u0(self) -> float: ...
    @property
    def order(self) -> int: ...
    @property
    def param_order(self) -> int: ...
    @property
    def m(self) -> int: ...
    @property
    def n(self) -> int: ...
    @property
    def method(self) -> str: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def n_terms(self) -> int: ...

class RomCheck:
    """How good a reduced model is at one ū (``Rom.check``)."""

    @property
    def u(self) -> float: ...
    @property
    def state(self) -> str: ...
    @property
    def amplitude(self) -> float: ...
    @property
    def corrected_amplitude(self) -> float: ...
    @property
    def amplitude_error(self) -> float:
        """Estimated relative error (A − A*)/A* of the ROM's amplitude."""
    @property
    def period(self) -> float: ...
    @property
    def period_error(self) -> float: ...
    @property
    def defect(self) -> float: ...
    @property
    def defect_inside(self) -> float: ...
    @property
    def defect_outside(self) -> float: ...
    @property
    def corrected_defect(self) -> float: ...
    @property
    def corrections(self) -> int: ...
    @property
    def evaluations(self) -> int: ...

class RankedModes:
    """One trial mode set of ``rank_modes`` and what its check found."""

    @property
    def modes(self) -> ComplexArray: ...
    @property
    def amplitude_error(self) -> float: ...
    @property
    def checks(self) -> list[RomCheck]: ...
    @property
    def failure(self) -> str | None: ...

def rank_modes(
    model: Model,
    u0: float,
    *,
    candidates: int = 6,
    u: float | Sequence[float] | None = None,
    state: str | None = None,
    order: int = 5,
    param_order: int = 3,
    progress: bool | Callable[[int, int], Any] | None = None,
) -> list[RankedModes]:
    """Mode sets (critical pair alone and with each candidate) ranked by their checked
    amplitude error, best first; `progress` over the sets checked."""

class Amplitude:
    """Half peak-to-peak amplitudes over the settled end of a response."""

    plunge: float | None
    pitch: float | None
    value: float | None
    values: list[float]
    period: float
    status: str
    @property
    def settled(self) -> bool: ...

class Branch:
    """Amplitudes (or critical initial values) of named states or outputs over ū."""

    u: FloatArray
    status: list[str]
    names: list[str]
    def amplitude(self, name: str) -> FloatArray: ...
    @property
    def plunge(self) -> FloatArray: ...
    @property
    def pitch(self) -> FloatArray: ...
    def __len__(self) -> int: ...

def lco_amplitude(
    sol: Solution | tuple[ArrayLike, ArrayLike],
    state: str | None = None,
    tail: float | None = None,
    settle_tol: float = 1e-3,
    decay_tol: float = 1e-3,
    window: float | None = None,
) -> Amplitude: ...
def stable_branch(
    model_or_rom: Model | Rom,
    us: ArrayLike,
    alpha0: float = 0.0,
    xi0: float = 0.0,
    w0: ArrayLike | None = None,
    t_end: float = 3000.0,
    dt: float = 0.1,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    progress: bool | Callable[[int, int], object] | None = None,
    states: Sequence[str] | None = None,
    *,
    max_steps: int | None = None,
    initial: dict[str, float] | None = None,
) -> Branch: ...
def critical_alpha0(
    model_or_rom: Model | Rom,
    u: float,
    lo: float = 0.0,
    hi: float | None = None,
    tol: float = 1e-4,
    component: str = "alpha",
    t_end: float = 3000.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    direction: ArrayLike | None = None,
    probe: str | None = None,
    *,
    max_steps: int | None = None,
) -> float: ...
def critical_disturbance(
    model_or_rom: Model | Rom,
    u: float,
    *,
    state: str | None = None,
    direction: ArrayLike | None = None,
    probe: str | None = None,
    lo: float = 0.0,
    hi: float = 0.5,
    tol: float = 1e-4,
    t_end: float = 3000.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int | None = None,
) -> float:
    """The smallest initial value of ``state`` (or multiple of ``direction``) whose response
    at ``u`` ends on the large stable LCO rather than decaying, by bisection to ``tol``."""
def unstable_branch(
    model_or_rom: Model | Rom,
    us: ArrayLike,
    lo: float = 0.0,
    hi_alpha: float = 0.5,
    hi_xi: float = 3.0,
    tol: float = 1e-4,
    t_end: float = 3000.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    progress: bool | Callable[[int, int], object] | None = None,
    states: Sequence[str] | None = None,
    hi: Sequence[float] | None = None,
    *,
    max_steps: int | None = None,
) -> Branch: ...

class NormalForm:
    """The Hopf normal form ż = iωz + c₁z|z|² + c₂z|z|⁴ at a flutter point.

    W = z q + z̄ q̄ + O(|z|²) with ‖q‖₂ = 1 in the full-order model's coordinates, also
    for a `Rom` (whose q is scaled so that its lifted vector Φz + Φ̄z̄ has unit norm), so
    that c₁, c₂, l₁ = Re c₁/ω and l₂ = Re c₂/ω of a model and of its ROM agree.
    """

    @property
    def u(self) -> float: ...
    @property
    def omega(self) -> float: ...
    @property
    def eigenvalue(self) -> complex: ...
    @property
    def dlambda_du(self) -> complex: ...
    @property
    def c1(self) -> complex: ...
    @property
    def c2(self) -> complex: ...
    @property
    def l1(self) -> float: ...
    @property
    def l2(self) -> float: ...
    @property
    def criticality(self) -> str: ...
    @property
    def q(self) -> ComplexArray: ...
    @property
    def p(self) -> ComplexArray: ...
    @property
    def method(self) -> str: ...
    @property
    def fd_step(self) -> float | None: ...
    @property
    def fd_error(self) -> tuple[float, float] | None: ...
    @property
    def residual_evals(self) -> int: ...
    def amplitude(self, u: float, state: str = "alpha", order: int = 3) -> list[float]: ...
    def radius(self, u: float, order: int = 3) -> list[float]: ...
    def fold(self, state: str = "alpha") -> tuple[float, float] | None: ...
    def gain(self, state: str) -> float: ...

def hopf_normal_form(
    model_or_rom: Model | Rom,
    u: float | None = None,
    *,
    u_min: float | None = None,
    u_max: float | None = None,
    method: str = "auto",
    fd_step: float | None = None,
    degenerate_tol: float = 1e-6,
    progress: bool | Callable[[int, int], Any] | None = None,
) -> NormalForm: ...
class OrbitBranch:
    """A branch of periodic orbits (limit cycles) from a Hopf point, in arclength order."""

    @property
    def u(self) -> FloatArray: ...
    @property
    def period(self) -> FloatArray: ...
    @property
    def stable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def multipliers(self) -> ComplexArray:
        """(points, dim) Floquet multipliers: trivial (≈ 1) first, then by decreasing modulus."""
    @property
    def trivial_error(self) -> FloatArray: ...
    @property
    def du_ds(self) -> FloatArray: ...
    @property
    def y0(self) -> FloatArray: ...
    @property
    def names(self) -> list[str]: ...
    @property
    def state(self) -> str:
        """The state whose amplitude `folds` reports."""
    @property
    def hopf(self) -> tuple[float, float]:
        """(u, omega) of the Hopf point."""
    @property
    def stop_reason(self) -> str: ...
    @property
    def shots(self) -> int: ...
    @property
    def folds(self) -> list[tuple[float, float]]:
        """Located folds of cycles as (u, amplitude of `state`)."""
    @property
    def bifurcations(self) -> list[dict[str, Any]]:
        """Detected bifurcations: kind, u, period, amplitude {name: value}, multipliers,
        located, after."""
    def amplitude(self, state: str) -> FloatArray: ...
    def __len__(self) -> int: ...

def cycle_fold(
    model_or_rom: Model | Rom,
    u: float,
    y0: ArrayLike,
    period: float,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-12,
    tol: float = 1e-7,
    max_iter: int = 20,
) -> dict[str, Any]:
    """The fold of cycles near an orbit guess: "u", "period", "y0", "multipliers",
    "amplitude" (a dict by state), "shots"."""
def harmonic_balance(
    model: Model,
    u: float,
    start: Rom | ArrayLike,
    *,
    period: float | None = None,
    samples: int | None = None,
    tol: float = 1e-9,
    max_iter: int = 20,
    executor: Any | None = None,
) -> dict[str, Any]:
    """The full model's periodic orbit at ``u`` by harmonic balance (Fourier collocation
    in time on N samples of one period) and matrix-free Newton–Krylov: GMRES on
    Jacobian-vector products by central differences (2N residual evaluations each, in
    one batch, on `executor` when given), preconditioned by the equilibrium's linear part
    harmonic by harmonic (sparse LU for a large model). `start` is a ``Rom`` (its stable
    limit cycle at ``u``, lifted to the full state at `samples` times, 64 by default; even,
    8 to 1024) or an (N, n) array of states at t_j = j·period/N with `period`. Converged
    when the collocation residual is below `tol` relative to the orbit's rate, or, where
    round-off keeps it above that, when no Newton step reduces it and it is below 1e-5
    ("residual" says which). Returns "u", "period", "t" (N,), "w" (N, n), "amplitude"
    (half peak-to-peak of each state and output), "residual", "newton_steps",
    "krylov_iterations", "evaluations". RuntimeError when Newton stalls above that,
    falls to the equilibrium or does not converge in `max_iter` steps."""

def continue_orbits(
    model_or_rom: Model | Rom,
    u_min: float,
    u_max: float,
    *,
    state: str | None = None,
    epsilon: float = 1e-3,
    ds: float = 0.01,
    ds_min: float = 1e-6,
    ds_max: float = 0.05,
    max_points: int = 200,
    max_amplitude: float | None = None,
    samples: int = 256,
    locate: bool = True,
    rtol: float = 1e-9,
    atol: float = 1e-12,
    tol: float = 1e-7,
    max_iter: int = 10,
    progress: bool | Callable[[int, int], Any] | None = None,
) -> OrbitBranch: ...

class FlutterBoundary:
    """The Hopf curve ū(p) of ``flutter_boundary`` with the normal form along it."""

    @property
    def p(self) -> FloatArray: ...
    @property
    def u(self) -> FloatArray: ...
    @property
    def frequency(self) -> FloatArray: ...
    @property
    def l1(self) -> FloatArray: ...
    @property
    def l2(self) -> FloatArray: ...
    @property
    def criticality(self) -> list[Literal["supercritical", "subcritical", "degenerate"]]: ...
    @property
    def special_points(self) -> list[dict[str, Any]]: ...
    @property
    def end(self) -> str: ...
    @property
    def parameter(self) -> str: ...
    def __len__(self) -> int: ...

def _flutter_boundary(
    family: Callable[[float], Model],
    parameter: str,
    p_min: float,
    p_max: float,
    u_min: float | None = None,
    u_max: float | None = None,
    step: float = 0.05,
    max_step: float = 0.1,
    max_points: int = 200,
    progress: bool | Callable[[int, int], Any] | None = None,
) -> FlutterBoundary: ...

def _rom_from_bytes(data: bytes) -> Rom: ...
def _simulate_many(
    model_or_rom: Model | Rom,
    cases: list[dict[str, object]],
    t_end: float,
    t_eval: FloatArray | None = None,
    keep: str = "summary",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    progress: bool | None = None,
    dt: float = 0.1,
    max_steps: int | None = None,
) -> tuple[
    list[str], list[str], FloatArray, FloatArray, list[str | None], list[Solution | None] | None
]: ...

class TaylorForms:
    """Taylor coefficients a^(j)_β of R(Bx, ū) about (0, ū₀) on the span of a basis B."""

    @property
    def q(self) -> int: ...
    @property
    def order(self) -> int: ...
    @property
    def param_order(self) -> int: ...
    @property
    def residual_evals(self) -> int: ...
    @property
    def fd_step(self) -> float | None: ...
    @property
    def error(self) -> FloatArray | None: ...
    def indices(self, k: int) -> npt.NDArray[np.int64]: ...
    def coef(self, j: int, k: int) -> FloatArray: ...
    def form(self, k: int, j: int, *x: npt.ArrayLike) -> ComplexArray: ...

def taylor_forms(
    model: Model,
    u0: float,
    basis: FloatArray,
    order: int = 5,
    param_order: int = 3,
    method: str = "analytic",
    fd_step: float | None = None,
    fd_param_step: float | None = None,
    fd_error: bool = False,
    fd_step_tolerance: float | None = None,
) -> TaylorForms: ...
