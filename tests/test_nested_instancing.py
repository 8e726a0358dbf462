"""Nested instancing (SPEC §5 v2): a PointInstancer inside a PointInstancer's prototype and
inside a native instance's prototype places each of its instances at inner × outer placement
for bounds, selection and the area-weighted mean. Expected values are derived by hand and the
placements are checked against UsdGeom.BBoxCache.

The triangle Tri: (0,0,0), (1,0,0), (0,0,1), area 0.5. A 90° turn about +Y maps x → (0,0,−1),
z → (1,0,0); 180° maps (x, y, z) → (−x, y, −z). An instance matrix is scale, then
orientation, then position (UsdGeom.PointInstancer).

/World/Outer (a PointInstancer at the origin) instances /World/Outer/Protos/Inner, which holds
the PointInstancer PI (translate (0,0,1)) with one instance of Tri: scale 2, 90° about Y,
position (2,0,0): Tri → (2,0,0), (2,0,−2), (4,0,0), +PI's (0,0,1) → (2,0,1), (2,0,−1), (4,0,1).
* Outer instance 0 at (10,0,0): (12,0,1), (12,0,−1), (14,0,1) → bounds x [12,14], z [−1,1].
* Outer instance 1: scale 0.5, 180°, (20,0,0): (19,0,−0.5), (19,0,0.5), (18,0,−0.5).

/World/Native (instanceable, scale 2 then translate (30,0,0)) references the class </Kit>:
PointInstancer Scatter with Tri at (0,0,0) (identity) and at (0,0,3) (scale 2, 90° about Y):
a: (0,0,0), (1,0,0), (0,0,1); b: (0,0,3), (0,0,1), (2,0,3); ×2 + (30,0,0):
a: (30,0,0), (32,0,0), (30,0,2) (area 2); b: (30,0,6), (30,0,2), (34,0,6) (area 8).
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom
from scenes import weights_of

from usdprobe.bake.run import bake_stage
from usdprobe.source.instances import PrototypeCache, instancer_placements, place

TRI = """
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 0, 1)]
        uniform token subdivisionScheme = "none"
"""

SCENE = f"""#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

class "Kit"
{{
    def PointInstancer "Scatter"
    {{
        rel prototypes = [</Kit/Scatter/Protos/Tri>]
        int[] protoIndices = [0, 0]
        point3f[] positions = [(0, 0, 0), (0, 0, 3)]
        quatf[] orientationsf = [(1, 0, 0, 0), (0.70710677, 0, 0.70710677, 0)]
        float3[] scales = [(1, 1, 1), (2, 2, 2)]
        def Scope "Protos"
        {{
            def Mesh "Tri"
            {{{TRI}            }}
        }}
    }}
}}

