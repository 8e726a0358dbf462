"""The per-point weight of one probe box (SPEC §4, URP ``CalculateProbeWeight``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .arrays import BoolArray, FloatArray, FloatingArray
from .volumes import ProbeVolume


def face_distance(points: FloatingArray, volume: ProbeVolume) -> FloatArray:
    """Distance (n,) from each point to the nearest face of the box; negative outside."""
    q = volume.to_frame(np.asarray(points))
    # One coordinate at a time: contiguous columns reduce far faster than xyz rows. Two
    # buffers for the six differences: on a million points each new array costs its page
    # faults as much as its arithmetic. float64 always (`_minus`).
    nearest, other = _minus(q[:, 0], volume.lo[0]), _minus(volume.hi[0], q[:, 0])
    np.minimum(nearest, other, out=nearest)
    for axis in (1, 2):
        column = q[:, axis]
        _minus(column, volume.lo[axis], out=other)
        np.minimum(nearest, other, out=nearest)
        _minus(volume.hi[axis], column, out=other)
        np.minimum(nearest, other, out=nearest)
    return nearest


def _minus(a: ArrayLike, b: ArrayLike, out: FloatArray | None = None) -> FloatArray:
    """a − b in float64. Stored float32 points minus a float64 bound would otherwise be
    computed in float32 under numpy 1's value-based casting (the bound rounded to float32
    first), which puts points beside a face on it."""
    return np.subtract(a, b, out=out, dtype=np.float64)


def probe_weight(points: FloatingArray, volume: ProbeVolume) -> FloatArray:
    """Weight a (n,) of the probe at world points (n, 3).

    a = clamp(min(d₀, d₁, d₂) / blendDistance, 0, 1) inside the box, 0 outside. With a
    blend distance of 0 the edge is hard, as the GPU evaluates it (`hard_edge_weight`): 1
    strictly inside and on the faces and edges, 0 outside and on the 8 corners.
    Points with a NaN coordinate get weight 0 (they have no place relative to the box).
    """
    if volume.blend_distance == 0:
        return hard_edge_weight(points, volume)
    d = face_distance(points, volume)
    # fmax/fmin pick the number over a NaN: NaN points come out 0 without another pass. A
    # tiny blend distance overflows d / b to ±inf, which the clamp maps to 1 or 0 as it should.
    with np.errstate(over="ignore"):
        np.divide(d, volume.blend_distance, out=d)
    np.fmax(d, 0.0, out=d)
    return np.fmin(d, 1.0, out=d)


def hard_edge_weight(points: FloatingArray, volume: ProbeVolume) -> FloatArray:
    """Weight a (n,) of a blend-0 probe: URP ``CalculateProbeWeight`` divided by zero (SPEC §4).

    Per axis ``min(p - lo, hi - p) / 0`` is +inf inside, NaN on a face, −inf outside; the
    GPU's ``min`` is IEEE 754-2008 minNum (a NaN operand is dropped: np.fmin) and
    ``saturate(NaN)`` is 0. So one NaN axis (a face) or two (an edge) leave the other axes to
    decide, and only a corner (three NaN axes) or any outside axis gives 0.
    """
    q = volume.to_frame(np.asarray(points))
    with np.errstate(divide="ignore", invalid="ignore"):
        reach: FloatArray = np.minimum(_minus(q[:, 0], volume.lo[0]), _minus(volume.hi[0], q[:, 0])) / 0.0
        unplaced: BoolArray = np.isnan(q[:, 0])
        for axis in (1, 2):
            column = q[:, axis]
            per_axis = np.minimum(_minus(column, volume.lo[axis]), _minus(volume.hi[axis], column)) / 0.0
            np.fmin(reach, per_axis, out=reach)
            np.logical_or(unplaced, np.isnan(column), out=unplaced)
    # reach > 0 is False for NaN (saturate(NaN) = 0) and for −inf.
    return ((reach > 0) & ~unplaced).astype(np.float64)
