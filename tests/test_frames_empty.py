"""--frames with a mesh that has no points at some frames (SPEC §5 v2 frames): bound at the
frames where it has points, sky only (sky 1, weights 0) at the others.

/World/Cache is empty at frame 1 and a triangle at frames 2 and 3:
frame 2: (2,0,2), (3,0,2), (2,0,3); frame 3: the same moved by (4,0,0).
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Vt
from scenes import add_probe, new_stage

from usdprobe.bake.executors import executor_for
from usdprobe.bake.options import BakeOptions, RunOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main

FRAME_2 = [(2, 0, 2), (3, 0, 2), (2, 0, 3)]
FRAME_3 = [(6, 0, 2), (7, 0, 2), (6, 0, 3)]


def _define_cache(stage, path: str, frames=((2, FRAME_2), (3, FRAME_3))) -> None:
    """A triangle mesh at ``path``, empty at frame 1 and with the given points later."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    points, counts, indices = mesh.GetPointsAttr(), mesh.GetFaceVertexCountsAttr(), \
        mesh.GetFaceVertexIndicesAttr()
    for t, pts in ((1, []), *frames):
        points.Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts]), t)
        counts.Set(Vt.IntArray([3] if pts else []), t)
        indices.Set(Vt.IntArray([0, 1, 2] if pts else []), t)


def _cache(tmp_path, blend: float):
    stage = new_stage(tmp_path / "cache.usda")
    _define_cache(stage, "/World/Cache")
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


def _instanced_cache(tmp_path, empty_at_every_frame: bool = False):
    """/World/Inst: a native instance of the class /Asset, whose one mesh is the cache above
    (empty at frame 1; or empty at every frame)."""
    from pxr import UsdGeom

    tmp_path.mkdir(exist_ok=True)
    stage = new_stage(tmp_path / "instanced.usda")
    asset = stage.CreateClassPrim("/Asset")
    _define_cache(stage, "/Asset/Cache",
                  ((2, []), (3, [])) if empty_at_every_frame else ((2, FRAME_2), (3, FRAME_3)))
    inst = UsdGeom.Xform.Define(stage, "/World/Inst").GetPrim()
    inst.GetReferences().AddInternalReference(asset.GetPath())
    inst.SetInstanceable(True)
    add_probe(stage, "/World/Probe", (0, -5, 0), (10, 5, 10), blend=0.0)
    stage.Save()
    assert stage.GetPrimAtPath("/World/Inst").IsInstance()
    return stage


def test_an_instance_whose_prototype_is_empty_at_a_frame_is_sky_only_then(tmp_path):
    # As the mesh above, through a native instance (constant per-instance weights): its
    # one triangle is strictly inside the hard-edged box at frames 2 and 3 → area mean w 1,
    # sky 0; at frame 1 the prototype has no points → sky 1, weights 0.
    stage = _instanced_cache(tmp_path)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert [p.path for p in report.baked] == ["/World/Inst"] and report.skipped == []
    prim = stage.GetPrimAtPath("/World/Inst")
    weights = prim.GetAttribute("primvars:reflectionProbe:weights")
    sky = prim.GetAttribute("primvars:reflectionProbe:skyWeight")
    assert weights.GetMetadata("interpolation") == "constant"
    assert [list(weights.Get(t)) for t in (1, 2, 3)] == [[0], [1], [1]]
    assert [list(sky.Get(t)) for t in (1, 2, 3)] == [[1], [0], [0]]


def test_an_instance_whose_prototype_is_always_empty_is_skipped(tmp_path):
    # Empty at every frame: skipped, as a mesh would be, and so is its prototype mesh (as
    # in a one-time bake); at one time only, the instance is skipped as before.
    stage = _instanced_cache(tmp_path, empty_at_every_frame=True)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    skipped = [(n.path.rsplit("/", 1)[-1], n.reason) for n in report.skipped]
    assert report.baked == [] and skipped == [("Inst", "points is empty at every bake time"),
                                              ("Cache", "points is empty")]
    single = bake_stage(_instanced_cache(tmp_path / "one"), BakeOptions(time=1.0))
    skipped = [(n.path.rsplit("/", 1)[-1], n.reason) for n in single.skipped]
    assert skipped == [("Inst", "native instance whose prototype has no renderable mesh"),
                       ("Cache", "points is empty")]


def test_a_prototype_mesh_empty_at_some_frames_is_not_reported_skipped(tmp_path):
    stage = _instanced_cache(tmp_path)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert report.skipped == []
    jobs = bake_stage(_instanced_cache(tmp_path / "jobs"), BakeOptions(frames=(1.0, 2.0, 3.0)),
                      executor=executor_for(RunOptions(jobs=2)))
    assert jobs.skipped == [] and [p.path for p in jobs.baked] == ["/World/Inst"]
