"""Bake opinions through internal references (SPEC §2, §5, §7 v2): the output layer sits in the
root layer stack, so what it writes on /World/Source/Geo also composes into every prim that
references </World/Source>. Every binding property is authored on every baked prim, and a
native instance whose prototype would carry the source's binding is uninstanced.

The scene (hand-derived values):
* /World/Source/Geo: points (1,0,1), (2,0,1), (1,0,2). Probe A: centre (1.5,0,1.5), size 4,
  bd 0.5 → [−0.5,3.5]×[−2,2]×[−0.5,3.5], volume 64, |diag|² 48; probe B: size 3, bd 0.25 →
  [0,3]×[−1.5,1.5]×[0,3], volume 27, |diag|² 27. Both importance 1: B (smaller) is slot 0.
  Every point is ≥ 1 from B's faces (a_B = 1) and ≥ 1.5 from A's (a_A = 1); B dominates
  (27 − 48 < −1e-4): w_B = 1, w_A = min(1, 1 − 1) = 0; T = 1 → sky 0. Binding [B, A] = (1, 0).
* /World/Copy references it, translated (22,0,0): points (23,0,1), (24,0,1), (23,0,2) meet only
  probe C (centre (25,0,1.5), size 10, bd 1 → [20,30]×[−5,5]×[−3.5,6.5]): d ≥ 1 → a_C = 1 →
  binding [C] = (1), sky 0, and its elementSize must be 1, not the source's 2.
* /World/Instanced (instanceable) references it, translated (40,0,0): x ∈ [41,42] is outside
  every probe → sky only (sky 1, no weights).
* /World/Clean (instanceable) references the class </Proto>, which is not baked itself:
  translated (25,0,0) its mesh (26,0,1), (27,0,1), (26,0,2) is ≥ 1 inside C → constant (1) on
  the instance root, and it stays instanced.
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd
from scenes import weights_of

from usdprobe.bake.executors import executor_for
from usdprobe.bake.options import BakeOptions, RunOptions
from usdprobe.bake.run import bake_stage
from usdprobe.validation.facts import CheckOptions
from usdprobe.validation.files import validate_stage

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

class "Proto"
{
    def Mesh "Geo"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]
        uniform token subdivisionScheme = "none"
    }
}

def Xform "World"
{
    def Xform "Source"
    {
        def Mesh "Geo"
        {
            int[] faceVertexCounts = [3]
            int[] faceVertexIndices = [0, 1, 2]
            point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]
            uniform token subdivisionScheme = "none"
        }
    }

    def Xform "Copy" (
        references = </World/Source>
    )
    {
        double3 xformOp:translate = (22, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Xform "Instanced" (
        instanceable = true
        references = </World/Source>
    )
    {
        double3 xformOp:translate = (40, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Xform "Clean" (
        instanceable = true
        references = </Proto>
    )
    {
        double3 xformOp:translate = (25, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Xform "Probes"
    {
        def Xform "A" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {
            float3 reflectionProbe:boxSize = (4, 4, 4)
            float reflectionProbe:blendDistance = 0.5
            double3 xformOp:translate = (1.5, 0, 1.5)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }
        def Xform "B" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {
            float3 reflectionProbe:boxSize = (3, 3, 3)
            float reflectionProbe:blendDistance = 0.25
            double3 xformOp:translate = (1.5, 0, 1.5)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }
        def Xform "C" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {
            float3 reflectionProbe:boxSize = (10, 10, 10)
            float reflectionProbe:blendDistance = 1
            double3 xformOp:translate = (25, 0, 1.5)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }
    }
}
"""

