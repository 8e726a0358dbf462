"""Native instances and PointInstancers: per-instance bindings from area-weighted means.

The asset is one quad with corners (1,0,1), (2,0,1), (1,0,2), (2,0,2), fan-triangulated
as (0,1,3) and (0,3,2), each of area 1/2. The probe P spans [0,10] × [-5,5] × [0,10] with
blend 4, so a = min(x, 10-x, z, 10-z, 5) / 4:
* quad at the origin: a = 1/4, 1/4, 1/4, 1/2 → triangle means 1/3 and 1/3 → weight 1/3,
  sky 1 - a → 2/3;
* quad moved by (4,0,0): x ∈ {5, 6}: a = 1/4, 1/4, 1/2, 1/2 → means 1/3 and 5/12 →
  weight 3/8, sky 5/8.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES
from pxr import Gf, Usd, UsdGeom
from scenes import add_grid, add_probe, new_stage, weights_of

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.core.area import area_weighted_mean
from usdprobe.errors import UsageError
from usdprobe.source.instances import PrototypeCache


def test_area_weighted_mean_by_hand():
    points = np.array([[0, 0, 0], [2, 0, 0], [0, 0, 2], [4, 0, 0], [4, 0, 1]], float)
    # Triangle A (0,1,2) has area 2; triangle B (1,3,4) has area 1/2 × 2 × 1 = 1.
    triangles = np.array([[0, 1, 2], [1, 3, 4]])
    values = np.array([[0.0], [0.3], [0.6], [0.9], [0.9]])
    # A's corner mean 0.3, B's (0.3 + 0.9 + 0.9) / 3 = 0.7 → (2 × 0.3 + 1 × 0.7) / 3 = 13/30.
    np.testing.assert_allclose(area_weighted_mean(values, points, triangles), [13 / 30])
    # No area: the plain mean of the points.
    np.testing.assert_allclose(area_weighted_mean(values, points, np.zeros((0, 3), int)), [0.54])


def _asset(tmp_path):
    asset = new_stage(tmp_path / "quad.usda")
    add_grid(asset, "/World/Geo", 1, 2, 2, 1, 2, 2)
    asset.Save()


def _instance(stage, path, x):
    prim = stage.DefinePrim(path)
    prim.GetReferences().AddReference("./quad.usda")
    prim.SetInstanceable(True)
    UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
    return prim


@pytest.fixture
def instanced(tmp_path):
    _asset(tmp_path)
    stage = new_stage(tmp_path / "shot.usda")
    _instance(stage, "/World/A", 0)
    _instance(stage, "/World/B", 4)
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10), blend=4)
    stage.Save()
    return stage


def test_native_instances_get_constant_per_instance_weights(instanced):
    report = bake_stage(instanced)
    assert {(p.path, p.kind) for p in report.baked} == {("/World/A", "instance"),
                                                         ("/World/B", "instance")}
    for path, weight in (("/World/A", 1 / 3), ("/World/B", 3 / 8)):
        prim = instanced.GetPrimAtPath(path)
        assert prim.IsInstance()  # instancing untouched
        rel = prim.GetRelationship("reflectionProbe:probes")
        assert [str(t) for t in rel.GetTargets()] == ["/World/Probes/P"]
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("reflectionProbe:weights")
        assert pv.GetInterpolation() == "constant"
        np.testing.assert_allclose(pv.Get(), [weight], rtol=1e-6)
        sky = UsdGeom.PrimvarsAPI(prim).GetPrimvar("reflectionProbe:skyWeight").Get()
        np.testing.assert_allclose(sky, [1 - weight], rtol=1e-6)
        # The constant primvar reaches the prototype's mesh by inheritance.
        mesh = instanced.GetPrimAtPath(f"{path}/Geo")
        assert mesh.IsInstanceProxy()
        found = UsdGeom.PrimvarsAPI(mesh).FindPrimvarWithInheritance("reflectionProbe:weights")
        np.testing.assert_allclose(found.Get(), [weight], rtol=1e-6)
    layer = instanced.GetEditTarget().GetLayer()
    assert layer.GetPrimAtPath("/World/A/Geo") is None  # never authored below an instance


def test_prototypes_are_read_once(instanced):
    cache = PrototypeCache(Usd.TimeCode.EarliestTime())
    a, b = (instanced.GetPrimAtPath(p) for p in ("/World/A", "/World/B"))
    assert cache.parts(a) is cache.parts(b)
    assert len(cache.parts(a)) == 1 and len(cache.parts(a)[0].points) == 4


def test_uninstance_bakes_per_point(instanced):
    report = bake_stage(instanced, BakeOptions(instancing="uninstance"))
    assert {(p.path, p.kind) for p in report.baked} == {("/World/A/Geo", "mesh"),
                                                         ("/World/B/Geo", "mesh")}
    assert not instanced.GetPrimAtPath("/World/A").IsInstance()
    targets, w, sky = weights_of(instanced.GetPrimAtPath("/World/A/Geo"))
    np.testing.assert_allclose(w[:, 0], [0.25, 0.25, 0.25, 0.5])
    targets, w, sky = weights_of(instanced.GetPrimAtPath("/World/B/Geo"))
    np.testing.assert_allclose(w[:, 0], [0.25, 0.25, 0.5, 0.5])


def test_unknown_instancing_mode(instanced):
    with pytest.raises(UsageError, match="unknown instancing mode 'none'; available: "
                                         "per-instance, uninstance"):
        bake_stage(instanced, BakeOptions(instancing="none"))


@pytest.mark.parametrize("nested", [False, True])
def test_point_instancer_gets_one_tuple_per_instance(tmp_path, nested):
    _asset(tmp_path)
    stage = new_stage(tmp_path / "shot.usda")
    pi = UsdGeom.PointInstancer.Define(stage, "/World/PI")
    if nested:  # the prototype is itself a native instance (as in the teapot scene)
        _instance(stage, "/World/PI/Prototypes/Quad", 0)
    else:
        add_grid(stage, "/World/PI/Prototypes/Quad", 1, 2, 2, 1, 2, 2)
    pi.CreatePrototypesRel().SetTargets(["/World/PI/Prototypes/Quad"])
    pi.CreateProtoIndicesAttr([0, 0, 0, 0])
    pi.CreatePositionsAttr([Gf.Vec3f(0, 0, 0), Gf.Vec3f(4, 0, 0), Gf.Vec3f(50, 0, 0),
                            Gf.Vec3f(4, 0, 0)])
    pi.CreateInvisibleIdsAttr([3])
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10), blend=4)
    # Q: hard-edged box around the third instance (x ∈ [51, 52]): a = 1 there.
    add_probe(stage, "/World/Probes/Q", (45, -5, -5), (55, 5, 5), blend=0)
    report = bake_stage(stage)
    assert [(p.path, p.kind, p.points) for p in report.baked] == [("/World/PI", "pointInstancer", 4)]
    prim = stage.GetPrimAtPath("/World/PI")
    targets = [str(t) for t in prim.GetRelationship("reflectionProbe:probes").GetTargets()]
    assert targets == ["/World/Probes/P", "/World/Probes/Q"]  # union, in order of first use
    api = UsdGeom.PrimvarsAPI(prim)
    weights = api.GetPrimvar("reflectionProbe:weights")
    assert weights.GetInterpolation() == "vertex" and weights.GetElementSize() == 2
    np.testing.assert_allclose(np.array(weights.Get()).reshape(4, 2),
                               [[1 / 3, 0], [3 / 8, 0], [0, 1], [0, 0]], rtol=1e-6)
    np.testing.assert_allclose(api.GetPrimvar("reflectionProbe:skyWeight").Get(),
                               [2 / 3, 5 / 8, 0, 1], rtol=1e-6)
    # The prototype is not baked as itself.
    proto = stage.GetPrimAtPath("/World/PI/Prototypes/Quad")
    assert not proto.HasAPI("ReflectionProbeBindingAPI")


def test_placed_instances_are_placed_on_use_and_bound_exactly():
    # A PointInstancer's instances are placed when asked for, not held (a million would be
    # ~1 GB). A unit cube part [−0.5, 0.5]³ (corners only) moved by to_root (+1 in z), three
    # instances translated by (0,0,0), (10,0,0), (0,5,0), the last hidden: instance 0 spans
    # [−0.5, 0.5]×[−0.5, 0.5]×[0.5, 1.5], instance 1 the same 10 further in x, so the bounds
    # are (−0.5, −0.5, 0.5) – (10.5, 0.5, 1.5); the hidden one (y up to 5.5) is left out.
    from usdprobe.source.instances import PlacedInstances, PrototypePart, place

    corners = np.array([(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    to_root = np.eye(4)
    to_root[3, 2] = 1.0
    part = PrototypePart(corners, np.array([[0, 1, 2], [1, 3, 2]]), to_root)
    matrices = np.tile(np.eye(4), (3, 1, 1))
    matrices[1, 3, 0], matrices[2, 3, 1] = 10.0, 5.0
    placed = PlacedInstances("/Scatter", matrices, np.array([0, 0, 0]),
                             np.array([True, True, False]), [(part,)])
    assert len(placed) == 3 and placed[2] is None and placed[-1] is None
    first = placed[0]
    assert first.path == "/Scatter[0]"
    assert np.array_equal(first.lo, [-0.5, -0.5, 0.5]) and np.array_equal(first.hi, [0.5, 0.5, 1.5])
    assert np.array_equal(placed[1].lo, [9.5, -0.5, 0.5])
    lo, hi = placed.bounds()
    assert np.array_equal(lo, [-0.5, -0.5, 0.5]) and np.array_equal(hi, [10.5, 0.5, 1.5])
    assert [s is None for s in placed] == [False, False, True]
    assert [s.path for s in placed[:2]] == ["/Scatter[0]", "/Scatter[1]"]
    with pytest.raises(IndexError):
        placed[3]
    # Many instances under rotations and scales: the blocked bounds are the union of each
    # instance's own `place` bounds, bit for bit.
    rng = np.random.default_rng(4)
    many = np.zeros((5000, 4, 4))
    many[:, :3, :3] = rng.normal(size=(5000, 3, 3))
    many[:, 3, :3] = rng.normal(size=(5000, 3)) * 100
    many[:, 3, 3] = 1
    points = rng.normal(size=(37, 3)).astype(np.float32)
    rotated = PrototypePart(points, np.array([[0, 1, 2]]), np.eye(4))
    shown = rng.random(5000) < 0.9
    placed = PlacedInstances("/S", many, np.zeros(5000, np.int64), shown, [(rotated, part)])
    each = [place((rotated, part), "/S", m) for m, s in zip(many, shown, strict=True) if s]
    lo, hi = placed.bounds()
    assert np.array_equal(lo, np.min([s.lo for s in each], axis=0))
    assert np.array_equal(hi, np.max([s.hi for s in each], axis=0))


def test_one_tuple_per_surface_is_the_mean_in_the_union_of_first_use():
    """`weigh._weigh_means` (a PointInstancer's instances, an instance root's meshes) keeps
    the tuples in flat arrays: each row is its surface's area-weighted mean of the rule's
    weights and sky, in the union of the surfaces' probes in order of first use (0 where a
    surface does not bind a probe); a surface not drawn (None) is sky only."""
    from usdprobe.bake.plan import plan_bake
    from usdprobe.bake.weigh import _weigh_means
    from usdprobe.source.items import read_item

    stage = Usd.Stage.Open(str(SAMPLES / "room.usda"))
    plan = plan_bake(stage, BakeOptions())
    frame = plan.frames[0]
    meshes = [read_item(item, frame).surfaces[0] for item in plan.items if item.kind.per_point]
    surfaces = [meshes[2], None, *meshes, None, meshes[0]]
    got = _weigh_means(plan, surfaces, frame.probes)
    union: list[str] = []
    want_rows = []
    for surface in surfaces:
        if surface is None:
            want_rows.append(({}, 1.0))
            continue
        selection = plan.rule.select(surface, frame.probes, None)
        mean = area_weighted_mean(np.column_stack([selection.weights, selection.sky]),
                                  surface.points, surface.triangles)
        paths = [frame.probes.volumes[j].path for j in selection.chosen]
        union += [p for p in paths if p not in union]
        want_rows.append((dict(zip(paths, mean[:-1], strict=True)), mean[-1]))
    assert got.probes == tuple(union) and len(union) > 1
    assert got.weights.shape == (len(surfaces), len(union))
    for row, (weights, sky) in enumerate(want_rows):
        assert got.sky[row] == sky
        for slot, probe in enumerate(union):
            assert got.weights[row, slot] == weights.get(probe, 0.0)
