"""Flutter boundaries in two parameters (``lcorom.flutter_boundary``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from . import _core


def _family(model: Any, p: str) -> Callable[[float], Any]:
    """The function value ↦ model with parameter `p` set to value."""
    if not isinstance(model, _core.Model) and callable(model):
        return model
    params = getattr(model, "params", None)
    if not isinstance(params, dict):
        raise ValueError(
            f"model: {type(model).__name__} has no named parameters to vary; pass a "
            f"function p -> model instead (for example lambda v: Model.from_function(...))"
        )
    if p not in params:
        raise ValueError(f"p: must be one of {sorted(params)}, got {p!r}")
    cls = type(model)
    return lambda value: cls(**{**params, p: float(value)})


def flutter_boundary(
    model: Any,
    p: str,
    p_range: tuple[float, float],
    *,
    u_min: float | None = None,
    u_max: float | None = None,
    step: float = 0.05,
    max_step: float = 0.1,
    max_points: int = 200,
    progress: Any = None,
) -> _core.FlutterBoundary:
    """The flutter (Hopf) boundary ū(p) as a second parameter p varies over `p_range`.

    `model` is a model with named parameters (``Aerofoil``, ``Wing``: `p` is a keyword of
    its constructor, such as ``"a_h"`` or ``"beta3"``), or a function ``p -> model`` for
    any other family (`p` is then only the name). From the first flutter point at
    p_min (searched in `u_min`..`u_max`, the model's range by default), the Hopf curve
    Re λ(ū, p) = 0 of that mode is followed by pseudo-arclength continuation in
    (ū/ū₀, p/(p_max − p_min)) with steps from `step` up to `max_step`, through folds in p,
    until it reaches p_max, leaves the range or `max_points` are computed. Large sparse
    models take the sparse eigenvalue path (no n × n work).

    Returns a ``FlutterBoundary``: arrays ``p``, ``u``, ``frequency``, ``l1``, ``l2``
    (Lyapunov coefficients of the normal form, model normalisation), ``criticality``
    ("supercritical" | "subcritical" | "degenerate") per point, ``special_points`` (the
    Bautin points l₁ = 0 and folds in p, located) and ``end`` (why the curve ends).
    `progress` as for ``hopf_normal_form``; Ctrl-C interrupts.
    """
    try:
        p_min, p_max = (float(v) for v in p_range)
    except (TypeError, ValueError):
        raise ValueError(f"p_range: must be a pair (p_min, p_max), got {p_range!r}") from None
    return _core._flutter_boundary(
        _family(model, p), str(p), p_min, p_max, u_min, u_max, step, max_step, max_points,
        progress,
    )


@dataclass(frozen=True)
class FoldCurve:
    """The folds of cycles of ``fold_curve``: per value of p, the speed below which no
    limit cycle of the branch exists (NaN where the branch has no fold in the range)."""

    parameter: str
    state: str
    p: np.ndarray
    """The values of the second parameter."""
    u_hopf: np.ndarray
    """The Hopf (flutter) point of each member."""
    u: np.ndarray
    """The fold of cycles: the lowest ū of the branch's located folds."""
    amplitude: np.ndarray
    """The amplitude of `state` at the fold."""


def fold_curve(
    model: Any,
    p: str,
    values: Any,
    u_range: tuple[float, float],
    *,
    rom_modes: Any = None,
    order: int = 5,
    param_order: int = 3,
    state: str | None = None,
    **continuation: Any,
) -> FoldCurve:
    """The fold of cycles (the lowest speed at which limit cycles exist) versus a second
    parameter p, one value at a time.

    `model` and `p` as for ``flutter_boundary``. At each of `values`: the member's flutter
    point in `u_range`, then ``continue_orbits`` over `u_range` from it (on the member
    itself, or with `rom_modes` on a ROM built at that flutter point with `order` and
    `param_order`, which is cheap for a large model), and the lowest located fold of the
    branch. Further keywords go to ``continue_orbits``. This follows the fold from value to
    value by recomputing the branch; it does not continue the fold as a curve.
    """
    from . import _core as core

    family = _family(model, p)
    try:
        lo, hi = (float(v) for v in u_range)
    except (TypeError, ValueError):
        raise ValueError(f"u_range: must be a pair (u_min, u_max), got {u_range!r}") from None
    ps = np.asarray(values, dtype=float).ravel()
    if ps.size == 0 or not np.all(np.isfinite(ps)):
        raise ValueError("values: must be a non-empty array of finite numbers")
    rows = []
    name = state
    for v in ps:
        member = family(v)
        hopf = member.flutter(lo, hi)
        system = member
        if rom_modes is not None:
            system = core.Rom.build(member, hopf.u, rom_modes, order=order,
                                    param_order=param_order)
        branch = core.continue_orbits(system, lo, hi, state=state, **continuation)
        name = branch.state
        folds = branch.folds
        u, a = min(folds) if folds else (np.nan, np.nan)
        rows.append((hopf.u, u, a))
    u_hopf, u, amp = (np.array(c) for c in zip(*rows))
    return FoldCurve(parameter=str(p), state=str(name), p=ps, u_hopf=u_hopf, u=u, amplitude=amp)
