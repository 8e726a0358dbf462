"""Writes that would replace what the input reads (issue 25 items 1, 11, 14): an output, texture
folder, tile folder or picture that is one of the input's layers or assets, resolved as USD
resolves them, is refused before any work (one line, exit 2), and every file the input uses
is byte-identical afterwards; so are names USD cannot hold and inputs that are not files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom
from scenes import add_grid, add_probe, new_stage

from usdprobe.cli.app import main

from .snapshot import Snapshot


def _exit(argv) -> int:
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return exc.code


def _one_line_error(capsys, *fragments: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usdprobe: error:"), err
    for fragment in fragments:
        assert fragment in err, err
    return err


@pytest.fixture
def base(tmp_path) -> Path:
    """base.usda: a probe and a grid, with a cubemap asset beside it."""
    path = tmp_path / "base.usda"
    stage = new_stage(path)
    probe = add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11))
    (tmp_path / "cube.exr").write_bytes(b"not really an image, but a file the input uses")
    probe.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath("./cube.exr"))
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    return path


def _layer(path: Path, text: str) -> Path:
    path.write_text("#usda 1.0\n" + text)
    return path


def _composing(tmp_path: Path, how: str) -> Path:
    """top.usda, which composes base.usda ``how``."""
    arcs = {
        "sublayer": '(\n    subLayers = [@./base.usda@]\n)\n',
        "reference": 'def "R" (references = @./base.usda@</World>) {}\n',
        "payload": 'def "R" (payload = @./base.usda@</World>) {}\n',
        "variant": ('def "R" (\n    variants = { string v = "a" }\n    prepend variantSets = "v"\n'
                    ') {\n    variantSet "v" = {\n        "a" {}\n'
                    '        "b" (references = @./base.usda@</World>) {}\n    }\n}\n'),
    }
    return _layer(tmp_path / "top.usda", arcs[how])


@pytest.mark.parametrize("how", ["sublayer", "reference", "payload", "variant"])
def test_an_output_that_the_input_composes_is_refused(tmp_path, base, capsys, how):
    top = _composing(tmp_path, how)
    snap = Snapshot(top)
    assert base in snap.files or how == "variant"
    assert _exit(["bake", top, "-o", base]) == 2
    _one_line_error(capsys, f"output {base} is a file", "composes", "write to another file")
    snap.assert_unchanged()
    stage = Usd.Stage.Open(str(base))
    assert stage.GetPrimAtPath("/World/G")  # base.usda as it was


def test_the_same_file_by_another_name_is_refused(tmp_path, base, capsys):
    top = _composing(tmp_path, "sublayer")
    (tmp_path / "link.usda").symlink_to(base)
    os.link(base, tmp_path / "hard.usda")
    snap = Snapshot(top)
    for name in ("link.usda", "hard.usda", "./sub/../base.usda"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert _exit(["bake", top, "-o", tmp_path / name]) == 2, name
        _one_line_error(capsys, "composes")
    snap.assert_unchanged()


@pytest.mark.usd_diagnostics_expected  # the snapshot's own walk warns about the missing file
def test_an_output_the_input_names_but_cannot_find_yet_is_refused(tmp_path, base, capsys):
    top = _layer(tmp_path / "top.usda", '(\n    subLayers = [@./base.usda@, @./later.usda@]\n)\n')
    snap = Snapshot(top)
    assert _exit(["bake", top, "-o", tmp_path / "later.usda"]) == 2
    _one_line_error(capsys, "names but cannot find yet")
    assert not (tmp_path / "later.usda").exists()  # else top.usda would compose its own output
    snap.assert_unchanged()


def test_a_texture_folder_holding_an_asset_of_the_input_is_refused(tmp_path, capsys):
    folder = tmp_path / "out.textures"
    folder.mkdir()
    cube = folder / "cube.exr"
    cube.write_bytes(b"the input's cubemap, in the folder a bake prunes")
    path = tmp_path / "in.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11)).GetAttribute(
        "reflectionProbe:cubemap").Set(Sdf.AssetPath("./out.textures/cube.exr"))
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    snap = Snapshot(path)
    assert cube.resolve() in snap.files
    for extra in ([], ["--mode", "texture", "--texture-size", "8"]):
        assert _exit(["bake", path, "-o", tmp_path / "out.usda", *extra]) == 2
        _one_line_error(capsys, "its texture folder", "cube.exr", "a bake removes what it did not write")
    assert _exit(["preview", path, "-o", tmp_path / "out.usda"]) == 2
    _one_line_error(capsys, "its texture folder")
    snap.assert_unchanged()
    assert not (tmp_path / "out.usda").exists()


def test_a_tile_folder_holding_an_asset_of_the_input_is_refused(tmp_path, capsys):
    folder = tmp_path / "out.tiles"
    folder.mkdir()
    (folder / "cube.exr").write_bytes(b"the input's cubemap, in the folder a tiled bake removes")
    path = tmp_path / "in.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11)).GetAttribute(
        "reflectionProbe:cubemap").Set(Sdf.AssetPath("./out.tiles/cube.exr"))
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    snap = Snapshot(path)
    assert _exit(["bake", path, "-o", tmp_path / "out.usda", "--tile", "5"]) == 2
    _one_line_error(capsys, "the tiled bake's folder", "cube.exr")
    snap.assert_unchanged()


def test_preview_refuses_a_layer_or_picture_the_input_uses(tmp_path, base, capsys):
    top = _composing(tmp_path, "reference")
    snap = Snapshot(top)
    assert _exit(["preview", top, "-o", base]) == 2
    _one_line_error(capsys, f"output {base} is a file")
    assert _exit(["preview", base, "-o", tmp_path / "p.usda", "--png", tmp_path / "cube.exr"]) == 2
    _one_line_error(capsys, "--png", "cube.exr", "uses")
    snap.assert_unchanged()
    assert not (tmp_path / "p.usda").exists()


def test_an_in_place_texture_rebake_still_replaces_its_own_textures(tmp_path, capsys):
    path = tmp_path / "in.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (6, 3, 11))
    mesh = add_grid(stage, "/World/G", nx=3, nz=3)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            UsdGeom.Tokens.vertex).Set(
        [(x / 2, z / 2) for z in range(3) for x in range(3)])
    stage.Save()
    for size in ("8", "16"):  # the second bake's input uses the first one's textures
        assert _exit(["bake", path, "--in-place", "--mode", "texture", "--texture-size", size,
                      "--quiet"]) == 0, capsys.readouterr().err
    folders = list((tmp_path / "in.textures").iterdir())
    assert len(folders) == 1  # the 8² textures replaced by the 16² ones


def test_a_newline_in_the_input_name_is_one_line(tmp_path, base, capsys):
    odd = tmp_path / "new\nline.usda"
    odd.write_bytes(base.read_bytes())
    snap = Snapshot(odd)
    assert _exit(["bake", odd, "-o", tmp_path / "o.usda"]) == 2
    err = _one_line_error(capsys, "control character U+000A", "rename the file")
    assert "internal error" not in err
    assert _exit(["bake", base, "-o", tmp_path / "o\nx.usda"]) == 2
    _one_line_error(capsys, "control character U+000A")
    snap.assert_unchanged()


def test_a_backslash_in_the_output_path_is_refused(tmp_path, base, capsys):
    # USD reads "\" in the anchoring layer's path as a separator: the output's sublayer
    # ./base.usda would be looked for in a folder "a".
    snap = Snapshot(base)
    for out in (tmp_path / "a\\b.usda", tmp_path / "d\\e" / "o.usda"):
        out.parent.mkdir(exist_ok=True)
        assert _exit(["bake", base, "-o", out]) == 2, out
        _one_line_error(capsys, "backslash", "folder separator")
        assert not out.exists()
    snap.assert_unchanged()


@pytest.mark.parametrize("command", ["bake", "validate", "inspect"])
def test_a_fifo_as_input_is_refused_at_once(tmp_path, command):
    fifo = tmp_path / "pipe.usda"
    os.mkfifo(fifo)
    argv = {"bake": ["-o", str(tmp_path / "o.usda")], "validate": [],
            "inspect": ["--prim", "/World"]}[command]
    try:  # today's bake would block on the FIFO forever
        done = subprocess.run([sys.executable, "-m", "usdprobe", command, str(fifo), *argv],
                              capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail(f"usdprobe {command} blocked on a FIFO")
    assert done.returncode == 2, done.stderr
    assert "is a FIFO (named pipe), not a regular file" in done.stderr
    assert done.stderr.count("usdprobe: error:") == 1
