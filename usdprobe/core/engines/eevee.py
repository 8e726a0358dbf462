"""Blender EEVEE Next 4.2+ (SPEC §9 ``eevee``): cuboid or ellipsoid on the object matrix,
linear score sat(k − g·k), smallest unit volume first, expectation of the stochastic pick.

Sources (research/engines.md §3): `eevee_lightprobe.cc` sync_sphere (influence_scale =
influence_bias = 1/max(1e-8, falloff)), `eevee_lightprobe_sphere_eval_lib.glsl`
lightprobe_spheres_select (score > u picks), `eevee_lightprobe_sphere.cc` set_view (volume,
then location x, y, z). The pick's expectation is wᵢ = max(0, sᵢ − max earlier s), the world
probe 1 − max s. EEVEE has no capture offset: boxOffset is ignored.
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
    ellipsoid_reach,
    f32_product,
    full_region,
    local_coordinates,
    max3,
    norm3,
    per_axis,
    per_probe,
    probe_frame,
    sat,
    stacked,
)

NAME = "eevee"
MIN_FALLOFF = 1e-8  # sync_sphere: 1 / max(1e-8, falloff)
# SPHERE_PROBE_MAX = 128 slots, the world probe among them (eevee_defines.hh)
MAX_LOCAL_PROBES = 127


def offset_ignored(volume: ProbeVolume, f: ProbeFields, name: str) -> list[VolumeIssue]:
    """SPEC §9 RP017 in the bake report: a boxOffset the rule ignores."""
    if np.any(f.box_offset != 0):
        offset = ", ".join(f"{v:g}" for v in f.box_offset)
        return [VolumeIssue(volume.path, f"boxOffset ({offset}) is ignored by {name}: the volume "
                            "is centred on the prim origin", False)]
    return []


def map_probe(volume: ProbeVolume, f: ProbeFields) -> tuple[EngineProbe | None, list[VolumeIssue]]:
    """Centre t, axes Rᵢ, half-extents sᵢ·boxSizeᵢ/2 (cuboid) or sᵢ·radius (ellipsoid)."""
    frame = probe_frame(f.matrix)
    if frame.sheared:
        return None, [VolumeIssue(volume.path, "transform is sheared (or has a zero scale): "
                                  "eevee takes the probe no part", True)]
    half = frame.scale * (np.full(3, f.radius) if f.sphere else f.box_size / 2)
    falloff = f.falloff if f.falloff is not None else min(1.0, f.blend_distance / float(half.min()))
    centre = frame.translation
    params: Params = {"inv_half": 1.0 / half, "k": 1.0 / max(MIN_FALLOFF, falloff),
              "sphere": float(f.sphere)}
    reach = ellipsoid_reach(frame.axes, half) if f.sphere else box_reach(frame.axes, half)
    # eevee_lightprobe_sphere.cc set_view: volume then location x, y, z, as float compares
    # (`a->volume != b->volume`); the volume is |det| of the scaled object matrix, h₀h₁h₂.
    keys = (f32_product(*half), *(float(F32(c)) for c in centre))
    core = half * (1.0 - max(MIN_FALLOFF, falloff))  # s = 1 while g ≤ 1 − falloff
    return EngineProbe(volume.path, centre, frame.axes, reach, keys, params, half, f.sphere,
                       full_region(centre, frame.axes, -core, core)), offset_ignored(volume, f, NAME)


def scores(points: FloatingArray, probes: Sequence[EngineProbe]) -> FloatArray:
    """s (k, n) = sat(k − g·k); g = max|uᵢ| (cuboid) or |u| (ellipsoid), uᵢ = qᵢ/hᵢ."""
    u = local_coordinates(points, probes) * per_axis(probes, "inv_half")
    sphere = stacked(probes, "sphere").astype(bool)
    g = max3(np.abs(u))
    if sphere.any():
        g[sphere] = norm3(u[sphere])
    k = per_probe(probes, "k")
    return sat(k - g * k)


def weights(points: FloatingArray, probes: Sequence[EngineProbe]) -> tuple[FloatArray, FloatArray]:
    """E[pick] in order: wᵢ = max(0, sᵢ − m), m = max(m, sᵢ); world (sky) 1 − m."""
    if not probes:
        return np.zeros((len(points), 0)), np.ones(len(points))
    s = scores(points, probes)
    best = np.zeros(s.shape[1])
    for w in s:
        score = w.copy()
        np.maximum(w - best, 0.0, out=w)
        np.maximum(best, score, out=best)
    return np.ascontiguousarray(s.T), 1.0 - best


# The engine's order keys (EngineProbe.keys), each ascending, then the path.
ORDER = KeyOrder(("volume", "centre x", "centre y", "centre z"), (False,) * 4, (False,) * 4,
                 "volume and centre")
FILL = ("eevee picks one probe per sample; the bake writes the expectation, "
        "max(0, s − the best earlier score), and the world probe (sky) takes 1 − max s")
RULE = EngineRule(NAME, map_probe, weights, ORDER, FILL)
