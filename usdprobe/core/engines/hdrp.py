"""Unity HDRP (SPEC §9 ``hdrp``): oriented box or sphere, scale ignored, smoothstep alpha,
importance/volume/shape order, front-to-back fill w = min(raw, 1 − H).

Sources (research/engines.md §1): `HDProbe.influenceToWorld` is TRS with unit scale;
`VolumeProjection.hlsl` InfluenceBoxWeight/InfluenceSphereWeight; `LightLoop.cs`
PackProbeKey (importance, then exact volume, then LightVolumeType Sphere=1 before Box=2);
`LightLoop.hlsl` UpdateLightingHierarchyWeights; the sky takes 1 − H.
Neutral: blend-normal distances 0 and face fades 1 (factors 1), no camera fade, no caps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..arrays import FloatArray, FloatingArray
from ..order import KeyOrder
from ..probe_fields import ProbeFields
from ..volumes import ProbeVolume, VolumeIssue
from .mapping import (
    F32,
    EngineProbe,
    EngineRule,
    Params,
    box_reach,
    f32_product,
    full_region,
    local_coordinates,
    min3,
    norm3,
    per_axis,
    per_probe,
    probe_frame,
    sat,
    stacked,
)

NAME = "hdrp"
MIN_EXTENT = 1e-4  # VolumeProjection.hlsl: extents and blend distances clamped to 1e-4
MAX_IMPORTANCE = 32767  # HDProbe.importance setter clamps to [0, 32767]


def map_probe(volume: ProbeVolume, f: ProbeFields) -> tuple[EngineProbe | None, list[VolumeIssue]]:
    """The HDRP influence volume: centre t + Σ boxOffsetᵢ·Rᵢ, axes Rᵢ, sizes unscaled."""
    frame = probe_frame(f.matrix)
    if frame.sheared:
        return None, [VolumeIssue(volume.path, "transform is sheared (or has a zero scale): "
                                  "hdrp takes the probe no part", True)]
    centre = frame.translation + f.box_offset @ frame.axes
    importance = float(min(max(volume.importance, 0), MAX_IMPORTANCE))
    if f.sphere:
        radius = max(MIN_EXTENT, f.radius)
        reach = np.full(3, radius) * (1 + 1e-9) + 1e-9
        extents = (radius,) * 3
    else:
        half = np.maximum(MIN_EXTENT, f.box_size / 2)
        reach = box_reach(frame.axes, half)
        radius = 0.0
        extents = tuple(np.maximum(F32(MIN_EXTENT), f.box_size.astype(F32) / F32(2)))
    # LightLoop.cs CalculateProbePriority: floatBits(8·ex·ey·ez) in float32, compared as
    # bits (positive floats order as their bits). The extents are the legacy probe's bounds
    # (boxSize, or 2r for a sphere, in PrepareCulling): an assumption about Unity's native
    # bounds, which are C++ and were not read (SPEC §9).
    size = f32_product(8.0, *extents)
    assert f.blend_positive is not None and f.blend_negative is not None  # set by __post_init__
    params: Params = {
        "sphere": float(f.sphere),
        "half": np.maximum(MIN_EXTENT, f.box_size / 2),
        "radius": radius,
        "blend": f.blend_distance,
        "inv_pos": 1.0 / np.maximum(MIN_EXTENT, f.blend_positive),
        "inv_neg": 1.0 / np.maximum(MIN_EXTENT, f.blend_negative),
        "weight": f.weight,
    }
    # Order: importance ↓ (as −importance ascending), volume ↑, Sphere (0) before Box (1).
    keys = (-importance, size, 0.0 if f.sphere else 1.0)
    half = np.full(3, radius) if f.sphere else np.asarray(params["half"])  # typed for numpy 1.26 too
    if f.sphere:  # α = 1 while |q| ≤ r − b
        core = np.full(3, radius - max(f.blend_distance, 0.0))
        full = full_region(centre, frame.axes, -core, core)
    else:  # α = 1 while every face is at least its own blend away
        full = full_region(centre, frame.axes, -half + np.maximum(MIN_EXTENT, f.blend_negative),
                           half - np.maximum(MIN_EXTENT, f.blend_positive))
    return EngineProbe(volume.path, centre, frame.axes, reach, keys, params, half, f.sphere,
                       full), []


def raw_weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> FloatArray:
    """Smoothstep01(α)·weight (k, n) of every probe at every point, before the fill."""
    q = local_coordinates(points, probes)  # (k, 3, n)
    half = per_axis(probes, "half")
    to_pos = (half - q) * per_axis(probes, "inv_pos")  # distance to +X +Y +Z / its blend
    to_neg = (half + q) * per_axis(probes, "inv_neg")
    alpha = sat(np.minimum(min3(to_pos), min3(to_neg)))
    sphere = stacked(probes, "sphere").astype(bool)
    if sphere.any():
        length = norm3(q[sphere])
        r, b = per_probe(probes, "radius")[sphere], per_probe(probes, "blend")[sphere]
        alpha[sphere] = sat(1.0 - np.maximum(length - (r - b), 0.0) / np.maximum(b, MIN_EXTENT))
    weighted: FloatArray = alpha * alpha * (3.0 - 2.0 * alpha) * per_probe(probes, "weight")
    return weighted


def weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> tuple[FloatArray, FloatArray]:
    """Effective weights in order: H = 0; wᵢ = min(raw, 1 − H), none once H ≥ 1; sky 1 − H."""
    if not probes:
        return np.zeros((len(points), 0)), np.ones(len(points))
    raw = raw_weights(points, probes)
    total = np.zeros(raw.shape[1])
    for w in raw:  # one row per probe, in order
        np.maximum(np.minimum(w, 1.0 - total, out=w), 0.0, out=w)
        total += w
    return np.ascontiguousarray(raw.T), np.maximum(1.0 - total, 0.0)


# The engine's order keys (EngineProbe.keys), each ascending, then the path.
ORDER = KeyOrder(("importance", "volume", "shape"), (False, False, False), (False, False, False),
                 "importance, volume and shape")
FILL = ("hdrp fills front to back: each probe takes min(w, 1 − H) of what is left "
        "(w = smoothstep(α)·weight); the sky takes 1 − H")
RULE = EngineRule(NAME, map_probe, weights, ORDER, FILL)
