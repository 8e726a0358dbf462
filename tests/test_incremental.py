"""Incremental bakes: the live engine's dirty sets, random edits against full bakes, and
``bake --incremental PREVIOUS`` round trips."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import SAMPLES
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import add_grid, add_probe, new_stage

from usdprobe.bake.fingerprints import Fingerprints, fingerprint_items, read_fingerprints
from usdprobe.bake.incremental import compute_dirty, incremental_bake
from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.core.rules import get_rule
from usdprobe.live.engine import LiveBake
from usdprobe.source.probes import read_probes
from usdprobe.source.walk import bake_time, renderable_prims

WEIGHTS = "primvars:reflectionProbe:weights"
SKY = "primvars:reflectionProbe:skyWeight"


def _values(attr):
    if not attr or not attr.HasValue():
        return None
    samples = attr.GetTimeSamples()
    if samples:
        return {t: np.asarray(attr.Get(t), float).tolist() for t in samples}
    return np.asarray(attr.Get(), float).tolist()


def bindings(stage: Usd.Stage, time=None) -> dict:
    """Every bake item's composed binding: targets, weights, sky, interpolation, rule."""
    table = {}
    for item in renderable_prims(stage, bake_time(time))[0]:
        prim = item.prim
        rel = prim.GetRelationship("reflectionProbe:probes")
        weights = prim.GetAttribute(WEIGHTS)
        rule = prim.GetAttribute("reflectionProbe:rule")
        table[str(prim.GetPath())] = (
            [str(t) for t in rel.GetTargets()] if rel else None,
            _values(weights),
            weights.GetMetadata("interpolation") if weights and weights.HasValue() else None,
            _values(prim.GetAttribute(SKY)), rule.Get() if rule else None)
    return table


def full_bake_bindings(stage: Usd.Stage, options: BakeOptions) -> dict:
    """Bindings of a fresh full bake of a copy of ``stage``'s root layer (not its session layer)."""
    copy = Sdf.Layer.CreateAnonymous("copy.usda")
    copy.TransferContent(stage.GetRootLayer())
    fresh = Usd.Stage.Open(copy)
    fresh.SetEditTarget(Usd.EditTarget(fresh.GetSessionLayer()))
    bake_stage(fresh, options)
    return bindings(fresh, options.time)


def assert_equal_bindings(got: dict, expected: dict) -> None:
    assert got.keys() == expected.keys()
    for path, want in expected.items():
        have = got[path]
        assert have[0] == want[0], f"{path}: targets {have[0]} != {want[0]}"
        assert have[2:] == want[2:] or (np.allclose(have[3], want[3]) and have[2] == want[2]
                                        and have[4] == want[4]), f"{path}: sky/rule differ"
        assert (have[1] is None) == (want[1] is None), f"{path}: weights {have[1]} vs {want[1]}"
        if want[1] is not None:
            assert np.array_equal(np.asarray(have[1]), np.asarray(want[1])), f"{path}: weights differ"


def row_scene() -> Usd.Stage:
    """Ten 5 × 5 grids along x (M0 at x 0..5, M1 at 10..15, …) under /World/Geo, probes A at
    M0–M1, B at M4, C at M7."""
    stage = Usd.Stage.CreateInMemory("row.usda")
    UsdGeom.Xform.Define(stage, "/World")
    UsdGeom.Xform.Define(stage, "/World/Geo")
    for i in range(10):
        add_grid(stage, f"/World/Geo/M{i}", x0=10 * i, x1=10 * i + 5, nx=5, z0=0, z1=5, nz=5)
    add_probe(stage, "/World/Probes/A", (-1, -1, -1), (16, 2, 6), blend=2.0)
    add_probe(stage, "/World/Probes/B", (39, -1, -1), (46, 2, 6), importance=2)
    add_probe(stage, "/World/Probes/C", (69, -1, -1), (76, 2, 6))
    return stage


def translate(stage, path, value):
    prim = stage.GetPrimAtPath(path)
    ops = UsdGeom.Xformable(prim).GetOrderedXformOps()
    op = ops[0] if ops else UsdGeom.Xformable(prim).AddTranslateOp()
    op.Set(Gf.Vec3d(*value))


@pytest.fixture
def live():
    stage = row_scene()
    with LiveBake(stage) as engine:
        yield engine


