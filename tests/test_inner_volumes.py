"""Where a probe's own blend is full (`RuleProbes.inner`): the dashed core `usdprobe view`
draws inside each volume. Extents are derived by hand from SPEC §4 and §9; each rule's kernel
then gives the probe its full weight inside the core and less in the band around it."""

from __future__ import annotations

import numpy as np
import pytest
from engine_probes import probe

from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet


def inner(rule: str, volume):
    return get_rule(rule).probes(ProbeSet((volume,))).inner(0)


def extent(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = segments.reshape(-1, 3)
    return points.min(axis=0), points.max(axis=0)


def weight_at(rule: str, volume, points) -> np.ndarray:
    return get_rule(rule).weigh(np.asarray(points, dtype=np.float64), [volume])[0][:, 0]


@pytest.mark.parametrize("rule", ["urp", "urp-forward-plus"])
def test_urp_core_is_the_box_less_the_blend_distance(rule):
    # box (-1, -1, -1)..(3, 5, 7), blend 1: a = 1 where every face is at least 1 away
    v = probe(centre=(1, 2, 3), size=(4, 6, 8), bd=1.0)
    lo, hi = extent(inner(rule, v))
    assert lo == pytest.approx([0, 0, 0]) and hi == pytest.approx([2, 4, 6])
    assert inner(rule, v).shape == (12, 2, 3)
    corner, band = [0.001, 0.001, 0.001], [-0.5, 2, 3]  # band: 0.5 from the −X face
    assert weight_at(rule, v, [corner, band]) == pytest.approx([1.0, 0.5])


def test_urp_core_edge_cases():
    # blend 0: a = 1 on the faces too (SPEC §4 v2): the core is the box
    hard = probe(centre=(0, 0, 0), size=(2, 2, 2), bd=0.0)
    assert extent(inner("urp", hard))[0] == pytest.approx([-1, -1, -1])
    # blend 2 on a side of 4: a reaches 1 only on the mid-plane (RP003): no core to draw
    assert inner("urp", probe(size=(4, 10, 10), bd=2.0)) is None
    assert inner("urp", probe(size=(4, 10, 10), bd=3.0)) is None


def test_hdrp_box_core_uses_each_face_blend():
    # half 2; +X blend 0.5, −X 1.5: q_x ∈ [−2 + 1.5, 2 − 0.5] = [−0.5, 1.5]; y, z: [−1, 1]
    v = probe(size=(4, 4, 4), bd=1.0, blend_positive=np.array([0.5, 1, 1]),
              blend_negative=np.array([1.5, 1, 1]))
    lo, hi = extent(inner("hdrp", v))
    assert lo == pytest.approx([-0.5, -1, -1]) and hi == pytest.approx([1.5, 1, 1])
    w = weight_at("hdrp", v, [[1.499, 0.999, -0.999], [-0.499, 0, 0], [1.75, 0, 0]])
    assert w[:2] == pytest.approx([1, 1]) and w[2] < 1


def test_hdrp_sphere_core_is_radius_less_blend():
    v = probe(shape="sphere", radius=3.0, bd=1.0)
    lo, hi = extent(inner("hdrp", v))
    assert hi == pytest.approx([2, 2, 2], abs=1e-12) and lo == pytest.approx([-2, -2, -2], abs=1e-12)
    assert weight_at("hdrp", v, [[1.999, 0, 0], [2.5, 0, 0]]) == pytest.approx([1, 0.5])  # smoothstep(0.5)


def test_godot_core_scales_with_the_node():
    # extents (2, 3, 4) node-local, blend 1 (node-local, d = 1): |l| ≤ (1, 2, 3), world × (2, 1, 1)
    v = probe(size=(4, 6, 8), bd=1.0, scale=(2, 1, 1))
    lo, hi = extent(inner("godot", v))
    assert hi == pytest.approx([2, 2, 3]) and lo == pytest.approx([-2, -2, -3])
    assert weight_at("godot", v, [[1.999, 1.999, 2.999], [3, 0, 0]]) == pytest.approx([1, 0.25])


def test_eevee_core_is_the_volume_scaled_by_one_less_falloff():
    # half 2, falloff = blend / min half = 0.5: s = 1 while max|u| ≤ 0.5, i.e. |q| ≤ 1
    v = probe(size=(4, 4, 4), bd=1.0)
    lo, hi = extent(inner("eevee", v))
    assert hi == pytest.approx([1, 1, 1]) and lo == pytest.approx([-1, -1, -1])
    sphere = probe(shape="sphere", radius=2.0, falloff=0.25)
    assert extent(inner("eevee", sphere))[1] == pytest.approx([1.5, 1.5, 1.5], abs=1e-12)


def test_bevy_core_leaves_the_falloff_ramp_out():
    # size 4, falloff 1/4 per axis: w = 1 while |v| ≤ 1/2 − 1/4, i.e. |q| ≤ 1
    v = probe(size=(4, 4, 4), bd=1.0)
    lo, hi = extent(inner("bevy", v))
    assert hi == pytest.approx([1, 1, 1]) and lo == pytest.approx([-1, -1, -1])
    assert weight_at("bevy", v, [[0.999, 0.999, 0.999], [1.5, 0, 0]]) == pytest.approx([1, 0.5])
    assert inner("bevy", probe(size=(4, 4, 4), bd=2.0)) is None  # the ramp meets in the middle
