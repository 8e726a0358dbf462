"""One bad prim must not sink the bake (issue 25 item 9): an xformOp USD cannot evaluate,
NaN in a transform or in skinning, a PointInstancer index outside its prototypes, prims
nested a thousand deep. Each bad prim is skipped (a probe: excluded) with one line — the
same line in the bake report, in validate's finding (RP015; RP008 for a probe), in inspect
and in preview — and the rest bakes: never an internal error, never silently sky only, no
USD multi-line warning, and the input's layer byte-identical afterwards."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from usdprobe.cli.app import main

HEAD = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
"""
TRI = """
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(1, 0, 1), (2, 0, 1), (1, 0, 2)]
        uniform token subdivisionScheme = "none\""""
# The probe P holds every triangle here: a good one bakes to weight 1, sky 0.
PROBE = """
    def Xform "P" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float3 reflectionProbe:boxSize = (20, 20, 20)
        float reflectionProbe:blendDistance = 0.5
    }"""
GOOD = f"""
    def Mesh "Good"
    {{{TRI}
    }}"""


def _scene(tmp_path: Path, body: str, top: str = "") -> Path:
    path = tmp_path / "scene.usda"
    path.write_text(f"{HEAD}{top}\ndef Xform \"World\"\n{{{PROBE}{GOOD}{body}\n}}\n")
    return path


def _json(capsys, *argv) -> dict:
    code = main([*argv, "--json"])
    out = capsys.readouterr()
    assert code in (0, 1), out.err
    _no_noise(out.err)
    return json.loads(out.out)


def _no_noise(err: str) -> None:
    assert "internal error" not in err, err
    assert "Warning:" not in err and "Error in" not in err and "pxrInternal" not in err, err


def _check(tmp_path: Path, capsys, path: Path, skipped: dict[str, str],
           excluded: dict[str, str] = {}) -> None:  # noqa: B006 (read only)
    """Bake, validate, inspect and preview ``path``: ``skipped`` (path → the reason's text)
    are skipped with one line each, /World/Good bakes to weight 1, ``excluded`` probes are
    left out with theirs, and the input is unchanged."""
    before = path.read_bytes()
    report = _json(capsys, "bake", str(path), "-o", str(tmp_path / "out.usda"))
    reasons = {s["path"]: s["reason"] for s in report["skipped"]}
    for where, text in skipped.items():
        assert text in reasons.get(where, ""), (where, reasons)
        assert "\n" not in reasons[where]
    baked = {p["path"]: p for p in report["prims"]}
    assert baked["/World/Good"]["probes"] == ["/World/P"]
    assert not set(skipped) & set(baked), "a bad prim was bound (sky only?)"
    left_out = {n["path"]: n["reason"] for n in report["probes"]["excluded"]}
    for where, text in excluded.items():
        assert text in left_out.get(where, ""), (where, left_out)
    # A tiled bake places its items by USD's BBoxCache, which raises on the same xformOps.
    tiled = _json(capsys, "bake", str(path), "-o", str(tmp_path / "tiled.usda"), "--tile", "5")
    assert {s["path"]: s["reason"] for s in tiled["skipped"]} == reasons
    assert {p["path"] for p in tiled["prims"]} == set(baked)
    findings = _json(capsys, "validate", str(path))["findings"]
    assert not any(f["code"] == "internal-error" for f in findings), findings
    by_path = {(f["code"], f["path"]): f["message"] for f in findings}
    for where in skipped:
        assert by_path.get(("RP015", where)) == reasons[where], (where, by_path)
    for where in excluded:
        assert left_out[where] in by_path.get(("RP008", where), ""), (where, by_path)
    for where in ["/World/Good", *skipped]:
        code = main(["inspect", str(path), "--prim", where])
        out = capsys.readouterr()
        _no_noise(out.err)
        assert code == (0 if where == "/World/Good" else 2), out.err
    png = tmp_path / "preview.png"
    assert main(["preview", str(path), "-o", str(tmp_path / "preview.usda"), "--png", str(png)]) == 0
    err = capsys.readouterr().err
    _no_noise(err)
    assert png.stat().st_size > 0
    for where in skipped:
        assert f"{where}: not coloured: {reasons[where]}" in err, err
    assert path.read_bytes() == before


# ------------------------------------------------------------------ invalid xformOps


def _xformed(name: str, ops: str, order: str, inner: str = TRI, kind: str = "Mesh") -> str:
    return f"""
    def {kind} "{name}"
    {{{inner}
        {ops}
        uniform token[] xformOpOrder = [{order}]
    }}"""


