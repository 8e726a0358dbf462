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
    image = oiio.ImageInput.open(str(path))
    spec = image.spec()
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    return spec, {name: pixels[:, :, i] for i, name in enumerate(spec.channelnames)}


def test_every_texel_holds_the_weight_at_its_surface_point(plane, tmp_path, capsys):
    out = tmp_path / "out" / "plane.probes.usda"
    out.parent.mkdir()
    n = 16
    assert main(["bake", str(plane), "-o", str(out), "--mode", "texture", "--texture-size",
                 str(n), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (baked,) = report["prims"]
    assert baked["texture"]["texels"] == n * n
    # The bake's own folder, named by the digest of its files (SPEC §5, atomic writes).
    assert re.fullmatch(r"\./plane\.probes\.textures/[0-9a-f]{12}/World_Plane\.exr",
                        baked["texture"]["asset"])
    assert report["skipped"] == [{"path": "/World/NoUV",
                                  "reason": "no primvar 'st' (texCoord2f) for the texture bake"}]
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Plane")
    asset = prim.GetAttribute("primvars:reflectionProbe:weightsTexture").Get()
    assert asset.resolvedPath == os.path.normpath(out.parent / baked["texture"]["asset"])
    spec, channels = read_exr(asset.resolvedPath)
    assert (spec.width, spec.height) == (n, n) and spec.format == oiio.HALF
    assert sorted(spec.channelnames) == ["sky", "w0"]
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
