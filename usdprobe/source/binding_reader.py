"""Reads a baked binding back as numbers, whichever primvar layout wrote it (SPEC §2).

Every part of usdprobe that reads a binding (validation, preview, inspect, the incremental
report) calls `read_binding`, so a layout added to the sink is read everywhere at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..tokens import PROBES_REL, SKY_WEIGHT, WEIGHTS, weight_slot


@dataclass(frozen=True, slots=True)
class StoredBinding:
    """A binding as authored: ``weights`` (rows, k) and ``sky`` (rows,) as float64, one row
    when every primvar is ``constant``; ``layout`` is ``packed`` or ``slots`` (the one read:
    packed when both are there) or ``none`` (no targets); ``interpolation`` the weights'
    (``constant`` or ``vertex``; the sky's when there are no targets)."""

    targets: tuple[str, ...]
    weights: np.ndarray
    sky: np.ndarray
    layout: str
    interpolation: str


def primvar_values(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    """(values float64 flat, interpolation, elementSize) of a primvar, or None when it is
    absent, blocked or has no value at ``time``."""
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    value = attr.Get(time)
    if value is None:
        return None
    primvar = UsdGeom.Primvar(attr)
    return (np.asarray(value, dtype=np.float64).reshape(-1), str(primvar.GetInterpolation()),
            primvar.GetElementSize())


def binding_targets(prim: Usd.Prim) -> tuple[str, ...]:
    """The probes of the binding in slot order (empty when there is no relationship)."""
    rel = prim.GetRelationship(PROBES_REL)
    return tuple(str(t) for t in rel.GetTargets()) if rel else ()


def binding_times(prim: Usd.Prim) -> tuple[float, ...]:
    """The time samples of the binding's primvars (a ``--frames`` bake), sorted; empty when
    every value is a default."""
    times: set[float] = set()
    k = len(binding_targets(prim))
    for name in (SKY_WEIGHT, WEIGHTS, *(weight_slot(i) for i in range(k))):
        attr = prim.GetAttribute(name)
        if attr:
            times.update(attr.GetTimeSamples())
    return tuple(sorted(times))


def layouts_present(prim: Usd.Prim, k: int, time: Usd.TimeCode) -> tuple[str, ...]:
    """The layouts holding values on ``prim`` for ``k`` targets: ``packed`` (``weights``),
    ``slots`` (``weight0`` … ``weight{k-1}``, all of them), in that order."""
    found = []
    if k and primvar_values(prim, WEIGHTS, time) is not None:
        found.append("packed")
    if k and all(primvar_values(prim, weight_slot(i), time) is not None for i in range(k)):
        found.append("slots")
    return tuple(found)


def _rows(values: np.ndarray, interpolation: str, width: int, count: int | None):
    """(rows, width) for constant (one tuple) or vertex (``count`` tuples, or as many as the
    values hold when ``count`` is None) values; None when malformed."""
    if interpolation == UsdGeom.Tokens.constant and len(values) == width:
        return values.reshape(1, width)
    if interpolation == UsdGeom.Tokens.vertex and len(values) % width == 0 and \
            (count is None or len(values) == count * width):
        return values.reshape(-1, width)
    return None


def read_binding(prim: Usd.Prim, time: Usd.TimeCode | None = None,
                 count: int | None = None) -> StoredBinding | None:
    """The binding on ``prim`` at ``time`` in any layout, or None when it is malformed (no
    sky, lengths that do not fit, a target without weights). ``count`` (points or instances,
    when known) checks vertex primvars' lengths and broadcasts constant ones to it; without
    it a constant binding has one row. A constant primvar beside a vertex one is broadcast.
    ``time`` None reads the defaults."""
    time = Usd.TimeCode.Default() if time is None else time
    targets = binding_targets(prim)
    k = len(targets)
    sky = primvar_values(prim, SKY_WEIGHT, time)
    if sky is None or sky[2] != 1:
        return None
    sky_rows = _rows(sky[0], sky[1], 1, count)
    if sky_rows is None:
        return None
    if k == 0:
        weights, layout, interpolation = np.zeros((len(sky_rows), 0)), "none", sky[1]
    else:
        layouts = layouts_present(prim, k, time)
        if not layouts:
            return None
        layout = layouts[0]
        if layout == "packed":
            packed = primvar_values(prim, WEIGHTS, time)
            if packed[2] != k:
                return None
            weights, interpolation = _rows(packed[0], packed[1], k, count), packed[1]
        else:
            columns = [primvar_values(prim, weight_slot(i), time) for i in range(k)]
            if any(c[2] != 1 for c in columns):
                return None
            rows = [_rows(c[0], c[1], 1, count) for c in columns]
            if any(r is None for r in rows):
                return None
            length = max(len(r) for r in rows)
            if any(len(r) not in (1, length) for r in rows):
                return None
            weights = np.column_stack([np.broadcast_to(r[:, 0], (length,)) for r in rows])
            interpolation = "constant" if length == 1 and all(c[1] == "constant" for c in columns) \
                else "vertex"
        if weights is None:
            return None
        if len(weights) != len(sky_rows):
            if len(weights) != 1 and len(sky_rows) != 1:
                return None
            length = max(len(weights), len(sky_rows))
            weights = np.broadcast_to(weights, (length, k))
            sky_rows = np.broadcast_to(sky_rows, (length, 1))
    if count is not None and len(sky_rows) == 1 and count != 1:
        weights = np.broadcast_to(weights, (count, k))
        sky_rows = np.broadcast_to(sky_rows, (count, 1))
    return StoredBinding(targets, np.array(weights, dtype=np.float64),
                         np.array(sky_rows[:, 0], dtype=np.float64), layout, str(interpolation))