def test_invalid_xform_ops_on_a_mesh_a_parent_and_a_probe(tmp_path, capsys):
    children = f"""
        def Mesh "First"
        {{{TRI}
        }}
        def Mesh "Second"
        {{{TRI}
        }}
        def Xform "Probe" (prepend apiSchemas = ["ReflectionProbeAPI"])
        {{
            float3 reflectionProbe:boxSize = (4, 4, 4)
        }}"""
    body = "".join([
        _xformed("UnknownOp", "double3 xformOp:bogus = (1, 2, 3)", '"xformOp:bogus"'),
        _xformed("WrongType", 'string xformOp:translate = "up"', '"xformOp:translate"'),
        # Both children of a broken parent: USD raises once, then caches an identity.
        _xformed("Parent", "double3 xformOp:bogus = (1, 2, 3)", '"xformOp:bogus"', children, "Xform"),
        _xformed("BadProbe", 'string xformOp:translate = "x"', '"xformOp:translate"',
                 '\n        float3 reflectionProbe:boxSize = (4, 4, 4)', 'Xform (prepend apiSchemas = '
                 '["ReflectionProbeAPI"])'),
    ])
    path = _scene(tmp_path, body.replace('Xform (prepend apiSchemas = ["ReflectionProbeAPI"]) "BadProbe"',
                                         'Xform "BadProbe" (prepend apiSchemas = ["ReflectionProbeAPI"])'))
    unknown = "cannot be evaluated: invalid xform opType token 'bogus' (xformOpOrder ['xformOp:bogus'])"
    _check(tmp_path, capsys, path, {
        "/World/UnknownOp": f"the xformOps of /World/UnknownOp {unknown}",
        "/World/WrongType": ("the xformOps of /World/WrongType cannot be evaluated: invalid "
                             "combination of opType (TypeTranslate) and opVal (up)"),
        "/World/Parent/First": f"the xformOps of /World/Parent {unknown}",
        "/World/Parent/Second": f"the xformOps of /World/Parent {unknown}",
    }, excluded={"/World/BadProbe": "the xformOps of /World/BadProbe cannot be evaluated",
                 "/World/Parent/Probe": f"the xformOps of /World/Parent {unknown}"})


# ------------------------------------------------------------------ NaN transforms, skinning


def test_a_nan_transform_skips_the_mesh_and_the_picture_draws(tmp_path, capsys):
    body = _xformed("NaN", "double3 xformOp:translate = (nan, 0, 0)", '"xformOp:translate"')
    body += _xformed("Holder", "double3 xformOp:scale = (1, inf, 1)", '"xformOp:scale"',
                     f'\n        def Mesh "Inside"\n        {{{TRI}\n        }}', "Xform")
    path = _scene(tmp_path, body)
    _check(tmp_path, capsys, path, {
        "/World/NaN": "its transform is not finite at the bake time (the xformOps of /World/NaN "
                      "hold inf or NaN)",
        "/World/Holder/Inside": "(the xformOps of /World/Holder hold inf or NaN)",
    })


def _skinned(weights: str = "[1, 1, 1]", translations: str = "[(0, 0, 0)]") -> str:
    return f"""
    def SkelRoot "Skel"
    {{
        def Skeleton "Sk" (prepend apiSchemas = ["SkelBindingAPI"])
        {{
            uniform token[] joints = ["j"]
            uniform matrix4d[] bindTransforms = [( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )]
            uniform matrix4d[] restTransforms = [( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )]
            rel skel:animationSource = </World/Skel/Anim>
        }}
        def SkelAnimation "Anim"
        {{
            uniform token[] joints = ["j"]
            float3[] translations = {translations}
            quatf[] rotations = [(1, 0, 0, 0)]
            half3[] scales = [(1, 1, 1)]
        }}
        def Mesh "M" (prepend apiSchemas = ["SkelBindingAPI"])
        {{{TRI}
            int[] primvars:skel:jointIndices = [0, 0, 0] (
                elementSize = 1
                interpolation = "vertex"
            )
            float[] primvars:skel:jointWeights = {weights} (
                elementSize = 1
                interpolation = "vertex"
            )
            matrix4d primvars:skel:geomBindTransform = (
                (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )
            rel skel:skeleton = </World/Skel/Sk>
        }}
    }}"""


@pytest.mark.parametrize("weights, translations, reason", [
    ("[1, nan, 1]", "[(0, 0, 0)]", "primvars:skel:jointWeights[1] is nan; joint weights must be finite"),
    ("[1, 1, inf]", "[(0, 0, 0)]", "primvars:skel:jointWeights[2] is inf; joint weights must be finite"),
    ("[1, 1, 1]", "[(nan, 0, 0)]", "the skinning transform of joint 'j' is not finite at the bake time"),
])
def test_non_finite_skinning_skips_the_skinned_mesh(tmp_path, capsys, weights, translations, reason):
    path = _scene(tmp_path, _skinned(weights, translations))
    _check(tmp_path, capsys, path, {"/World/Skel/M": reason})