# --------------------------------------------------------------------------- constructed cases


def test_first_bake_binds_everything_and_matches_a_full_bake(live):
    assert live.last.paths == {f"/World/Geo/M{i}" for i in range(10)}
    assert_equal_bindings(bindings(live.stage), full_bake_bindings(live.stage, live.options))
    assert live.stage.GetRootLayer().ExportToString().count("ReflectionProbeBindingAPI") == 0


def test_moving_a_probe_dirties_what_its_old_and_new_volumes_meet(live):
    translate(live.stage, "/World/Probes/B", (62.5, 0.5, 2.5))  # from M4 to M6
    assert live.pending
    result = live.refresh()
    assert result.paths == {"/World/Geo/M4", "/World/Geo/M6"}
    assert result.fingerprinted == 0  # no mesh changed: fingerprints reused
    assert_equal_bindings(bindings(live.stage), full_bake_bindings(live.stage, live.options))


def test_resizing_and_importance_dirty_the_overlapping_items(live):
    live.stage.GetPrimAtPath("/World/Probes/C").GetAttribute("reflectionProbe:boxSize").Set(
        Gf.Vec3f(30, 3, 7))  # now 57.5 .. 87.5: meets M6, M7, M8
    assert live.refresh().paths == {"/World/Geo/M6", "/World/Geo/M7", "/World/Geo/M8"}
    live.stage.GetPrimAtPath("/World/Probes/A").GetAttribute("reflectionProbe:importance").Set(5)
    assert live.refresh().paths == {"/World/Geo/M0", "/World/Geo/M1"}
    assert_equal_bindings(bindings(live.stage), full_bake_bindings(live.stage, live.options))


def test_adding_and_removing_probes(live):
    add_probe(live.stage, "/World/Probes/D", (19, -1, -1), (36, 2, 6))
    assert live.refresh().paths == {"/World/Geo/M2", "/World/Geo/M3"}
    live.stage.RemovePrim("/World/Probes/A")
    assert live.refresh().paths == {"/World/Geo/M0", "/World/Geo/M1"}
    assert_equal_bindings(bindings(live.stage), full_bake_bindings(live.stage, live.options))


