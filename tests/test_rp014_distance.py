"""RP014's "nearest" under ``--rotation honor`` (issue 26 item 5): the distance is the oriented
box's distance to the mesh's points, and the nearest probe the truly nearest.

Hand-derived: the triangle (1.2, 0, 1.2), (1.4, 0, 1.2), (1.2, 0, 1.4) (bounds x, z ∈ [1.2, 1.4]).

* Big: a 2 × 2 × 2 box at the origin turned 45° about +Y. Its world AABB reaches
  x, z = ±√2 ≈ ±1.414, so the AABBs overlap (gap 0), but in the box frame (axes
  (cos 45°, 0, −sin 45°), (0, 1, 0), (sin 45°, 0, cos 45°)) the first point sits at
  (0, 0, 1.2·√2) = (0, 0, 1.697): 1.2·√2 − 1 = 0.697 beyond the face z' = 1; the other two at
  (±0.141, 0, 1.838): 0.838. Distance 0.697.
* Near: axis-aligned x ∈ [2, 3], y ∈ [−1, 1], z ∈ [1.2, 1.4]; the nearest point (1.4, 0, 1.2)
  is 0.6 from its face x = 2 (the AABB gap, 0.6, is exact for an aligned box).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, UsdGeom
from scenes import add_mesh, add_probe, new_stage

from usdprobe.core.volumes import probe_volume
from usdprobe.validation.facts import CheckOptions
from usdprobe.validation.files import validate_stage

TRIANGLE = [(1.2, 0, 1.2), (1.4, 0, 1.2), (1.2, 0, 1.4)]
BIG = 1.2 * math.sqrt(2) - 1  # 0.6971


def _stage(tmp_path, near: bool):
    stage = new_stage(tmp_path / "scene.usda")
    big = UsdGeom.Xform.Define(stage, "/World/Big")
    big.AddRotateYOp().Set(45.0)
    prim = big.GetPrim()
    prim.ApplyAPI("ReflectionProbeAPI")
    prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(2, 2, 2))
    prim.GetAttribute("reflectionProbe:blendDistance").Set(0.1)
    if near:
        add_probe(stage, "/World/Near", (2, -1, 1.2), (3, 1, 1.4), blend=0.1)
    add_mesh(stage, "/World/Tri", TRIANGLE, [3], [0, 1, 2])
    return stage


def _rp014(stage, rotation: str) -> str:
    findings, _ = validate_stage(stage, "scene.usda", CheckOptions(rotation=rotation))
    (message,) = [f.message for f in findings if f.code == "RP014" and f.path == "/World/Tri"]
    return message


def test_the_rotated_box_is_measured_to_the_points(tmp_path):
    message = _rp014(_stage(tmp_path, near=False), "honor")
    assert f"(nearest: /World/Big, {BIG:.3g} away)" in message  # 0.697, not 0


def test_the_nearest_is_the_truly_nearest(tmp_path):
    message = _rp014(_stage(tmp_path, near=True), "honor")
    assert "(nearest: /World/Near, 0.6 away)" in message


def test_box_distance_by_hand():
    from usdprobe.core.volumes import box_distance

    m = np.array(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), 45)))
    big, _ = probe_volume("/Big", m, (2, 2, 2), (0, 0, 0), 1, 0.1, rotation="honor")
    assert big is not None and not big.aligned
    points = np.array(TRIANGLE)
    assert box_distance(big, points) == pytest.approx(BIG, abs=1e-12)
    # (1.4, 0, 1.2) and (1.2, 0, 1.4): z' = 2.6/√2 = 1.838, x' = ±0.2/√2 inside |x'| ≤ 1.
    assert box_distance(big, points[1:]) == pytest.approx(2.6 / math.sqrt(2) - 1, abs=1e-12)
    assert box_distance(big, np.array([[0.0, 0.0, 0.0]])) == 0.0  # inside
    flat, _ = probe_volume("/Big", m, (2, 2, 2), (0, 0, 0), 1, 0.1, rotation="ignore")
    # Rotation ignored: the box is [−1, 1]³; (1.2, 0, 1.2) is 0.2 beyond it on x and on z.
    assert box_distance(flat, points) == pytest.approx(math.hypot(0.2, 0.2), abs=1e-12)
