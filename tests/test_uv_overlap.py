"""Overlapping UVs (issue 24): the share of covered texels under more than one UV triangle,
measured per prim by a texture bake (a warning in the report, counts in the summary line)
and by ``validate`` as RP020; the sample props' textures agree with their vertex weights."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SAMPLES
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import add_mesh, add_probe, new_stage, weights_of

from usdprobe.cli.app import main
from usdprobe.core.texels import OVERLAP_WARNING_SHARE, uv_overlap
from usdprobe.sink.texture_file import read_weights_texture
from usdprobe.source.meshes import read_mesh_arrays
from usdprobe.source.uv import read_uv_primvar

N = 16  # texture size of the scenes below: 256 texels


def _card(stage, path: str, second_quad_uv) -> UsdGeom.Mesh:
    """Two quads side by side in x (x ∈ [0, 2], z ∈ [0, 1]): quad A's UVs cover the whole
    square, quad B's the rectangle ``second_quad_uv`` = (u1, v1) from the origin."""
    points = [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1), (2, 0, 0), (2, 0, 1)]
    mesh = add_mesh(stage, path, points, [4, 4], [0, 1, 2, 3, 1, 4, 5, 2])
    u1, v1 = second_quad_uv
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                   UsdGeom.Tokens.faceVarying)
    st.Set([Gf.Vec2f(*uv) for uv in [(0, 0), (1, 0), (1, 1), (0, 1),
                                     (0, 0), (u1, 0), (u1, v1), (0, v1)]])
    return mesh


@pytest.fixture
def cards(tmp_path):
    """/World/Stacked: quad B on one square with A (256 of 256 texels twice);
    /World/Sliver: B over 3 texel centres of the bottom row (3 / 256 = 1.17 % > 1 %);
    /World/Speck: B over one texel centre (1 / 256 = 0.39 % < 1 %)."""
    path = tmp_path / "cards.usda"
    stage = new_stage(path)
    _card(stage, "/World/Stacked", (1, 1))
    _card(stage, "/World/Sliver", (3 / N, 1 / N))  # centres (0.5, 1.5, 2.5)/16, v 0.5/16
    _card(stage, "/World/Speck", (1 / N, 1 / N))
    add_probe(stage, "/World/Probe", (-1, -1, -1), (3, 1, 2), blend=0.5)
    stage.Save()
    return path


def _overlap(stage_path, prim_path):
    stage = Usd.Stage.Open(str(stage_path))
    prim = stage.GetPrimAtPath(prim_path)
    arrays = read_mesh_arrays(prim, Usd.TimeCode.Default())
    uv = read_uv_primvar(prim, Usd.TimeCode.Default(), "st", len(arrays.indices))
    return uv_overlap(uv, arrays.corner_fans, arrays.fans(), len(arrays.points), N)


def test_uv_overlap_counts_the_texels_under_two_triangles(cards):
    stacked, sliver, speck = (_overlap(cards, f"/World/{name}")
                              for name in ("Stacked", "Sliver", "Speck"))
    assert (stacked.texels, stacked.overlapping, stacked.share) == (256, 256, 1.0)
    assert (sliver.texels, sliver.overlapping) == (256, 3) and sliver.overlaps
    assert (speck.texels, speck.overlapping) == (256, 1) and not speck.overlaps
    assert OVERLAP_WARNING_SHARE == 0.01  # README and RP020 state 1 %


def test_a_texture_bake_warns_of_overlapping_uvs_and_counts_them_in_the_summary(cards, tmp_path,
                                                                               capsys):
    out = tmp_path / "cards.probes.usda"
    assert main(["bake", str(cards), "-o", str(out), "--mode", "texture", "--texture-size",
                 str(N), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    entries = {p["path"]: p["texture"] for p in report["prims"]}
    assert entries["/World/Stacked"]["overlappingTexels"] == 256
    assert entries["/World/Stacked"]["overlappingShare"] == 1.0
    assert entries["/World/Sliver"]["overlappingShare"] == round(3 / 256, 6)
    assert [w["path"] for w in report["warnings"]] == ["/World/Stacked", "/World/Sliver"]
    assert "3 of its 256 covered texels (1.2%, above 1%)" in report["warnings"][1]["reason"]
    assert main(["bake", str(cards), "-o", str(out), "--mode", "texture", "--texture-size",
                 str(N)]) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f"warning {w['path']}: {w['reason']}"
                                         for w in report["warnings"]]
    assert "textures for 3 prim(s) (0 fell back to per-point weights, 2 with overlapping " \
           "UVs)" in captured.out


def test_the_summary_counts_per_point_fallbacks_without_json(tmp_path, capsys):
    out = tmp_path / "room.probes.usda"
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", str(out), "--mode", "texture",
                 "--texture-size", "64"]) == 0
    line = capsys.readouterr().out
    # room.usda: Floor, Table, Cabinet and Ball have st; the ceiling, four walls and the sofa not
    assert "textures for 4 prim(s) (6 fell back to per-point weights, 0 with overlapping UVs)" \
        in line
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", str(out)]) == 0
    assert "textures" not in capsys.readouterr().out  # vertex mode: nothing to count


