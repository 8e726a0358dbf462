"""Godot 4.5+ Forward+ (SPEC §9 ``godot``): oriented scaled box, squared per-axis product
blend, smallest half-diagonal first, running max w = max(0, b − A).

Sources (research/engines.md §2): `scene_forward_lights_inc.glsl` reflection_process (the
4.5+ blend and accumulation, full precision here), `light_storage.cpp` (sort by
−|size/2|, visited smallest first), the composite's `env·(1 − A)` sky. Neutral: the
32-probe word split, clustering and culling are ignored; boxOffset is the negated
`origin_offset` (projection only), so the box is centred at boxOffset·M.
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
    f32_length,
    full_region,
    local_coordinates,
    per_axis,
    probe_frame,
    sat,
    stacked,
)

NAME = "godot"


def map_probe(volume: ProbeVolume, f: ProbeFields) -> tuple[EngineProbe | None, list[VolumeIssue]]:
    """The Godot node: centre boxOffset·M, axes Rᵢ, local units scaled by sᵢ; box only."""
    frame = probe_frame(f.matrix)
    if frame.sheared:
        return None, [VolumeIssue(volume.path, "transform is sheared (or has a zero scale): "
                                  "godot takes the probe no part", True)]
    if not f.intensity > 0:
        return None, [VolumeIssue(volume.path, f"intensity {f.intensity:g} ≤ 0: Godot skips the "
                                  "probe (reflection_process)", True)]
    issues = []
    if f.sphere:
        issues.append(VolumeIssue(volume.path, "sphere probe under godot (box only): baked as its "
                                  "bounding box", False))
    extents = f.urp_box_size() / 2
    centre = f.box_offset @ frame.rows + frame.translation
    params: Params = {"inv_scale": 1.0 / frame.scale, "extents": extents, "blend": f.blend_distance}
    # light_storage.cpp: probe_size = extents.length() in float (real_t), sorted exactly.
    keys = (f32_length(*(F32(v) / F32(2) for v in f.urp_box_size())),)
    reach = box_reach(frame.axes, frame.scale * extents)
    # b = 1 while every |lᵢ| ≤ eᵢ − dᵢ (dᵢ = min(blend, eᵢ); blend 0: the whole box).
    core = frame.scale * (extents - np.minimum(max(f.blend_distance, 0.0), extents))
    return EngineProbe(volume.path, centre, frame.axes, reach, keys, params,
                       frame.scale * extents, full=full_region(centre, frame.axes, -core, core)), issues


def blends(points: FloatingArray, probes: Sequence[EngineProbe]) -> FloatArray:
    """b (k, n): 0 outside; 1 with blend 0; else (∏ᵢ sat(1 − aᵢ))², dᵢ = min(bd, eᵢ)."""
    local = np.abs(local_coordinates(points, probes) * per_axis(probes, "inv_scale"))
    extents = per_axis(probes, "extents")
    blend = stacked(probes, "blend")
    inside = (local[:, 0] <= extents[:, 0]) & (local[:, 1] <= extents[:, 1]) \
        & (local[:, 2] <= extents[:, 2])
    hard = blend == 0
    d = np.where(hard[:, None, None], 1.0, np.minimum(blend[:, None, None], extents))
    fade = sat(1.0 - (local - extents + d) / d)  # any value for hard probes: set to 1 below
    b: FloatArray = fade[:, 0] * fade[:, 1] * fade[:, 2]
    b *= b
    b[hard] = 1.0
    b[~inside] = 0.0
    return b


def weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> tuple[FloatArray, FloatArray]:
    """Running max in order: wᵢ = max(0, b − A), A += wᵢ (none once A ≥ 1); sky 1 − A."""
    if not probes:
        return np.zeros((len(points), 0)), np.ones(len(points))
    b = blends(points, probes)
    total = np.zeros(b.shape[1])
    for w in b:
        np.maximum(w - total, 0.0, out=w)
        total += w
    return np.ascontiguousarray(b.T), np.maximum(1.0 - total, 0.0)


# The engine's order keys (EngineProbe.keys), each ascending, then the path.
ORDER = KeyOrder(("half-diagonal",), (False,), (False,), "half-diagonal |boxSize/2|")
FILL = "godot adds what exceeds the running maximum: w = max(0, b − A); the sky takes 1 − A"
RULE = EngineRule(NAME, map_probe, weights, ORDER, FILL)
