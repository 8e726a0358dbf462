"""``usdprobe cubemaps --latlong`` (issue 24): every probe's cubemap as a lat-long EXR. For
each of the sample's six cubemaps, known lat-long texels hold the source face texel their
centre direction falls in, derived by hand below; colour is decoded to linear (SPEC §6)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from conftest import SAMPLES
from pxr import Sdf, Usd

from usdprobe.cli.app import main

N = 32  # the samples' face size: lat-long outputs are 4N × 2N = 128 × 64

# Lat-long texel (col, row) of the 128 × 64 output → (face, face col, face row) by hand:
# lon = π(1 − 2(col + ½)/128), lat = π(½ − (row + ½)/64), d = (sin lon cos lat, sin lat,
# cos lon cos lat); δ = π/128 (half a texel). Face coordinates (make_samples.py's table,
# +X: (1, −v, −u), −X: (−1, −v, u), +Y: (u, 1, v), −Y: (u, −1, −v), +Z: (u, −v, 1),
# −Z: (−u, −v, −1)); face col = ⌊(u + 1)/2 · 32⌋, row = ⌊(v + 1)/2 · 32⌋.
KNOWN = {
    # lon = π/2 + δ, lat = δ: d ≈ +X, u = tan δ > 0, v = −sin δ / cos² δ < 0
    (31, 31): ("+X", 16, 15),
    # lon = π/2 − δ, lat = −δ: u = −tan δ, v = +sin δ / cos² δ
    (32, 32): ("+X", 15, 16),
    # lon = δ, lat = δ: d ≈ +Z, u = x/z = tan δ, v = −y/z < 0
    (63, 31): ("+Z", 16, 15),
    # lon = −π/2 − δ, lat = −δ: d ≈ −X, u = z/|x| = −tan δ, v = −y/|x| > 0
    (96, 32): ("-X", 15, 16),
    # lon = π − δ, lat = δ: d ≈ −Z, u = −x/|z| = −tan δ, v = −y/|z| < 0
    (0, 31): ("-Z", 15, 15),
    # lat = π/2 − δ, lon = π/2 + δ: d ≈ +Y, u = x/y = sin δ > 0, v = z/y = −sin² δ/cos δ < 0
    (31, 0): ("+Y", 16, 15),
    # lat = −π/2 + δ, lon = π/2 + δ: d ≈ −Y, u = x/|y| > 0, v = −z/|y| = +sin² δ/cos δ > 0
    (31, 63): ("-Y", 16, 16),
}
FACES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
# Where each face sits in each sample layout (samples/make_samples.py's docstring): the
# (col, row) of its cell, in faces.
CELLS = {
    "horizontal strip": {f: (i, 0) for i, f in enumerate(FACES)},
    "vertical strip": {f: (0, i) for i, f in enumerate(FACES)},
    "horizontal cross": {"+Y": (1, 0), "-X": (0, 1), "+Z": (1, 1), "+X": (2, 1), "-Z": (3, 1),
                         "-Y": (1, 2)},
    "vertical cross": {"+Y": (1, 0), "-X": (0, 1), "+Z": (1, 1), "+X": (2, 1), "-Y": (1, 2),
                       "-Z": (1, 3)},
}
SAMPLE_CUBEMAPS = {  # probe file name: (source, its layout)
    "World_Probes_Room.exr": ("room.exr", "lat-long"),
    "World_Probes_Left.exr": ("left.exr", "horizontal cross"),
    "World_Probes_Right.exr": ("right.exr", "vertical cross"),
    "World_Probes_Table.exr": ("table.exr", "horizontal strip"),
    "World_Probes_Cabinet.exr": ("cabinet.exr", "vertical strip"),
    "World_Probes_SofaRig_Sofa.exr": ("sofa.png", "horizontal cross"),
}


def read(path: Path):
    image = oiio.ImageInput.open(str(path))
    assert image, oiio.geterror()
    spec, pixels = image.spec(), image.read_image(oiio.FLOAT)
    image.close()
    return spec, pixels


def stored(layout: str, face: str, col: int, row: int) -> tuple[int, int]:
    """(x, y) in the stored image of texel (col, row) of ``face``; the vertical cross holds
    −Z rotated by 180°."""
    cell_col, cell_row = CELLS[layout][face]
    if layout == "vertical cross" and face == "-Z":
        col, row = N - 1 - col, N - 1 - row
    return cell_col * N + col, cell_row * N + row


def srgb_to_linear(value: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding."""
    return np.where(value <= 0.04045, value / 12.92, ((value + 0.055) / 1.055) ** 2.4)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("latlong")
    assert main(["cubemaps", str(SAMPLES / "room.usda"), "--latlong", "-o", str(folder)]) == 0
    return folder


@pytest.mark.parametrize("name", list(SAMPLE_CUBEMAPS))
def test_known_latlong_texels_hold_their_source_face_texel(converted, name):
    source, layout = SAMPLE_CUBEMAPS[name]
    spec, out = read(converted / name)
    _, src = read(SAMPLES / "cubemaps" / source)
    assert (spec.width, spec.height, spec.nchannels) == (128, 64, 3)
    assert spec.get_string_attribute("oiio:ColorSpace") in ("lin_rec709", "lin_rec709_scene")
    decode = srgb_to_linear if source.endswith(".png") else (lambda v: v)
    if layout == "lat-long":  # the source's own size: each texel is its own source texel
        np.testing.assert_array_equal(out, src[..., :3])
        return
    for (col, row), (face, face_col, face_row) in KNOWN.items():
        x, y = stored(layout, face, face_col, face_row)
        np.testing.assert_allclose(out[row, col], decode(src[y, x, :3]), rtol=1e-3, atol=1e-6,
                                   err_msg=f"{name} texel ({col}, {row}) ← {face} ({face_col}, {face_row})")