# What a v1 bake wrote over SCENE: elementSize left out when 1, no uninstancing, a constant
# binding on the instance root that the prototype's (the source's) binding overrides.
V1_OUTPUT = """#usda 1.0
(
    subLayers = [@./scene.usda@]
)

over "World"
{
    over "Source"
    {
        over "Geo" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
        {
            float[] primvars:reflectionProbe:skyWeight = [0] (interpolation = "constant")
            float[] primvars:reflectionProbe:weights = [1, 0] (
                elementSize = 2
                interpolation = "constant"
            )
            rel reflectionProbe:probes = [</World/Probes/B>, </World/Probes/A>]
            uniform token reflectionProbe:rule = "urp"
        }
    }
    over "Copy"
    {
        over "Geo" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
        {
            float[] primvars:reflectionProbe:skyWeight = [0] (interpolation = "constant")
            float[] primvars:reflectionProbe:weights = [1] (interpolation = "constant")
            rel reflectionProbe:probes = [</World/Probes/C>]
            uniform token reflectionProbe:rule = "urp"
        }
    }
    over "Instanced" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
    {
        float[] primvars:reflectionProbe:skyWeight = [1] (interpolation = "constant")
        rel reflectionProbe:probes = None
        uniform token reflectionProbe:rule = "urp"
    }
    over "Clean" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
    {
        float[] primvars:reflectionProbe:skyWeight = [0] (interpolation = "constant")
        float[] primvars:reflectionProbe:weights = [1] (interpolation = "constant")
        rel reflectionProbe:probes = [</World/Probes/C>]
        uniform token reflectionProbe:rule = "urp"
    }
}
"""


def _scene(tmp_path) -> Usd.Stage:
    (tmp_path / "scene.usda").write_text(SCENE)
    layer = Sdf.Layer.CreateNew(str(tmp_path / "out.usda"))
    layer.subLayerPaths.append("./scene.usda")
    layer.Save()
    return Usd.Stage.Open(layer)


def _weights_attr(stage, path):
    return stage.GetPrimAtPath(path).GetAttribute("primvars:reflectionProbe:weights")


def test_source_and_copy_each_get_their_own_complete_binding(tmp_path):
    stage = _scene(tmp_path)
    bake_stage(stage)
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Source/Geo"))
    assert targets == ["/World/Probes/B", "/World/Probes/A"]
    np.testing.assert_array_equal(w, [[1, 0]] * 3)
    np.testing.assert_array_equal(sky, [0, 0, 0])
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Copy/Geo"))
    assert targets == ["/World/Probes/C"]
    np.testing.assert_array_equal(w, [[1]] * 3)
    np.testing.assert_array_equal(sky, [0, 0, 0])
    # elementSize authored 1 on the copy: the source's 2 does not reach it.
    assert _weights_attr(stage, "/World/Copy/Geo").GetMetadata("elementSize") == 1
    spec = stage.GetRootLayer().GetAttributeAtPath("/World/Copy/Geo.primvars:reflectionProbe:weights")
    assert spec.GetInfo("elementSize") == 1


def test_instance_of_a_baked_source_is_uninstanced_with_a_note(tmp_path):
    stage = _scene(tmp_path)
    report = bake_stage(stage)
    assert not stage.GetPrimAtPath("/World/Instanced").IsInstance()
    (note,) = [n for n in report.notes if n.startswith("/World/Instanced:")]
    assert "uninstanced" in note and "/World/Source/Geo" in note
    # Sky only, and the source's weights are blocked rather than inherited.
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Instanced/Geo"))
    assert targets == [] and w.shape == (3, 0)
    np.testing.assert_array_equal(sky, [1, 1, 1])
    attr = _weights_attr(stage, "/World/Instanced/Geo")
    assert attr.Get() is None and attr.GetResolveInfo().ValueIsBlocked()
    baked = {p.path: p.kind for p in report.baked}
    assert baked["/World/Instanced/Geo"] == "mesh" and "/World/Instanced" not in baked


def test_an_instance_of_an_unbaked_class_stays_instanced(tmp_path):
    stage = _scene(tmp_path)
    report = bake_stage(stage)
    assert stage.GetPrimAtPath("/World/Clean").IsInstance()
    assert not any(n.startswith("/World/Clean") for n in report.notes)
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Clean"))
    assert targets == ["/World/Probes/C"]
    np.testing.assert_array_equal(w, [[1]])
    np.testing.assert_array_equal(sky, [0])


def test_a_sky_only_prim_blocks_every_value_it_must_not_have(tmp_path):
    stage = _scene(tmp_path)
    bake_stage(stage)
    layer = stage.GetRootLayer()
    for name in ("weights", "weightsTexture"):
        spec = layer.GetAttributeAtPath(f"/World/Instanced/Geo.primvars:reflectionProbe:{name}")
        assert spec.default == Sdf.ValueBlock()


