"""Prims that compose a baked prim's opinions (issue 26 item 4, SPEC §2): the output layer sits
in the root layer stack, so the binding written on </Base> also reaches every prim that
references, inherits or specializes it there, whatever its type. Each such prim that the bake
does not bind gets a block of its own — found from composition (the prim index), not by name
— and ``validate --check-bake`` is clean; RP012 says what a binding there should have been.

</Base> is a PointInstancer with no instances: it is bound with an empty vertex skyWeight.
Composing it: the Points prim Dots (2 points), the BasisCurves Curve (2 points), the Xform
Holder (no points), and Heir (a Points that inherits </Base>) — names that say nothing of it.
Each of them also composes </Base/Protos/Tri>, a Mesh, under its own path: those meshes are
bake items (bound per point, weight 1 in the probe P).
"""

from __future__ import annotations

import json

import pytest
from pxr import Sdf, Usd, UsdGeom

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.validation.facts import CheckOptions
from usdprobe.validation.files import validate_stage

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def PointInstancer "Base"
{
    rel prototypes = [</Base/Protos/Tri>]
    int[] protoIndices = []
    point3f[] positions = []
    def Scope "Protos"
    {
        def Mesh "Tri"
        {
            int[] faceVertexCounts = [3]
            int[] faceVertexIndices = [0, 1, 2]
            point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]
            uniform token subdivisionScheme = "none"
        }
    }
}

def Xform "World"
{
    def Xform "P" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float3 reflectionProbe:boxSize = (20, 20, 20)
        float reflectionProbe:blendDistance = 0.5
    }
    def Points "Dots" (references = </Base>)
    {
        point3f[] points = [(1, 0, 1), (2, 0, 2)]
    }
    def BasisCurves "Curve" (references = </Base>)
    {
        point3f[] points = [(1, 0, 1), (2, 0, 2)]
        int[] curveVertexCounts = [2]
    }
    def Xform "Holder" (references = </Base>)
    {
    }
    def Points "Heir" (inherits = </Base>)
    {
        point3f[] points = [(1, 0, 1), (2, 0, 2)]
    }
}
"""
COMPOSERS = ["/World/Dots", "/World/Curve", "/World/Holder", "/World/Heir"]
BINDING = ["primvars:reflectionProbe:skyWeight", "primvars:reflectionProbe:weights",
           "primvars:reflectionProbe:weightsTexture", "reflectionProbe:rule"]


@pytest.fixture
def scene(tmp_path):
    (tmp_path / "scene.usda").write_text(SCENE)
    return tmp_path / "scene.usda"


def _baked(path) -> tuple[Usd.Stage, object]:
    layer = Sdf.Layer.CreateAnonymous("out.usda")
    layer.subLayerPaths.append(str(path))
    stage = Usd.Stage.Open(layer)
    return stage, bake_stage(stage, BakeOptions())


def test_every_prim_composing_the_baked_prim_gets_a_block(scene):
    stage, report = _baked(scene)
    baked = {p.path: p for p in report.baked}
    assert baked["/Base"].kind == "pointInstancer" and baked["/Base"].points == 0
    layer = stage.GetRootLayer()
    for path in COMPOSERS:
        prim = stage.GetPrimAtPath(path)
        assert path not in baked
        assert not prim.HasAPI("ReflectionProbeBindingAPI"), path
        spec = layer.GetPrimAtPath(path)
        assert "ReflectionProbeBindingAPI" in spec.GetInfo("apiSchemas").deletedItems
        for name in BINDING:
            attr = prim.GetAttribute(name)
            assert attr.Get() is None and attr.GetResolveInfo().ValueIsBlocked(), (path, name)
        assert prim.GetRelationship("reflectionProbe:probes").GetTargets() == []
        (note,) = [n for n in report.notes if n.startswith(f"{path}:")]
        assert "composes the binding baked on /Base" in note
        # Its own copy of the prototype mesh is a bake item with a binding of its own.
        tri = f"{path}/Protos/Tri"
        assert baked[tri].probes == ("/World/P",)
    # The baked prim itself keeps its binding: sky only, no elements.
    base = stage.GetPrimAtPath("/Base")
    assert base.HasAPI("ReflectionProbeBindingAPI")
    assert list(base.GetAttribute("primvars:reflectionProbe:skyWeight").Get()) == []


def test_check_bake_is_clean_on_the_output(scene, tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main(["bake", str(scene), "-o", str(out), "--quiet"]) == 0
    assert main(["validate", str(out), "--check-bake", "--json"]) == 0
    findings = json.loads(capsys.readouterr().out)["findings"]
    assert {f["code"] for f in findings} <= {"RP004"}, findings


def test_rp012_says_what_was_expected_without_the_blocks(scene, tmp_path):
    # The output of a bake that wrote /Base's binding only (as before the blocks).
    (tmp_path / "old.usda").write_text("""#usda 1.0