def test_every_texel_comes_from_a_face_texel_and_every_face_is_used(converted):
    """Nearest sampling: the output's values are the source's own (decoded) texels."""
    _, out = read(converted / "World_Probes_Left.exr")
    _, src = read(SAMPLES / "cubemaps" / "left.exr")
    faces = [src[r * N:(r + 1) * N, c * N:(c + 1) * N, :3] for c, r in CELLS["horizontal cross"].values()]
    values = {tuple(v) for face in faces for v in face.reshape(-1, 3)}
    assert {tuple(v) for v in out.reshape(-1, 3)} <= values
    for face in faces:  # each face shows somewhere
        assert {tuple(v) for v in face.reshape(-1, 3)} & {tuple(v) for v in out.reshape(-1, 3)}


def test_a_six_subimage_cube_file_and_the_width_option(tmp_path, capsys):
    # faces of constant value i / 8 (+X … −Z): the equator row's texels around ±X, ±Z
    path = tmp_path / "cube.exr"
    out = oiio.ImageOutput.create(str(path))
    specs = [oiio.ImageSpec(4, 4, 3, "half") for _ in range(6)]
    assert out.open(str(path), specs)
    for i in range(6):
        if i:
            assert out.open(str(path), specs[i], "AppendSubimage")
        assert out.write_image(np.full((4, 4, 3), (i + 1) / 8, np.float32))
    out.close()
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    prim = stage.DefinePrim("/Probe", "Xform")
    prim.ApplyAPI("ReflectionProbeAPI")
    prim.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath("./cube.exr"))
    stage.DefinePrim("/Bare", "Xform").ApplyAPI("ReflectionProbeAPI")  # no cubemap
    stage.Save()
    assert main(["cubemaps", str(tmp_path / "scene.usda"), "--latlong", "-o",
                 str(tmp_path / "out"), "--width", "16", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (entry,) = report["cubemaps"]
    assert (entry["layout"], entry["size"], entry["probe"]) == ("cube environment", [16, 8], "/Probe")
    assert report["skipped"] == [{"probe": "/Bare", "reason": "no reflectionProbe:cubemap authored"}]
    _, image = read(tmp_path / "out" / "Probe.exr")
    # row 3 (lat = π/16 > 0, just above the equator): col 3 lon = π(1 − 7/16) = 9π/16 → +X;
    # col 7: lon = π/16 → +Z; col 11: −7π/16 → −X (−x largest); col 15: −15π/16 → −Z;
    # row 0 (lat = 7π/16): +Y; row 7: −Y.
    assert image[3, [3, 7, 11, 15], 0].tolist() == [1 / 8, 5 / 8, 2 / 8, 6 / 8]
    assert image[0, :, 0].tolist() == [3 / 8] * 16 and image[7, :, 0].tolist() == [4 / 8] * 16


def test_text_output_and_usage_errors(tmp_path, capsys):
    folder = tmp_path / "new" / "folder"
    assert main(["cubemaps", str(SAMPLES / "room.usda"), "--latlong", "-o", str(folder)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"wrote 6 lat-long cubemap(s) of 6 probe(s) to {folder}, 0 skipped"
    assert f"{folder}/World_Probes_Left.exr: /World/Probes/Left (@./cubemaps/left.exr@, " \
           "horizontal cross) as 128×64 lat-long, lin_rec709_scene" in out
    assert sorted(p.name for p in folder.iterdir()) == sorted(SAMPLE_CUBEMAPS)  # no temporaries
    for argv, message in [
        (["cubemaps", str(SAMPLES / "room.usda"), "-o", str(folder)],
         "the following arguments are required: --latlong"),
        (["cubemaps", str(SAMPLES / "room.usda"), "--latlong", "-o", str(folder), "--width", "7"],
         "lat-long width '7' is not an even whole number from 2 to 16384"),
        (["cubemaps", str(tmp_path / "missing.usda"), "--latlong", "-o", str(folder)],
         "missing.usda: no such file"),
    ]:
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        assert code == 2
        assert message in capsys.readouterr().err


def test_a_probe_whose_cubemap_is_missing_or_too_big_is_skipped_with_the_reason(tmp_path, capsys):
    from faults.test_huge_cubemap import forged_png

    forged_png(tmp_path / "huge.png", 60000, 30000, 4096)
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    room = (SAMPLES / "cubemaps" / "room.exr").as_posix()
    for name, cubemap in (("Huge", "./huge.png"), ("Missing", "./nowhere.exr"), ("Odd", room)):
        prim = stage.DefinePrim(f"/{name}", "Xform")
        prim.ApplyAPI("ReflectionProbeAPI")
        prim.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath(cubemap))
    stage.GetPrimAtPath("/Odd").GetAttribute("reflectionProbe:cubemap").SetColorSpace("weird")
    stage.Save()
    assert main(["cubemaps", str(tmp_path / "scene.usda"), "--latlong", "-o", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1].endswith("0 lat-long cubemap(s) of 3 probe(s) to "
                                                   f"{tmp_path / 'o'}, 3 skipped")
    err = captured.err.splitlines()
    assert err[0].startswith("skipped /Huge: cubemap @./huge.png@ is 60000×30000 (1,800,000,000 "
                             "pixels), more than usdprobe cubemaps reads (33,554,432 pixels")
    assert err[1].startswith("skipped /Missing: cubemap @./nowhere.exr@ does not resolve")
    assert err[2].startswith(f"skipped /Odd: cubemap @{room}@ colour space 'weird' is not supported")
