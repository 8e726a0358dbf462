"""Stale ``:indices`` of binding primvars (issue 25 item 2): DCC exporters index primvars, and
an index array left in the input would index the bake's new arrays (``[1, 1, 1, 1]`` where
the bake wrote ``[1, 0, 0, 1]``). The bake blocks them, on the direct and the template path,
with ``-o`` and ``--in-place``; RP012 reports an indexed binding primvar and the binding
reader refuses it."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt
from scenes import add_mesh, add_probe, new_stage

from usdprobe.cli.app import main
from usdprobe.source.binding_reader import read_binding
from usdprobe.validation.files import validate_files

from .snapshot import Snapshot

QUAD = [(0, 0, 0), (10, 0, 0), (10, 0, 10), (0, 0, 10)]
WEIGHTS = "primvars:reflectionProbe:weights"
SKY = "primvars:reflectionProbe:skyWeight"


def _scene(path, indexed: dict[str, tuple[list, list]], meshes: int = 1):
    """Quads under a probe over x ≤ 5, each with the primvars ``indexed`` (name -> (values,
    indices)) an exporter left, without the binding API (a DCC's export)."""
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (6, 3, 11), blend=1.0)
    for i in range(meshes):
        mesh = add_mesh(stage, f"/World/Q{i}", QUAD, [4], [0, 1, 2, 3])
        for name, (values, indices) in indexed.items():
            primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
                name.removeprefix("primvars:"), Sdf.ValueTypeNames.FloatArray, "vertex")
            primvar.Set(Vt.FloatArray(values))
            primvar.SetIndices(Vt.IntArray(indices))
    stage.Save()
    return path


def _flattened(path, prim: str, name: str) -> list[float]:
    """What a renderer reads: the primvar with its indices applied."""
    stage = Usd.Stage.Open(str(path))
    primvar = UsdGeom.Primvar(stage.GetPrimAtPath(prim).GetAttribute(name))
    return list(primvar.ComputeFlattened())


STALE = {WEIGHTS: ([1.0, 0.0], [0, 0, 0, 0]), SKY: ([0.5], [0, 0, 0, 0])}


@pytest.mark.parametrize("in_place", [False, True])
def test_stale_indices_are_blocked(tmp_path, capsys, in_place):
    clean = _scene(tmp_path / "clean.usda", {})
    assert main(["bake", str(clean), "-o", str(tmp_path / "clean.o.usda"), "--quiet"]) == 0
    expected = {n: _flattened(tmp_path / "clean.o.usda", "/World/Q0", n) for n in (WEIGHTS, SKY)}
    assert expected[WEIGHTS] == [1, 0, 0, 1]  # the probe covers x ≤ 5: points 0 and 3
    stale = _scene(tmp_path / "stale.usda", STALE)
    out = stale if in_place else tmp_path / "stale.o.usda"
    snap = Snapshot(stale)
    argv = ["--in-place"] if in_place else ["-o", str(out)]
    assert main(["bake", str(stale), *argv, "--quiet"]) == 0, capsys.readouterr().err
    for name in (WEIGHTS, SKY):
        assert _flattened(out, "/World/Q0", name) == expected[name], name
    if not in_place:
        snap.assert_unchanged()
    findings = validate_files([str(out)], check_bake=True).findings
    assert not [f for f in findings if f.code in ("RP012", "RP013")], findings


def test_stale_indices_of_every_layout_on_the_template_path(tmp_path, capsys):
    # Three prims of one shape: the first is authored directly, the second makes the
    # template, the third is copied from it; every one blocks the indices.
    stale = _scene(tmp_path / "stale.usda", {**STALE, "primvars:reflectionProbe:weight0":
                                             ([0.0, 1.0], [1, 1, 1, 1])}, meshes=3)
    out = tmp_path / "o.usda"
    assert main(["bake", str(stale), "-o", str(out), "--primvars", "both", "--quiet"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(out))
    for i in range(3):
        for name in (WEIGHTS, SKY, "primvars:reflectionProbe:weight0"):
            spec = layer.GetAttributeAtPath(f"/World/Q{i}.{name}:indices")
            assert spec is not None and spec.default == Sdf.ValueBlock(), (i, name)
            assert spec.typeName == Sdf.ValueTypeNames.IntArray
        assert _flattened(out, f"/World/Q{i}", "primvars:reflectionProbe:weight0") == [1, 0, 0, 1]


def _indexed_output(tmp_path):
    """What today's bake wrote over an exporter's indexed primvars: the binding, and the
    stale indices still composing from the input."""
    stale = _scene(tmp_path / "stale.usda", STALE)
    out = tmp_path / "old.usda"
    assert main(["bake", str(stale), "-o", str(out), "--quiet"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(out))
    for name in (WEIGHTS, SKY):
        block = layer.GetAttributeAtPath(f"/World/Q0.{name}:indices")
        if block is not None:  # today's bake wrote none
            layer.GetPrimAtPath("/World/Q0").RemoveProperty(block)
    layer.Save()
    return out


def test_rp012_reports_indexed_binding_primvars(tmp_path):
    out = _indexed_output(tmp_path)
    result = validate_files([str(out)], check_bake=True)
    rp012 = {f.path: f.message for f in result.findings if f.code == "RP012"}
    for name, short in ((WEIGHTS, "weights"), (SKY, "skyWeight")):
        message = rp012[f"/World/Q0.{name}:indices"]
        assert message.startswith(f"{short} is indexed (4 indices, authored in ")
        assert "stale.usda" in message and "renderers read" in message
    assert result.exit_code() == 1


def test_the_reader_refuses_an_indexed_binding(tmp_path):
    out = _indexed_output(tmp_path)
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Q0")
    assert read_binding(prim) is None
    from usdprobe.source.binding_reader import examine_binding

    problems = examine_binding(prim, count=4, exact=True).problems
    assert {path for path, _ in problems} == {f"/World/Q0.{WEIGHTS}:indices",
                                              f"/World/Q0.{SKY}:indices"}
    # With the indices blocked in a stronger layer the same binding reads as baked.
    for name in (WEIGHTS, SKY):
        UsdGeom.Primvar(prim.GetAttribute(name)).BlockIndices()
    stored = read_binding(prim, count=4, exact=True)
    assert stored is not None and np.array_equal(stored.weights[:, 0], [1, 0, 0, 1])


def test_jobs_block_stale_indices_as_one_process_does(tmp_path):
    """With ``--jobs`` the helpers author their shards apart and the bake copies them
    (`write.merge_shard`): the blocks of stale ``:indices`` come along."""
    stale = _scene(tmp_path / "stale.usda", STALE, meshes=40)
    outs = [tmp_path / f"out{jobs}.usda" for jobs in (1, 2)]
    for jobs, out in zip((1, 2), outs, strict=True):
        assert main(["bake", str(stale), "-o", str(out), "--jobs", str(jobs), "--quiet"]) == 0
    assert outs[0].read_text() == outs[1].read_text()
    assert _flattened(outs[1], "/World/Q39", WEIGHTS) == [1, 0, 0, 1]
