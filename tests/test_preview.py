"""`usdprobe preview`: displayColor per point, guide prims, colour spaces, picture, radiance."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom

from tests.conftest import SAMPLES
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.preview.colourspaces import linear_to_srgb8
from usdprobe.preview.layer import GUIDE_NAME, PreviewOptions, preview_stage
from usdprobe.preview.palette import probe_palette, sky_grey
from usdprobe.preview.picture import MIN_HEIGHT
from usdprobe.preview.radiance import constant_environment, environment_from_file

ROOM = SAMPLES / "room.usda"
PROBES = ["/World/Probes/Room", "/World/Probes/Left", "/World/Probes/Right",
          "/World/Probes/Table", "/World/Probes/Cabinet", "/World/Probes/SofaRig/Sofa"]


@pytest.fixture(scope="module")
def previewed(tmp_path_factory):
    out = tmp_path_factory.mktemp("preview")
    code = main(["preview", str(ROOM), "-o", str(out / "room.preview.usda"),
                 "--png", str(out / "room.png")])
    assert code == 0
    return out


def _expected_colours(path: str) -> np.ndarray:
    """Σ wᵢ·paletteᵢ + sky·grey from a bake of the sample, computed here from the primvars."""
    stage = Usd.Stage.Open(str(ROOM))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    bake_stage(stage)
    prim = stage.GetPrimAtPath(path)
    targets = [str(t) for t in prim.GetRelationship("reflectionProbe:probes").GetTargets()]
    weights = np.array(prim.GetAttribute("primvars:reflectionProbe:weights").Get()).reshape(-1, len(targets))
    sky = np.array(prim.GetAttribute("primvars:reflectionProbe:skyWeight").Get())
    palette = dict(zip(PROBES, probe_palette(len(PROBES)), strict=True))
    return weights @ np.array([palette[t] for t in targets]) + sky[:, None] * sky_grey()


def test_display_color_per_point(previewed):
    stage = Usd.Stage.Open(str(previewed / "room.preview.usda"))
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        primvar = mesh.GetDisplayColorPrimvar()
        assert primvar.GetInterpolation() in ("vertex", "constant"), prim.GetPath()
        colours = np.array(primvar.Get())
        if primvar.GetInterpolation() == "vertex":
            assert len(colours) == len(mesh.GetPointsAttr().Get())
        assert primvar.GetAttr().GetColorSpace() == "lin_rec709_scene"
    floor = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Room/Floor")).GetDisplayColorPrimvar().Get())
    assert floor == pytest.approx(_expected_colours("/World/Room/Floor"), abs=1e-5)
    # the preview holds colours only: the bake on the fly stayed in the session layer
    layer = Sdf.Layer.FindOrOpen(str(previewed / "room.preview.usda"))
    assert "ReflectionProbeBindingAPI" not in layer.ExportToString()
    assert not stage.GetPrimAtPath("/World/Room/Floor").GetAttribute("primvars:reflectionProbe:weights")


def test_guides(previewed):
    stage = Usd.Stage.Open(str(previewed / "room.preview.usda"))
    palette = probe_palette(len(PROBES))
    colours = []
    for path, expected in zip(PROBES, palette, strict=True):
        guide = stage.GetPrimAtPath(f"{path}/{GUIDE_NAME}")
        assert guide.IsA(UsdGeom.BasisCurves)
        assert UsdGeom.Imageable(guide).GetPurposeAttr().Get() == UsdGeom.Tokens.guide
        colour = np.array(UsdGeom.Gprim(guide).GetDisplayColorPrimvar().Get())[0]
        assert colour == pytest.approx(expected, abs=1e-6)
        colours.append(colour)
    distances = np.linalg.norm(np.array(colours)[:, None] - np.array(colours)[None], axis=-1)
    assert distances[~np.eye(len(PROBES), dtype=bool)].min() > 0.1
    # the Sofa guide, under its parent's scale, draws the world box of samples/README.md
    sofa = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/World/Probes/SofaRig/Sofa/{GUIDE_NAME}"))
    matrix = np.array(sofa.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    points = np.c_[np.array(sofa.GetPointsAttr().Get()), np.ones(24)] @ matrix
    assert points[:, :3].min(axis=0) == pytest.approx([-4.3, 0.15, 2.5], abs=1e-5)
    assert points[:, :3].max(axis=0) == pytest.approx([-1.7, 1.35, 3.7], abs=1e-5)


def test_picture_shows_every_probe_colour(previewed):
    image = oiio.ImageBuf(str(previewed / "room.png"))
    spec = image.spec()
    assert spec.width >= 512 and spec.height >= MIN_HEIGHT
    pixels = np.asarray(image.get_pixels(oiio.UINT8)).reshape(spec.height, spec.width, -1)[..., :3]
    views = pixels[: spec.height - 90].astype(int)  # above the legend
    for path, colour in zip(PROBES, probe_palette(len(PROBES)), strict=True):
        target = linear_to_srgb8(colour).astype(int)
        near = np.abs(views - target).max(axis=-1) <= 2
        assert near.sum() >= 50, f"{path}'s colour {target} barely shows ({near.sum()} px)"


def _constant_probe_stage(tmp_path, cubemap: str, intensity: float, dome=None) -> Usd.Stage:
    """A quad inside one hard-edged probe (weight 1 everywhere), another quad outside it."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    for name, x in (("Inside", 0.0), ("Outside", 20.0)):
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        mesh.CreatePointsAttr([(x - 1, 0, -1), (x + 1, 0, -1), (x + 1, 0, 1), (x - 1, 0, 1)])
        mesh.CreateFaceVertexCountsAttr([4])
        mesh.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
        mesh.CreateExtentAttr([(x - 1, 0, -1), (x + 1, 0, 1)])
    probe = UsdGeom.Xform.Define(stage, "/World/Probe").GetPrim()
    probe.ApplyAPI("ReflectionProbeAPI")
    probe.GetAttribute("reflectionProbe:boxSize").Set((4, 4, 4))
    probe.GetAttribute("reflectionProbe:blendDistance").Set(0.0)
    probe.GetAttribute("reflectionProbe:intensity").Set(intensity)
    probe.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath(cubemap))
    if dome is not None:
        from pxr import UsdLux

        light = UsdLux.DomeLight.Define(stage, "/World/Dome")
        light.CreateColorAttr(dome[0])
        light.CreateIntensityAttr(dome[1])
    stage.Save()
    return stage


