"""Flutter boundaries in two parameters (``lcorom.flutter_boundary``)."""

from __future__ import annotations

from typing import Any, Callable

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
