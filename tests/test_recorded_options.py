"""A bake records its options in the output, and ``validate --check-bake`` re-bakes with them."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf, Vt

from tests.conftest import SAMPLES
from tests.scenes import add_grid, add_probe, new_stage
from usdprobe.bake.options import BakeOptions
from usdprobe.bake.recorded import OPTIONS_KEY, options_from_record, options_record
from usdprobe.cli.app import main

ROOM = SAMPLES / "room.usda"


def _instanced(tmp_path):
    """Two instances of one prototype, one per probe, for --instancing uninstance."""
    stage = new_stage(tmp_path / "inst.usda")
    add_probe(stage, "/P0", (-1, -1, -1), (4, 1, 4), blend=0.5)
    add_probe(stage, "/P1", (5, -1, -1), (10, 1, 4), blend=0.5)
    add_grid(stage, "/Proto/Geom", 0, 3, 4, 0, 3, 4)
    stage.GetPrimAtPath("/Proto").SetSpecifier(Sdf.SpecifierClass)
    for name, x in (("A", 0.0), ("B", 6.0)):
        prim = stage.DefinePrim(f"/World/{name}", "Xform")
        prim.GetInherits().AddInherit("/Proto")
        prim.SetInstanceable(True)
        from pxr import UsdGeom
        UsdGeom.Xformable(prim).AddTranslateOp().Set((x, 0, 0))
    stage.GetRootLayer().Save()
    return tmp_path / "inst.usda"


CASES = {
    "max-probes": (ROOM, ["--max-probes", "1"]),
    "time": (ROOM, ["--time", "3"]),
    "frames": (ROOM, ["--frames", "1:3"]),
    "forward-plus": (ROOM, ["--rule", "urp-forward-plus", "--max-probes", "2"]),
    "rotation": (ROOM, ["--rotation", "honor"]),
    "texture": (ROOM, ["--mode", "texture", "--texture-size", "16"]),
    "uninstance": (None, ["--instancing", "uninstance"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_check_bake_is_clean_on_a_fresh_bake_with_any_option(case, tmp_path, capsys):
    source, extra = CASES[case]
    source = source or _instanced(tmp_path)
    out = tmp_path / "out.usda"
    assert main(["bake", str(source), "-o", str(out), "--quiet", *extra]) == 0
    assert main(["validate", str(out), "--check-bake", "--json"]) in (0, 1)
    findings = json.loads(capsys.readouterr().out)["findings"]
    assert [f for f in findings if f["code"] in ("RP012", "RP013")] == []


def test_a_hand_edited_weight_is_still_caught(tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main(["bake", str(ROOM), "-o", str(out), "--quiet", "--max-probes", "1"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(out))
    spec = layer.GetAttributeAtPath("/World/Room/Floor.primvars:reflectionProbe:skyWeight")
    values = list(spec.default)
    if len(values) > 1:
        values[0] = min(1.0, values[0] + 0.5) if values[0] < 0.5 else values[0] - 0.5
    else:
        values = [0.25]
    spec.default = Vt.FloatArray(values)
    layer.Save()
    assert main(["validate", str(out), "--check-bake", "--json"]) == 1
    findings = json.loads(capsys.readouterr().out)["findings"]
    assert any(f["code"] == "RP013" and f["path"] == "/World/Room/Floor" for f in findings)


def test_the_record_is_readable_and_round_trips(tmp_path):
    options = BakeOptions(rule="urp-forward-plus", rotation="honor", frames=(1.0, 2.0),
                          max_probes=3, instancing="uninstance")
    assert options_from_record(options_record(options)) == options
    out = tmp_path / "out.usda"
    assert main(["bake", str(ROOM), "-o", str(out), "--quiet", "--max-probes", "1"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(out))
    record = dict(layer.customLayerData[OPTIONS_KEY])
    assert record["maxProbes"] == 1 and record["rule"] == "urp" and record["time"] == "earliest"
