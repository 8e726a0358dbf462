"""Hostile scene values: each prim the bake cannot read is skipped with its reason, and
the commands that read the scene (bake, validate, inspect, preview) never crash on it."""

from __future__ import annotations

import json
import math

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import add_grid, add_mesh, add_probe, new_stage

from usdprobe.cli.app import main


@pytest.fixture
def huge_points(tmp_path):
    """A mesh with one finite point of 3e38 (float32 sums of it overflow) beside a good one."""
    path = tmp_path / "huge.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11))
    add_grid(stage, "/World/Good", nx=3, nz=3)
    add_mesh(stage, "/World/Huge", [(3e38, 0, 0), (3e38, 0, 1), (0, 0, 1)], [3], [0, 1, 2])
    stage.Save()
    return path


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors
        return exc.code


def _report(capsys, *args) -> dict:
    code = main([*args, "--json"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    return json.loads(out)


def test_a_point_of_3e38_does_not_crash_any_command(huge_points, tmp_path, capsys):
    report = _report(capsys, "bake", str(huge_points), "-o", str(tmp_path / "o.usda"))
    baked = {p["path"] for p in report["prims"]}
    skipped = {s["path"]: s["reason"] for s in report["skipped"]}
    assert "/World/Good" in baked
    assert "/World/Huge" in baked | skipped.keys()
    _report(capsys, "validate", str(huge_points))
    _report(capsys, "inspect", str(huge_points), "--prim", "/World/Huge")
    _report(capsys, "preview", str(huge_points), "-o", str(tmp_path / "p.usda"))


def _instancers(path):
    """Pixar's pi_bad_schema_input.usda cases: PointInstancers missing each required part."""
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-5, -5, -5), (5, 5, 5))
    protos = stage.DefinePrim("/prototypes", "Xform")
    add_mesh(stage, "/prototypes/Cube", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
    protos.SetActive(False)
    for name, drop in [("NoPrototypes", "prototypes"), ("NoProtoIndices", "protoIndices"),
                       ("NoPositions", "positions")]:
        pi = UsdGeom.PointInstancer.Define(stage, f"/World/{name}")
        proto = stage.DefinePrim(f"/World/{name}/protos/proto1")
        proto.GetReferences().AddInternalReference("/prototypes")
        if drop != "positions":
            pi.CreatePositionsAttr([Gf.Vec3f(-2, 0, 0), Gf.Vec3f(2, 0, 0)])
        if drop != "protoIndices":
            pi.CreateProtoIndicesAttr([0, 0])
        if drop != "prototypes":
            pi.CreatePrototypesRel().SetTargets([proto.GetPath()])
    for name, positions, indices in [("EmptyPositions", [], [0, 0]),
                                     ("EmptyProtoIndices", [Gf.Vec3f(0, 0, 0)], [])]:
        pi = UsdGeom.PointInstancer.Define(stage, f"/World/{name}")
        pi.CreatePositionsAttr(positions)
        pi.CreateProtoIndicesAttr(indices)
        pi.CreatePrototypesRel().SetTargets(["/World/NoPositions/protos/proto1"])
    stage.Save()
    return path


def test_point_instancers_missing_their_parts_are_skipped_with_a_reason(tmp_path, capsys):
    path = _instancers(tmp_path / "pi_bad.usda")
    report = _report(capsys, "bake", str(path), "-o", str(tmp_path / "o.usda"))
    skipped = {s["path"]: s["reason"] for s in report["skipped"]}
    for name, missing in [("NoPrototypes", "prototypes"), ("NoProtoIndices", "protoIndices"),
                          ("NoPositions", "positions")]:
        assert skipped[f"/World/{name}"] == (f"{missing} not authored: a PointInstancer needs "
                                             "positions, protoIndices and prototypes")
    assert skipped["/World/EmptyPositions"].startswith("positions has 0 entries and protoIndices 2")
    assert skipped["/World/EmptyProtoIndices"].startswith("positions has 1 entries and protoIndices 0")
    assert "internal error" not in capsys.readouterr().err


@pytest.mark.parametrize("value", [math.inf, math.nan, -math.inf])
def test_a_non_finite_blend_distance_is_an_error_and_excluded(tmp_path, capsys, value):
    path = tmp_path / "blend.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11), blend=value)
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    findings = _report(capsys, "validate", str(path))["findings"]
    codes = {f["code"]: f["message"] for f in findings}
    assert "RP003" not in codes
    assert f"blendDistance {value:g} is not a finite number" in codes["RP002"]
    report = _report(capsys, "bake", str(path), "-o", str(tmp_path / "o.usda"))
    assert report["counts"]["probesExcluded"] == 1
    err = capsys.readouterr().err
    assert main(["bake", str(path), "-o", str(tmp_path / "o.usda")]) == 0
    err = capsys.readouterr().err
    assert f"probe /World/P: blendDistance {value:g} is not a finite number" in err, err


def test_time_and_frames_must_be_finite(tmp_path, capsys, huge_points):
    for args in (["--time", "nan"], ["--time", "inf"], ["--frames", "nan:5"],
                 ["--frames", "1:inf"]):
        assert _exit_code(["bake", str(huge_points), "-o", str(tmp_path / "o.usda"), *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "finite" in err, err
    assert not (tmp_path / "o.usda").exists()


def test_usage_errors_are_one_line(tmp_path, capsys, huge_points):
    with pytest.raises(SystemExit) as exit_:
        main(["bake", "--bogus"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usdprobe: error:"), err
    assert main(["bake", str(huge_points), "-o", str(tmp_path / "o.usda"), "--scheduler",
                 "tcp://h:1"]) == 2
    assert "--executor dask" in capsys.readouterr().err
    assert main(["preview", str(huge_points), "-o", str(huge_points)]) == 2
    assert "--in-place" not in capsys.readouterr().err


def test_long_output_names_and_in_place_through_a_link(tmp_path, capsys, huge_points):
    for length in (241, 250, 255):
        out = tmp_path / ("o" * (length - 5) + ".usda")
        assert main(["bake", str(huge_points), "-o", str(out), "--quiet"]) == 0, \
            capsys.readouterr().err
        assert Sdf.Layer.FindOrOpen(str(out))
    link = tmp_path / "link.usda"
    link.symlink_to(huge_points)
    assert main(["bake", str(link), "--in-place", "--quiet"]) == 0
    assert link.is_symlink()
    stage = Usd.Stage.Open(str(huge_points))
    assert stage.GetPrimAtPath("/World/Good").HasAPI("ReflectionProbeBindingAPI")


@pytest.mark.usd_diagnostics_expected
def test_a_missing_reference_prints_usdprobe_s_line_only(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "ref.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (11, 3, 11))
    stage.DefinePrim("/World/Ref").GetReferences().AddReference("./missing.usda")
    stage.Save()
    r = subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(path), "-o",
                        str(tmp_path / "o.usda"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Warning" not in r.stderr and "pxr" not in r.stderr, r.stderr


def test_write_errors_name_no_cpp(tmp_path, capsys, huge_points):
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "x.usda").mkdir()  # a folder where the output should go: the rename fails
    assert main(["bake", str(huge_points), "-o", str(folder / "x.usda")]) == 2
    err = capsys.readouterr().err
    assert "::" not in err and err.count("\n") == 1, err


def test_a_probe_with_an_infinite_translate_is_blamed_on_its_transform(tmp_path, capsys):
    path = tmp_path / "far.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (1, 1, 1), translate=(math.inf, 0, 0))
    add_grid(stage, "/World/G", nx=3, nz=3)
    stage.Save()
    assert main(["bake", str(path), "-o", str(tmp_path / "o.usda")]) == 0
    err = capsys.readouterr().err
    assert "probe /World/P: its transform is not finite" in err, err
