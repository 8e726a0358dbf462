"""bake_stage on real USD stages: what it binds, what it writes, what it skips."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import add_grid, add_mesh, add_probe, interpolation, new_stage, weights_of

from usdprobe.bake.options import BakeOptions, frame_range
from usdprobe.bake.run import bake_stage
from usdprobe.errors import UsageError


@pytest.fixture
def one_probe(tmp_path):
    """A 11 × 11 grid on y = 0 over x, z ∈ [0, 10] and one probe [0,10] × [-1,1] × [0,10]."""
    stage = new_stage(tmp_path / "scene.usda")
    add_grid(stage, "/World/Floor")
    add_probe(stage, "/World/Probes/P", (0, -1, 0), (10, 1, 10), blend=2.0)
    stage.Save()
    return stage


def test_per_point_weights_follow_the_blend_ramp(one_probe):
    report = bake_stage(one_probe)
    prim = one_probe.GetPrimAtPath("/World/Floor")
    targets, w, sky = weights_of(prim)
    assert targets == ["/World/Probes/P"]
    points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)
    # d = min(x, 10 - x, z, 10 - z, y + 1, 1 - y) with y = 0, so d ≤ 1 and blend 2:
    # a = min(x, 10-x, z, 10-z, 1) / 2. On the border a = 0; inside the grid a = 1/2.
    d = np.minimum.reduce([points[:, 0], 10 - points[:, 0], points[:, 2], 10 - points[:, 2],
                           np.ones(len(points))])
    a = d / 2
    np.testing.assert_allclose(w[:, 0], np.where(a > 0.01, a, 0), atol=1e-7)
    np.testing.assert_allclose(sky, 1 - a, atol=1e-7)  # a < 0.99 everywhere
    assert interpolation(prim, "reflectionProbe:weights") == "vertex"
    # Authored even when 1 (SPEC §2): a prim referencing this one must not inherit another size.
    assert prim.GetAttribute("primvars:reflectionProbe:weights").GetMetadata("elementSize") == 1
    assert prim.GetAttribute("reflectionProbe:rule").Get() == "urp"
    assert prim.GetAttribute("reflectionProbe:rule").GetVariability() == Sdf.VariabilityUniform
    assert "ReflectionProbeBindingAPI" in prim.GetAppliedSchemas()
    assert [p.path for p in report.baked] == ["/World/Floor"]
    assert report.baked[0].points == 121


def test_constant_when_every_point_agrees(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)  # far from every face of [0, 10]³
    add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10))
    add_probe(stage, "/World/Probes/B", (0, -5, 0), (10, 5, 10))
    bake_stage(stage)
    prim = stage.GetPrimAtPath("/World/Floor")
    targets, w, sky = weights_of(prim)
    # Identical boxes, equal importance: a tie, both a = 1 → T = 2 → 0.5 / 0.5, sky 0.
    assert targets == ["/World/Probes/A", "/World/Probes/B"]  # area tie → path order
    assert interpolation(prim, "reflectionProbe:weights") == "constant"
    assert interpolation(prim, "reflectionProbe:skyWeight") == "constant"
    assert prim.GetAttribute("primvars:reflectionProbe:weights").Get() == [0.5, 0.5]
    assert prim.GetAttribute("primvars:reflectionProbe:weights").GetMetadata("elementSize") == 2
    np.testing.assert_array_equal(sky, 0)


def test_prim_outside_every_probe_gets_sky_only(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 20, 30, 3, 20, 30, 3)
    add_probe(stage, "/World/Probes/P", (0, -1, 0), (10, 1, 10))
    bake_stage(stage)
    prim = stage.GetPrimAtPath("/World/Floor")
    rel = prim.GetRelationship("reflectionProbe:probes")
    assert rel.HasAuthoredTargets() and rel.GetTargets() == []
    assert not prim.GetAttribute("primvars:reflectionProbe:weights").HasAuthoredValue()
    assert prim.GetAttribute("primvars:reflectionProbe:skyWeight").Get() == [1.0]
    assert interpolation(prim, "reflectionProbe:skyWeight") == "constant"


def test_forward_plus_binds_every_contributing_probe_in_stage_order(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)
    # Nested, equal importance: Forward+ orders by |diagonal|² ascending: Small, Mid, Big.
    add_probe(stage, "/World/Probes/Big", (-10, -10, -10), (20, 10, 20), blend=0)
    add_probe(stage, "/World/Probes/Small", (3, -1, 3), (7, 1, 7), blend=0)
    add_probe(stage, "/World/Probes/Mid", (2, -2, 2), (8, 2, 8), blend=0)
    bake_stage(stage, BakeOptions(rule="urp-forward-plus"))
    prim = stage.GetPrimAtPath("/World/Floor")
    targets, w, sky = weights_of(prim)
    # Small fills 1 (hard edge, strictly inside) and the walk stops: Mid and Big weigh 0
    # everywhere and are not bound.
    assert targets == ["/World/Probes/Small"]
    np.testing.assert_array_equal(w, 1)
    np.testing.assert_array_equal(sky, 0)
    assert prim.GetAttribute("reflectionProbe:rule").Get() == "urp-forward-plus"


def test_max_probes_limits_the_slots(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)
    add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10), importance=2)
    add_probe(stage, "/World/Probes/B", (0, -5, 0), (10, 5, 10))
    bake_stage(stage, BakeOptions(max_probes=1))
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Floor"))
    assert targets == ["/World/Probes/A"]
    np.testing.assert_array_equal(w, 1)


def test_composed_meshes_are_baked_in_the_composed_namespace(tmp_path):
    asset = new_stage(tmp_path / "asset.usda")
    add_grid(asset, "/World/Geo", 1, 2, 2, 1, 2, 2)
    vset = asset.GetPrimAtPath("/World").GetVariantSets().AddVariantSet("size")
    for name, scale in (("small", 1.0), ("big", 3.0)):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            UsdGeom.Xformable(asset.GetPrimAtPath("/World/Geo")).AddScaleOp().Set(
                Gf.Vec3f(scale, 1, scale))
    vset.SetVariantSelection("small")
    asset.Save()
    stage = new_stage(tmp_path / "shot.usda")
    ref = stage.DefinePrim("/World/ByRef")
    ref.GetReferences().AddReference("./asset.usda")
    ref.GetVariantSet("size").SetVariantSelection("big")
    stage.DefinePrim("/World/ByPayload").GetPayloads().AddPayload("./asset.usda")
    add_probe(stage, "/World/Probes/P", (0, -1, 0), (10, 1, 10), blend=0)
    stage.Save()
    stage = Usd.Stage.Open(str(tmp_path / "shot.usda"))
    report = bake_stage(stage)
    assert sorted(p.path for p in report.baked) == ["/World/ByPayload/Geo", "/World/ByRef/Geo"]
    # The variant scales the big grid by 3: x ∈ [3, 6], still inside the hard-edged box.
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/World/ByRef/Geo")).GetPointsAttr().Get()
    bounds = UsdGeom.Imageable(stage.GetPrimAtPath("/World/ByRef/Geo")).ComputeWorldBound(
        Usd.TimeCode.Default(), "default").ComputeAlignedRange()
    assert bounds.GetMax()[0] == pytest.approx(6) and len(points) == 4
    for path in ("/World/ByRef/Geo", "/World/ByPayload/Geo"):
        targets, w, sky = weights_of(stage.GetPrimAtPath(path))
        assert targets == ["/World/Probes/P"]
        np.testing.assert_array_equal(w, 1)


def test_probe_exclusions_and_mesh_skips_are_reported(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)
    add_grid(stage, "/World/Guide", 4, 6, 3, 4, 6, 3)
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Guide")).CreatePurposeAttr("guide")
    add_grid(stage, "/World/Hidden", 4, 6, 3, 4, 6, 3)
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Hidden")).MakeInvisible()
    add_mesh(stage, "/World/Broken", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [3], [0, 1, 7])
    add_probe(stage, "/World/Probes/Good", (0, -5, 0), (10, 5, 10), importance=1)
    add_probe(stage, "/World/Probes/Flat", (0, 0, 0), (10, 0, 10), importance=9)
    add_probe(stage, "/World/Probes/Hidden", (0, -5, 0), (10, 5, 10), importance=9)
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Probes/Hidden")).MakeInvisible()
    add_probe(stage, "/World/Probes/Off", (0, -5, 0), (10, 5, 10), importance=9).SetActive(False)
    add_probe(stage, "/World/Probes/NegBlend", (0, -5, 0), (10, 5, 10), importance=9, blend=-1)
    report = bake_stage(stage)
    assert report.probes == ["/World/Probes/Good"]
    excluded = {n.path: n.reason for n in report.probes_excluded}
    assert set(excluded) == {"/World/Probes/Flat", "/World/Probes/NegBlend"}
    assert "(10, 0, 10)" in excluded["/World/Probes/Flat"]
    assert "blendDistance -1" in excluded["/World/Probes/NegBlend"]
    skipped = {n.path: n.reason for n in report.skipped}
    assert set(skipped) == {"/World/Guide", "/World/Hidden", "/World/Broken"}
    assert "guide" in skipped["/World/Guide"]
    assert "7" in skipped["/World/Broken"] and "3 points" in skipped["/World/Broken"]
    assert [p.path for p in report.baked] == ["/World/Floor"]
    assert weights_of(stage.GetPrimAtPath("/World/Floor"))[0] == ["/World/Probes/Good"]
    assert not stage.GetPrimAtPath("/World/Broken").HasAPI("ReflectionProbeBindingAPI")


def test_probe_scale_and_offset_through_parents(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_mesh(stage, "/World/Pt", [(9, 0, 0), (9.5, 0, 0), (9, 0, 0.5)], [3], [0, 1, 2])
    rig = UsdGeom.Xform.Define(stage, "/World/Rig")
    rig.AddTranslateOp().Set(Gf.Vec3d(2, 0, 0))
    rig.AddScaleOp().Set(Gf.Vec3f(2, 1, 1))
    probe = add_probe(stage, "/World/Rig/P", (-1, -1, -1), (1, 1, 1), blend=1)
    probe.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(4, 2, 2))
    probe.GetAttribute("reflectionProbe:boxOffset").Set(Gf.Vec3f(1, 0, 0))
    # probe translate (0,0,0) from add_probe centre; world: t = (2,0,0), s = (2,1,1):
    # centre = t + s⊙offset = (4, 0, 0), size = s⊙boxSize = (8, 2, 2) → x ∈ [0, 8]. The
    # mesh at x ≥ 9 lies outside: no candidate.
    report = bake_stage(stage)
    assert weights_of(stage.GetPrimAtPath("/World/Pt"))[0] == []
    probe.GetAttribute("reflectionProbe:boxOffset").Set(Gf.Vec3f(1.5, 0, 0))
    # centre x = 2 + 2 × 1.5 = 5 → x ∈ [1, 9]; the point (9, 0, 0) is on the face (a = 0),
    # (9.5, 0, 0) is outside, (9, 0, 0.5): d = min(0, ...) = 0.
    report = bake_stage(stage)
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Pt"))
    assert targets == ["/World/Rig/P"] and report.probes == ["/World/Rig/P"]
    np.testing.assert_array_equal(w[:, 0], [0, 0, 0])


def test_time_option_evaluates_animated_probes(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)
    probe = add_probe(stage, "/World/Probes/P", (0, -1, 0), (10, 1, 10), blend=0)
    op = UsdGeom.Xformable(probe).GetOrderedXformOps()[0]
    op.Set(Gf.Vec3d(5, 0, 5), 1)
    op.Set(Gf.Vec3d(50, 0, 5), 10)
    bake_stage(stage, BakeOptions(time=1))
    assert weights_of(stage.GetPrimAtPath("/World/Floor"))[0] == ["/World/Probes/P"]
    bake_stage(stage, BakeOptions(time=10))
    assert weights_of(stage.GetPrimAtPath("/World/Floor"))[0] == []
    bake_stage(stage)  # the earliest time is frame 1
    assert weights_of(stage.GetPrimAtPath("/World/Floor"))[0] == ["/World/Probes/P"]


def test_rebaking_replaces_the_previous_binding(one_probe):
    bake_stage(one_probe)
    bake_stage(one_probe, BakeOptions(rule="urp-forward-plus"))
    prim = one_probe.GetPrimAtPath("/World/Floor")
    spec = one_probe.GetRootLayer().GetPrimAtPath("/World/Floor")
    assert list(spec.GetInfo("apiSchemas").prependedItems) == ["ReflectionProbeBindingAPI"]
    assert prim.GetAttribute("reflectionProbe:rule").Get() == "urp-forward-plus"
    # Move the probe away: the weights a weaker bake left are removed, not left stale.
    UsdGeom.Xformable(one_probe.GetPrimAtPath("/World/Probes/P")).GetOrderedXformOps()[0].Set(
        Gf.Vec3d(100, 0, 0))
    bake_stage(one_probe)
    assert not prim.GetAttribute("primvars:reflectionProbe:weights").HasAuthoredValue()


def test_bake_writes_into_the_current_edit_target(one_probe, tmp_path):
    over = Sdf.Layer.CreateNew(str(tmp_path / "over.usda"))
    one_probe.GetRootLayer().subLayerPaths.insert(0, over.identifier)
    one_probe.SetEditTarget(Usd.EditTarget(over))
    before = one_probe.GetRootLayer().ExportToString()
    bake_stage(one_probe)
    assert one_probe.GetRootLayer().ExportToString() == before
    assert over.GetPrimAtPath("/World/Floor").HasInfo("apiSchemas")


def test_weaker_bake_is_blocked_when_no_probe_applies(one_probe, tmp_path):
    bake_stage(one_probe)  # the root layer now holds weights
    one_probe.Save()
    top = Sdf.Layer.CreateNew(str(tmp_path / "top.usda"))
    top.subLayerPaths.append("./scene.usda")
    top.Save()
    stage = Usd.Stage.Open(top)
    stage.GetPrimAtPath("/World/Probes/P").SetActive(False)
    bake_stage(stage)
    prim = stage.GetPrimAtPath("/World/Floor")
    assert prim.GetRelationship("reflectionProbe:probes").GetTargets() == []
    assert not prim.GetAttribute("primvars:reflectionProbe:weights").HasAuthoredValue()


@pytest.mark.parametrize("field,value,message", [
    ("rule", "unreal", "unknown rule 'unreal'; available: urp, urp-forward-plus, hdrp, godot, eevee, "
     "bevy"),
    ("rotation", "sideways", "unknown rotation mode 'sideways'; available: ignore, honor"),
    ("max_probes", 0, "max probes 0 must be at least 1"),
])
def test_bad_options_name_the_valid_values(one_probe, field, value, message):
    with pytest.raises(UsageError) as err:
        bake_stage(one_probe, BakeOptions(**{field: value}))
    assert str(err.value) == message


def test_frames_write_time_samples_and_the_union_of_probes(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor", 4, 6, 3, 4, 6, 3)
    add_grid(stage, "/World/Still", 4, 6, 3, 4, 6, 3, y=-50)
    moving = add_probe(stage, "/World/Probes/Moving", (0, -1, 0), (10, 1, 10), blend=0)
    op = UsdGeom.Xformable(moving).GetOrderedXformOps()[0]
    op.Set(Gf.Vec3d(5, 0, 5), 1)  # frame 1: the floor is strictly inside → 1
    op.Set(Gf.Vec3d(50, 0, 5), 3)  # frame 3: far away (linear in between: x = 27.5 at 2)
    add_probe(stage, "/World/Probes/Big", (-10, -10, -10), (20, 10, 20), importance=0, blend=0)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert report.frames == [1.0, 2.0, 3.0]
    floor = stage.GetPrimAtPath("/World/Floor")
    # Frame 1: Moving (importance 1) and Big (0) → Moving dominates: 1 and min(1, 1-1) = 0.
    # Frames 2, 3: only Big → 1. The union, in order of first use: Moving, Big.
    assert [str(t) for t in floor.GetRelationship("reflectionProbe:probes").GetTargets()] == [
        "/World/Probes/Moving", "/World/Probes/Big"]
    weights = floor.GetAttribute("primvars:reflectionProbe:weights")
    assert weights.GetTimeSamples() == [1.0, 2.0, 3.0]
    assert list(weights.Get(1)) == [1, 0] and list(weights.Get(2)) == [0, 1] == list(weights.Get(3))
    sky = floor.GetAttribute("primvars:reflectionProbe:skyWeight")
    assert sky.GetTimeSamples() == [] and list(sky.Get()) == [0]  # unchanged: a default
    still = stage.GetPrimAtPath("/World/Still")  # y = -50: outside both boxes at every frame
    assert still.GetRelationship("reflectionProbe:probes").GetTargets() == []
    assert still.GetAttribute("primvars:reflectionProbe:skyWeight").GetTimeSamples() == []


@pytest.mark.parametrize("text,frames", [("1:3", (1.0, 2.0, 3.0)), ("0:1:0.5", (0.0, 0.5, 1.0)),
                                         ("5:5", (5.0,)), ("1:4:2", (1.0, 3.0))])
def test_frame_ranges(text, frames):
    assert frame_range(text) == frames


@pytest.mark.parametrize("text,message", [
    ("1", "is not A:B or A:B:STEP"), ("a:b", "is not A:B or A:B:STEP"),
    ("3:1", "need A ≤ B and STEP > 0"), ("1:3:0", "need A ≤ B and STEP > 0"),
    ("0:1e9", "at most 10000 in one bake")])
def test_bad_frame_ranges(text, message):
    with pytest.raises(UsageError, match=message):
        frame_range(text)


def test_paths_limit_the_bake_to_those_items(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/A", 4, 6, 3, 4, 6, 3)
    add_grid(stage, "/World/B", 4, 6, 3, 4, 6, 3)
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10))
    report = bake_stage(stage, paths=["/World/B"])
    assert [p.path for p in report.baked] == ["/World/B"]
    assert not stage.GetPrimAtPath("/World/A").HasAPI("ReflectionProbeBindingAPI")


@pytest.mark.parametrize("points,reason", [
    ([(0, 0, 0), (float("nan"), 0, 0), (0, 0, 1)], "points[1] is not finite"),
    ([], "points is empty"),
])
def test_unreadable_points_skip_the_mesh_and_the_rest_bakes(tmp_path, points, reason):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Good", 4, 6, 3, 4, 6, 3)
    add_mesh(stage, "/World/Bad", points, [3] if points else [], [0, 1, 2] if points else [])
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10))
    report = bake_stage(stage)
    assert [p.path for p in report.baked] == ["/World/Good"]
    (note,) = report.skipped
    assert note.path == "/World/Bad" and note.reason.startswith(reason)


def test_frames_bake_a_prim_hidden_at_the_first_frame_but_shown_later(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Late", 4, 6, 3, 4, 6, 3)
    add_grid(stage, "/World/Never", 4, 6, 3, 4, 6, 3)
    vis = UsdGeom.Imageable(stage.GetPrimAtPath("/World/Late")).CreateVisibilityAttr()
    vis.Set(UsdGeom.Tokens.invisible, 1)
    vis.Set(UsdGeom.Tokens.inherited, 2)
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Never")).MakeInvisible()
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10))
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0)))
    assert [p.path for p in report.baked] == ["/World/Late"]
    assert [(n.path, n.reason) for n in report.skipped] == [("/World/Never",
                                                              "invisible at every bake time")]
    one = bake_stage(stage, BakeOptions(time=1.0))
    assert [n.path for n in one.skipped] == ["/World/Late", "/World/Never"]


def test_blend_shapes_move_the_points_the_bake_weighs(tmp_path):
    """A triangle whose point 0 a blend shape moves by (4, 0, 0) × weight; the weight goes
    0 → 1 over frames 1 → 3, so point 0 sits at x = 0, 2, 4. Probe [0,10] × [-5,5]²,
    blend 4: a = min(x, 10 - x, 5) / 4 → 0, 0.5, 1."""
    from pxr import UsdSkel

    stage = new_stage(tmp_path / "bs.usda")
    root = UsdSkel.Root.Define(stage, "/World/Root")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Root/Skel")
    skel.CreateJointsAttr(["j"])
    skel.CreateBindTransformsAttr([Gf.Matrix4d(1)])
    skel.CreateRestTransformsAttr([Gf.Matrix4d(1)])
    anim = UsdSkel.Animation.Define(stage, "/World/Root/Skel/Anim")
    anim.CreateJointsAttr(["j"])
    anim.CreateTranslationsAttr([Gf.Vec3f(0, 0, 0)])
    anim.CreateRotationsAttr([Gf.Quatf(1)])
    anim.CreateScalesAttr([Gf.Vec3h(1, 1, 1)])
    anim.CreateBlendShapesAttr(["a"])
    weights = anim.CreateBlendShapeWeightsAttr()
    weights.Set([0.0], 1)
    weights.Set([1.0], 3)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])
    mesh = add_mesh(stage, "/World/Root/Mesh", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [3], [0, 1, 2])
    shape = UsdSkel.BlendShape.Define(stage, "/World/Root/Mesh/a")
    shape.CreateOffsetsAttr([Gf.Vec3f(4, 0, 0)])
    shape.CreatePointIndicesAttr([0])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateBlendShapesAttr(["a"])
    binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set([0])
    binding.CreateJointWeightsPrimvar(True, 1).Set([1.0])
    add_probe(stage, "/World/Probes/P", (0, -5, -5), (10, 5, 5), blend=4)
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert [(p.path, p.kind) for p in report.baked] == [("/World/Root/Mesh", "skinnedMesh")]
    attr = stage.GetPrimAtPath("/World/Root/Mesh").GetAttribute("primvars:reflectionProbe:weights")
    assert [attr.Get(t)[0] for t in (1, 2, 3)] == [0.0, 0.5, 1.0]
