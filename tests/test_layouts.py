"""Primvar layouts of a binding (SPEC §2 v2): packed, slots, both; every reader reads each."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom
from scenes import add_grid, add_probe, new_stage, weights_of

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.source.binding_reader import read_binding
from usdprobe.validation.files import validate_files

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
WEIGHTS = "primvars:reflectionProbe:weights"
SKY = "primvars:reflectionProbe:skyWeight"


def slot(i: int) -> str:
    return f"primvars:reflectionProbe:weight{i}"


def _room(tmp_path) -> Path:
    for name in ("room.usda", "props.usda"):
        shutil.copy(SAMPLES / name, tmp_path / name)
    shutil.copytree(SAMPLES / "cubemaps", tmp_path / "cubemaps")
    return tmp_path / "room.usda"


def _bake(room: Path, out: Path, *extra: str) -> Usd.Stage:
    assert main(["bake", str(room), "-o", str(out), "--quiet", *extra]) == 0
    return Usd.Stage.Open(str(out))


def _bound(stage: Usd.Stage):
    return [p for p in stage.Traverse() if p.HasAPI("ReflectionProbeBindingAPI")]


def _codes(path: Path, check_bake: bool = False) -> set[tuple[str, str]]:
    result = validate_files([str(path)], check_bake=check_bake)
    return {(f.code, f.path) for f in result.findings if f.severity == "error"}


def test_slots_hold_the_packed_weights_one_plain_primvar_each(tmp_path):
    room = _room(tmp_path)
    packed = _bake(room, tmp_path / "packed.usda")
    slots = _bake(room, tmp_path / "slots.usda", "--primvars", "slots")
    both = _bake(room, tmp_path / "both.usda", "--primvars", "both")
    prims = _bound(packed)
    assert len(prims) >= 10
    for prim in prims:
        path = prim.GetPath()
        targets, weights, sky = weights_of(prim)
        s, b = slots.GetPrimAtPath(path), both.GetPrimAtPath(path)
        assert not s.GetAttribute(WEIGHTS).HasAuthoredValue()
        assert b.GetAttribute(WEIGHTS).HasAuthoredValue()
        sky_pv = UsdGeom.Primvar(s.GetAttribute(SKY))
        for i in range(len(targets)):
            for stage_prim in (s, b):
                pv = UsdGeom.Primvar(stage_prim.GetAttribute(slot(i)))
                # plain floats, the sky's interpolation, elementSize authored even though 1
                assert pv.GetTypeName() == Sdf.ValueTypeNames.FloatArray
                assert pv.GetInterpolation() == sky_pv.GetInterpolation()
                assert pv.GetAttr().GetMetadata("elementSize") == 1
                values = np.array(pv.Get(), float)
                want = weights[:, i] if pv.GetInterpolation() == "vertex" else weights[:1, i]
                np.testing.assert_array_equal(values, want)
        assert not s.GetAttribute(slot(len(targets))).IsValid()
        for stage_prim in (s, b):
            stored = read_binding(stage_prim, Usd.TimeCode.EarliestTime(), len(sky))
            assert stored.targets == tuple(targets)
            np.testing.assert_array_equal(stored.weights, weights)
            np.testing.assert_array_equal(stored.sky, sky)
    for name in ("packed", "slots", "both"):
        assert _codes(tmp_path / f"{name}.usda", check_bake=True) == set(), name


def test_a_rebake_with_another_layout_blocks_the_other_layouts_primvars(tmp_path):
    room = _room(tmp_path)
    assert main(["bake", str(room), "--in-place", "--quiet", "--primvars", "slots"]) == 0
    over = _bake(room, tmp_path / "over.usda")  # packed over an in-place slots bake
    checked = 0
    for prim in _bound(over):
        targets = prim.GetRelationship("reflectionProbe:probes").GetTargets()
        for i in range(len(targets)):
            attr = prim.GetAttribute(slot(i))
            assert not attr.HasAuthoredValue() and attr.Get() is None  # blocked
            spec = over.GetRootLayer().GetAttributeAtPath(attr.GetPath())
            assert spec.default == Sdf.ValueBlock()
            checked += 1
    assert checked
    assert _codes(tmp_path / "over.usda", check_bake=True) == set()

    (tmp_path / "b").mkdir()
    room2 = _room(tmp_path / "b")
    assert main(["bake", str(room2), "--in-place", "--quiet"]) == 0
    over = _bake(room2, tmp_path / "b" / "over.usda", "--primvars", "slots")
    for prim in _bound(over):
        if prim.GetRelationship("reflectionProbe:probes").GetTargets():
            assert not prim.GetAttribute(WEIGHTS).HasAuthoredValue()
            assert prim.GetAttribute(slot(0)).HasAuthoredValue()
    assert _codes(tmp_path / "b" / "over.usda", check_bake=True) == set()


def test_a_rebake_in_the_same_layer_blocks_every_primvar_of_the_old_layout(tmp_path):
    stage = new_stage(tmp_path / "s.usda")
    add_grid(stage, "/World/Floor")
    add_probe(stage, "/World/A", (0, -1, 0), (6, 1, 10), blend=2)
    add_probe(stage, "/World/B", (4, -1, 0), (10, 1, 10), blend=2)
    bake_stage(stage, BakeOptions(primvars="both"))
    layer = stage.GetRootLayer()
    assert layer.GetAttributeAtPath(f"/World/Floor.{slot(1)}") is not None
    stage.GetPrimAtPath("/World/B").SetActive(False)  # one probe fewer, and packed only
    bake_stage(stage, BakeOptions(primvars="packed"))
    spec = layer.GetPrimAtPath("/World/Floor")
    assert spec.properties[WEIGHTS].default != Sdf.ValueBlock()
    # the old layout's slots are blocked (SPEC §2: a complete opinion on the prim), not left
    for name in (slot(0), slot(1)):
        assert spec.properties[name].default == Sdf.ValueBlock()
        assert stage.GetPrimAtPath("/World/Floor").GetAttribute(name).Get() is None
    assert _codes_on(stage) == set()


def _codes_on(stage: Usd.Stage) -> set:
    stage.GetRootLayer().Save()
    return _codes(Path(stage.GetRootLayer().realPath))


def _slot_stage(tmp_path, edit) -> Path:
    stage = new_stage(tmp_path / "hand.usda")
    add_grid(stage, "/World/Floor", nx=2, nz=2)  # 4 points
    add_probe(stage, "/World/A", (-1, -1, -1), (20, 1, 20), blend=0.0)
    prim = stage.GetPrimAtPath("/World/Floor")
    prim.AddAppliedSchema("ReflectionProbeBindingAPI")
    prim.CreateRelationship("reflectionProbe:probes").SetTargets(["/World/A"])
    prim.CreateAttribute("reflectionProbe:rule", Sdf.ValueTypeNames.Token).Set("urp")
    api = UsdGeom.PrimvarsAPI(prim)
    api.CreatePrimvar("reflectionProbe:skyWeight", Sdf.ValueTypeNames.FloatArray,
                      "vertex", 1).Set([0.0, 0.0, 0.0, 0.0])
    api.CreatePrimvar("reflectionProbe:weight0", Sdf.ValueTypeNames.FloatArray,
                      "vertex", 1).Set([1.0, 1.0, 1.0, 1.0])
    edit(api)
    stage.Save()
    return tmp_path / "hand.usda"


def test_a_hand_written_slots_binding_reads_and_validates(tmp_path):
    path = _slot_stage(tmp_path, lambda api: None)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/World/Floor")
    stored = read_binding(prim)
    assert stored.layout == "slots" and stored.interpolation == "vertex"
    np.testing.assert_array_equal(stored.weights, np.ones((4, 1)))
    np.testing.assert_array_equal(stored.sky, np.zeros(4))
    assert _codes(path, check_bake=True) == set()


@pytest.mark.parametrize("edit, where, words", [
    (lambda api: api.CreatePrimvar("reflectionProbe:weight1", Sdf.ValueTypeNames.FloatArray,
                                   "vertex", 1).Set([0.0] * 4), "weight1", "1 target"),
    (lambda api: api.GetPrimvar("reflectionProbe:weight0").SetInterpolation("constant"),
     "weight0", "skyWeight's interpolation"),
    (lambda api: api.GetPrimvar("reflectionProbe:weight0").Set([1.0] * 3), "weight0", "expected 4"),
    (lambda api: api.GetPrimvar("reflectionProbe:weight0").Set([1.5] * 4), "weight0", "outside [0, 1]"),
    (lambda api: api.GetPrimvar("reflectionProbe:skyWeight").Set([0.5] * 4), "weight0", "sum to 1.5"),
])
def test_rp012_reports_a_malformed_slots_binding(tmp_path, edit, where, words):
    path = _slot_stage(tmp_path, edit)
    findings = [f for f in validate_files([str(path)]).findings if f.code == "RP012"]
    assert findings, "RP012 found nothing"
    assert any(f.path.endswith(where) and words in f.message for f in findings), \
        [(f.path, f.message) for f in findings]


def test_incremental_carries_slots_and_preview_reads_them(tmp_path):
    room = _room(tmp_path)
    first = tmp_path / "first.usda"
    _bake(room, first, "--primvars", "slots")
    second = tmp_path / "second.usda"
    stage = _bake(room, second, "--primvars", "slots", "--incremental", str(first))
    for prim in _bound(stage):
        if prim.GetRelationship("reflectionProbe:probes").GetTargets():
            assert prim.GetAttribute(slot(0)).HasAuthoredValue()
            assert not prim.GetAttribute(WEIGHTS).HasAuthoredValue()
    assert _codes(second, check_bake=True) == set()
    colours = {}
    for name, extra in (("packed", ()), ("slots", ("--primvars", "slots"))):
        baked = tmp_path / f"{name}.usda"
        _bake(room, baked, *extra)
        assert main(["preview", str(baked), "-o", str(tmp_path / f"{name}.preview.usda")]) == 0
        preview = Usd.Stage.Open(str(tmp_path / f"{name}.preview.usda"))
        colours[name] = {str(p.GetPath()): np.array(p.GetAttribute("primvars:displayColor").Get())
                         for p in _bound(preview)}
    assert colours["packed"].keys() == colours["slots"].keys()
    for path, colour in colours["packed"].items():
        np.testing.assert_allclose(colours["slots"][path], colour, atol=1e-6, err_msg=path)
