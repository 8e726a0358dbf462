"""Meshes driven only by blend shapes (SPEC §5 v2): a Skeleton without joints that drives only
blend shapes is valid UsdSkel; its meshes get the blend shapes and no skinning step, keeping
their own transform (what UsdSkelBakeSkinning writes, checked here too).

The scene: SkelRoot at (0,1,0); its Skeleton at (100,0,0) (ignored: nothing is skinned); the
Mesh at (5,0,0) with rest points (0,0,0), (1,0,0), (0,0,1) and a blend shape moving point 0 by
(4,0,0) × weight, the weight 0 → 1 over frames 1 → 3. World points at frame t:
(5 + 4w, 1, 0), (6, 1, 0), (5, 1, 1) with w = 0, 0.5, 1 → point 0 at x = 5, 7, 9.
Probe [5,15]×[−4,6]×[−5,5], blend 4: a = min(x − 5, 15 − x, 5, 5, z + 5, 5 − z) / 4, so
point 0 → 0, 0.5, 1; point 1 (x = 6) → 0.25; point 2 (x = 5) → 0.
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Y"
    metersPerUnit = 1
    startTimeCode = 1
    endTimeCode = 3
)
def Xform "World"
{
    def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        rel skel:skeleton = </World/Root/Skel>
        double3 xformOp:translate = (0, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]

        def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
        {
            rel skel:animationSource = </World/Root/Skel/Anim>
            JOINTS
            double3 xformOp:translate = (100, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
            def SkelAnimation "Anim"
            {
                uniform token[] blendShapes = ["a"]
                float[] blendShapeWeights.timeSamples = {1: [0], 3: [1]}
            }
        }

        def Mesh "Mesh" (prepend apiSchemas = ["SkelBindingAPI"])
        {
            int[] faceVertexCounts = [3]
            int[] faceVertexIndices = [0, 1, 2]
            point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 0, 1)]
            uniform token subdivisionScheme = "none"
            uniform token[] skel:blendShapes = ["a"]
            rel skel:blendShapeTargets = </World/Root/Mesh/a>
            double3 xformOp:translate = (5, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
            def BlendShape "a"
            {
                uniform vector3f[] offsets = [(4, 0, 0)]
                uniform int[] pointIndices = [0]
            }
        }
    }

    def Xform "Probe" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float3 reflectionProbe:boxSize = (10, 10, 10)
        float reflectionProbe:blendDistance = 4
        double3 xformOp:translate = (10, 1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"""

# A Skeleton with one joint that does not influence the mesh (no jointIndices): the same.
ONE_JOINT = ('uniform token[] joints = ["j"]\n'
             "            uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]\n"
             "            uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]")


@pytest.fixture(params=["jointless", "one uninfluencing joint"])
def stage(tmp_path, request):
    text = SCENE.replace("JOINTS", "" if request.param == "jointless" else ONE_JOINT)
    (tmp_path / "bs.usda").write_text(text)
    return Usd.Stage.Open(str(tmp_path / "bs.usda"))


def test_blend_shapes_without_skinning_are_baked(stage):
    report = bake_stage(stage, BakeOptions(frames=(1.0, 2.0, 3.0)))
    assert [(p.path, p.kind) for p in report.baked] == [("/World/Root/Mesh", "skinnedMesh")]
    assert report.skipped == []
    attr = stage.GetPrimAtPath("/World/Root/Mesh").GetAttribute("primvars:reflectionProbe:weights")
    expected = {1: [0, 0.25, 0], 2: [0.5, 0.25, 0], 3: [1, 0.25, 0]}
    for t, want in expected.items():
        np.testing.assert_allclose(np.array(attr.Get(t)), want, rtol=0, atol=1e-7)


def test_points_match_usdskel_bake_skinning(stage):
    from usdprobe.source.meshes import read_surface
    from usdprobe.source.walk import renderable_prims

    code = Usd.TimeCode(2)
    (item,), _ = renderable_prims(stage, code)
    ours = read_surface(item.prim, code, UsdGeom.XformCache(code), item.skin).points
    np.testing.assert_allclose(ours, [(7, 1, 0), (6, 1, 0), (5, 1, 1)], rtol=0, atol=1e-6)
    stage.SetEditTarget(stage.GetSessionLayer())
    assert UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(1, 3))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Root/Mesh"))
    m = np.array(mesh.ComputeLocalToWorldTransform(code))
    theirs = np.array(mesh.GetPointsAttr().Get(code), float) @ m[:3, :3] + m[3, :3]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
