"""A texture bake is one transaction: its layer and its texture folder appear together; what
no layer points at any more (an earlier bake's folder, a killed bake's staging) goes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pxr import Sdf

from usdprobe.cli.app import main

from .scene import grids_scene

TEXTURE = ["--mode", "texture", "--texture-size", "8", "--quiet"]


@pytest.fixture
def scene(tmp_path):
    return grids_scene(tmp_path / "in" / "grids.usda", meshes=3, side=5)


def _folders(out: Path) -> list[str]:
    folder = out.with_name(out.stem + ".textures")
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def _assets(out: Path) -> set[str]:
    layer = Sdf.Layer.OpenAsAnonymous(str(out))
    found = set()
    for prim in layer.rootPrims[0].nameChildren:
        attr = prim.attributes.get("primvars:reflectionProbe:weightsTexture")
        if attr is not None and isinstance(attr.default, Sdf.AssetPath):  # (not a block)
            found.add(attr.default.path)
    return found


def test_each_bake_has_its_folder_and_the_old_one_goes(scene, tmp_path):
    out = tmp_path / "grids.probes.usda"
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE]) == 0
    (first,) = _folders(out)
    assert {a.split("/")[2] for a in _assets(out)} == {first}
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE]) == 0
    assert _folders(out) == [first]  # the same textures: the same folder, the same layer
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE[:3], "16", "--quiet"]) == 0
    (second,) = _folders(out)
    assert second != first and {a.split("/")[2] for a in _assets(out)} == {second}
    for asset in _assets(out):
        assert (out.parent / asset).is_file()


def test_a_vertex_rebake_over_a_texture_output_leaves_nothing_of_it(scene, tmp_path):
    out = tmp_path / "grids.probes.usda"
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE]) == 0
    assert _assets(out)
    assert main(["bake", str(scene), "-o", str(out), "--quiet"]) == 0
    assert not _assets(out)
    assert not out.with_name("grids.probes.textures").exists()


def test_a_failed_bake_keeps_the_old_layer_and_its_textures(scene, tmp_path):
    out = tmp_path / "grids.probes.usda"
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE]) == 0
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    # The layer cannot replace a folder: the bake fails at its very last step.
    out.rename(tmp_path / "kept.usda")
    out.mkdir()
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE[:3], "16", "--quiet"]) == 2
    out.rmdir()
    (tmp_path / "kept.usda").rename(out)
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before
    assert not [p for p in tmp_path.rglob(".*")]


def test_a_killed_bakes_staging_folder_is_removed_by_the_next(scene, tmp_path):
    out = tmp_path / "grids.probes.usda"
    big = grids_scene(tmp_path / "in" / "big.usda", meshes=40, side=40)
    bake = subprocess.Popen([sys.executable, "-m", "usdprobe", "bake", str(big), "-o", str(out),
                             "--mode", "texture", "--texture-size", "64", "--quiet"])
    deadline = time.time() + 20
    while not [p for p in _folders(out) if p.startswith(".")] and time.time() < deadline:
        time.sleep(0.005)
    os.kill(bake.pid, signal.SIGKILL)  # the staging folder exists before the bake starts
    bake.wait()
    assert [p for p in _folders(out) if p.startswith(".")], "the killed bake left no staging"
    assert main(["bake", str(scene), "-o", str(out), *TEXTURE]) == 0
    assert len(_folders(out)) == 1 and not _folders(out)[0].startswith(".")
