"""Texture mode through the CLI: files, channels, asset paths, texels against the SPEC."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom
from scenes import add_mesh, add_probe, new_stage

from usdprobe.cli.app import main


@pytest.fixture
def plane(tmp_path):
    """A 10 × 10 quad on y = 0 with st = (x, z) / 10, a UV-less twin, and one probe over
    [0,10] × [-5,5] × [0,10] with blend 4: a = min(min(x, 10-x, z, 10-z, 5) / 4, 1)."""
    stage = new_stage(tmp_path / "plane.usda")
    mesh = add_mesh(stage, "/World/Plane", [(0, 0, 0), (10, 0, 0), (10, 0, 10), (0, 0, 10)],
                    [4], [0, 1, 2, 3])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                   UsdGeom.Tokens.vertex)
    st.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    add_mesh(stage, "/World/NoUV", [(0, 0, 0), (10, 0, 0), (10, 0, 10)], [3], [0, 1, 2])
    add_probe(stage, "/World/Probes/P", (0, -5, 0), (10, 5, 10), blend=4)
    stage.Save()
    return tmp_path / "plane.usda"


def read_exr(path):
    """(spec, {what a channel holds: its pixels}), by the file's ``usdprobe:channels`` map."""
    image = oiio.ImageInput.open(str(path))
    spec = image.spec()
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    held = spec.get_string_attribute("usdprobe:channels").split(",")
    assert list(spec.channelnames) == ["R", "G", "B", "A"][:len(held)]
    assert len(held) >= 3  # SPEC §5 v3: padded to RGB
    for i, name in enumerate(held):
        if name == "-":  # padding: zeros, after every used channel
            assert set(held[i:]) == {"-"}
            np.testing.assert_array_equal(pixels[:, :, i], 0.0)
    return spec, {name: pixels[:, :, i] for i, name in enumerate(held) if name != "-"}


