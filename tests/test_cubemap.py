"""Cubemaps (SPEC §6): layouts, colour spaces, Ar resolution (also inside usdz), OIIO reading."""

from __future__ import annotations

import shutil

import numpy as np
import OpenImageIO as oiio
import pytest
from conftest import SAMPLES
from pxr import Sdf, Usd, UsdUtils

from usdprobe.source.cubemap import (
    CUBE_FILE,
    CubemapError,
    classify_layout,
    cubemap_asset,
    cubemap_colour_space,
    read_cubemap,
)
from usdprobe.validation.files import validate_files


@pytest.mark.parametrize("size, layout, face", [
    ((256, 128), "lat-long", 64),
    ((128, 96), "horizontal cross", 32),
    ((96, 128), "vertical cross", 32),
    ((192, 32), "horizontal strip", 32),
    ((32, 192), "vertical strip", 32),
])
def test_layouts_by_shape(size, layout, face):
    assert classify_layout(*size) == (layout, face)


def test_cube_files():
    assert classify_layout(16, 16, ((16, 16),) * 6) == (CUBE_FILE, 16)
    assert classify_layout(96, 64, texture_format="CubeFace Environment") == (CUBE_FILE, 32)
    with pytest.raises(CubemapError, match="not square"):
        classify_layout(16, 8, ((16, 8),) * 6)


@pytest.mark.parametrize("size", [(100, 70), (96, 64), (130, 96), (0, 10)])
def test_other_shapes_are_not_cubemaps(size):
    with pytest.raises(CubemapError) as exc:
        classify_layout(*size)
    assert exc.value.kind == "layout"


def test_colour_space_order_and_names():
    # OIIO 3.2 reads the interop IDs; SPEC §6 names the spaces lin_rec709 / srgb_rec709.
    assert cubemap_colour_space("", "lin_rec709_scene", True) == ("lin_rec709", "file")
    assert cubemap_colour_space("", "srgb_rec709_scene", False) == ("srgb_rec709", "file")
    assert cubemap_colour_space("acescg", "lin_rec709_scene", True) == ("acescg", "metadata")
    assert cubemap_colour_space("", "", True) == ("lin_rec709", "default")
    assert cubemap_colour_space("", "", False) == ("srgb_rec709", "default")


def test_sample_room_cubemaps():
    stage = Usd.Stage.Open(str(SAMPLES / "room.usda"))
    info = {p: read_cubemap(cubemap_asset(stage.GetPrimAtPath(f"/World/Probes/{p}")))
            for p in ("Room", "Left", "Right", "Table", "Cabinet", "SofaRig/Sofa")}
    assert [(i.layout, i.face_size) for i in info.values()] == [
        ("lat-long", 32), ("horizontal cross", 32), ("vertical cross", 32),
        ("horizontal strip", 32), ("vertical strip", 32), ("horizontal cross", 32)]
    assert (info["Cabinet"].colour_space, info["Cabinet"].colour_source) == ("lin_rec709", "metadata")
    assert (info["SofaRig/Sofa"].colour_space, info["SofaRig/Sofa"].pixel_type) == ("srgb_rec709", "uint8")


def _write(path, images, fmt="half", **attrs):
    out = oiio.ImageOutput.create(str(path))
    specs = []
    for image in images:
        spec = oiio.ImageSpec(image.shape[1], image.shape[0], image.shape[2], fmt)
        for key, value in attrs.items():
            spec.attribute(key, value)
        specs.append(spec)
    assert out.open(str(path), specs) if len(specs) > 1 else out.open(str(path), specs[0]), out.geterror()
    for i, image in enumerate(images):
        if i:
            assert out.open(str(path), specs[i], "AppendSubimage")
        assert out.write_image(image)
    out.close()


def _probe_stage(folder, cubemap: str):
    layer = folder / "scene.usda"
    stage = Usd.Stage.CreateNew(str(layer))
    prim = stage.DefinePrim("/Probe", "Xform")
    prim.ApplyAPI("ReflectionProbeAPI")
    prim.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath(cubemap))
    stage.SetDefaultPrim(prim)
    stage.Save()
    return stage, prim, layer


def test_six_subimage_cube_file(tmp_path):
    _write(tmp_path / "cube.exr", [np.full((8, 8, 3), i / 6, np.float32) for i in range(6)])
    stage, prim, _layer = _probe_stage(tmp_path, "./cube.exr")
    info = read_cubemap(cubemap_asset(prim))
    assert (info.layout, info.face_size, info.subimages, info.colour_space) == \
        (CUBE_FILE, 8, 6, "lin_rec709")


def test_truncated_file_is_unreadable(tmp_path):
    _write(tmp_path / "full.exr", [np.ones((32, 64, 3), np.float32)], fmt="float")
    data = (tmp_path / "full.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 2])
    stage, prim, _layer = _probe_stage(tmp_path, "./cut.exr")
    with pytest.raises(CubemapError) as exc:
        read_cubemap(cubemap_asset(prim))
    assert exc.value.kind == "unreadable"


def test_relative_path_anchors_to_the_authoring_layer(tmp_path):
    (tmp_path / "assets").mkdir()
    shutil.copy(SAMPLES / "cubemaps" / "left.exr", tmp_path / "assets" / "env.exr")
    _probe_stage(tmp_path / "assets", "./env.exr")
    shot = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    shot.DefinePrim("/Shot").GetReferences().AddReference("./assets/scene.usda")
    shot.Save()
    asset = cubemap_asset(shot.GetPrimAtPath("/Shot"))
    assert asset.resolved == str(tmp_path / "assets" / "env.exr")
    assert read_cubemap(asset).layout == "horizontal cross"


def test_cubemap_inside_a_usdz_package(tmp_path):
    shutil.copy(SAMPLES / "cubemaps" / "right.exr", tmp_path / "env.exr")
    _, _, layer = _probe_stage(tmp_path, "./env.exr")
    package = tmp_path / "probe.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(layer), str(package))
    stage = Usd.Stage.Open(str(package))
    asset = cubemap_asset(stage.GetPrimAtPath("/Probe"))
    assert asset.resolved.endswith("probe.usdz[env.exr]")
    info = read_cubemap(asset)
    assert (info.layout, info.face_size) == ("vertical cross", 32)
    result = validate_files([str(package)])
    assert result.summary["error"] == 0, result.findings
    assert [n.description.split(",")[0] for n in result.cubemaps] == ["vertical cross"]