def _codes(capsys, *args):
    code = main(["validate", *args, "--json"])
    findings = json.loads(capsys.readouterr().out)["findings"]
    return code, {(f["code"], f["path"]) for f in findings if f["code"] == "RP020"}


def test_validate_reports_rp020_when_asked_or_when_the_stage_records_a_texture_bake(
        cards, tmp_path, capsys):
    assert _codes(capsys, str(cards)) == (0, set())  # no texture bake asked for
    # validate --uv, at the bake's default size (512: the same shares)
    assert _codes(capsys, str(cards), "--uv", "st") == (
        0, {("RP020", "/World/Stacked"), ("RP020", "/World/Sliver")})
    out = tmp_path / "cards.probes.usda"
    assert main(["bake", str(cards), "-o", str(out), "--mode", "texture", "--texture-size",
                 str(N), "--quiet"]) == 0
    assert _codes(capsys, str(out)) == (0, {("RP020", "/World/Stacked"), ("RP020", "/World/Sliver")})
    vertex = tmp_path / "cards.vertex.usda"
    assert main(["bake", str(cards), "-o", str(vertex), "--quiet"]) == 0
    assert _codes(capsys, str(vertex)) == (0, set())  # a vertex bake: UVs do not matter
    assert main(["validate", str(cards), "--uv", "not a name"]) == 2
    assert "--uv 'not a name' is not a primvar name" in capsys.readouterr().err


def _bilinear(image: np.ndarray, st: np.ndarray) -> np.ndarray:
    """What a shader reads at ``st`` (UsdUVTexture: texel centres at ((col + .5)/N,
    1 − (row + .5)/N), bilinear, clamped)."""
    n = image.shape[0]
    x, y = st[:, 0] * n - 0.5, (1 - st[:, 1]) * n - 0.5
    x0 = np.clip(np.floor(x), 0, n - 1).astype(int)
    y0 = np.clip(np.floor(y), 0, n - 1).astype(int)
    x1, y1 = np.minimum(x0 + 1, n - 1), np.minimum(y0 + 1, n - 1)
    fx, fy = np.clip(x - x0, 0, 1), np.clip(y - y0, 0, 1)
    return (image[y0, x0] * (1 - fx) * (1 - fy) + image[y0, x1] * fx * (1 - fy)
            + image[y1, x0] * (1 - fx) * fy + image[y1, x1] * fx * fy)


def test_the_sample_props_textures_agree_with_their_vertex_weights(tmp_path, capsys):
    """samples/room.usda's Table and Cabinet have UVs that do not overlap (issue 24): read at
    every face-vertex's st, their 512² textures give that vertex's weights to within what
    the texel size allows (measured 0.033 and 0.010; 0.30 and 1.0 with the stacked UVs
    they had, where 100 % of their texels overlapped)."""
    out = tmp_path / "room.probes.usda"
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", str(out), "--mode", "texture",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["warnings"] == []
    stage = Usd.Stage.Open(str(out))
    for path, bound in (("/World/Props/Table/Geom", 0.05), ("/World/Props/Cabinet/Geom", 0.02)):
        (entry,) = [p["texture"] for p in report["prims"] if p["path"] == path]
        assert entry["overlappingTexels"] == 0
        prim = stage.GetPrimAtPath(path)
        _, weights, sky = weights_of(prim)
        st = np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("st").ComputeFlattened(), float)
        corners = np.array(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get())
        texels = read_weights_texture(
            prim.GetAttribute("primvars:reflectionProbe:weightsTexture").Get().resolvedPath)
        for name, image in texels.items():
            want = (sky if name == "sky" else weights[:, int(name[1:])])[corners]
            error = np.abs(_bilinear(image, st) - want)
            assert error.max() <= bound, (path, name, error.max())
            assert error.mean() <= 0.005, (path, name, error.mean())
