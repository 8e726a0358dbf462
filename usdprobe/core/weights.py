"""The per-point weight of one probe box (SPEC §4, URP ``CalculateProbeWeight``)."""

from __future__ import annotations

import numpy as np

from .volumes import ProbeVolume


def face_distance(points: np.ndarray, volume: ProbeVolume) -> np.ndarray:
    """Distance (n,) from each point to the nearest face of the box; negative outside."""
    # float32 points meet float64 bounds: numpy computes in float64 without a copy first.
    q = volume.to_frame(np.asarray(points))
    # One coordinate at a time: contiguous columns reduce far faster than xyz rows.
    nearest = np.minimum(q[:, 0] - volume.lo[0], volume.hi[0] - q[:, 0])
    for axis in (1, 2):
        column = q[:, axis]
        np.minimum(nearest, np.minimum(column - volume.lo[axis], volume.hi[axis] - column), out=nearest)
    return nearest


def probe_weight(points: np.ndarray, volume: ProbeVolume) -> np.ndarray:
    """Weight a (n,) of the probe at world points (n, 3).

    a = clamp(min(d₀, d₁, d₂) / blendDistance, 0, 1) inside the box, 0 outside. With a
    blend distance of 0 the edge is hard: 1 strictly inside, 0 on or outside the faces
    (the shader divides by zero there; on a face that is 0/0, which saturates to 0).
    NaN points get weight 0.
    """
    d = face_distance(points, volume)
    if volume.blend_distance == 0:
        return (d > 0).astype(np.float64)
    # fmax/fmin pick the number over a NaN: NaN points come out 0 without another pass.
    return np.fmin(np.fmax(d / volume.blend_distance, 0.0), 1.0)