def test_parallel_bake_uninstances_the_same_way(tmp_path):
    stage = _scene(tmp_path)
    stage.GetRootLayer().Save()
    report = bake_stage(stage, BakeOptions(), executor=executor_for(RunOptions(jobs=2)))
    assert not stage.GetPrimAtPath("/World/Instanced").IsInstance()
    assert weights_of(stage.GetPrimAtPath("/World/Instanced/Geo"))[0] == []
    assert any(n.startswith("/World/Instanced:") for n in report.notes)


def test_validate_reports_a_v1_bake_shadowed_through_the_reference(tmp_path):
    (tmp_path / "scene.usda").write_text(SCENE)
    (tmp_path / "v1.usda").write_text(V1_OUTPUT)
    stage = Usd.Stage.Open(str(tmp_path / "v1.usda"))
    assert stage.GetPrimAtPath("/World/Instanced").IsInstance()
    findings, _ = validate_stage(stage, "v1.usda", CheckOptions(check_bake=True))
    found = {(f.code, f.path) for f in findings if f.code in ("RP012", "RP013")}
    assert found == {
        # The copy inherits elementSize 2 for its one target.
        ("RP012", "/World/Copy/Geo.primvars:reflectionProbe:weights"),
        # The prototype mesh shows the source's binding over the instance root's sky.
        ("RP012", "/World/Instanced/Geo"),
        # A fresh bake binds nothing there (sky only): the stored [B, A] is stale.
        ("RP013", "/World/Instanced/Geo"),
    }
    (shadow,) = [f for f in findings if (f.code, f.path) == ("RP012", "/World/Instanced/Geo")]
    assert "/World/Source/Geo" in shadow.message and "/World/Instanced" in shadow.message


def test_validate_finds_nothing_on_a_fresh_bake(tmp_path):
    stage = _scene(tmp_path)
    bake_stage(stage)
    stage.GetRootLayer().Save()
    findings, _ = validate_stage(Usd.Stage.Open(str(tmp_path / "out.usda")), "out.usda",
                                 CheckOptions(check_bake=True))
    assert {f.code for f in findings} <= {"RP004", "RP014"}


def test_live_bake_uninstances_in_its_own_layer(tmp_path):
    from usdprobe.live.engine import LiveBake

    (tmp_path / "scene.usda").write_text(SCENE)
    stage = Usd.Stage.Open(str(tmp_path / "scene.usda"))
    with LiveBake(stage) as live:
        assert "/World/Instanced/Geo" in live.last.rebaked
        assert not stage.GetPrimAtPath("/World/Instanced").IsInstance()
        assert weights_of(stage.GetPrimAtPath("/World/Instanced/Geo"))[0] == []
    assert not stage.GetRootLayer().dirty  # the session layer holds the uninstancing
    assert stage.GetSessionLayer().GetPrimAtPath("/World/Instanced").instanceable is False


def test_incremental_bake_of_the_uninstanced_copy(tmp_path, capsys):
    from usdprobe.cli.app import main

    (tmp_path / "scene.usda").write_text(SCENE)
    first, second = tmp_path / "first.usda", tmp_path / "second.usda"
    assert main(["bake", str(tmp_path / "scene.usda"), "-o", str(first), "--quiet"]) == 0
    assert main(["bake", str(tmp_path / "scene.usda"), "-o", str(second), "--incremental",
                 str(first), "--quiet"]) == 0
    stage = Usd.Stage.Open(str(second))
    assert not stage.GetPrimAtPath("/World/Instanced").IsInstance()
    targets, _, sky = weights_of(stage.GetPrimAtPath("/World/Instanced/Geo"))
    assert targets == [] and list(sky) == [1, 1, 1]
    assert weights_of(stage.GetPrimAtPath("/World/Copy/Geo"))[0] == ["/World/Probes/C"]


