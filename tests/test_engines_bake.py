"""The SPEC §9 engine rules through every bake path: vertex (hand-derived), texture,
native instances, PointInstancers, frames, --jobs 2, --incremental and validate, on
samples/engines.usda and small scenes."""

from __future__ import annotations

import json
import shutil

import numpy as np
import OpenImageIO as oiio
import pytest
from conftest import SAMPLES
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import EARLIEST, add_grid, add_probe, new_stage, weights_of

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.core.area import area_weighted_mean
from usdprobe.core.rules import RULES as ALL_RULES
from usdprobe.core.rules import get_rule
from usdprobe.source.meshes import read_local_mesh
from usdprobe.source.probes import read_probes
from usdprobe.validation.files import validate_files

RULES = sorted(r.name for r in ALL_RULES.values() if r.honours_rotation)  # SPEC §9
SAMPLE = SAMPLES / "engines.usda"

# Box centred at 0, size 10, blend 1, at (0, 0, 0) and (4.5, 0, 0) (test_engines_kernels.ONE_BOX)
BAND = {"hdrp": 0.5, "godot": 0.25, "eevee": 0.5, "bevy": 0.5}


def sample_stage() -> Usd.Stage:
    """The sample, opinions going into an in-memory session layer."""
    stage = Usd.Stage.Open(str(SAMPLE))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    return stage


def by_path(prim, time=EARLIEST):
    targets, w, sky = weights_of(prim, time)
    return {t: w[:, i] for i, t in enumerate(targets)}, sky


@pytest.mark.parametrize("rule", RULES)
def test_vertex_bake_writes_the_hand_derived_weights(tmp_path, rule):
    stage = new_stage(tmp_path / "grid.usda")
    add_probe(stage, "/World/P", (-5, -5, -5), (5, 5, 5), blend=1.0)
    add_grid(stage, "/World/Grid", 0, 5, 11, 0, 1, 3)  # x step 0.5: (0, 0, 0) and (4.5, 0, 0)
    report = bake_stage(stage, BakeOptions(rule=rule))
    assert report.rule == rule and report.rotation == "honor"
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Grid"))
    assert targets == ["/World/P"]
    assert w[0, 0] == pytest.approx(1.0) and w[9, 0] == pytest.approx(BAND[rule])
    assert w[10, 0] == pytest.approx(0.0) and sky[10] == pytest.approx(1.0)  # on the face
    np.testing.assert_allclose(w.sum(axis=1) + sky, 1.0, atol=1e-6)
    assert stage.GetPrimAtPath("/World/Grid").GetAttribute("reflectionProbe:rule").Get() == rule


@pytest.mark.parametrize("rule", RULES)
def test_sample_bakes_as_the_kernel_weighs(rule):
    stage = sample_stage()
    report = bake_stage(stage, BakeOptions(rule=rule))
    assert {b.path for b in report.baked} == {"/World/Floor", "/World/Ball", "/World/Crates/A",
                                              "/World/Crates/B", "/World/Scatter"}
    probes, _ = read_probes(stage, Usd.TimeCode.EarliestTime(), "ignore")
    floor = stage.GetPrimAtPath("/World/Floor")
    targets, w, sky = weights_of(floor)
    points, _ = read_local_mesh(floor, Usd.TimeCode.EarliestTime())
    volumes = {v.path: v for v in probes.volumes}
    expected, expected_sky = get_rule(rule).weigh(points, [volumes[t] for t in targets])
    np.testing.assert_allclose(w, expected, atol=1e-6)
    np.testing.assert_allclose(sky, expected_sky, atol=1e-6)
    for item in report.baked:
        _, w, sky = weights_of(stage.GetPrimAtPath(item.path))
        np.testing.assert_allclose(w.sum(axis=1) + sky, 1.0, atol=1e-5)
    assert len(weights_of(stage.GetPrimAtPath("/World/Scatter"))[2]) == 3