def Xform "World"
{{
    def PointInstancer "Outer"
    {{
        rel prototypes = [</World/Outer/Protos/Inner>]
        int[] protoIndices = [0, 0]
        point3f[] positions = [(10, 0, 0), (20, 0, 0)]
        quath[] orientations = [(1, 0, 0, 0), (0, 0, 1, 0)]
        float3[] scales = [(1, 1, 1), (0.5, 0.5, 0.5)]
        def Scope "Protos"
        {{
            def Xform "Inner"
            {{
                def PointInstancer "PI"
                {{
                    double3 xformOp:translate = (0, 0, 1)
                    uniform token[] xformOpOrder = ["xformOp:translate"]
                    rel prototypes = [</World/Outer/Protos/Inner/PI/Protos/Tri>]
                    int[] protoIndices = [0]
                    point3f[] positions = [(2, 0, 0)]
                    quatf[] orientationsf = [(0.70710677, 0, 0.70710677, 0)]
                    float3[] scales = [(2, 2, 2)]
                    def Scope "Protos"
                    {{
                        def Mesh "Tri"
                        {{{TRI}                        }}
                    }}
                }}
            }}
        }}
    }}

    def Xform "Native" (
        instanceable = true
        references = </Kit>
    )
    {{
        double3 xformOp:translate = (30, 0, 0)
        float3 xformOp:scale = (2, 2, 2)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }}

    def Xform "Probes"
    {{
        def Xform "Q" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {{
            float3 reflectionProbe:boxSize = (4, 8, 8)
            float reflectionProbe:blendDistance = 2
            double3 xformOp:translate = (14, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }}
        def Xform "R" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {{
            float3 reflectionProbe:boxSize = (3.5, 2, 2)
            float reflectionProbe:blendDistance = 0.5
            double3 xformOp:translate = (20.25, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }}
        def Xform "S" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {{
            float3 reflectionProbe:boxSize = (4, 2, 4)
            float reflectionProbe:blendDistance = 1
            double3 xformOp:translate = (31, 0, 1)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }}
    }}
}}
"""

TOL = {"rtol": 0, "atol": 2e-6}
INSTANCE_0 = [(12, 0, 1), (12, 0, -1), (14, 0, 1)]
INSTANCE_1 = [(19, 0, -0.5), (19, 0, 0.5), (18, 0, -0.5)]
NATIVE = [(30, 0, 0), (32, 0, 0), (30, 0, 2), (30, 0, 6), (30, 0, 2), (34, 0, 6)]


@pytest.fixture
def stage(tmp_path):
    (tmp_path / "nested.usda").write_text(SCENE)
    return Usd.Stage.Open(str(tmp_path / "nested.usda"))


def _surfaces_of_outer(stage):
    code = Usd.TimeCode.Default()
    prototypes = PrototypeCache(code)
    prim = stage.GetPrimAtPath("/World/Outer")
    matrices, indices, shown, parts = instancer_placements(prim, code, UsdGeom.XformCache(code),
                                                           prototypes)
    return [place(parts[indices[i]], f"/World/Outer[{i}]", m) for i, m in enumerate(matrices)]


def test_two_levels_of_point_instancers_place_inner_times_outer(stage):
    first, second = _surfaces_of_outer(stage)
    np.testing.assert_allclose(first.points, INSTANCE_0, **TOL)
    np.testing.assert_allclose(second.points, INSTANCE_1, **TOL)


def test_placements_agree_with_usd_bounds(stage):
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    instancer = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Outer"))
    for surface, i in zip(_surfaces_of_outer(stage), (0, 1), strict=True):
        (box,) = cache.ComputePointInstanceWorldBounds(instancer, [i])
        r = box.ComputeAlignedRange()
        np.testing.assert_allclose(surface.lo, r.GetMin(), **TOL)
        np.testing.assert_allclose(surface.hi, r.GetMax(), **TOL)
    native = cache.ComputeWorldBound(stage.GetPrimAtPath("/World/Native")).ComputeAlignedRange()
    np.testing.assert_allclose(native.GetMin(), [30, 0, 0], **TOL)
    np.testing.assert_allclose(native.GetMax(), [34, 0, 6], **TOL)


def test_native_instance_holding_a_point_instancer(stage):
    code = Usd.TimeCode.Default()
    prim = stage.GetPrimAtPath("/World/Native")
    matrix = np.array(UsdGeom.XformCache(code).GetLocalToWorldTransform(prim))
    surface = place(PrototypeCache(code).parts(prim), "/World/Native", matrix)
    np.testing.assert_allclose(surface.points, NATIVE, **TOL)


def test_bake_weighs_each_outer_instance_over_all_it_contains(stage):
    bake_stage(stage)
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Outer"))
    # Instance 0 meets only Q ([12,16]×[−4,4]²): a = 0, 0 on the face x = 12 and
    # (14,0,1): d = min(2, 2, 4, 4, 5, 3) = 2 → 2/2 = 1; w = (0,0,1), sky = (1,1,0); one
    # triangle: w = 1/3, sky 2/3. Instance 1 meets only R ([18.5,22]×[−1,1]²): (18,0,−0.5)
    # outside → 0, the two at x = 19: d = min(0.5, 1, 0.5) = 0.5 → 1; w = 2/3, sky = 1/3.
    assert targets == ["/World/Probes/Q", "/World/Probes/R"]
    np.testing.assert_allclose(w, [[1 / 3, 0], [0, 2 / 3]], **TOL)
    np.testing.assert_allclose(sky, [2 / 3, 1 / 3], **TOL)


def test_bake_native_instance_area_weighted_over_the_nested_instances(stage):
    bake_stage(stage)
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Native"))
    # S: [29,33]×[−1,1]×[−1,3], bd 1. Tri a: every corner d = 1 → 1 (corner mean 1, sky 0);
    # Tri b: only (30,0,2) inside (d = 1 → 1), z = 6 outside → corner mean 1/3, sky 2/3.
    # Areas 2 and 8: w = (2·1 + 8·1/3)/10 = 7/15, sky = (8·2/3)/10 = 8/15.
    assert targets == ["/World/Probes/S"]
    np.testing.assert_allclose(w, [[7 / 15]], **TOL)
    np.testing.assert_allclose(sky, [8 / 15], **TOL)


def test_invisible_nested_instances_take_no_part(stage):
    # Hide Scatter's instance b (invisibleIds): only Tri a remains → w = 1, sky 0.
    inner = UsdGeom.PointInstancer(stage.GetPrimAtPath("/Kit/Scatter"))
    inner.CreateIdsAttr().Set([0, 1])
    inner.CreateInvisibleIdsAttr().Set([1])
    bake_stage(stage)
    _, w, sky = weights_of(stage.GetPrimAtPath("/World/Native"))
    np.testing.assert_allclose(w, [[1]], **TOL)
    np.testing.assert_allclose(sky, [0], **TOL)


def test_nested_prototypes_are_not_read_twice(stage):
    # The inner prototype Tri sits under the inner PointInstancer: read through it only.
    code = Usd.TimeCode.Default()
    parts = PrototypeCache(code).parts(stage.GetPrimAtPath("/World/Outer/Protos/Inner"))
    assert len(parts) == 1
    m = parts[0].to_root
    np.testing.assert_allclose(np.array([0, 0, 1, 1.0]) @ m, [4, 0, 1, 1], **TOL)
    assert Gf.Matrix4d(m.tolist()).ExtractTranslation() == pytest.approx(Gf.Vec3d(2, 0, 1))


def test_a_prototype_that_is_itself_a_point_instancer(tmp_path):
    # /World/Outer2 instances /World/Outer2/Protos/PI directly (the prototype is the inner
    # instancer): PI's own translate (0,0,1) is the prototype's xform, its one instance is
    # Tri scaled 2, turned 90° about Y, at (2,0,0) → (2,0,1), (2,0,−1), (4,0,1) as for Inner;
    # Outer2's one instance at (50,0,0) → (52,0,1), (52,0,−1), (54,0,1).
    text = SCENE.replace('def Xform "Probes"', '''def PointInstancer "Outer2"
    {
        rel prototypes = [</World/Outer2/Protos/PI>]
        int[] protoIndices = [0]
        point3f[] positions = [(50, 0, 0)]
        def Scope "Protos"
        {
            def PointInstancer "PI"
            {
                double3 xformOp:translate = (0, 0, 1)
                uniform token[] xformOpOrder = ["xformOp:translate"]
                rel prototypes = [</World/Outer2/Protos/PI/Protos/Tri>]
                int[] protoIndices = [0]
                point3f[] positions = [(2, 0, 0)]
                quatf[] orientationsf = [(0.70710677, 0, 0.70710677, 0)]
                float3[] scales = [(2, 2, 2)]
                def Scope "Protos"
                {
                    def Mesh "Tri"
                    {''' + TRI + '''                    }
                }
            }
        }
    }

    def Xform "Probes"''')
    (tmp_path / "nested2.usda").write_text(text)
    stage = Usd.Stage.Open(str(tmp_path / "nested2.usda"))
    code = Usd.TimeCode.Default()
    prim = stage.GetPrimAtPath("/World/Outer2")
    matrices, indices, _, parts = instancer_placements(prim, code, UsdGeom.XformCache(code),
                                                       PrototypeCache(code))
    surface = place(parts[indices[0]], "/World/Outer2[0]", matrices[0])
    np.testing.assert_allclose(surface.points, [(52, 0, 1), (52, 0, -1), (54, 0, 1)], **TOL)
    cache = UsdGeom.BBoxCache(code, [UsdGeom.Tokens.default_])
    (box,) = cache.ComputePointInstanceWorldBounds(UsdGeom.PointInstancer(prim), [0])
    r = box.ComputeAlignedRange()
    np.testing.assert_allclose(surface.lo, r.GetMin(), **TOL)
    np.testing.assert_allclose(surface.hi, r.GetMax(), **TOL)
