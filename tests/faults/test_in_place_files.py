"""``--in-place`` and the file it rewrites (issue 25 item 5): a read-only input is refused, a
hard-linked one too (an atomic rename would break the link, writing through it would not be
atomic); otherwise the file keeps its mode, and an output replaced by ``-o`` keeps its own."""

from __future__ import annotations

import os
import stat

import pytest
from pxr import Usd
from scenes import add_grid, add_probe, new_stage

from usdprobe.cli.app import main

from .snapshot import Snapshot


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "scene.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11))
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    return path


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _baked(path) -> bool:
    stage = Usd.Stage.Open(str(path))
    return stage.GetPrimAtPath("/World/G").HasAPI("ReflectionProbeBindingAPI")


def test_a_read_only_input_is_not_baked_in_place(scene, capsys):
    scene.chmod(0o444)
    snap = Snapshot(scene)
    assert main(["bake", str(scene), "--in-place"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is read-only (mode 0444)" in err and "-o" in err, err
    snap.assert_unchanged()
    assert _mode(scene) == 0o444


@pytest.mark.parametrize("mode", [0o664, 0o600, 0o640])
def test_in_place_keeps_the_file_s_mode(scene, capsys, mode):
    scene.chmod(mode)
    assert main(["bake", str(scene), "--in-place", "--quiet"]) == 0, capsys.readouterr().err
    assert _baked(scene)
    assert _mode(scene) == mode


def test_in_place_through_a_link_keeps_the_target_s_mode(scene, tmp_path, capsys):
    scene.chmod(0o664)
    link = tmp_path / "link.usda"
    link.symlink_to(scene)
    assert main(["bake", str(link), "--in-place", "--quiet"]) == 0, capsys.readouterr().err
    assert link.is_symlink() and _mode(scene) == 0o664 and _baked(scene)


def test_a_hard_linked_input_is_not_baked_in_place(scene, tmp_path, capsys):
    other = tmp_path / "other.usda"
    os.link(scene, other)
    snap = Snapshot(scene, other)
    assert main(["bake", str(scene), "--in-place"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has 2 hard links" in err, err
    snap.assert_unchanged()  # both names, one inode, two links
    assert os.stat(scene).st_nlink == 2


def test_an_output_replaced_by_a_bake_keeps_its_mode(scene, tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main(["bake", str(scene), "-o", str(out), "--quiet"]) == 0
    out.chmod(0o664)
    snap = Snapshot(scene)
    assert main(["bake", str(scene), "-o", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert _mode(out) == 0o664
    snap.assert_unchanged()