@pytest.mark.parametrize("rule", RULES)
def test_instance_weights_are_the_area_mean_of_the_uninstanced_bake(rule):
    instanced = sample_stage()
    bake_stage(instanced, BakeOptions(rule=rule))
    flat = sample_stage()
    bake_stage(flat, BakeOptions(rule=rule, instancing="uninstance"))
    for crate in ("/World/Crates/A", "/World/Crates/B"):
        mean, mean_sky = by_path(instanced.GetPrimAtPath(crate))
        geom = flat.GetPrimAtPath(f"{crate}/Geom")
        w, sky = by_path(geom)
        local, triangles = read_local_mesh(geom, Usd.TimeCode.EarliestTime())
        names = sorted(set(w) | set(mean))
        values = np.column_stack([w.get(n, np.zeros(len(sky))) for n in names] + [sky])
        expected = area_weighted_mean(values, local, triangles)
        got = [mean[n][0] if n in mean else 0.0 for n in names] + [mean_sky[0]]
        np.testing.assert_allclose(got, expected, atol=1e-6)


@pytest.mark.parametrize("rule", RULES)
def test_frames_equal_single_time_bakes(rule):
    timed = sample_stage()
    bake_stage(timed, BakeOptions(rule=rule, frames=(1.0, 2.0, 3.0)))
    for t in (1.0, 3.0):
        single = sample_stage()
        bake_stage(single, BakeOptions(rule=rule, time=t))
        w_t, sky_t = by_path(timed.GetPrimAtPath("/World/Ball"), Usd.TimeCode(t))
        w_s, sky_s = by_path(single.GetPrimAtPath("/World/Ball"), Usd.TimeCode(t))
        np.testing.assert_allclose(sky_t, sky_s, atol=1e-7)
        for path, values in w_s.items():
            np.testing.assert_allclose(w_t[path], values, atol=1e-7)
    # the ball moves from the room into the lamp: its weights change over the frames
    first, _ = by_path(timed.GetPrimAtPath("/World/Ball"), Usd.TimeCode(1))
    last, _ = by_path(timed.GetPrimAtPath("/World/Ball"), Usd.TimeCode(3))
    assert any(not np.allclose(first[p], last[p]) for p in first)


def read_exr(path):
    image = oiio.ImageInput.open(str(path))
    spec = image.spec()
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    return spec, pixels


@pytest.mark.parametrize("rule", RULES)
def test_texture_bake_holds_the_rule_at_each_texel(tmp_path, rule):
    out = tmp_path / "engines.probes.usda"
    n = 16
    assert main(["bake", str(SAMPLE), "-o", str(out), "--rule", rule, "--mode", "texture",
                 "--texture-size", str(n), "--quiet"]) == 0
    stage = Usd.Stage.Open(str(out))
    floor = stage.GetPrimAtPath("/World/Floor")
    targets = [str(t) for t in floor.GetRelationship("reflectionProbe:probes").GetTargets()]
    asset = floor.GetAttribute("primvars:reflectionProbe:weightsTexture").Get()
    assert len(targets) + 1 <= 4  # one file
    spec, pixels = read_exr(asset.resolvedPath)
    # v2 packs [w0 … sky] as R, G, B, A; v1 named the channels w0 … sky (EXR sorts them)
    rgba = spec.channelnames[0] == "R"
    names = [f"w{i}" for i in range(len(targets))] + ["sky"]
    column = {name: (i if rgba else spec.channelnames.index(name)) for i, name in enumerate(names)}
    # texel (col, row) ↔ uv ((col + .5)/n, 1 − (row + .5)/n) ↔ world (8u − 4, 0, 8v − 4)
    col, row = np.meshgrid(np.arange(n), np.arange(n))
    u, v = (col.ravel() + 0.5) / n, 1 - (row.ravel() + 0.5) / n
    world = np.stack([8 * u - 4, np.zeros(u.size), 8 * v - 4], axis=1)
    probes, _ = read_probes(stage, Usd.TimeCode.EarliestTime(), "ignore")
    volumes = {p.path: p for p in probes.volumes}
    w, sky = get_rule(rule).weigh(world, [volumes[t] for t in targets])
    stored = pixels.reshape(n * n, -1)
    for i in range(len(targets)):
        np.testing.assert_allclose(stored[:, column[f"w{i}"]], w[:, i], atol=2e-3)  # half floats
    np.testing.assert_allclose(stored[:, column["sky"]], sky, atol=2e-3)