(subLayers = [@./scene.usda@])
over "Base" (prepend apiSchemas = ["ReflectionProbeBindingAPI"])
{
    float[] primvars:reflectionProbe:skyWeight = [] (elementSize = 1
        interpolation = "vertex")
    float[] primvars:reflectionProbe:weights = None
    rel reflectionProbe:probes = None
    uniform token reflectionProbe:rule = "urp"
}
""")
    stage = Usd.Stage.Open(str(tmp_path / "old.usda"))
    findings, _ = validate_stage(stage, "old.usda", CheckOptions(check_bake=True))
    rp012 = {f.path: f.message for f in findings if f.code == "RP012"}
    sky = "primvars:reflectionProbe:skyWeight"
    assert rp012[f"/World/Dots.{sky}"] == ("vertex skyWeight has 0 values; expected 2 (one value "
                                           "per point)")
    assert rp012[f"/World/Holder.{sky}"] == (
        "vertex skyWeight has 0 values; a Xform prim has no points or instances, so a vertex "
        "binding has nothing to follow: expected constant, 1 value(s)")
    assert "None" not in " ".join(rp012.values())


def test_incremental_and_tiled_bakes_block_the_same_prims(scene, tmp_path):
    first, second, tiled = (tmp_path / n for n in ("first.usda", "second.usda", "tiled.usda"))
    assert main(["bake", str(scene), "-o", str(first), "--quiet"]) == 0
    assert main(["bake", str(scene), "-o", str(second), "--incremental", str(first),
                 "--quiet"]) == 0
    assert main(["bake", str(scene), "-o", str(tiled), "--tile", "1", "--quiet"]) == 0
    for out in (first, second, tiled):
        stage = Usd.Stage.Open(str(out))
        for path in COMPOSERS:
            assert not stage.GetPrimAtPath(path).HasAPI("ReflectionProbeBindingAPI"), (out, path)
        assert stage.GetPrimAtPath("/World/Dots/Protos/Tri").HasAPI("ReflectionProbeBindingAPI")


def test_a_prim_composing_an_unbaked_prim_is_left_alone(scene):
    # No binding on </Base> (nothing bakes it: it is hidden), so nothing is blocked.
    stage = Usd.Stage.Open(str(scene))
    stage.GetPrimAtPath("/Base").GetAttribute("visibility").Set("invisible")
    layer = Sdf.Layer.CreateAnonymous("out.usda")
    layer.subLayerPaths.append(stage.GetRootLayer().identifier)
    out = Usd.Stage.Open(layer)
    report = bake_stage(out, BakeOptions())
    assert not any("composes the binding" in n for n in report.notes)
    assert layer.GetPrimAtPath("/World/Dots") is None or \
        not layer.GetPrimAtPath("/World/Dots").GetInfo("apiSchemas").deletedItems


def test_a_blocked_prim_that_becomes_a_bake_item_is_bound_in_place(scene, tmp_path):
    # In place twice: the first bake blocks /World/Holder; then Holder is made a Mesh (a bake
    # item): the second bake binds it on the spec that held the block.
    import shutil

    path = tmp_path / "inplace.usda"
    shutil.copy(scene, path)
    assert main(["bake", str(path), "--in-place", "--quiet"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(path))  # held: its specs expire with it
    assert "ReflectionProbeBindingAPI" in \
        layer.GetPrimAtPath("/World/Holder").GetInfo("apiSchemas").deletedItems
    del layer
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/World/Holder").SetTypeName("Mesh")
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Holder"))
    mesh.CreatePointsAttr([(1, 0, 1), (2, 0, 1), (1, 0, 2)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.Save()
    del stage, mesh
    assert main(["bake", str(path), "--in-place", "--quiet"]) == 0
    stage = Usd.Stage.Open(str(path))
    holder = stage.GetPrimAtPath("/World/Holder")
    assert holder.IsA(UsdGeom.Mesh) and holder.HasAPI("ReflectionProbeBindingAPI")
    assert [str(t) for t in holder.GetRelationship("reflectionProbe:probes").GetTargets()] == \
        ["/World/P"]
