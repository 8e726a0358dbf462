"""Bevy 0.19+ (SPEC §9 ``bevy``): a unit cube scaled by the transform, per-axis linear
falloff, order-free sum; the view environment map takes 1 − T, or everything is ÷ T.

Sources (research/engines.md §4): Bevy 0.19.x `crates/bevy_pbr/src/light_probe/light_probe.wgsl`
light_probe_iterator_next (saturate((1 − 2|p|)/(2·falloff)), min over axes, falloff clamped
to 1e-4) and `environment_map.wgsl` compute_radiances (the env map only while T < 0.9999,
then ÷ T); later main moved them to `light_probe.wesl`.
Neutral: no 8-nearest or frustum cull. Bevy's capture point is the box centre: boxOffset is
ignored. The ramp is falloff·size wide, as the code (not the docs) gives.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..arrays import FloatArray, FloatingArray
from ..order import KeyOrder
from ..probe_fields import ProbeFields
from ..volumes import ProbeVolume, VolumeIssue
from .eevee import offset_ignored
from .mapping import (
    EngineProbe,
    EngineRule,
    Params,
    box_reach,
    full_region,
    local_coordinates,
    min3,
    per_axis,
    probe_frame,
    sat,
)

NAME = "bevy"
MIN_FALLOFF = 1e-4  # light_probe.wgsl: max(falloff, 1e-4)
FULL = 0.9999  # environment_map.wgsl: the view env map joins only while T < 0.9999


def map_probe(volume: ProbeVolume, f: ProbeFields) -> tuple[EngineProbe | None, list[VolumeIssue]]:
    """Centre t, axes Rᵢ, size Sᵢ = sᵢ·boxSizeᵢ; falloff fᵢ = falloff or blendDistance/Sᵢ."""
    frame = probe_frame(f.matrix)
    if frame.sheared:
        return None, [VolumeIssue(volume.path, "transform is sheared (or has a zero scale): "
                                  "bevy takes the probe no part", True)]
    issues = offset_ignored(volume, f, NAME)
    if f.sphere:
        issues.append(VolumeIssue(volume.path, "sphere probe under bevy (box only): baked as its "
                                  "bounding box", False))
    size = frame.scale * f.urp_box_size()
    falloff = np.full(3, f.falloff) if f.falloff is not None else f.blend_distance / size
    params: Params = {"inv_size": 1.0 / size, "inv_ramp": 1.0 / (2.0 * np.maximum(falloff, MIN_FALLOFF))}
    reach = box_reach(frame.axes, size / 2)
    core = size * (0.5 - np.maximum(falloff, MIN_FALLOFF))  # w = 1 while |vᵢ| ≤ 1/2 − fᵢ
    return EngineProbe(volume.path, frame.translation, frame.axes, reach, (), params,
                       size / 2, full=full_region(frame.translation, frame.axes, -core, core)), issues


def raw_weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> FloatArray:
    """w (k, n) = minᵢ sat((1 − 2|vᵢ|)/(2fᵢ)), vᵢ = qᵢ/Sᵢ."""
    v = np.abs(local_coordinates(points, probes) * per_axis(probes, "inv_size"))
    return sat(min3((1.0 - 2.0 * v) * per_axis(probes, "inv_ramp")))


def weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> tuple[FloatArray, FloatArray]:
    """T = Σ w: below 0.9999 the weights as they are and sky 1 − T; else w / T and sky 0."""
    if not probes:
        return np.zeros((len(points), 0)), np.ones(len(points))
    w = raw_weights(points, probes)
    total = w.sum(axis=0)
    full = total >= FULL
    if full.any():
        w[:, full] /= total[full]
    return np.ascontiguousarray(w.T), np.where(full, 0.0, 1.0 - total)


# The engine's order keys (EngineProbe.keys), each ascending, then the path.
ORDER = KeyOrder((), (), (), "the path (an order-free sum)")
FILL = ("bevy sums its probes (the order only names slots): the environment takes 1 − T "
        "while T < 0.9999, else every weight is divided by T")
RULE = EngineRule(NAME, map_probe, weights, ORDER, FILL)