def test_mesh_edits_dirty_that_mesh_and_a_parent_transform_its_children(live):
    stage = live.stage
    UsdGeom.Mesh(stage.GetPrimAtPath("/World/Geo/M9")).GetPointsAttr().Set(
        [Gf.Vec3f(70 + i % 5, 0, i // 5) for i in range(25)])  # into C
    result = live.refresh()
    assert result.paths == {"/World/Geo/M9"} and result.fingerprinted == 1
    translate(stage, "/World/Geo/M2", (0, 0, 0.5))
    assert live.refresh().paths == {"/World/Geo/M2"}
    translate(stage, "/World/Geo", (1, 0, 0))  # an ancestor's transform: every mesh moves
    result = live.refresh()
    assert result.fingerprinted == 10 and result.paths == {f"/World/Geo/M{i}" for i in range(10)}
    assert set(result.dirty.reasons.values()) == {"inputs"}
    assert_equal_bindings(bindings(stage), full_bake_bindings(stage, live.options))


def test_adding_and_removing_meshes(live):
    stage = live.stage
    add_grid(stage, "/World/Geo/New", x0=40, x1=45, nx=3, z0=0, z1=5, nz=3)
    assert live.refresh().paths == {"/World/Geo/New"}
    stage.RemovePrim("/World/Geo/M4")
    result = live.refresh()
    assert result.paths == set() and result.cleared == ("/World/Geo/M4",)
    assert not stage.GetSessionLayer().GetPrimAtPath("/World/Geo/M4")
    assert_equal_bindings(bindings(stage), full_bake_bindings(stage, live.options))


def test_invisible_mesh_loses_its_binding_and_regains_it(live):
    stage = live.stage
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Geo/M0")).MakeInvisible()
    assert live.refresh().cleared == ("/World/Geo/M0",)
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Geo/M0")).MakeVisible()
    assert live.refresh().paths == {"/World/Geo/M0"}
    assert_equal_bindings(bindings(stage), full_bake_bindings(stage, live.options))


def test_edits_no_rule_reads_dirty_nothing_and_own_writes_are_ignored(live):
    stage = live.stage
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Geo/M1"))
    mesh.CreateDisplayColorPrimvar().Set([(1, 0, 0)])
    mesh.GetDoubleSidedAttr().Set(True)
    stage.GetPrimAtPath("/World/Probes/A").GetAttribute("reflectionProbe:intensity").Set(2.0)
    stage.GetPrimAtPath("/World/Geo").SetCustomDataByKey("note", "hello")
    assert not live.pending
    assert live.refresh().paths == set()
    translate(stage, "/World/Probes/C", (72.5, 0.5, 2.6))
    live.refresh()
    assert not live.pending  # the engine's writes raised notices; none was taken for an edit


def test_on_dirty_is_called_from_the_notice_and_close_stops_listening():
    stage = row_scene()
    calls = []
    engine = LiveBake(stage, on_dirty=calls.append)
    translate(stage, "/World/Probes/A", (0, 0, 0))
    assert calls == [engine]
    engine.close()
    translate(stage, "/World/Probes/A", (1, 0, 0))
    assert len(calls) == 1


def _near_tie_scene(grow) -> Usd.Stage:
    """Mesh M under probes A (/World/Pc) and C (/World/Pa), and B (/World/Pb) far from it;
    ``grow`` lengthens the z sizes of B, A, C so their order keys nearly tie."""
    stage = Usd.Stage.CreateInMemory("ties.usda")
    UsdGeom.Xform.Define(stage, "/World")
    add_grid(stage, "/World/M", x0=0, x1=10, nx=6, z0=0, z1=10, nz=6)
    add_grid(stage, "/World/Far", x0=100, x1=101, nx=2, z0=0, z1=1, nz=2)
    add_probe(stage, "/World/Pc", (-4, -5, -5), (6, 5, 5 + grow[1]), blend=3.0)  # A
    add_probe(stage, "/World/Pb", (200, -5, -5), (210, 5, 5 + grow[0]), blend=3.0)  # B, far
    add_probe(stage, "/World/Pa", (4, -5, -5), (14, 5, 5 + grow[2]), blend=3.0)  # C
    return stage


def _assert_removing_b_reorders_a_and_c(stage: Usd.Stage, options: BakeOptions) -> None:
    """Removing B re-bakes M for the order of A and C alone, and equals a full bake."""
    with LiveBake(stage, options) as engine:
        before = bindings(stage)["/World/M"][0]
        stage.RemovePrim("/World/Pb")
        result = engine.refresh()
        assert result.paths == {"/World/M"}
        assert result.dirty.reasons["/World/M"].startswith("order ")
        after = bindings(stage)["/World/M"][0]
        assert before == ["/World/Pc", "/World/Pa"] and after == ["/World/Pa", "/World/Pc"]
        assert_equal_bindings(bindings(stage), full_bake_bindings(stage, options))


def test_forward_plus_reorder_of_unchanged_probes_is_dirtied():
    """Forward+ ties on |diagonal|² group around the smallest of a run (SPEC's relative
    1e-6): with B (smallest, far from M) present, {B, A} tie and C, 1.5e-6 above B, does
    not, so A comes before C; removing B makes A the anchor, A and C tie, and the path
    puts C (/World/Pa) first. Unchanged probes reorder, and M must be re-baked."""
    # Sizes so that diag² of B, A, C are 300·(1, 1 + 0.75e-6, 1 + 1.5e-6).
    stage = _near_tie_scene([np.sqrt(100 + 300.0 * f) - 10 for f in (0.0, 0.75e-6, 1.5e-6)])
    probes, _ = read_probes(stage, bake_time(None), "ignore")
    names = [probes.volumes[i].path for i in get_rule("urp-forward-plus").probes(probes).order]
    assert names.index("/World/Pc") < names.index("/World/Pa")  # A before C with B present
    _assert_removing_b_reorders_a_and_c(stage, BakeOptions(rule="urp-forward-plus"))


def test_an_engine_rules_exact_order_does_not_depend_on_other_probes():
    """Godot compares its float32 |size/2| exactly (SPEC §9 v3): the Forward+ scene above,
    under godot, orders A before C with or without B, so removing B (which reaches nothing)
    re-bakes nothing — and still equals a full bake."""
    # z sizes 10 + g so that |size/2| of B, A, C is √75 · (1, 1 + 0.75e-6, 1 + 1.5e-6).
    stage = _near_tie_scene([2 * (np.sqrt(75 * (1 + f) ** 2 - 50) - 5) for f in (0.0, 0.75e-6, 1.5e-6)])
    options = BakeOptions(rule="godot")
    with LiveBake(stage, options) as engine:
        before = bindings(stage)["/World/M"][0]
        stage.RemovePrim("/World/Pb")
        assert engine.refresh().paths == set()
        assert bindings(stage)["/World/M"][0] == before == ["/World/Pc", "/World/Pa"]
        assert_equal_bindings(bindings(stage), full_bake_bindings(stage, options))


def test_compute_dirty_without_previous_or_with_new_options_is_everything():
    stage = row_scene()
    new = fingerprint_items(stage, BakeOptions())
    assert compute_dirty(None, new, get_rule("urp")).paths == set(new.items)
    other = fingerprint_items(stage, BakeOptions(rule="urp-forward-plus"))
    assert compute_dirty(new, other, get_rule("urp-forward-plus")).paths == set(new.items)
    assert compute_dirty(new, fingerprint_items(stage, BakeOptions()), get_rule("urp")).paths == set()


@pytest.mark.parametrize("rule", ["urp-forward-plus", "hdrp"])  # order keys 2 and 3 wide
def test_fingerprints_round_trip_through_layer_custom_data(tmp_path, rule):
    stage = row_scene()
    hidden = stage.GetPrimAtPath("/World/Probes").GetChildren()[0]
    visibility = UsdGeom.Imageable(hidden).GetVisibilityAttr()
    visibility.Set(UsdGeom.Tokens.inherited, 1.0)
    visibility.Set(UsdGeom.Tokens.invisible, 2.0)  # takes part at 1, not at 2
    prints = fingerprint_items(stage, BakeOptions(frames=(1.0, 2.0), rule=rule))
    assert prints.probes[str(hidden.GetPath())].keys[1] is None
    layer = Sdf.Layer.CreateNew(str(tmp_path / "f.usda"))
    from usdprobe.bake.fingerprints import fingerprint_entries
    from usdprobe.sink.layers import write_layer_data

    write_layer_data(layer, fingerprint_entries(prints))
    layer.Save()
    back = read_fingerprints(Sdf.Layer.OpenAsAnonymous(str(tmp_path / "f.usda")))
    assert isinstance(back, Fingerprints)
    assert back.options == prints.options
    assert {p: i.digest for p, i in back.items.items()} == {p: i.digest for p, i in prints.items.items()}
    assert back.probes.keys() == prints.probes.keys()
    for path, probe in prints.probes.items():
        assert back.probes[path].keys == probe.keys
        assert back.probes[path].digest == probe.digest
        assert np.array_equal(back.probes[path].lo, probe.lo)
        assert np.array_equal(back.probes[path].hi, probe.hi)


# --------------------------------------------------------------------------- random edits


def _random_edit(rng, stage, counter):
    probes = [p for p in stage.GetPrimAtPath("/World/Probes").GetChildren()]
    meshes = [p for p in stage.GetPrimAtPath("/World/Geo").GetChildren()]
    kind = rng.choice(["move", "resize", "importance", "add_probe", "remove_probe", "add_mesh",
                       "remove_mesh", "move_mesh", "points", "blend"])
    sizes = [4.0, 6.0, 9.0]  # few sizes: equal volumes, ties decided by area and path
    if kind in ("move", "resize", "importance", "remove_probe", "blend") and not probes:
        kind = "add_probe"
    if kind in ("remove_mesh", "move_mesh", "points") and not meshes:
        kind = "add_mesh"
    if kind == "move":
        translate(stage, rng.choice(probes).GetPath(), rng.uniform(-2, 42, 3) * (1, 0.1, 0.2))
    elif kind == "resize":
        rng.choice(probes).GetAttribute("reflectionProbe:boxSize").Set(
            Gf.Vec3f(float(rng.choice(sizes)), 4.0, float(rng.choice(sizes))))
    elif kind == "importance":
        rng.choice(probes).GetAttribute("reflectionProbe:importance").Set(int(rng.integers(1, 4)))
    elif kind == "blend":
        rng.choice(probes).GetAttribute("reflectionProbe:blendDistance").Set(float(rng.choice([0, 0.5, 2])))
    elif kind == "add_probe":
        centre = rng.uniform(0, 40, 3) * (1, 0.05, 0.1)
        half = np.array([rng.choice(sizes), 4.0, rng.choice(sizes)]) / 2
        add_probe(stage, f"/World/Probes/N{counter}", centre - half, centre + half,
                  importance=int(rng.integers(1, 3)), blend=float(rng.choice([0, 1, 2])))
    elif kind == "remove_probe":
        stage.RemovePrim(rng.choice(probes).GetPath())
    elif kind == "add_mesh":
        x = float(rng.uniform(0, 40))
        add_grid(stage, f"/World/Geo/N{counter}", x0=x, x1=x + float(rng.uniform(1, 6)), nx=4,
                 z0=0, z1=3, nz=3)
    elif kind == "remove_mesh":
        stage.RemovePrim(rng.choice(meshes).GetPath())
    elif kind == "move_mesh":
        translate(stage, rng.choice(meshes).GetPath(), (float(rng.uniform(-10, 10)), 0, 0))
    else:
        mesh = UsdGeom.Mesh(rng.choice(meshes))
        points = np.asarray(mesh.GetPointsAttr().Get(), np.float32)
        mesh.GetPointsAttr().Set(points + rng.uniform(-1.5, 1.5, points.shape).astype(np.float32))
    return kind


@pytest.mark.parametrize("rule", ["urp", "urp-forward-plus", "hdrp", "godot", "eevee", "bevy"])
def test_random_edit_sequences_equal_a_full_bake(rule):
    rng = np.random.default_rng(20260611 + len(rule))
    stage = Usd.Stage.CreateInMemory("random.usda")
    UsdGeom.Xform.Define(stage, "/World")
    UsdGeom.Xform.Define(stage, "/World/Probes")
    UsdGeom.Xform.Define(stage, "/World/Geo")
    for i in range(8):
        x = 5.0 * i
        add_grid(stage, f"/World/Geo/M{i}", x0=x, x1=x + 4, nx=4, z0=0, z1=3, nz=3)
    for i in range(5):
        centre = np.array([8.0 * i + 2, 0, 1.5])
        add_probe(stage, f"/World/Probes/P{i}", centre - (3, 2, 3), centre + (3, 2, 3),
                  importance=1 + i % 2, blend=1.0)
    options = BakeOptions(rule=rule)
    kinds = set()
    with LiveBake(stage, options) as engine:
        for step in range(40):
            for _ in range(int(rng.integers(1, 3))):  # sometimes two edits per refresh
                kinds.add(_random_edit(rng, stage, step))
            engine.refresh()
            assert not engine.pending
            assert_equal_bindings(bindings(stage), full_bake_bindings(stage, options))
    assert len(kinds) >= 9, kinds


def test_random_edits_with_frames_and_rotation_honor():
    rng = np.random.default_rng(7)
    stage = row_scene()
    translate(stage, "/World/Probes/A", (7.5, 0.5, 2.5))
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Probes/A")).GetOrderedXformOps()[0].Set(
        Gf.Vec3d(30, 0.5, 2.5), 10.0)  # animated: A moves between frame 1 and 10
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Probes/A")).GetOrderedXformOps()[0].Set(
        Gf.Vec3d(7.5, 0.5, 2.5), 1.0)
    options = BakeOptions(frames=(1.0, 10.0), rotation="honor")
    with LiveBake(stage, options) as engine:
        assert_equal_bindings(bindings(stage), full_bake_bindings(stage, options))
        for _ in range(10):
            probe = f"/World/Probes/{rng.choice(['B', 'C'])}"
            translate(stage, probe, rng.uniform(0, 90, 3) * (1, 0.01, 0.05))
            engine.refresh()
            assert_equal_bindings(bindings(stage), full_bake_bindings(stage, options))


# --------------------------------------------------------------------------- --incremental


def _room(tmp_path):
    folder = tmp_path / "room"
    shutil.copytree(SAMPLES, folder)
    return folder / "room.usda"


def _cli_json(capsys, *argv) -> dict:
    capsys.readouterr()
    assert main(["bake", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _file_bindings(path) -> dict:
    return bindings(Usd.Stage.Open(str(path), Usd.Stage.LoadAll))


def test_full_bake_stores_fingerprints(tmp_path, capsys):
    room = _room(tmp_path)
    _cli_json(capsys, room, "-o", tmp_path / "a.usda")
    prints = read_fingerprints(Sdf.Layer.FindOrOpen(str(tmp_path / "a.usda")))
    assert prints is not None and "/World/Room/Floor" in prints.items
    assert prints.probes


def test_incremental_round_trip_after_moving_a_probe(tmp_path, capsys):
    room = _room(tmp_path)
    _cli_json(capsys, room, "-o", tmp_path / "a.usda")
    unchanged = _cli_json(capsys, room, "-o", tmp_path / "same.usda", "--incremental", tmp_path / "a.usda")
    assert unchanged["incremental"]["rebaked"] == 0
    assert unchanged["incremental"]["reused"] == unchanged["counts"]["baked"] == 10
    assert_equal_bindings(_file_bindings(tmp_path / "same.usda"), _file_bindings(tmp_path / "a.usda"))

    stage = Usd.Stage.Open(str(room), Usd.Stage.LoadAll)
    translate(stage, "/World/Probes/Table", (0.5, 1.0, 0.0))
    stage.GetRootLayer().Save()
    del stage
    report = _cli_json(capsys, room, "-o", tmp_path / "b.usda", "--incremental", tmp_path / "a.usda")
    _cli_json(capsys, room, "-o", tmp_path / "full.usda")
    inc = report["incremental"]
    assert inc["probesChanged"] == ["/World/Probes/Table"]
    assert 0 < inc["rebaked"] < 10 and inc["rebaked"] + inc["reused"] == 10
    assert report["counts"]["baked"] == 10
    assert_equal_bindings(_file_bindings(tmp_path / "b.usda"), _file_bindings(tmp_path / "full.usda"))
    # b.usda can be PREVIOUS in turn, written over itself
    again = _cli_json(capsys, room, "-o", tmp_path / "b.usda", "--incremental", tmp_path / "b.usda")
    assert again["incremental"]["rebaked"] == 0
    assert_equal_bindings(_file_bindings(tmp_path / "b.usda"), _file_bindings(tmp_path / "full.usda"))


def test_incremental_after_mesh_edit_and_removal(tmp_path, capsys):
    stage = new_stage(tmp_path / "in.usda")
    for i in range(6):
        add_grid(stage, f"/World/M{i}", x0=10 * i, x1=10 * i + 5, nx=4, nz=4)
    add_probe(stage, "/World/P", (-1, -1, -1), (26, 2, 6))
    stage.GetRootLayer().Save()
    _cli_json(capsys, tmp_path / "in.usda", "-o", tmp_path / "a.usda", "--rule", "urp-forward-plus")
    translate(stage, "/World/M0", (0, 0, 3))
    stage.RemovePrim("/World/M5")
    add_grid(stage, "/World/Extra", x0=3, x1=4, nx=2, nz=2)
    stage.GetRootLayer().Save()
    report = _cli_json(capsys, tmp_path / "in.usda", "-o", tmp_path / "b.usda", "--rule", "urp-forward-plus",
                       "--incremental", tmp_path / "a.usda")
    assert report["incremental"]["reasons"] == {"inputs": 1, "new": 1}
    assert report["incremental"]["removed"] == 1 and report["incremental"]["reused"] == 4
    _cli_json(capsys, tmp_path / "in.usda", "-o", tmp_path / "full.usda", "--rule", "urp-forward-plus")
    assert_equal_bindings(_file_bindings(tmp_path / "b.usda"), _file_bindings(tmp_path / "full.usda"))
    assert not Sdf.Layer.FindOrOpen(str(tmp_path / "b.usda")).GetPrimAtPath("/World/M5")


def test_incremental_with_other_options_or_no_fingerprints_rebakes_everything(tmp_path, capsys):
    room = _room(tmp_path)
    _cli_json(capsys, room, "-o", tmp_path / "a.usda")
    other = _cli_json(capsys, room, "-o", tmp_path / "b.usda", "--rule", "urp-forward-plus",
                      "--incremental", tmp_path / "a.usda")
    assert other["incremental"]["rebaked"] == 10 and other["incremental"]["reasons"] == {"options": 10}
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "a.usda"))
    layer.customLayerData = {}
    layer.Save()
    bare = _cli_json(capsys, room, "-o", tmp_path / "c.usda", "--incremental", tmp_path / "a.usda")
    assert bare["incremental"]["rebaked"] == 10
    assert any("no usdprobe fingerprints" in n for n in bare["notes"])


def test_incremental_instances_and_frames(tmp_path, capsys):
    """The room has a reference, a payload and a variant; bake two frames, move a probe."""
    room = _room(tmp_path)
    _cli_json(capsys, room, "-o", tmp_path / "a.usda", "--frames", "1:2")
    stage = Usd.Stage.Open(str(room), Usd.Stage.LoadAll)
    stage.GetPrimAtPath("/World/Probes/Left").GetAttribute("reflectionProbe:importance").Set(3)
    stage.GetRootLayer().Save()
    del stage
    report = _cli_json(capsys, room, "-o", tmp_path / "b.usda", "--frames", "1:2",
                       "--incremental", tmp_path / "a.usda")
    assert report["incremental"]["reused"] > 0
    _cli_json(capsys, room, "-o", tmp_path / "full.usda", "--frames", "1:2")
    assert_equal_bindings(_file_bindings(tmp_path / "b.usda"), _file_bindings(tmp_path / "full.usda"))


def test_incremental_bake_function_in_place_previous(tmp_path):
    stage = new_stage(tmp_path / "in.usda")
    for i in range(3):
        add_grid(stage, f"/World/M{i}", x0=10 * i, x1=10 * i + 5, nx=3, nz=3)
    add_probe(stage, "/World/P", (-1, -1, -1), (6, 2, 6))
    from usdprobe.bake.incremental import bake_with_fingerprints

    bake_with_fingerprints(stage)  # in place: the root layer holds bindings and fingerprints
    translate(stage, "/World/P", (12.5, 0.5, 2.5))
    report = incremental_bake(stage, stage.GetRootLayer())
    assert report.incremental["rebaked"] == 2 and report.incremental["reused"] == 1
    assert_equal_bindings(bindings(stage), full_bake_bindings(stage, BakeOptions()))


def test_incremental_missing_previous_is_a_usage_error(tmp_path, capsys):
    room = _room(tmp_path)
    assert main(["bake", str(room), "-o", str(tmp_path / "b.usda"), "--incremental",
                 str(tmp_path / "nope.usda")]) == 2
    assert "nope.usda: no such file" in capsys.readouterr().err


def test_incremental_texture_mode_copies_the_reused_textures(tmp_path, capsys):
    room = _room(tmp_path)
    _cli_json(capsys, room, "-o", tmp_path / "a.usda", "--mode", "texture", "--texture-size", "8")
    stage = Usd.Stage.Open(str(room), Usd.Stage.LoadAll)
    translate(stage, "/World/Probes/Table", (0.5, 1.0, 0.0))
    stage.GetRootLayer().Save()
    del stage
    report = _cli_json(capsys, room, "-o", tmp_path / "b.usda", "--mode", "texture", "--texture-size", "8",
                       "--incremental", tmp_path / "a.usda")
    assert report["incremental"]["reused"] > 0
    baked = Usd.Stage.Open(str(tmp_path / "b.usda"), Usd.Stage.LoadAll)
    textures = 0
    for item in renderable_prims(baked, bake_time(None))[0]:
        asset = item.prim.GetAttribute("primvars:reflectionProbe:weightsTexture")
        if asset and asset.HasAuthoredValue():
            textures += 1
            assert asset.Get().path.startswith("./b.textures/")
            assert asset.Get().resolvedPath, asset.Get().path
    assert textures > 0 and report["incremental"]["reused"] > 0


def test_live_history_is_bounded(live, monkeypatch):
    """A usdview session refreshes for hours: only the last HISTORY refreshes are kept."""
    from usdprobe.live import engine as live_engine

    for k in range(live_engine.HISTORY + 5):
        translate(live.stage, "/World/Probes/C", (72.5 + 0.01 * (k + 1), 0.5, 2.5))
        live.refresh()
    assert len(live.history) == live_engine.HISTORY
    assert live.history[-1] is live.last