def _baked_asset_shot(tmp_path):
    """asset.baked.usda binds its Geo to the asset's own probe; shot.usda instances it as
    /World/Clean (SCENE with the class reference swapped for the asset)."""
    (tmp_path / "asset.usda").write_text("""#usda 1.0
(defaultPrim = "Asset")
def Xform "Asset"
{
    def Mesh "Geo"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]
        uniform token subdivisionScheme = "none"
    }
}
""")
    (tmp_path / "asset.baked.usda").write_text("""#usda 1.0
(defaultPrim = "Asset"
 subLayers = [@./asset.usda@])
over "Asset"
{
    over "Geo" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
    {
        float[] primvars:reflectionProbe:skyWeight = [0] (interpolation = "constant")
        float[] primvars:reflectionProbe:weights = [1] (interpolation = "constant")
        rel reflectionProbe:probes = [</Asset/Probe>]
    }
}
""")
    (tmp_path / "shot.usda").write_text(SCENE.replace(
        'references = </Proto>', 'references = @./asset.baked.usda@'))


def test_instances_of_an_asset_baked_on_its_own_are_uninstanced(tmp_path):
    # The prototype's binding (to the asset's own probe) would show instead of the instance
    # root's, so the instance is baked per point.
    _baked_asset_shot(tmp_path)
    stage = Usd.Stage.Open(str(tmp_path / "shot.usda"))
    report = bake_stage(stage)
    assert not stage.GetPrimAtPath("/World/Clean").IsInstance()
    (note,) = [n for n in report.notes if n.startswith("/World/Clean:")]
    assert "holds a binding already (on Geo" in note
    # Geo at (26,0,1), (27,0,1), (26,0,2): ≥ 1 inside C → (1), sky 0, now on the mesh itself.
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Clean/Geo"))
    assert targets == ["/World/Probes/C"]
    np.testing.assert_array_equal(w, [[1]] * 3)
    np.testing.assert_array_equal(sky, [0, 0, 0])


def test_tiled_bake_uninstances_the_copy_like_a_plain_bake(tmp_path, capsys):
    from usdprobe.cli.app import main

    (tmp_path / "scene.usda").write_text(SCENE)
    plain, tiled = tmp_path / "plain.usda", tmp_path / "tiled.usda"
    assert main(["bake", str(tmp_path / "scene.usda"), "-o", str(plain), "--quiet"]) == 0
    # Tiles of 10 units: Source, Copy and Instanced land in different tiles.
    assert main(["bake", str(tmp_path / "scene.usda"), "-o", str(tiled), "--tile", "10",
                 "--quiet"]) == 0
    a, b = Usd.Stage.Open(str(plain)), Usd.Stage.Open(str(tiled))
    assert not b.GetPrimAtPath("/World/Instanced").IsInstance()
    for path in ("/World/Source/Geo", "/World/Copy/Geo", "/World/Instanced/Geo", "/World/Clean"):
        ta, wa, sa = weights_of(a.GetPrimAtPath(path))
        tb, wb, sb = weights_of(b.GetPrimAtPath(path))
        assert ta == tb, path
        np.testing.assert_array_equal(wa, wb)
        np.testing.assert_array_equal(sa, sb)


def test_validate_reports_an_instance_shadowed_by_an_asset_baked_on_its_own(tmp_path):
    # The baked asset of the test above, instanced under /World/Clean, whose root holds a
    # constant binding of its own (as a bake that did not uninstance would write).
    _baked_asset_shot(tmp_path)
    (tmp_path / "v1.usda").write_text("""#usda 1.0
(subLayers = [@./shot.usda@])
over "World"
{
    over "Clean" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
    {
        float[] primvars:reflectionProbe:skyWeight = [0] (interpolation = "constant")
        float[] primvars:reflectionProbe:weights = [1] (interpolation = "constant")
        rel reflectionProbe:probes = [</World/Probes/C>]
        uniform token reflectionProbe:rule = "urp"
    }
}
""")
    stage = Usd.Stage.Open(str(tmp_path / "v1.usda"))
    assert stage.GetPrimAtPath("/World/Clean").IsInstance()
    findings, _ = validate_stage(stage, "v1.usda", CheckOptions())
    (f,) = [f for f in findings if (f.code, f.path) == ("RP012", "/World/Clean/Geo")]
    assert "composed from /Asset/Geo" in f.message and "/World/Clean" in f.message