def _write_image(path, pixels, fmt):
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels, dtype=np.float32))
    out.close()


@pytest.mark.parametrize("shape", [(32, 192), (96, 128), (64, 128)], ids=["strip", "cross", "latlong"])
def test_constant_cubemap_irradiance_is_pi_l(tmp_path, shape):
    radiance = np.array([0.2, 0.4, 0.8])
    image = np.broadcast_to(radiance, (*shape, 3)).copy()
    if shape == (96, 128):  # the empty cells of a cross are black; they must not count
        image[:32, :32] = image[64:, :32] = image[:32, 64:] = image[64:, 64:] = 0
    _write_image(tmp_path / "c.exr", image, oiio.HALF)
    env = environment_from_file(str(tmp_path / "c.exr"), "lin_rec709", "lin_rec709_scene")
    normals = np.random.default_rng(1).normal(size=(50, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    half = radiance.astype(np.float16).astype(np.float64)
    # cube faces integrate a constant exactly; lat-long rows sample SH at texel centres (5e-4)
    tolerance = 5e-4 if shape == (64, 128) else 1e-9
    assert env.irradiance(normals) == pytest.approx(np.broadcast_to(np.pi * half, (50, 3)), rel=tolerance)


def test_radiance_preview_of_constant_cubemaps(tmp_path):
    radiance = np.array([0.25, 0.5, 1.0])  # exact in half float
    _write_image(tmp_path / "probe.exr", np.broadcast_to(radiance, (32, 192, 3)), oiio.HALF)
    stage = _constant_probe_stage(tmp_path, "./probe.exr", intensity=2.0)
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    report = preview_stage(stage, PreviewOptions(radiance=True))
    assert report.baked_on_the_fly and not report.notes
    inside = np.array(stage.GetPrimAtPath("/World/Inside").GetAttribute("primvars:displayColor").Get())
    assert inside == pytest.approx(np.broadcast_to(2.0 * radiance, inside.shape), abs=1e-6)
    outside = np.array(stage.GetPrimAtPath("/World/Outside").GetAttribute("primvars:displayColor").Get())
    assert outside == pytest.approx(np.broadcast_to(sky_grey(), outside.shape), abs=1e-6)  # no dome


def test_radiance_srgb_cubemap_and_dome_light(tmp_path):
    level = 128 / 255  # 8-bit sRGB grey → linear 0.2158605
    _write_image(tmp_path / "probe.png", np.full((96, 128, 3), level), oiio.UINT8)
    stage = _constant_probe_stage(tmp_path, "./probe.png", intensity=1.0,
                                  dome=((1.0, 0.5, 0.25), 0.5))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    preview_stage(stage, PreviewOptions(radiance=True))
    inside = np.array(stage.GetPrimAtPath("/World/Inside").GetAttribute("primvars:displayColor").Get())
    # the cross's empty cells are not part of the sphere: the full sphere sees the grey
    linear = ((level + 0.055) / 1.055) ** 2.4
    assert inside == pytest.approx(np.full(inside.shape, linear), abs=1e-5)
    outside = np.array(stage.GetPrimAtPath("/World/Outside").GetAttribute("primvars:displayColor").Get())
    assert outside == pytest.approx(np.broadcast_to([0.5, 0.25, 0.125], outside.shape), abs=1e-6)


def test_palette_is_uniform_and_in_another_space():
    import colour

    rec709 = probe_palette(5)
    lab = colour.XYZ_to_Oklab(colour.RGB_to_XYZ(rec709, colour.RGB_COLOURSPACES["ITU-R BT.709"]))
    lch = colour.Oklab_to_Oklch(lab)
    assert lch[:, 0] == pytest.approx(0.75, abs=1e-6) and lch[:, 1] == pytest.approx(0.12, abs=1e-6)
    hues = np.sort(lch[:, 2])
    assert np.diff(hues) == pytest.approx(72.0, abs=1e-4)
    ap1 = probe_palette(5, "lin_ap1_scene")
    assert not np.allclose(ap1, rec709)
    assert constant_environment([1, 1, 1], "lin_rec709_scene").reflected(np.eye(3)) == pytest.approx(1.0)


@pytest.mark.parametrize("rule", ["hdrp", "eevee"])
def test_picture_outlines_each_rules_own_volume(tmp_path, monkeypatch, rule):
    """The picture draws what the guides draw: under a rule that weighs spheres, the sphere
    probe's three rings (SPEC §9), not the box around it that urp would use."""
    import usdprobe.preview.layer as layer

    drawn = {}
    real = layer.render_picture

    def capture(meshes, boxes, path, **kwargs):
        drawn.update((b.label, b.segments) for b in boxes)
        return real(meshes, boxes, path, **kwargs)

    monkeypatch.setattr(layer, "render_picture", capture)
    out = tmp_path / "engines.preview.usda"
    assert main(["preview", str(SAMPLES / "engines.usda"), "-o", str(out), "--rule", rule,
                 "--png", str(tmp_path / "engines.png")]) == 0
    stage = Usd.Stage.Open(str(out))
    for path in ("/World/Probes/Lamp", "/World/Probes/Room"):
        guide = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"{path}/{GUIDE_NAME}"))
        matrix = np.array(guide.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        local = np.array(guide.GetPointsAttr().Get(), dtype=np.float64)
        world = (np.c_[local, np.ones(len(local))] @ matrix)[:, :3]
        assert drawn[path].reshape(-1, 3) == pytest.approx(world, abs=1e-4)
    assert len(drawn["/World/Probes/Lamp"]) > 12  # rings, not 12 box edges
    assert len(drawn["/World/Probes/Room"]) == 12
    assert (tmp_path / "engines.png").stat().st_size > 0


def test_no_picture_meshes_without_a_png(tmp_path, monkeypatch):
    # The picture's triangles and colours (144 bytes a triangle: 2.9 GB on ten 1 M-point
    # meshes) are gathered only when a PNG is asked for; the layer is the same either way.
    from usdprobe.preview import layer as preview_layer

    def stages():
        stage = Usd.Stage.Open(str(ROOM))
        stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
        return stage

    with_picture = stages()
    preview_stage(with_picture, PreviewOptions(png=str(tmp_path / "room.png")))

    def refuse(*args, **kwargs):
        raise AssertionError("a picture mesh was made without --png")

    monkeypatch.setattr(preview_layer, "PictureMesh", refuse)
    without = stages()
    report = preview_stage(without, PreviewOptions())
    assert report.coloured and report.picture is None
    assert without.GetSessionLayer().ExportToString() == with_picture.GetSessionLayer().ExportToString()


def test_picture_by_triangle_chunks_equals_one_pass(tmp_path, monkeypatch):
    # The picture gathers, projects and culls its triangles a chunk at a time (no corner
    # arrays of every mesh at once): any chunk size draws the same pixels.
    from usdprobe.preview import picture
    from usdprobe.preview.picture import PictureBox, PictureMesh, render_picture

    rng = np.random.default_rng(8)
    points = rng.uniform(0, 10, (400, 3))
    triangles = rng.integers(0, 400, (900, 3))
    colours = rng.uniform(0, 1, (400, 3))
    meshes = [PictureMesh(points, triangles, colours),
              PictureMesh(points + 3.0, triangles[:50], np.broadcast_to(colours[0], (400, 3)))]
    box = PictureBox(np.array([[[0, 0, 0], [10, 10, 10.0]]]), np.array([1.0, 0, 0]), "/P")
    render_picture(meshes, [box], str(tmp_path / "whole.png"))
    monkeypatch.setattr(picture, "_CHUNK_TRIANGLES", 37)
    render_picture(meshes, [box], str(tmp_path / "chunked.png"))
    whole = oiio.ImageBuf(str(tmp_path / "whole.png"))
    chunked = oiio.ImageBuf(str(tmp_path / "chunked.png"))
    assert np.array_equal(whole.get_pixels(), chunked.get_pixels())
    assert (whole.get_pixels() != whole.get_pixels()[0, 0]).any()  # something was drawn


def test_reflected_radiance_by_blocks_equals_one_pass(monkeypatch):
    # Radiance mode shades a big mesh's normals a block at a time: the same numbers.
    from usdprobe.core import surface
    from usdprobe.preview import radiance

    rng = np.random.default_rng(6)
    normals = rng.normal(size=(5000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    coefficients = rng.normal(size=(9, 3))
    env = radiance.Environment(coefficients, "lin_rec709_scene")
    monkeypatch.setattr(radiance, "BLOCK_POINTS", 333)
    blocked = env.reflected(normals)
    monkeypatch.setattr(radiance, "BLOCK_POINTS", surface.BLOCK_POINTS)
    assert np.array_equal(blocked, env.reflected(normals))
    assert (blocked > 0).any() and (blocked >= 0).all()
