"""A tile job opens only its tile's prims (a population mask, expanded along relationships)
and takes the probes from the parent, and the stitched output still equals a one-machine
bake: native instances and PointInstancers, skinned meshes, variants and payloads, several
frames, and a stage-wide probe order (issue 23 target 3)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import SAMPLES, SHARED
from pxr import Sdf, Usd
from scenes import add_grid, add_probe, new_stage, wrap_with_probes

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.tiles import TileJob, bake_tile
from usdprobe.cli.app import main
from usdprobe.sink.layers import open_layer, open_stage
from usdprobe.source.items import read_frames

ASSETS = SHARED / "assets"
BINDING = re.compile(r"reflectionProbe:")


def _bindings(path) -> dict:
    """Every binding property of the composed output, at every time it has a value."""
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    found = {}
    for prim in stage.Traverse():
        for prop in prim.GetProperties():
            if not BINDING.search(prop.GetName()):
                continue
            key = f"{prim.GetPath()}.{prop.GetName()}"
            if isinstance(prop, Usd.Relationship):
                found[key] = [str(t) for t in prop.GetTargets()]
                continue
            times = prop.GetTimeSamples() or [Usd.TimeCode.Default()]
            found[key] = [(str(t), None if prop.Get(t) is None else np.asarray(prop.Get(t)).tolist())
                          for t in times]
    return found


def _tiled_equals_one(tmp_path, capsys, scene, tile: float, *extra: str) -> dict:
    one, tiled = tmp_path / "one.usda", tmp_path / "tiled.usda"
    assert main(["bake", str(scene), "-o", str(one), "--quiet", "--no-fingerprints", *extra]) == 0
    capsys.readouterr()
    assert main(["bake", str(scene), "-o", str(tiled), "--json", "--tile", str(tile), "--jobs", "2",
                 *extra]) == 0
    report = json.loads(capsys.readouterr().out)
    expected = _bindings(one)
    assert expected and _bindings(tiled) == expected
    return report


def _composed(report: dict) -> tuple[int, int]:
    """(most prims a tile job composed, the stage's prims) from the tiled bake's note."""
    note = next(n for n in report["notes"] if "a tile job composed at most" in n)
    most, total = re.search(r"composed at most ([\d,]+) of the stage's ([\d,]+) prims", note).groups()
    return int(most.replace(",", "")), int(total.replace(",", ""))


def test_the_engines_sample_instances_and_point_instancers(tmp_path, capsys):
    for rule in ("urp", "urp-forward-plus", "hdrp", "godot"):
        report = _tiled_equals_one(tmp_path, capsys, SAMPLES / "engines.usda", 2.0, "--rule", rule,
                                   "--frames", "1:3")
        most, total = _composed(report)
        assert most < total


def test_the_room_variants_payloads_and_references(tmp_path, capsys):
    report = _tiled_equals_one(tmp_path, capsys, SAMPLES / "room.usda", 1.5)
    most, total = _composed(report)
    assert most < total


def test_a_forward_plus_grid_of_near_ties(tmp_path, capsys):
    """Forward+ orders every probe of the stage with URP's tolerance: a tile job that read
    only the probes near its tile could order them otherwise. It has them all, as data."""
    stage = new_stage(tmp_path / "grid.usda")
    for k in range(12):
        add_grid(stage, f"/World/Geo/M{k}", 4.0 * k, 4.0 * k + 3, 4, 0, 3, 4)
    for k in range(10):  # sizes within 1e-6 of each other: ties under the tolerance
        x = 5.0 * k
        add_probe(stage, f"/World/Probes/P{k}", (x - 4, -1, -1), (x + 4 + 1e-7 * k, 2, 5))
    stage.GetRootLayer().Save()
    _tiled_equals_one(tmp_path, capsys, tmp_path / "grid.usda", 8.0, "--rule", "urp-forward-plus")


@pytest.mark.skipif(not (ASSETS / "openusd").is_dir(), reason="../shared/assets is not here")
def test_skinned_meshes_find_their_skeleton_through_the_mask(tmp_path, capsys):
    scene = wrap_with_probes(ASSETS / "openusd" / "testUsdSkelBakeSkinning" / "lbs.usda",
                             tmp_path / "lbs_probes.usda")
    _tiled_equals_one(tmp_path, capsys, scene, 0.5, "--frames", "1:30:10")


@pytest.mark.skipif(not (ASSETS / "openusd").is_dir(), reason="../shared/assets is not here")
def test_time_sampled_point_instancers(tmp_path, capsys):
    scene = wrap_with_probes(ASSETS / "openusd" / "testUsdImagingGLVelocityMotion" / "scene.usda",
                             tmp_path / "velocity_probes.usda")
    _tiled_equals_one(tmp_path, capsys, scene, 1.0, "--frames", "0:5")


def test_a_tile_job_composes_its_items_and_no_probe(tmp_path):
    """The job's stage holds its items and their ancestors only; the probes come as data."""
    stage = new_stage(tmp_path / "row.usda")
    for k in range(20):
        add_grid(stage, f"/World/Geo/M{k}", 5.0 * k, 5.0 * k + 4, 3, 0, 4, 3)
    add_probe(stage, "/World/Probes/A", (-1, -1, -1), (101, 2, 5))
    stage.GetRootLayer().Save()
    options = BakeOptions()
    probes = [f.probes for f in read_frames(stage, options.time_codes(), options.rotation)]
    job = TileJob((0, 0), ("/World/Geo/M3", "/World/Geo/M4"), str(tmp_path / "tile_0_0.usdc"))
    report, composed = bake_tile(str(tmp_path / "row.usda"), options, job, probes)
    assert composed == 4  # /World, /World/Geo and the two meshes
    assert [p["path"] for p in report["prims"]] == list(job.paths)
    assert report["prims"][0]["probes"] == ["/World/Probes/A"]
    baked = open_stage(open_layer(str(tmp_path / "tile_0_0.usdc")))
    assert baked.GetPrimAtPath("/World/Geo/M3").HasAPI("ReflectionProbeBindingAPI")
    assert not Sdf.Layer.FindOrOpen(str(tmp_path / "tile_0_0.usdc")).GetPrimAtPath("/World/Geo/M5")
