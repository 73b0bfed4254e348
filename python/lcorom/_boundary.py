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
    numeric = sorted(k for k, v in params.items()
                     if isinstance(v, (int, float)) and not isinstance(v, bool))
    if p not in numeric:
        raise ValueError(f"p: must be one of the numeric parameters {numeric}, got {p!r}")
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
    period: np.ndarray
    """The period of the orbit at the fold."""
    continued: np.ndarray
    """Whether the fold at each value was followed from the previous one (``cycle_fold``)
    rather than located on a branch computed afresh."""


def _rom_coordinates(rom: Any, w: np.ndarray) -> np.ndarray:
    """A full-order state as a ROM's orbit coordinates (Re z, then Im z of its complex
    modes), as ``continue_orbits`` on the ROM uses them."""
    z = rom.project(w)
    complex_modes = np.asarray(rom.eigenvalues).imag != 0.0
    return np.concatenate([z.real, z.imag[complex_modes]])


def _rom_state(rom: Any, s: np.ndarray) -> np.ndarray:
    """The full-order state of a ROM's orbit coordinates (the inverse of the above)."""
    m = len(rom.eigenvalues)
    complex_modes = np.flatnonzero(np.asarray(rom.eigenvalues).imag != 0.0)
    z = np.asarray(s[:m], dtype=complex).copy()
    z[complex_modes] += 1j * np.asarray(s[m:])
    return rom.reconstruct(z)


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
    parameter p.

    `model` and `p` as for ``flutter_boundary``; `values` in the order to follow. At the
    first value: the member's flutter point in `u_range`, ``continue_orbits`` over
    `u_range` from it (on the member itself, or with `rom_modes` on a ROM built at that
    flutter point with `order` and `param_order`, cheap for a large model), and the
    lowest located fold of the branch. At each next value the fold is followed:
    ``cycle_fold`` (Newton's method on the orbit equations and the fold condition) from
    the previous fold, predicted linearly in p from the last two; with `rom_modes` each
    value has its own ROM, and the previous fold's state passes to it through the
    full-order state. Where that fails the branch is computed afresh, as at the first
    value (``FoldCurve.continued`` says which). Further keywords go to
    ``continue_orbits``.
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
    integration = {k: continuation[k] for k in ("rtol", "atol", "tol") if k in continuation}
    rows, folds = [], []  # folds: (p, u, period, full-order y0) of the followed folds
    name = state
    for v in ps:
        member = family(v)
        hopf = member.flutter(lo, hi)
        system = member
        if rom_modes is not None:
            system = core.Rom.build(member, hopf.u, rom_modes, order=order,
                                    param_order=param_order)
        to_system = (lambda w: w) if rom_modes is None else (
            lambda w, rom=system: _rom_coordinates(rom, w))
        to_state = (lambda s: s) if rom_modes is None else (
            lambda s, rom=system: _rom_state(rom, s))
        fold = None
        if folds:
            # Linear prediction in p from the last two folds (or the last one).
            if len(folds) >= 2:
                (p1, *a), (p2, *b) = folds[-2], folds[-1]
                t = (v - p2) / (p2 - p1) if p2 != p1 else 0.0
                guess = [bj + t * (bj - aj) for aj, bj in zip(a, b)]
            else:
                guess = list(folds[-1][1:])
            u0, period0, w0 = guess
            try:
                fold = core.cycle_fold(system, u0, to_system(np.asarray(w0)), period0,
                                       **integration)
            except RuntimeError:
                fold = None
            if fold is not None and not lo <= fold["u"] <= hi:
                fold = None
        continued = fold is not None
        if fold is None:
            branch = core.continue_orbits(system, lo, hi, state=state, **continuation)
            name = branch.state
            located = [b for b in branch.bifurcations if b["kind"] == "fold" and b["located"]]
            fold = min(located, key=lambda b: b["u"]) if located else None
        if fold is None:
            rows.append((hopf.u, np.nan, np.nan, np.nan, False))
            folds.clear()
            continue
        if name is None:
            name = "alpha" if "alpha" in fold["amplitude"] else next(iter(fold["amplitude"]))
        rows.append((hopf.u, fold["u"], fold["amplitude"][name], fold["period"], continued))
        folds.append((v, fold["u"], fold["period"], to_state(np.asarray(fold["y0"]))))
    u_hopf, u, amp, period, cont = (np.array(c) for c in zip(*rows))
    return FoldCurve(parameter=str(p), state=str(name), p=ps, u_hopf=u_hopf, u=u,
                     amplitude=amp, period=period, continued=cont.astype(bool))