@pytest.mark.usd_diagnostics_expected  # UsdSkel warns (held, and ends the reason)
@pytest.mark.parametrize("indices, said", [
    ("[0, 0]", "size of jointIndices [2] != size of jointWeights [3]"),
    ("[0, 3, 0]", "out of range joint index 3 at index 1 (num joints = 1)"),
])
def test_usd_s_skinning_warnings_end_the_one_line_reason(tmp_path, capsys, indices, said):
    path = _scene(tmp_path, _skinned().replace("jointIndices = [0, 0, 0]", f"jointIndices = {indices}"))
    _check(tmp_path, capsys, path, {"/World/Skel/M": (
        "skinning failed at the bake time: the joint influences do not match the points or the "
        f"joints (USD: {said})")})


def test_finite_skinning_still_bakes(tmp_path, capsys):
    # The same rig with finite values: bound like Good (weight 1, sky 0), not skipped.
    path = _scene(tmp_path, _skinned())
    report = _json(capsys, "bake", str(path), "-o", str(tmp_path / "out.usda"))
    baked = {p["path"]: p for p in report["prims"]}
    assert baked["/World/Skel/M"]["kind"] == "skinnedMesh"
    assert baked["/World/Skel/M"]["probes"] == ["/World/P"]


# ------------------------------------------------------------------ PointInstancer index


def test_a_point_instancer_index_outside_its_prototypes(tmp_path, capsys):
    body = f"""
    def PointInstancer "PI"
    {{
        rel prototypes = [</World/PI/Protos/Tri>]
        int[] protoIndices = [0, 5, 0]
        point3f[] positions = [(0, 0, 0), (1, 0, 0), (2, 0, 0)]
        def Scope "Protos"
        {{
            def Mesh "Tri"
            {{{TRI}
            }}
        }}
    }}"""
    path = _scene(tmp_path, body)
    _check(tmp_path, capsys, path, {
        "/World/PI": ("protoIndices[1] is 5, but the instancer has 1 prototype(s): every index "
                      "must be in 0 … 0")})


# ------------------------------------------------------------------ deep nesting


def test_a_probe_and_a_mesh_a_thousand_prims_deep(tmp_path, capsys):
    # A plain hierarchy 1,000 deep (a recursion up to the root failed here), baked as any
    # other. In usdc: USD's text parser stops below 999 levels.
    from pxr import Gf, Sdf, Usd, UsdGeom

    layer = Sdf.Layer.FindOrOpen(str(_scene(tmp_path, "")))
    deep = Sdf.Path("/World/Deep/" + "/".join(f"L{i}" for i in range(1000)))
    path = tmp_path / "deep.usdc"
    layer.Export(str(path))
    stage = Usd.Stage.Open(str(path))
    for prefix in deep.GetPrefixes()[1:]:
        UsdGeom.Xform.Define(stage, prefix)
    probe = UsdGeom.Xform.Define(stage, deep.AppendChild("Probe"))
    probe.AddTranslateOp().Set(Gf.Vec3d(50, 0, 50))
    probe.GetPrim().ApplyAPI("ReflectionProbeAPI")
    probe.GetPrim().GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(4, 4, 4))
    mesh = UsdGeom.Mesh.Define(stage, deep.AppendChild("M"))
    mesh.CreatePointsAttr([Gf.Vec3f(50, 0, 50), Gf.Vec3f(51, 0, 50), Gf.Vec3f(50, 0, 51)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.Save()
    del stage
    _check(tmp_path, capsys, path, {})
    report = _json(capsys, "bake", str(path), "-o", str(tmp_path / "out.usda"))
    baked = {p["path"]: p["probes"] for p in report["prims"]}
    assert baked[f"{deep}/M"] == [f"{deep}/Probe"]
    assert report["probes"]["used"] == ["/World/P", f"{deep}/Probe"]


def test_native_instances_nested_four_hundred_deep(tmp_path, capsys):
    # Instances of instances (each level a class holding an instance of the next): read to
    # usdprobe's limit of 100 levels, then skipped with the reason (not a RecursionError).
    levels = 400
    classes = "".join(f'\nclass "C{i}"\n{{\n    def Xform "I" (instanceable = true\n'
                      f'        references = </C{i + 1}>)\n    {{\n    }}\n}}' for i in range(levels))
    classes += f'\nclass "C{levels}"\n{{\n    def Mesh "M"\n    {{{TRI}\n    }}\n}}'
    body = """
    def Xform "Top" (instanceable = true
        references = </C0>)
    {
    }"""
    path = _scene(tmp_path, body, classes)
    before = path.read_bytes()
    report = _json(capsys, "bake", str(path), "-o", str(tmp_path / "out.usda"))
    (reason,) = [s["reason"] for s in report["skipped"] if s["path"] == "/World/Top"]
    assert reason.startswith("native instances nest more than 100 levels deep (at /__Prototype_")
    assert reason.endswith("usdprobe reads at most 100")
    assert [p["path"] for p in report["prims"]] == ["/World/Good"]
    assert main(["inspect", str(path), "--prim", "/World/Top"]) == 2
    err = capsys.readouterr().err
    _no_noise(err)
    assert "nest more than 100 levels deep" in err
    assert path.read_bytes() == before
