"""Validation under the SPEC §9 engine rules (RP010 per rule, RP011, RP016–RP019) and
inspect's explanation of an engine rule's order."""

from __future__ import annotations

import json

import pytest
from conftest import SAMPLES
from pxr import Gf, UsdGeom
from scenes import add_grid, add_probe, new_stage

from usdprobe.cli.app import main
from usdprobe.validation.files import validate_files


def findings(path, rule):
    return {(f.code, f.path) for f in validate_files([str(path)], rule=rule).findings
            if f.code not in ("RP004",)}


@pytest.fixture
def twins(tmp_path):
    """Two overlapping probes of equal importance and size, centres 1 apart in x."""
    stage = new_stage(tmp_path / "twins.usda")
    add_probe(stage, "/World/A", (-2, -2, -2), (2, 2, 2))
    add_probe(stage, "/World/B", (-1, -2, -2), (3, 2, 2))
    stage.Save()
    return tmp_path / "twins.usda"


@pytest.mark.parametrize("rule,tied", [("urp", True), ("hdrp", True), ("godot", True),
                                       ("eevee", False), ("bevy", False)])
def test_rp010_uses_the_rules_order_key(twins, rule, tied):
    codes = findings(twins, rule)
    expected = {("RP010", "/World/A"), ("RP010", "/World/B")} if tied else set()
    assert {c for c in codes if c[0] == "RP010"} == expected


def test_rp011_never_for_rotation_but_for_scale_under_hdrp(tmp_path):
    stage = new_stage(tmp_path / "turned.usda")
    turned = add_probe(stage, "/World/Turned", (-2, -2, -2), (2, 2, 2))
    UsdGeom.Xformable(turned).AddRotateYOp().Set(30.0)
    scaled = add_probe(stage, "/World/Scaled", (4, -2, -2), (8, 2, 2))
    UsdGeom.Xformable(scaled).AddScaleOp().Set(Gf.Vec3f(2, 1, 1))
    stage.Save()
    path = tmp_path / "turned.usda"
    rp011 = {rule: {p for c, p in findings(path, rule) if c == "RP011"}
             for rule in ("urp", "hdrp", "godot", "eevee", "bevy")}
    # urp (--scale honor): the rotation, and the scale Unity would ignore (SPEC §7 v2).
    assert rp011["urp"] == {"/World/Turned", "/World/Scaled"}
    assert rp011["hdrp"] == {"/World/Scaled"}
    assert rp011["godot"] == rp011["eevee"] == rp011["bevy"] == set()


def test_rp019_names_each_bad_value(tmp_path):
    stage = new_stage(tmp_path / "bad.usda")
    add_probe(stage, "/World/P", (-2, -2, -2), (2, 2, 2), radius=-1.0, weight=1.5, falloff=0.0,
              blendDistancePositive=Gf.Vec3f(-1, 0, 0), shape="sphere")
    stage.Save()
    result = validate_files([str(tmp_path / "bad.usda")], rule="hdrp")
    bad = {f.path: f.message for f in result.findings if f.code == "RP019"}
    assert set(bad) == {f"/World/P.reflectionProbe:{n}" for n in
                        ("radius", "weight", "falloff", "blendDistancePositive")}
    assert bad["/World/P.reflectionProbe:weight"] == "weight 1.5 must be in [0, 1] (baked clamped)"
    assert result.exit_code() == 1


def test_rp018_names_what_the_rule_ignores(tmp_path):
    stage = new_stage(tmp_path / "extra.usda")
    add_probe(stage, "/World/P", (-2, -2, -2), (2, 2, 2), weight=0.5, falloff=0.5, radius=2.0)
    stage.Save()
    path = tmp_path / "extra.usda"
    info = {rule: {p.rsplit(":", 1)[1] for c, p in findings(path, rule) if c == "RP018"}
            for rule in ("hdrp", "eevee", "urp")}
    assert info == {"hdrp": {"falloff", "radius"}, "eevee": {"weight", "radius"},
                    "urp": {"weight", "falloff", "radius"}}


@pytest.mark.parametrize("rule", ["hdrp", "godot", "eevee", "bevy"])
def test_inspect_explains_the_rules_order_and_fill(capsys, rule):
    assert main(["inspect", str(SAMPLES / "engines.usda"), "--prim", "/World/Floor", "--rule",
                 rule, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rule"] == rule and out["rotation"] == "honor"
    ranks = [c["rank"] for c in out["candidates"]]
    assert ranks == sorted(ranks) and len(ranks) == 3
    assert any(rule in note for note in out["notes"])
    selected = [c for c in out["candidates"] if c["selected"]]
    assert [c["slot"] for c in selected] == list(range(len(selected)))


def test_inspect_orders_hdrp_by_importance_then_volume(tmp_path, capsys):
    stage = new_stage(tmp_path / "two.usda")
    add_probe(stage, "/World/Big", (-5, -5, -5), (5, 5, 5))
    add_probe(stage, "/World/Small", (1, -2, -2), (5, 2, 2))
    add_grid(stage, "/World/Grid", 0, 4, 5, 0, 1, 2)
    stage.Save()
    assert main(["inspect", str(tmp_path / "two.usda"), "--prim", "/World/Grid", "--rule",
                 "hdrp", "--json"]) == 0
    first, second = json.loads(capsys.readouterr().out)["candidates"]
    assert (first["probe"], first["decidedBy"]) == ("/World/Small", "volume")
    assert second["probe"] == "/World/Big"


def test_an_explicit_scale_with_an_engine_rule_is_a_usage_error():
    # --scale is parsed elsewhere with default None; the check sees whether it was given.
    from argparse import Namespace

    from usdprobe.cli.parsing import frame_modes
    from usdprobe.errors import UsageError

    assert frame_modes(Namespace(rule="hdrp", rotation=None, scale=None)) == ("ignore", "honor")
    assert frame_modes(Namespace(rule="urp", rotation="honor", scale="ignore")) == ("honor", "ignore")
    with pytest.raises(UsageError, match="--scale does not apply to rule bevy"):
        frame_modes(Namespace(rule="bevy", rotation=None, scale="ignore"))
