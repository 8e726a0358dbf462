"""Mistyped ``points`` (issue 26 item 3, issue 25 item 9): a mesh whose ``points`` is not an
array of 3-vectors is unreadable — skipped with one reason, RP015 — and bake, validate,
inspect and preview read it through one reader (`usdprobe.source.meshes.point_array`),
never as xyz triples of a flat array and never as an internal error."""

from __future__ import annotations

import json

import pytest
from scenes import add_probe, new_stage, weights_of

from usdprobe.cli.app import main

# Each value as USD text (the Usd API would refuse the wrong types) and the reason's head.
MISTYPED = {
    "Scalar": ("int points = 7", "points is int (7)"),
    "Ints": ("int[] points = [1, 0, 1, 2, 0, 1, 1, 0, 2, 1, 0, 1]", "points is int[] (12 elements)"),
    "Doubles": ("double[] points = [1, 0, 1, 2, 0, 1, 1, 0, 2]", "points is double[] (9 elements)"),
    "Float2": ("float2[] points = [(1, 0), (2, 0), (1, 0)]", "points is float2[] (3 elements)"),
    "Float4": ("float4[] points = [(1, 0, 1, 1), (2, 0, 1, 1), (1, 0, 2, 1)]",
               "points is float4[] (3 elements)"),
    "Text": ('string points = "(1, 0, 1)"', "points is string ('(1, 0, 1)')"),
}
WANTED = "a mesh's points must be an array of 3-vectors: point3f[] (or float3[], double3[])"


def _mesh(name: str, points: str) -> str:
    return f"""
    def Mesh "{name}"
    {{
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        {points}
        uniform token subdivisionScheme = "none"
    }}"""


@pytest.fixture
def scene(tmp_path):
    """One probe around x, z ∈ [0, 3]; a good mesh, a double3[] one (read), and the mistyped."""
    path = tmp_path / "points.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (4, 1, 4), blend=0.5)
    stage.Save()
    meshes = [_mesh("Good", "point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]"),
              _mesh("Double3", "double3[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]")]
    meshes += [_mesh(name, text) for name, (text, _) in MISTYPED.items()]
    text = path.read_text()
    head, tail = text.rsplit("}", 1)  # inside /World, the last prim of the file
    path.write_text(head + "".join(meshes) + "\n}" + tail)
    return path


def _run(capsys, *argv) -> dict:
    code = main([*argv, "--json"])
    out = capsys.readouterr()
    assert code in (0, 1), out.err
    assert "internal error" not in out.err, out.err
    return json.loads(out.out)


def test_mistyped_points_are_skipped_with_one_reason(scene, tmp_path, capsys):
    before = scene.read_bytes()
    report = _run(capsys, "bake", str(scene), "-o", str(tmp_path / "out.usda"))
    baked = {p["path"]: p for p in report["prims"]}
    skipped = {s["path"]: s["reason"] for s in report["skipped"]}
    assert set(baked) == {"/World/Good", "/World/Double3"}
    # 3 points each, all ≥ 0.5 inside the probe (blend 0.5): weight 1, sky 0.
    assert baked["/World/Double3"]["points"] == 3
    for name, (_, head) in MISTYPED.items():
        assert skipped[f"/World/{name}"] == f"{head}; {WANTED}"
        assert "\n" not in skipped[f"/World/{name}"]
    from pxr import Usd

    stage = Usd.Stage.Open(str(tmp_path / "out.usda"))
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Double3"))
    assert targets == ["/World/P"] and w.tolist() == [[1.0]] * 3 and sky.tolist() == [0.0] * 3
    for name in MISTYPED:  # no binding at all: not "12 values; expected 36" later
        assert not stage.GetPrimAtPath(f"/World/{name}").HasAPI("ReflectionProbeBindingAPI")
    assert scene.read_bytes() == before


def test_validate_inspect_and_preview_read_them_as_the_bake_does(scene, tmp_path, capsys):
    before = scene.read_bytes()
    findings = _run(capsys, "validate", str(scene))["findings"]
    rp015 = {f["path"]: f["message"] for f in findings if f["code"] == "RP015"}
    assert rp015 == {f"/World/{name}": f"{head}; {WANTED}" for name, (_, head) in MISTYPED.items()}
    assert not any(f["code"] == "internal-error" for f in findings), findings
    for name, (_, head) in MISTYPED.items():
        assert main(["inspect", str(scene), "--prim", f"/World/{name}"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and head in err, err
    assert main(["preview", str(scene), "-o", str(tmp_path / "p.usda"), "--png",
                 str(tmp_path / "p.png")]) == 0
    err = capsys.readouterr().err
    for name, (_, head) in MISTYPED.items():
        assert f"/World/{name}: not coloured: {head}" in err, err
    assert scene.read_bytes() == before


def test_check_bake_is_clean_after_the_bake(scene, tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main(["bake", str(scene), "-o", str(out), "--quiet"]) == 0
    findings = _run(capsys, "validate", str(out), "--check-bake")["findings"]
    # USD's own validator reports the type (AttributeTypeMismatch); no RP012/RP013.
    codes = {f["code"] for f in findings}
    assert codes - {"RP004", "RP015"} == {"usdValidation:AttributeTypeMismatch.AttributeTypeMismatch"}
