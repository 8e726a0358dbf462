"""Blender (the ``bpy`` module) reads the slots layout, the preview and the texture EXRs
exactly as pxr does (issue 11, SPEC §2 slots layout, §5 v2 textures)."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from client_runs import asset, blender, need, per_point, recipe_function, run
from conftest import ROOT, SAMPLES
from pxr import Usd
from scenes import add_probe, add_texel_grid, new_stage, texel_of_points, weights_of, wrap_with_probes

RECIPES = ROOT / "docs" / "dccs.md"  # the DCC page: its recipes run here as written
SLOT = "primvars:reflectionProbe:weight{}"
SKY = "primvars:reflectionProbe:skyWeight"
SCENES = {  # name: (entry, bake options) — a room, a skinned asset, an uninstanced instancer
    "room": (None, ()),
    # usdc: bindings copied from templates store their fields in another order than those
    # authored spec by spec (each shape's first prim); Blender must read both alike.
    "room-usdc": (None, ()),
    "skinned": ("usd-wg-assets/CesiumMan/CesiumMan.usdz", ()),
    "instanced": ("usd-wg-assets/SubdivisionSurfaces/Creases_SpinningPyramids.usda",
                  ("--instancing", "uninstance")),
}


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """Each scene baked with --primvars slots, and its preview: {name: (bake, preview, report)}."""
    need("bpy", "Blender (bpy)")
    done = {}

    def get(name):
        if name not in done:
            folder = tmp_path_factory.mktemp(name)
            entry, options = SCENES[name]
            source = SAMPLES / "room.usda" if entry is None else \
                wrap_with_probes(asset(entry), folder / f"{name}.usda")
            out = folder / f"{name}.probes.{'usdc' if name.endswith('-usdc') else 'usda'}"
            report = run("bake", str(source), "-o", str(out), "--primvars", "slots", *options)
            preview = folder / f"{name}.preview.usda"
            run("preview", str(out), "-o", str(preview))
            done[name] = (out, preview, report)
        return done[name]
    return get


def _meshes(report) -> list[str]:
    paths = [p["path"] for p in report["prims"] if p["kind"] in ("mesh", "skinnedMesh")]
    assert paths
    return paths


@pytest.mark.parametrize("scene", list(SCENES))
def test_blender_reads_every_slot_and_the_sky_as_pxr_does(baked, scene, tmp_path):
    out, _, report = baked(scene)
    paths = _meshes(report)
    seen = blender(tmp_path / "meshes.npz", "meshes", out, *paths)
    stage = Usd.Stage.Open(str(out))
    for path in paths:
        prim = stage.GetPrimAtPath(path)
        targets, _, _ = weights_of(prim)
        assert int(seen[f"{path}|#points"][0]) == len(per_point(prim, SKY))
        for name in [SLOT.format(i) for i in range(len(targets))] + [SKY]:
            got = seen.get(f"{path}|{name.removeprefix('primvars:')}")
            assert got is not None, f"{path}: Blender has no attribute {name}"
            np.testing.assert_allclose(got, per_point(prim, name), atol=1e-6, err_msg=f"{path} {name}")
        assert f"{path}|reflectionProbe:weight{len(targets)}" not in seen


@pytest.mark.parametrize("scene", list(SCENES))
def test_blender_colour_attribute_equals_the_previews_display_colour(baked, scene, tmp_path):
    _, preview, report = baked(scene)
    paths = _meshes(report)
    seen = blender(tmp_path / "preview.npz", "meshes", preview, *paths)
    stage = Usd.Stage.Open(str(preview))
    empty = []
    for path in paths:
        prim = stage.GetPrimAtPath(path)
        colours = per_point(prim, "primvars:displayColor")
        if not len(colours):
            empty.append(path)
            continue
        got = seen.get(f"{path}|displayColor")
        assert got is not None, f"{path}: Blender has no displayColor attribute"
        np.testing.assert_allclose(got[:, :3], colours, atol=1e-6, err_msg=path)
    if empty and scene == "skinned":
        pytest.xfail(f"item model: the preview leaves skinned meshes uncoloured ({', '.join(empty)})")
    assert not empty, f"meshes without displayColor: {empty}"


def _texture_scene(tmp_path, probes: int):
    n = 8
    stage = new_stage(tmp_path / "grid.usda")
    mesh = add_texel_grid(stage, "/World/Floor", n)
    for i in range(probes):  # wide blends: every probe weighs every point, Σ < 0.99
        add_probe(stage, f"/World/Probes/P{i}", (-1 - 0.5 * i, -5, -1 + 0.3 * i),
                  (11 - 0.3 * i, 5, 11 + 0.2 * i), blend=40 + 7 * i)
    stage.Save()
    return tmp_path / "grid.usda", mesh.GetPointsAttr().Get(), n


@pytest.mark.parametrize("rule, probes, files", [("urp", 1, 1), ("urp", 2, 1),
                                                 ("urp-forward-plus", 5, 2)])
def test_blender_and_openimageio_read_the_texture_channels_by_position(tmp_path, rule, probes, files):
    need("bpy", "Blender (bpy)")
    source, points, n = _texture_scene(tmp_path, probes)
    out = tmp_path / "grid.probes.usda"
    report = run("bake", str(source), "-o", str(out), "--rule", rule, "--mode", "texture",
                 "--texture-size", str(n))
    (entry,) = report["prims"]
    channel_map = entry["texture"]["channels"]
    assert len(channel_map) == files
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Floor")
    targets, weights, sky = weights_of(prim)
    assert len(targets) == probes
    inner, rows, cols = texel_of_points(points, n)
    name = "primvars:reflectionProbe:weightsTexture"
    exrs = [prim.GetAttribute(name + (str(i) if i else "")).Get().resolvedPath for i in range(files)]
    seen = blender(tmp_path / "images.npz", "images", *exrs)
    for exr, held in zip(exrs, channel_map, strict=True):
        image = oiio.ImageInput.open(exr)
        spec = image.spec()
        pixels = image.read_image(oiio.FLOAT)
        image.close()
        assert spec.get_string_attribute("usdprobe:channels") == ",".join(held)
        for position, what in enumerate(held):
            want = np.zeros(inner.sum()) if what == "-" else \
                (sky if what == "sky" else weights[:, int(what[1:])])[inner]
            by_name = pixels[..., spec.channelindex("RGBA"[position])]
            np.testing.assert_array_equal(by_name, pixels[..., position])
            np.testing.assert_allclose(pixels[rows, cols, position], want, atol=5e-4, err_msg=what)
            np.testing.assert_allclose(seen[exr][rows, cols, position], want, atol=5e-4,
                                       err_msg=f"Blender {exr} {what}")
        assert int(seen[f"{exr}|#channels"][0]) >= 3  # SPEC §5 v3: never two channels


# (rule, probes): every file layout — urp with one probe (w0, sky, -) and two (w0, w1, sky);
# Forward+ with 3 (RGBA), 5 (RGBA + w4, sky, -) and 12 (three RGBA files + sky, -, -).
RECIPE_BAKES = [("urp", 1), ("urp", 2), ("urp-forward-plus", 3), ("urp-forward-plus", 5),
                ("urp-forward-plus", 12)]


@pytest.mark.parametrize("rule, probes", RECIPE_BAKES)
def test_the_documented_blender_recipe_renders_the_vertex_weights_in_cycles(tmp_path, rule, probes):
    """Every texture file of the bake, read through the DCC page's own node recipe
    (``weight_sockets``: Image Texture, Separate Color, the Alpha output) and rendered by
    Cycles, gives at each vertex that sits on a texel centre the layer's vertex weights."""
    need("bpy", "Blender (bpy)")
    source, points, n = _texture_scene(tmp_path, probes)
    out = tmp_path / "grid.probes.usda"
    report = run("bake", str(source), "-o", str(out), "--rule", rule, "--mode", "texture",
                 "--texture-size", str(n))
    (entry,) = report["prims"]
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Floor")
    targets, weights, sky = weights_of(prim)
    assert len(targets) == probes
    files = [prim.GetAttribute("primvars:reflectionProbe:weightsTexture" + (str(i) if i else ""))
             .Get().resolvedPath for i in range(len(entry["texture"]["assets"]))]
    assert len(files) == probes // 4 + 1
    seen = blender(tmp_path / "recipe.npz", "recipe", RECIPES, out, "/World/Floor", n, probes, *files)
    assert sorted(seen) == sorted([*(f"w{i}" for i in range(probes)), "sky"])
    inner, rows, cols = texel_of_points(points, n)
    assert inner.sum() == n * n  # a vertex at every texel centre
    for name, rendered in seen.items():
        want = (sky if name == "sky" else weights[:, int(name[1:])])[inner]
        # half floats (within one half-ulp, 4.9e-4 below 1: `to_half` may round a channel
        # down to keep Σ ≤ 1) and Cycles' linear lookup within 0.005 px of the texel centre
        # (≤ 1e-4 here: 6.5e-5 measured)
        np.testing.assert_allclose(rendered[rows, cols], want, atol=4.9e-4 + 1e-4, err_msg=name)