def test_every_texel_holds_the_weight_at_its_surface_point(plane, tmp_path, capsys):
    out = tmp_path / "out" / "plane.probes.usda"
    out.parent.mkdir()
    n = 16
    assert main(["bake", str(plane), "-o", str(out), "--mode", "texture", "--texture-size",
                 str(n), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    baked, no_uv = report["prims"]
    assert no_uv["path"] == "/World/NoUV" and "texture" in no_uv  # per point, with the reason
    assert baked["texture"]["texels"] == n * n
    # The bake's own folder, named by the digest of its files (SPEC §5, atomic writes).
    assert re.fullmatch(r"\./plane\.probes\.textures/[0-9a-f]{12}/World_Plane\.exr",
                        baked["texture"]["asset"])
    assert report["skipped"] == []  # SPEC §5 v2: the UV-less mesh gets per-point weights
    assert "/World/NoUV: texture mode: no primvar 'st' (texCoord2f) for the texture bake; " \
           "per-point weights instead" in report["notes"]
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Plane")
    asset = prim.GetAttribute("primvars:reflectionProbe:weightsTexture").Get()
    assert asset.resolvedPath == os.path.normpath(out.parent / baked["texture"]["asset"])
    spec, channels = read_exr(asset.resolvedPath)
    assert (spec.width, spec.height) == (n, n) and spec.format == oiio.HALF
    assert list(spec.channelnames) == ["R", "G", "B"] and sorted(channels) == ["sky", "w0"]
    assert spec.get_string_attribute("usdprobe:channels") == "w0,sky,-"  # SPEC §5 v3
    # Texel (col, row) ↔ st = ((col + .5)/n, 1 - (row + .5)/n) ↔ world (10 s, 0, 10 t).
    col, row = np.meshgrid(np.arange(n), np.arange(n))
    x, z = 10 * (col + 0.5) / n, 10 * (1 - (row + 0.5) / n)
    a = np.minimum(np.minimum.reduce([x, 10 - x, z, 10 - z, np.full_like(x, 5.0)]) / 4, 1)
    want = np.where(a > 0.01, a, 0)
    np.testing.assert_allclose(channels["w0"], want, atol=1e-3)  # half floats
    np.testing.assert_allclose(channels["sky"], np.where(a < 0.99, 1 - a, 0), atol=1e-3)
    # The per-point binding is written too, as in vertex mode (corners: a = 0).
    assert list(prim.GetAttribute("primvars:reflectionProbe:weights").Get()) == [0]


def test_texture_mode_usage_errors(plane, tmp_path, capsys):
    out = str(tmp_path / "o.usda")
    assert main(["bake", str(plane), "-o", out, "--mode", "texture", "--frames", "1:2"]) == 2
    assert "texture mode bakes one time" in capsys.readouterr().err
    assert main(["bake", str(plane), "-o", out, "--mode", "paint"]) == 2
    assert "unknown mode 'paint'; available: vertex, texture" in capsys.readouterr().err


def test_a_vertex_rebake_removes_the_texture(plane, capsys):
    assert main(["bake", str(plane), "--in-place", "--mode", "texture", "--texture-size", "4",
                 "--quiet"]) == 0
    assert len(list((plane.parent / "plane.textures").glob("*/World_Plane.exr"))) == 1
    layer = Sdf.Layer.FindOrOpen(str(plane))
    layer.Reload()
    assert layer.GetAttributeAtPath("/World/Plane.primvars:reflectionProbe:weightsTexture")
    assert main(["bake", str(plane), "--in-place", "--quiet"]) == 0
    layer.Reload()
    # Blocked, not removed (SPEC §2: a value must not show through from anywhere).
    spec = layer.GetAttributeAtPath("/World/Plane.primvars:reflectionProbe:weightsTexture")
    assert spec.default == Sdf.ValueBlock()
    assert not (plane.parent / "plane.textures").exists()  # nothing points at it any more


def test_more_than_ten_forward_plus_slots_each_channel_where_the_map_says(tmp_path, capsys):
    """12 probes bind every point (Forward+): 13 channels in files of 4, 4, 4, 1; every
    channel's texels at the grid's points equal the layer's per-point weights of the slot its
    file's ``usdprobe:channels`` names (SPEC §5 v2), and the name order (w10 after w1 when
    sorted as text) never decides the position."""
    from scenes import add_texel_grid, texel_of_points, weights_of

    n = 12
    stage = new_stage(tmp_path / "many.usda")
    mesh = add_texel_grid(stage, "/World/Floor", n)
    for i in range(12):  # shifted boxes, blends so wide that no weight nears 1: Σ < 0.99
        add_probe(stage, f"/World/Probes/P{i:02d}", (-1 - 0.3 * i, -5, -1 + 0.2 * i),
                  (11 - 0.4 * i, 5, 11 + 0.1 * i), importance=i % 3, blend=60 + 5 * i)
    stage.Save()
    out = tmp_path / "many.probes.usda"
    assert main(["bake", str(tmp_path / "many.usda"), "-o", str(out), "--rule", "urp-forward-plus",
                 "--mode", "texture", "--texture-size", str(n), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (baked,) = report["prims"]
    assert baked["texture"]["channels"] == [["w0", "w1", "w2", "w3"], ["w4", "w5", "w6", "w7"],
                                            ["w8", "w9", "w10", "w11"], ["sky", "-", "-"]]
    baked_stage = Usd.Stage.Open(str(out))
    prim = baked_stage.GetPrimAtPath("/World/Floor")
    targets, weights, sky = weights_of(prim)
    assert len(targets) == 12 and weights.shape == ((n + 2) ** 2, 12)
    assert len({tuple(np.round(row, 4)) for row in weights.T}) == 12  # twelve distinct slots
    inner, rows, cols = texel_of_points(mesh.GetPointsAttr().Get(), n)
    assert inner.sum() == n * n
    seen = []
    for index in range(4):
        name = "primvars:reflectionProbe:weightsTexture" + (str(index) if index else "")
        asset = prim.GetAttribute(name).Get()
        assert asset.path == baked["texture"]["assets"][index]
        spec, channels = read_exr(asset.resolvedPath)  # asserts R, G, B, A in order
        for held, texels in channels.items():
            want = (sky if held == "sky" else weights[:, int(held[1:])])[inner]
            np.testing.assert_allclose(texels[rows, cols], want, atol=5e-4, err_msg=held)
            seen.append(held)
    assert seen == [*(f"w{i}" for i in range(12)), "sky"]
    assert not prim.GetAttribute("primvars:reflectionProbe:weightsTexture4").IsValid()


def test_incremental_carries_every_texture_file_of_a_prim(tmp_path, capsys):
    from scenes import add_texel_grid

    stage = new_stage(tmp_path / "five.usda")
    add_texel_grid(stage, "/World/Floor", 4)
    for i in range(5):
        add_probe(stage, f"/World/Probes/P{i}", (-1 - 0.5 * i, -5, -1), (11, 5, 11), blend=50 + 5 * i)
    stage.Save()
    first, second = tmp_path / "a" / "first.usda", tmp_path / "b" / "second.usda"
    first.parent.mkdir()
    second.parent.mkdir()
    common = ["--rule", "urp-forward-plus", "--mode", "texture", "--texture-size", "4", "--quiet"]
    assert main(["bake", str(tmp_path / "five.usda"), "-o", str(first), *common]) == 0
    capsys.readouterr()
    assert main(["bake", str(tmp_path / "five.usda"), "-o", str(second), "--incremental", str(first),
                 *common[:-1], "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["incremental"]["reused"] == 1  # copied, not re-baked
    baked = Usd.Stage.Open(str(second))
    prim = baked.GetPrimAtPath("/World/Floor")
    for index, name in enumerate(("weightsTexture", "weightsTexture1")):
        asset = prim.GetAttribute(f"primvars:reflectionProbe:{name}").Get()
        suffix = f".{index}" if index else ""
        assert re.fullmatch(rf"\./second\.textures/[0-9a-f]{{12}}/World_Floor{suffix}\.exr",
                            asset.path)
        assert asset.resolvedPath == os.path.normpath(second.parent / asset.path)
    second_file = prim.GetAttribute("primvars:reflectionProbe:weightsTexture1").Get().resolvedPath
    spec, channels = read_exr(second_file)
    assert sorted(channels) == ["sky", "w4"]
