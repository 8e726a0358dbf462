"""--frames with a mesh that has no points at some frames (SPEC §5 v2 frames): bound at the
frames where it has points, sky only (sky 1, weights 0) at the others.

/World/Cache is empty at frame 1 and a triangle at frames 2 and 3:
frame 2: (2,0,2), (3,0,2), (2,0,3); frame 3: the same moved by (4,0,0).
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Vt
from scenes import add_probe, new_stage

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main

FRAME_2 = [(2, 0, 2), (3, 0, 2), (2, 0, 3)]
FRAME_3 = [(6, 0, 2), (7, 0, 2), (6, 0, 3)]


def _cache(tmp_path, blend: float):
    stage = new_stage(tmp_path / "cache.usda")
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh.Define(stage, "/World/Cache")
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    points, counts, indices = mesh.GetPointsAttr(), mesh.GetFaceVertexCountsAttr(), \
        mesh.GetFaceVertexIndicesAttr()
    points.Set(Vt.Vec3fArray(), 1)
    counts.Set(Vt.IntArray(), 1)
    indices.Set(Vt.IntArray(), 1)
    for t, pts in ((2, FRAME_2), (3, FRAME_3)):
        points.Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts]), t)
        counts.Set(Vt.IntArray([3]), t)
        indices.Set(Vt.IntArray([0, 1, 2]), t)
    # Box [0,10]×[−5,5]×[0,10].
    add_probe(stage, "/World/Probe", (0, -5, 0), (10, 5, 10), blend=blend)
    stage.Save()
    return stage


def _primvar(stage, name):
    return stage.GetPrimAtPath("/World/Cache").GetAttribute(f"primvars:reflectionProbe:{name}")


def test_constant_frames_and_a_sky_only_empty_frame(tmp_path):
    # Hard edge: every point strictly inside at frames 2 and 3 → w 1, sky 0, constant; frame 1
    # has no points → constant w 0, sky 1.
    stage = _cache(tmp_path, blend=0.0)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert [p.path for p in report.baked] == ["/World/Cache"] and report.skipped == []
    assert report.baked[0].points == 3
    weights, sky = _primvar(stage, "weights"), _primvar(stage, "skyWeight")
    assert weights.GetMetadata("interpolation") == "constant"
    assert [list(weights.Get(t)) for t in (1, 2, 3)] == [[0], [1], [1]]
    assert [list(sky.Get(t)) for t in (1, 2, 3)] == [[1], [0], [0]]
    targets = stage.GetPrimAtPath("/World/Cache").GetRelationship("reflectionProbe:probes").GetTargets()
    assert [str(t) for t in targets] == ["/World/Probe"]


def test_per_point_frames_and_an_empty_frame(tmp_path):
    # Blend 4: a = min(x, 10 − x, 5, z, 10 − z) / 4. Frame 2: (2,0,2), (3,0,2), (2,0,3) all
    # have min 2 → 0.5. Frame 3: (6,0,2): min(6, 4, 5, 2, 8) = 2 → 0.5; (7,0,2): min(7, 3, 5,
    # 2, 8) = 2 → 0.5; (6,0,3): min(6, 4, 5, 3, 7) = 3 → 0.75. Frame 3 is per point, so the
    # primvar is vertex and frame 1 holds no tuples (the mesh has no points then).
    stage = _cache(tmp_path, blend=4.0)
    bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    weights, sky = _primvar(stage, "weights"), _primvar(stage, "skyWeight")
    assert weights.GetMetadata("interpolation") == "vertex"
    assert list(weights.Get(1)) == [] and list(sky.Get(1)) == []
    np.testing.assert_allclose(weights.Get(2), [0.5, 0.5, 0.5], rtol=0, atol=1e-7)
    np.testing.assert_allclose(weights.Get(3), [0.5, 0.5, 0.75], rtol=0, atol=1e-7)
    np.testing.assert_allclose(sky.Get(3), [0.5, 0.5, 0.25], rtol=0, atol=1e-7)


def test_a_single_time_on_the_empty_frame_still_skips_it(tmp_path, capsys):
    stage = _cache(tmp_path, blend=0.0)
    report = bake_stage(stage, BakeOptions(time=1.0))
    assert [(n.path, n.reason) for n in report.skipped] == [("/World/Cache", "points is empty")]
    # Empty at every frame of the range: skipped with that reason.
    report = bake_stage(stage, BakeOptions(frames=(1.0,)))
    assert report.skipped[0].reason == "points is empty at every bake time"


def test_cli_frames_binds_the_late_mesh(tmp_path, capsys):
    _cache(tmp_path, blend=0.0)
    out = tmp_path / "out.usda"
    assert main(["bake", str(tmp_path / "cache.usda"), "-o", str(out), "--frames", "1:3",
                 "--quiet"]) == 0
    from pxr import Usd

    stage = Usd.Stage.Open(str(out))
    assert list(_primvar(stage, "skyWeight").Get(1)) == [1]
    assert list(_primvar(stage, "weights").Get(2)) == [1]