def test_blender_imports_a_y_up_stage_with_its_y_axis_as_blender_z(tmp_path):
    """What the lat-long recipe's Y-up turn relies on: USD (x, y, z) arrives as Blender
    (x, −z, y)."""
    need("bpy", "Blender (bpy)")
    from scenes import add_mesh

    stage = new_stage(tmp_path / "yup.usda")
    add_mesh(stage, "/World/Mesh", [(1, 2, 3), (0, 0, 0), (1, 0, 0)], [3], [0, 1, 2])
    stage.Save()
    seen = blender(tmp_path / "points.npz", "points", tmp_path / "yup.usda", "/World/Mesh")
    np.testing.assert_allclose(seen["points"][0], (1, -3, 2), atol=1e-6)


# Texels (col, row) of a 128 × 64 lat-long looked up: near the equator around ±X, ±Z, near
# both poles, and elsewhere.
LATLONG_TEXELS = [(31, 31), (32, 32), (63, 31), (96, 32), (0, 31), (127, 32), (31, 0),
                  (31, 63), (100, 50), (10, 5)]
CUBEMAP_PROBES = ["Room", "Left", "Right", "Table", "Cabinet", "SofaRig_Sofa"]


@pytest.mark.parametrize("probe, y_up", [*((p, True) for p in CUBEMAP_PROBES), ("Room", False)])
def test_blender_environment_texture_reads_the_latlong_cubemaps_along_the_stage_axes(
        tmp_path, probe, y_up):
    """Each sample cubemap written by ``usdprobe cubemaps --latlong`` loads in an Environment
    Texture node through the DCC page's ``probe_environment`` recipe; looked up along a Blender
    direction b, it shows the file's texel whose centre looks along the stage direction u of
    b (Y-up stage: b = (u_x, −u_z, u_y), the importer's turn; Z-up: b = u)."""
    need("bpy", "Blender (bpy)")
    folder = tmp_path / "latlong"
    report = run("cubemaps", str(SAMPLES / "room.usda"), "--latlong", "-o", str(folder))
    (entry,) = [c for c in report["cubemaps"] if c["file"].endswith(f"World_Probes_{probe}.exr")]
    assert entry["size"] == [128, 64]
    image = oiio.ImageInput.open(entry["file"])
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    width, height = 128, 64
    cols, rows = np.array(LATLONG_TEXELS).T
    lon = np.pi * (1 - 2 * (cols + 0.5) / width)  # OpenEXR LatLongMap
    lat = np.pi * (0.5 - (rows + 0.5) / height)
    u = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], axis=1)
    b = np.stack([u[:, 0], -u[:, 2], u[:, 1]], axis=1) if y_up else u
    seen = blender(tmp_path / "environment.npz", "environment", RECIPES, "1" if y_up else "0",
                   entry["file"], *(",".join(f"{c:.17g}" for c in d) for d in b))
    assert list(seen["size"]) == [width, height]
    assert str(seen["colorspace"]) == "Linear Rec.709"  # the file's lin_rec709 tag
    want = pixels[rows, cols, :3]
    # Blender's linear lookup over the camera's 0.001 rad (2 % of a 0.049 rad texel) mixes
    # at most 2 % of a neighbour in: the texel's 8 neighbours, wrapping in longitude and, as
    # Blender's lookup does, in latitude too (the top row blends with the bottom one).
    near = np.stack([pixels[(rows + dr) % height, (cols + dc) % width, :3]
                     for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    spread = np.abs(near - want).max(axis=0)
    error = np.abs(seen["colours"] - want)
    bad = error > 0.02 * spread + 1e-4
    assert not bad.any(), [(LATLONG_TEXELS[i], error[i].tolist(), spread[i].tolist(), want[i].tolist())
                           for i in np.flatnonzero(bad.any(axis=1))]
    assert np.abs(seen["colours"] - want).max() < 0.05 * np.abs(want).max()


# What Blender 5.0 makes of a PointInstancer: these point attributes and nothing else.
INSTANCER_ATTRIBUTES = {"position", "scale", "orientation", "proto_index", "mask"}


@pytest.mark.parametrize("layout", ["slots", "packed"])
def test_blender_drops_every_per_instance_weight_of_a_point_instancer(tmp_path, layout):
    need("bpy", "Blender (bpy)")
    out = tmp_path / "engines.probes.usda"
    run("bake", str(SAMPLES / "engines.usda"), "-o", str(out), "--primvars", layout)
    preview = tmp_path / "engines.preview.usda"
    run("preview", str(out), "-o", str(preview))
    for layer in (out, preview):
        seen = blender(tmp_path / "attributes.npz", "instancer", RECIPES, layer, "Scatter")
        assert set(seen["#attributes"].tolist()) == INSTANCER_ATTRIBUTES, layer.name


def test_the_documented_point_instancer_workaround_gets_each_instance_its_weights(tmp_path):
    """The DCC page's two scripts: ``add_instance_weight_points`` (pxr) on the Blender bake and
    on its preview layer, ``copy_instance_weights`` (bpy) after the import; Cycles renders
    each instance of /World/Scatter with its own weight slots, sky weight and colour."""
    need("bpy", "Blender (bpy)")
    out = tmp_path / "engines.blender.usda"
    run("bake", str(SAMPLES / "engines.usda"), "-o", str(out), "--primvars", "slots")
    preview = tmp_path / "engines.preview.usda"
    run("preview", str(out), "-o", str(preview))
    stage = Usd.Stage.Open(str(preview))
    instancer = stage.GetPrimAtPath("/World/Scatter")
    slots = len(instancer.GetRelationship("reflectionProbe:probes").GetTargets())
    names = [*(f"reflectionProbe:weight{i}" for i in range(slots)), "reflectionProbe:skyWeight",
             "displayColor"]
    values = {name: per_point_instancer(instancer, f"primvars:{name}") for name in names}
    assert slots == 2 and len(values["displayColor"]) == 3  # three instances
    positions = np.array(instancer.GetAttribute("positions").Get(), float)
    del stage
    recipe_function(RECIPES, "add_instance_weight_points")(str(preview))
    seen = blender(tmp_path / "instancer.npz", "instancer", RECIPES, preview, "Scatter", *names)
    assert set(seen["#attributes"].tolist()) == INSTANCER_ATTRIBUTES  # before the copy
    # Blender's Y-up import: USD (x, y, z) → (x, −z, y); pixel (col, row) of the top view
    # sees x = −5 + (col + ½)/10, y = 5 − (row + ½)/10; each cube is 0.4 wide.
    cols = np.floor((positions[:, 0] + 5) * 10).astype(int)
    rows = np.floor((5 + positions[:, 2]) * 10).astype(int)
    for name in names:
        want = values[name] if name == "displayColor" else np.repeat(values[name][:, None], 3, 1)
        np.testing.assert_allclose(seen[name][rows, cols], want, atol=1e-6, err_msg=name)


def per_point_instancer(prim, name: str) -> np.ndarray:
    """A PointInstancer's per-instance primvar as pxr flattens it."""
    from pxr import UsdGeom

    return np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar(name).ComputeFlattened(), float)


def test_blender_reads_packed_weights_as_one_float_per_point_as_the_docs_say(tmp_path):
    """Blender ignores elementSize: a per-point prim's packed weights arrive as zeros, a
    constant prim's as w0 repeated; with --primvars both the slots beside them are right."""
    need("bpy", "Blender (bpy)")
    out = tmp_path / "engines.both.usda"
    run("bake", str(SAMPLES / "engines.usda"), "-o", str(out), "--primvars", "both",
        "--instancing", "uninstance")
    stage = Usd.Stage.Open(str(out))
    floor, crate = stage.GetPrimAtPath("/World/Floor"), stage.GetPrimAtPath("/World/Crates/A/Geom")
    assert floor.GetAttribute("primvars:reflectionProbe:weights").GetMetadata("interpolation") == "vertex"
    assert crate.GetAttribute("primvars:reflectionProbe:weights").GetMetadata("interpolation") == "constant"
    seen = blender(tmp_path / "packed.npz", "meshes", out, "/World/Floor", "/World/Crates/A/Geom")
    np.testing.assert_array_equal(seen["/World/Floor|reflectionProbe:weights"], 0.0)
    assert np.count_nonzero(per_point(floor, SLOT.format(0)))  # the layer's are not all zero
    w0 = float(crate.GetAttribute("primvars:reflectionProbe:weights").Get()[0])
    np.testing.assert_array_equal(seen["/World/Crates/A/Geom|reflectionProbe:weights"], w0)
    for path in ("/World/Floor", "/World/Crates/A/Geom"):
        prim = stage.GetPrimAtPath(path)
        for slot in range(2):
            np.testing.assert_allclose(seen[f"{path}|reflectionProbe:weight{slot}"],
                                       per_point(prim, SLOT.format(slot)), atol=1e-6)