def bake_text(out, *args) -> str:
    assert main(["bake", str(SAMPLE), "-o", str(out), "--quiet", *args]) == 0
    return out.read_text()


@pytest.mark.parametrize("rule", RULES)
def test_jobs_2_write_the_same_layer(tmp_path, rule):
    one = bake_text(tmp_path / "one.usda", "--rule", rule, "--frames", "1:3")
    two = bake_text(tmp_path / "two.usda", "--rule", rule, "--frames", "1:3", "--jobs", "2")
    assert one == two


@pytest.mark.parametrize("rule", RULES)
def test_rotation_with_an_engine_rule_is_a_usage_error(tmp_path, capsys, rule):
    for flag in (["--rotation", "ignore"], ["--rotation", "honor"]):
        assert main(["bake", str(SAMPLE), "-o", str(tmp_path / "x.usda"), "--rule", rule,
                     *flag]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"rule {rule}" in err and "--rotation" in err
    assert not (tmp_path / "x.usda").exists()


def test_bake_json_reports_what_the_rule_reads_differently(tmp_path, capsys):
    assert main(["bake", str(SAMPLE), "-o", str(tmp_path / "x.usda"), "--rule", "bevy",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    text = json.dumps(report)
    assert "boxOffset (0.5, 0, 0) is ignored by bevy" in text
    assert "sphere probe under bevy" in text


def test_max_probes_one_keeps_the_first_probe(tmp_path):
    stage = sample_stage()
    bake_stage(stage, BakeOptions(rule="hdrp", max_probes=1))
    for path in ("/World/Floor", "/World/Ball"):
        targets, w, sky = weights_of(stage.GetPrimAtPath(path))
        assert len(targets) == 1
        np.testing.assert_allclose(w.sum(axis=1) + sky, 1.0, atol=1e-6)
    # the ball (inside the lamp, importance 2) keeps the lamp
    assert weights_of(stage.GetPrimAtPath("/World/Ball"))[0] == ["/World/Probes/Lamp"]


@pytest.mark.parametrize("rule", RULES)
def test_check_bake_finds_nothing_stale_and_then_a_changed_weight(tmp_path, rule):
    out = tmp_path / "baked.usda"
    bake_text(out, "--rule", rule)
    result = validate_files([str(out)], check_bake=True)
    assert not [f for f in result.findings if f.code == "RP013"]
    layer = Sdf.Layer.FindOrOpen(str(out))
    stage = Usd.Stage.Open(layer)
    lamp = stage.GetPrimAtPath("/World/Probes/Lamp")
    lamp.GetAttribute("reflectionProbe:radius").Set(1.0)  # every rule reads the sphere's size
    layer.Save()
    result = validate_files([str(out)], check_bake=True)
    assert "RP013" in {f.code for f in result.findings}


@pytest.mark.parametrize("rule,name", [("hdrp", "weight"), ("eevee", "falloff")])
def test_incremental_rebakes_after_a_section_9_property_changes(tmp_path, capsys, rule, name):
    scene = tmp_path / "engines.usda"
    shutil.copy(SAMPLE, scene)
    assert main(["bake", str(scene), "-o", str(tmp_path / "a.usda"), "--quiet", "--rule", rule]) == 0
    stage = Usd.Stage.Open(str(scene))
    stage.GetPrimAtPath("/World/Probes/Lamp").GetAttribute(f"reflectionProbe:{name}").Set(0.6)
    stage.GetRootLayer().Save()
    del stage
    assert main(["bake", str(scene), "-o", str(tmp_path / "b.usda"), "--json", "--rule", rule,
                 "--incremental", str(tmp_path / "a.usda")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["incremental"]["probesChanged"] == ["/World/Probes/Lamp"]
    assert report["incremental"]["rebaked"] > 0
    assert main(["bake", str(scene), "-o", str(tmp_path / "full.usda"), "--quiet", "--rule",
                 rule]) == 0
    inc, full = Usd.Stage.Open(str(tmp_path / "b.usda")), Usd.Stage.Open(str(tmp_path / "full.usda"))
    for path in ("/World/Ball", "/World/Floor", "/World/Scatter"):
        a, b = weights_of(inc.GetPrimAtPath(path)), weights_of(full.GetPrimAtPath(path))
        assert a[0] == b[0]
        np.testing.assert_allclose(a[1], b[1], atol=1e-7)
        np.testing.assert_allclose(a[2], b[2], atol=1e-7)


def test_validate_rule_defaults_to_the_recorded_rule(tmp_path):
    out = tmp_path / "baked.usda"
    bake_text(out, "--rule", "eevee")
    codes = {f.code for f in validate_files([str(out)]).findings}
    assert "RP017" in codes and "RP016" not in codes and "RP011" not in codes
    codes = {f.code for f in validate_files([str(out)], rule="urp").findings}
    assert "RP016" in codes and "RP017" not in codes
    assert main(["validate", str(out), "--rule", "hdrp", "--rotation", "honor"]) == 2


def test_unit_scale_moves_nothing_but_hdrp_ignores_scale(tmp_path):
    # A probe scaled ×2 around a grid: hdrp weighs it as authored size, the others scaled.
    stage = new_stage(tmp_path / "scaled.usda")
    prim = add_probe(stage, "/World/P", (-5, -5, -5), (5, 5, 5), blend=1.0)
    UsdGeom.Xformable(prim).AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    add_grid(stage, "/World/Grid", 0, 10, 21, 0, 1, 3)
    bake_stage(stage, BakeOptions(rule="hdrp"))
    _, w, _ = weights_of(stage.GetPrimAtPath("/World/Grid"))
    assert w[9, 0] == pytest.approx(0.5) and w[12, 0] == 0.0  # x = 4.5 and x = 6


def test_live_refresh_after_section_9_edits_equals_a_full_bake():
    from usdprobe.live.engine import LiveBake

    stage = sample_stage()
    live = LiveBake(stage, BakeOptions(rule="godot"))
    live.refresh()
    lamp = stage.GetPrimAtPath("/World/Probes/Lamp")
    lamp.GetAttribute("reflectionProbe:intensity").Set(0.0)  # godot skips the probe
    assert live.pending
    live.refresh()
    assert "/World/Probes/Lamp" not in weights_of(stage.GetPrimAtPath("/World/Ball"))[0]
    full = sample_stage()
    full.GetPrimAtPath("/World/Probes/Lamp").GetAttribute("reflectionProbe:intensity").Set(0.0)
    bake_stage(full, BakeOptions(rule="godot"))
    for path in ("/World/Ball", "/World/Floor"):
        a, b = weights_of(stage.GetPrimAtPath(path)), weights_of(full.GetPrimAtPath(path))
        assert a[0] == b[0]
        np.testing.assert_allclose(a[1], b[1], atol=1e-7)


@pytest.mark.parametrize("rule,lamp_segments", [("hdrp", 144), ("eevee", 144), ("godot", 12),
                                                ("urp", 12)])
def test_preview_guides_draw_the_rules_volume(tmp_path, rule, lamp_segments):
    out = tmp_path / "preview.usda"
    assert main(["preview", str(SAMPLE), "-o", str(out), "--rule", rule]) == 0
    stage = Usd.Stage.Open(str(out))
    lamp = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Probes/Lamp").GetChildren()[0])
    assert len(lamp.GetCurveVertexCountsAttr().Get()) == lamp_segments  # rings or box edges
    corner = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Probes/Corner").GetChildren()[0])
    local = np.array(corner.GetPointsAttr().Get())
    centre = (local.min(axis=0) + local.max(axis=0)) / 2
    # Corner: boxOffset (0.5, 0, 0) under x-scale 1.5; eevee ignores it, hdrp moves the box
    # 0.5 world units (1/3 local), godot 0.5 local units.
    expected = {"hdrp": 0.5 / 1.5, "eevee": 0.0, "godot": 0.5}.get(rule)
    if expected is not None:
        assert centre == pytest.approx((expected, 0, 0), abs=1e-5)


def test_tiled_bake_with_an_engine_rule_equals_the_one_machine_bake(tmp_path):
    one, tiled = tmp_path / "one.usda", tmp_path / "tiled.usda"
    assert main(["bake", str(SAMPLE), "-o", str(one), "--quiet", "--rule", "eevee"]) == 0
    assert main(["bake", str(SAMPLE), "-o", str(tiled), "--quiet", "--rule", "eevee",
                 "--tile", "4"]) == 0
    a, b = Usd.Stage.Open(str(one)), Usd.Stage.Open(str(tiled))
    for path in ("/World/Floor", "/World/Ball", "/World/Crates/A", "/World/Scatter"):
        wa, wb = weights_of(a.GetPrimAtPath(path)), weights_of(b.GetPrimAtPath(path))
        assert wa[0] == wb[0]
        np.testing.assert_allclose(wa[1], wb[1], atol=1e-7)
        np.testing.assert_allclose(wa[2], wb[2], atol=1e-7)


def test_bake_reports_values_it_reads_otherwise(tmp_path, capsys):
    stage = new_stage(tmp_path / "odd.usda")
    add_probe(stage, "/World/P", (-5, -5, -5), (5, 5, 5), weight=1.5, falloff=2.0)
    stage.GetPrimAtPath("/World/P").GetAttribute("reflectionProbe:shape").Set("cone")
    add_grid(stage, "/World/Grid", 0, 4, 5, 0, 1, 2)
    stage.Save()
    assert main(["bake", str(tmp_path / "odd.usda"), "-o", str(tmp_path / "x.usda"), "--rule",
                 "hdrp", "--json"]) == 0
    warnings = {n["reason"] for n in json.loads(capsys.readouterr().out)["probes"]["warnings"]}
    assert {"reflectionProbe:weight 1.5 is outside [0, 1]: baked clamped",
            "reflectionProbe:falloff 2 is outside (0, 1]: baked clamped",
            "reflectionProbe:shape is 'cone', neither box nor sphere: baked as box"} <= warnings


@pytest.mark.parametrize("rule", ["urp", "hdrp"])
def test_a_sphere_with_radius_zero_takes_no_part(tmp_path, capsys, rule):
    stage = new_stage(tmp_path / "flat.usda")
    add_probe(stage, "/World/S", (-5, -5, -5), (5, 5, 5), shape="sphere", radius=0.0)
    add_grid(stage, "/World/Grid", 0, 4, 5, 0, 1, 2)
    stage.Save()
    assert main(["bake", str(tmp_path / "flat.usda"), "-o", str(tmp_path / "x.usda"), "--rule",
                 rule, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [n["path"] for n in report["probes"]["excluded"]] == ["/World/S"]
    assert "radius is 0" in report["probes"]["excluded"][0]["reason"]


def test_urp_bakes_a_sphere_as_its_bounding_box_and_says_so(tmp_path, capsys):
    stage = new_stage(tmp_path / "ball.usda")
    add_probe(stage, "/World/S", (-5, -5, -5), (5, 5, 5), shape="sphere", radius=3.0)
    add_grid(stage, "/World/Grid", 0, 5, 11, 0, 1, 3)
    stage.Save()
    assert main(["bake", str(tmp_path / "ball.usda"), "-o", str(tmp_path / "x.usda"),
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert any("bounding box (6 on each side)" in n["reason"] for n in report["probes"]["warnings"])
    baked = Usd.Stage.Open(str(tmp_path / "x.usda"))
    _, w, _ = weights_of(baked.GetPrimAtPath("/World/Grid"))
    assert w[5, 0] == pytest.approx(0.5)  # x = 2.5: 0.5 inside the box's +X face, blend 1
