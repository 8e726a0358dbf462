"""Texture mode (SPEC §5): UV sets read from USD, weights per texel, the EXR file and its path.

The meshes lie in the plane y = 0 with a linear UV mapping, so the world point of texel
(col, row) is known in closed form: u = (col + 0.5)/N, v = 1 − (row + 0.5)/N and
(x, z) = (x0 + W·u, z0 + D·v). Expected weights are derived from those points by hand
(one probe) or with `probe_weight` / the rule's formula at those points (two probes).
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from scenes import add_mesh, add_probe, new_stage

from usdprobe.core.rasterise import texel_centres
from usdprobe.core.rules import get_rule
from usdprobe.core.texels import TextureResult, channel_names, texture_weights
from usdprobe.core.weights import probe_weight
from usdprobe.errors import InputError, UnreadablePrimError, UsageError
from usdprobe.sink.texture_file import (
    RAW_COLOR_SPACE,
    pack_channels,
    read_channel_map,
    read_weights_texture,
    texture_asset_path,
    texture_file_name,
    texture_path,
    to_half,
    write_weights_exr,
    write_weights_textures,
)
from usdprobe.source.meshes import read_surface
from usdprobe.source.probes import read_probes
from usdprobe.source.uv import check_uv_name, read_uv_primvar
from usdprobe.source.walk import bake_time

W, D = 10.0, 10.0  # the plane spans x ∈ [0, 10], z ∈ [0, 10]
# An irregular 3 × 3 grid (x and z at 0, 3, 10): triangles of different sizes, one linear map.
XS = np.array([0.0, 3.0, 10.0])
GRID = np.array([[x, 0.0, z] for z in XS for x in XS])
QUADS = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
COUNTS, INDICES = [4] * 4, [i for q in QUADS for i in q]


def uv_of(points):
    return np.stack([points[:, 0] / W, points[:, 2] / D], axis=1)


def texel_world_points(n, x0=0.0):
    """World point of every texel centre (N, N, 3) under the linear mapping."""
    u, v = texel_centres(n)
    x = np.broadcast_to(x0 + W * u[None, :], (n, n))
    z = np.broadcast_to(D * v[:, None], (n, n))
    return np.stack([x, np.zeros((n, n)), z], axis=-1)


def set_uv(mesh, kind, name="st"):
    api = UsdGeom.PrimvarsAPI(mesh)
    st = uv_of(GRID)
    if kind in ("vertex", "varying"):
        pv = api.CreatePrimvar(name, Sdf.ValueTypeNames.TexCoord2fArray, kind)
        pv.Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
    elif kind == "faceVarying":
        pv = api.CreatePrimvar(name, Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying")
        pv.Set(Vt.Vec2fArray.FromNumpy(st[INDICES].astype(np.float32)))
    elif kind == "faceVarying-indexed":
        pv = api.CreatePrimvar(name, Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying")
        # Values in a shuffled order, reached through the primvar's indices.
        order = np.array([4, 0, 8, 2, 6, 1, 3, 5, 7])
        pv.Set(Vt.Vec2fArray.FromNumpy(st[order].astype(np.float32)))
        where = np.argsort(order)
        pv.SetIndices(Vt.IntArray.FromNumpy(where[INDICES].astype(np.int32)))
    return pv


def plane_scene(tmp_path, uv_kind="vertex", probes="one", translate=None):
    stage = new_stage(tmp_path / "plane.usda")
    if probes == "one":  # blend 2: a = clamp(min(x, 10−x, z, 10−z, 5)/2) on the plane
        add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10), blend=2.0)
    else:  # two overlapping probes, B more important
        add_probe(stage, "/World/Probes/A", (0, -1, 0), (6, 1, 10), blend=1.0)
        add_probe(stage, "/World/Probes/B", (4, -1, 0), (10, 1, 10), importance=2, blend=2.0)
    mesh = add_mesh(stage, "/World/Plane", GRID, COUNTS, INDICES)
    if translate is not None:
        UsdGeom.Xformable(mesh).AddTranslateOp().Set(Gf.Vec3d(*translate))
    if uv_kind:
        set_uv(mesh, uv_kind)
    return stage, mesh.GetPrim()


def read_corners(prim, code, point_count):
    """Fan-triangle corners (m, 3) of a mesh as indices into faceVertexIndices (the bake's
    own triangulation: `MeshArrays.corners`)."""
    from usdprobe.source.meshes import read_mesh_arrays

    return read_mesh_arrays(prim, code).corners()


def bake_texture(prim, code, points, corners, triangles, volumes, rule, size, padding=4, uv="st",
                 corner_count=None):
    """One mesh's weights texture as the bake makes it: its UV set read, then rasterised,
    weighed with ``rule`` and the ``volumes`` selected, and padded (``corners`` None: read)."""
    primvar = read_uv_primvar(prim, code, uv, corner_count)
    if corners is None:
        corners = read_corners(prim, code, len(points))
    return texture_weights(primvar, corners, points, triangles,
                           lambda at: rule.weigh(at, volumes), len(volumes), size, padding)


def bake(prim, rule="urp", size=16, padding=4, uv="st", corners=None):
    """Select probes for the prim exactly as the vertex bake does, then bake its texture."""
    stage = prim.GetStage()
    code = bake_time(None)
    xforms = UsdGeom.XformCache(code)
    probes, _ = read_probes(stage, code, "ignore", xforms)
    surface = read_surface(prim, code, xforms)
    r = get_rule(rule)
    chosen = r.select(surface, probes, None).chosen
    volumes = [probes.volumes[i] for i in chosen]
    result = bake_texture(prim, code, surface.points, corners, surface.triangles, volumes, r,
                          size, padding, uv)
    return result, volumes


def one_probe_expected(points):
    """URP, one probe over the plane, by hand: d = min(x, 10−x, z, 10−z, 5), a = clamp(d/2)."""
    x, z = points[..., 0], points[..., 2]
    d = np.minimum.reduce([x, 10 - x, z, 10 - z, np.full_like(x, 5.0)])
    a = np.clip(d / 2, 0, 1)
    return np.where(a > 0.01, a, 0.0), np.where(a < 0.99, 1 - a, 0.0)


@pytest.mark.parametrize("uv_kind", ["vertex", "varying", "faceVarying", "faceVarying-indexed"])
def test_every_texel_holds_the_weight_at_its_world_point(tmp_path, uv_kind):
    stage, prim = plane_scene(tmp_path, uv_kind)
    n = 16
    result, _ = bake(prim, size=n)
    assert result.names == ("w0", "sky")
    assert result.channels.shape == (n, n, 2) and result.channels.dtype == np.float32
    assert result.texels == n * n and result.padded == 0 and result.overlapping == 0
    w, sky = one_probe_expected(texel_world_points(n))
    np.testing.assert_allclose(result.channels[..., 0], w, atol=1e-6)
    np.testing.assert_allclose(result.channels[..., 1], sky, atol=1e-6)
    # Spot checks by hand. Texel (col 0, row 0): u = 1/32, v = 31/32 → (x, z) = (0.3125,
    # 9.6875) → d = 0.3125, a = 0.15625. Texel (col 7, row 8): (4.6875, 4.6875) → d = 4.6875
    # → a = 1 (clamped), sky 0 (a ≥ 0.99).
    assert result.channels[0, 0] == pytest.approx([0.15625, 0.84375], abs=1e-6)
    assert result.channels[8, 7] == pytest.approx([1.0, 0.0], abs=1e-6)


def test_two_probes_match_probe_weight_and_the_urp_formula(tmp_path):
    stage, prim = plane_scene(tmp_path, "faceVarying", probes="two", translate=(0, 0, 0))
    n = 32
    result, volumes = bake(prim, size=n)
    assert [v.path for v in volumes] == ["/World/Probes/B", "/World/Probes/A"]
    p = texel_world_points(n).reshape(-1, 3)
    a0, a1 = probe_weight(p, volumes[0]), probe_weight(p, volumes[1])
    # B (slot 0) is more important, so it dominates: w1 = min(a1, 1 − a0); T = w0 + w1 ≤ 1.
    w0, w1 = a0, np.minimum(a1, 1 - a0)
    total = w0 + w1
    expected = np.stack([np.where(w0 > 0.01, w0, 0), np.where(w1 > 0.01, w1, 0),
                         np.where(total < 0.99, 1 - total, 0)], axis=1)
    np.testing.assert_allclose(result.channels.reshape(-1, 3), expected, atol=1e-6)
    # Texel (col 9, row 16): u = 19/64, v = 31/64 → x = 2.96875, z = 4.84375: only in A, with
    # d = min(2.96875, 3.03125, 1, …) = 1 (the y half-size) → a = 1 → (0, 1, 0).
    assert result.channels[16, 9] == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)


def test_world_transform_of_the_mesh_is_applied(tmp_path):
    stage, prim = plane_scene(tmp_path, "vertex", translate=(-2.0, 0.0, 0.0))
    n = 8
    result, _ = bake(prim, size=n)
    w, sky = one_probe_expected(texel_world_points(n, x0=-2.0))
    np.testing.assert_allclose(result.channels[..., 0], w, atol=1e-6)
    np.testing.assert_allclose(result.channels[..., 1], sky, atol=1e-6)


def test_face_varying_seams_follow_corners_not_points(tmp_path):
    # Two quads share the points at x = 5, but face 0 (x ∈ [0, 5]) is mapped to u ∈ [0.5, 1]
    # and face 1 (x ∈ [5, 10]) to u ∈ [0, 0.5]: only per-corner lookup gets this right.
    # World x of a texel: u < 0.5 → 5 + 10u; u > 0.5 → 10(u − 0.5); z = 10v.
    stage = new_stage(tmp_path / "seam.usda")
    add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10), blend=2.0)
    points = np.array([[0, 0, 0], [5, 0, 0], [10, 0, 0], [0, 0, 10], [5, 0, 10], [10, 0, 10]], float)
    mesh = add_mesh(stage, "/World/Seam", points, [4, 4], [0, 1, 4, 3, 1, 2, 5, 4])
    st = [(0.5, 0), (1, 0), (1, 1), (0.5, 1), (0, 0), (0.5, 0), (0.5, 1), (0, 1)]
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            "faceVarying").Set(st)
    n = 16
    result, _ = bake(mesh.GetPrim(), size=n)
    u, v = texel_centres(n)
    x = np.where(u < 0.5, 5 + 10 * u, 10 * (u - 0.5))[None, :].repeat(n, 0)
    p = np.stack([x, np.zeros((n, n)), (10 * v)[:, None].repeat(n, 1)], axis=-1)
    w, sky = one_probe_expected(p)
    np.testing.assert_allclose(result.channels[..., 0], w, atol=1e-6)
    np.testing.assert_allclose(result.channels[..., 1], sky, atol=1e-6)


def test_corners_passed_by_the_caller_are_used(tmp_path):
    from usdprobe.core.topology import fan_triangulate

    stage, prim = plane_scene(tmp_path, "faceVarying")
    corners = fan_triangulate(COUNTS, INDICES, len(GRID))
    given, _ = bake(prim, size=8, corners=corners)
    read, _ = bake(prim, size=8)
    np.testing.assert_array_equal(given.channels, read.channels)


def test_padding_fills_from_the_island_and_leaves_sky_beyond(tmp_path):
    # UVs squeezed into u ∈ [0, 0.5]: at N = 8 the island covers cols 0–3; padding 2 copies
    # col 3 into cols 4–5 (nearest covered texel, same row); cols 6–7 stay background.
    stage = new_stage(tmp_path / "half.usda")
    add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10), blend=2.0)
    mesh = add_mesh(stage, "/World/Plane", GRID, COUNTS, INDICES)
    st = uv_of(GRID) * (0.5, 1.0)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            "vertex").Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
    result, _ = bake(mesh.GetPrim(), size=8, padding=2)
    c = result.channels
    assert result.texels == 32 and result.padded == 16
    np.testing.assert_array_equal(c[:, 4], c[:, 3])
    np.testing.assert_array_equal(c[:, 5], c[:, 3])
    np.testing.assert_array_equal(c[:, 6:], np.broadcast_to([0.0, 1.0], (8, 2, 2)))
    # Covered texels: u' = 2u, so col 3 (u = 7/16) is x = 8.75; row 0 z = 9.375 → d = 0.625.
    assert c[0, 3] == pytest.approx([0.3125, 0.6875], abs=1e-6)


def test_uvs_outside_overlapping_and_degenerate_are_counted(tmp_path):
    # Four quads of the plane: face 0 in [0, 1]² (the reference), face 1 mapped to u ∈ [1, 2]
    # (ignored, 2 triangles outside), face 2 onto the same UVs as face 0 (overlap, it wins),
    # face 3 collapsed to one UV (2 degenerate triangles).
    stage = new_stage(tmp_path / "edge.usda")
    add_probe(stage, "/World/Probes/A", (0, -5, 0), (10, 5, 10), blend=2.0)
    mesh = add_mesh(stage, "/World/Plane", GRID, COUNTS, INDICES)
    unit = [(0, 0), (1, 0), (1, 1), (0, 1)]
    st = unit + [(1, 0), (2, 0), (2, 1), (1, 1)] + unit + [(0.5, 0.5)] * 4
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            "faceVarying").Set(st)
    n = 8
    result, _ = bake(mesh.GetPrim(), size=n)
    assert (result.outside, result.degenerate) == (2, 2)
    assert result.texels == n * n and result.overlapping == n * n
    assert result.report == {"uv": "st", "size": 8, "texels": 64, "paddedTexels": 0,
                             "overlappingTexels": 64, "overlappingShare": 1.0,
                             "uvOutsideTriangles": 2, "degenerateUvTriangles": 2}
    assert result.overlap_share == 1.0 and result.overlaps  # above 1 %: the bake warns
    # Face 2 (quad 3, 4, 7, 6: x ∈ [0, 3], z ∈ [3, 10]) wins: x = 3u, z = 3 + 7v.
    u, v = texel_centres(n)
    p = np.stack([np.broadcast_to(3 * u[None, :], (n, n)), np.zeros((n, n)),
                  np.broadcast_to(3 + 7 * v[:, None], (n, n))], axis=-1)
    w, sky = one_probe_expected(p)
    np.testing.assert_allclose(result.channels[..., 0], w, atol=1e-6)


def test_a_mesh_without_the_uv_set_is_skipped_with_a_reason(tmp_path):
    stage, prim = plane_scene(tmp_path, uv_kind=None)
    with pytest.raises(UnreadablePrimError, match=r"^no primvar 'st' \(texCoord2f\) for the texture bake$"):
        bake(prim)
    stage, prim = plane_scene(tmp_path / "..", uv_kind="vertex")
    with pytest.raises(UnreadablePrimError, match="no primvar 'map1'"):
        bake(prim, uv="map1")


def test_unusable_uv_primvars_name_what_is_wrong(tmp_path):
    stage, prim = plane_scene(tmp_path, uv_kind=None)
    api = UsdGeom.PrimvarsAPI(prim)
    api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "constant").Set([(0.5, 0.5)])
    with pytest.raises(UnreadablePrimError, match="interpolation constant"):
        read_uv_primvar(prim, bake_time(None), "st")
    api.CreatePrimvar("a", Sdf.ValueTypeNames.FloatArray, "vertex").Set([0.0] * 9)
    with pytest.raises(UnreadablePrimError, match="primvar 'a' is float"):
        read_uv_primvar(prim, bake_time(None), "a")
    api.CreatePrimvar("short", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set([(0, 0)] * 5)
    with pytest.raises(UnreadablePrimError,
                       match=r"'short' has 5 values \(vertex\) but the mesh has 9 points"):
        bake(prim, uv="short")
    pv = api.CreatePrimvar("idx", Sdf.ValueTypeNames.TexCoord2fArray, "vertex")
    pv.Set([(0, 0)] * 2)
    pv.SetIndices(Vt.IntArray([0, 1, 2] + [0] * 6))
    with pytest.raises(UnreadablePrimError, match="indices hold 2, outside its 2 values"):
        read_uv_primvar(prim, bake_time(None), "idx")
    assert check_uv_name("primvars:st") == "st"
    with pytest.raises(UsageError, match="not a primvar name"):
        check_uv_name("s t")


def test_uvs_all_outside_leave_nothing_to_bake(tmp_path):
    stage, prim = plane_scene(tmp_path, uv_kind=None)
    st = uv_of(GRID) + 1.0  # the UDIM tile 1002 area
    UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            "vertex").Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
    with pytest.raises(UnreadablePrimError, match=r"no texel centre .* 8 with UVs outside \[0, 1\]"):
        bake(prim)


def test_no_probe_gives_a_sky_only_texture(tmp_path):
    stage = new_stage(tmp_path / "sky.usda")
    mesh = add_mesh(stage, "/World/Plane", GRID, COUNTS, INDICES)
    set_uv(mesh, "vertex")
    result, volumes = bake(mesh.GetPrim(), size=4)
    assert volumes == [] and result.names == ("sky",)
    assert (result.channels == 1.0).all()


# ---------------------------------------------------------------- the EXR file

def read_exr(path):
    image = oiio.ImageInput.open(str(path))
    assert image, oiio.geterror()
    spec = image.spec()
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    return spec, pixels


def test_exr_has_half_channels_by_name_raw_colour_space_and_top_row_first(tmp_path):
    n = 4
    values = np.zeros((n, n, 3), np.float32)
    values[..., 0] = np.linspace(0, 1, n)[None, :]  # w0 grows with the column
    values[..., 1] = np.linspace(0, 0.5, n)[:, None]  # w1 grows downwards (row 0 = top)
    values[..., 2] = 1 - values[..., 0] - values[..., 1]
    values[..., 2] = np.clip(values[..., 2], 0, 1)
    path = tmp_path / "room.probes.textures" / "World_Room_Floor.exr"
    write_weights_exr(path, values, channel_names(2))
    spec, pixels = read_exr(path)
    assert spec.channelnames == ("R", "G", "B") and spec.nchannels == 3  # SPEC §5 v2
    assert spec.get_string_attribute("usdprobe:channels") == "w0,w1,sky"
    assert spec.format == oiio.TypeDesc("half")
    # the file's own tag (OpenImageIO 3.1+ also read it back as oiio:ColorSpace "data")
    assert spec.get_string_attribute("colorInteropID") == RAW_COLOR_SPACE == "data"
    assert (spec.width, spec.height) == (n, n)
    by_name = {"w0": pixels[..., 0], "w1": pixels[..., 1], "sky": pixels[..., 2]}
    np.testing.assert_allclose(by_name["w0"], values[..., 0], atol=5e-4)
    np.testing.assert_allclose(by_name["w1"], values[..., 1], atol=5e-4)
    np.testing.assert_allclose(by_name["sky"], values[..., 2], atol=5e-4)
    assert by_name["w1"][0, 0] == 0.0 and by_name["w1"][-1, 0] == 0.5  # top row first
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left


def test_exr_write_failure_names_the_file_and_leaves_nothing(tmp_path):
    blocker = tmp_path / "out.textures"
    blocker.write_text("a file where the folder should be")
    with pytest.raises(InputError, match="out.textures"):
        write_weights_exr(blocker / "A.exr", np.zeros((2, 2, 1)), ("sky",))
    with pytest.raises(ValueError, match="do not match"):
        write_weights_exr(tmp_path / "B.exr", np.zeros((2, 2, 2)), ("sky",))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.textures"]


def test_half_rounding_never_lifts_the_sum_above_one():
    rng = np.random.default_rng(5)
    w = rng.dirichlet([1, 1, 1], 20000).astype(np.float32)  # Σ = 1 (to float precision)
    naive = w.astype(np.float16).astype(np.float64).sum(axis=1)
    assert (naive > 1.0).any()  # the problem is real
    half = to_half(w)
    assert half.dtype == np.float16
    assert (half.astype(np.float64).sum(axis=1) <= 1.0).all()
    ulp = np.spacing(np.abs(w).astype(np.float16)).astype(np.float64)
    assert (np.abs(half.astype(np.float64) - w) <= ulp + 1e-12).all()


def test_texture_file_names_and_asset_path_from_the_output_layer(tmp_path):
    out = tmp_path / "room.probes.usda"
    folder = tmp_path / "room.probes.textures"
    assert texture_path(out, "/World/Room/Floor") == folder / "World_Room_Floor.exr"
    assert texture_asset_path(out, "/World/Room/Floor") == "./room.probes.textures/World_Room_Floor.exr"
    names = {texture_file_name(p) for p in ("/World/Room/Floor", "/World/Room_Floor",
                                            "/World_Room/Floor", "/World/A_/_B", "/World/A/__B")}
    assert len(names) == 5  # "_" in a name never makes two paths collide
    assert texture_file_name("/World/Room_Floor").startswith("World_Room_Floor-")
    assert texture_file_name("/CON").startswith("CON-")  # a Windows device name
    long = texture_file_name("/" + "/".join(["Level"] * 60))
    assert len(long) < 200 and long.endswith(".exr")
    for name in names | {texture_file_name("/World/PI[3]")}:
        assert all(ch.isalnum() or ch in "_-." for ch in name)
    # The asset path, authored in the output layer, resolves to the file written beside it.
    layer = Sdf.Layer.CreateNew(str(out))
    asset = texture_asset_path(out, "/World/Room/Floor")
    write_weights_exr(texture_path(out, "/World/Room/Floor"), np.ones((2, 2, 1)), ("sky",))
    resolved = layer.ComputeAbsolutePath(asset)
    assert resolved == str(texture_path(out, "/World/Room/Floor"))
    stage = Usd.Stage.Open(layer)
    prim = stage.OverridePrim("/World/Room/Floor")
    attr = prim.CreateAttribute("primvars:reflectionProbe:weightsTexture", Sdf.ValueTypeNames.Asset)
    attr.Set(Sdf.AssetPath(asset))
    assert attr.Get().resolvedPath == resolved


def test_texture_result_is_a_frozen_record(tmp_path):
    stage, prim = plane_scene(tmp_path, "vertex")
    result, _ = bake(prim, size=4)
    assert isinstance(result, TextureResult)
    with pytest.raises(AttributeError):
        result.size = 8


def test_channels_pack_four_to_a_file_in_list_order_and_pad_to_rgb():
    # SPEC §5 v3: urp → one RGB file; 5 slots → RGBA w0–w3, then RGB w4, sky, zero padding
    assert pack_channels(channel_names(2)) == [(0, ("w0", "w1", "sky"))]
    assert pack_channels(channel_names(1)) == [(0, ("w0", "sky", "-"))]
    assert pack_channels(channel_names(5)) == [(0, ("w0", "w1", "w2", "w3")), (4, ("w4", "sky", "-"))]
    assert pack_channels(channel_names(3)) == [(0, ("w0", "w1", "w2", "sky"))]
    assert pack_channels(channel_names(4)) == [(0, ("w0", "w1", "w2", "w3")), (4, ("sky", "-", "-"))]
    assert pack_channels(channel_names(6)) == [(0, ("w0", "w1", "w2", "w3")), (4, ("w4", "w5", "sky"))]


def test_texture_files_hold_their_slice_and_a_rebake_with_fewer_removes_the_rest(tmp_path):
    layer = tmp_path / "out.usda"
    n = 3
    values = np.zeros((n, n, 6), np.float32)
    for c in range(5):
        values[..., c] = 0.01 * (c + 1)  # w_c = 0.01 (c + 1)
    values[..., 5] = 1 - values[..., :5].sum(axis=-1)
    assets = write_weights_textures(layer, "/World/Floor", values, channel_names(5))
    assert assets == ["./out.textures/World_Floor.exr", "./out.textures/World_Floor.1.exr"]
    first, second = texture_path(layer, "/World/Floor"), texture_path(layer, "/World/Floor", 1)
    assert read_channel_map(first) == ("w0", "w1", "w2", "w3")
    assert read_channel_map(second) == ("w4", "sky", "-")
    spec, pixels = read_exr(second)
    assert spec.channelnames == ("R", "G", "B")  # SPEC §5 v3: never fewer than three
    np.testing.assert_allclose(pixels[..., 0], 0.05, atol=5e-4)
    np.testing.assert_allclose(pixels[..., 1], 0.85, atol=5e-4)
    np.testing.assert_array_equal(pixels[..., 2], 0.0)  # the padding is zero
    held = read_weights_texture(second)  # by name, the padding skipped
    assert sorted(held) == ["sky", "w4"]
    np.testing.assert_allclose(held["sky"], 0.85, atol=5e-4)
    assert write_weights_textures(layer, "/World/Floor", values[..., [0, 1, 5]],
                                  channel_names(2)) == ["./out.textures/World_Floor.exr"]
    assert sorted(p.name for p in first.parent.iterdir()) == ["World_Floor.exr"]


def test_one_probe_and_four_probe_files_are_padded_with_zeros_to_rgb(tmp_path):
    layer = tmp_path / "out.usda"
    values = np.zeros((2, 2, 2), np.float32)
    values[..., 0], values[..., 1] = 0.25, 0.75  # w0, sky
    (asset,) = write_weights_textures(layer, "/World/One", values, channel_names(1))
    spec, pixels = read_exr(texture_path(layer, "/World/One"))
    assert spec.channelnames == ("R", "G", "B") and spec.nchannels == 3
    assert spec.get_string_attribute("usdprobe:channels") == "w0,sky,-"
    np.testing.assert_array_equal(pixels[..., 0], 0.25)
    np.testing.assert_array_equal(pixels[..., 1], 0.75)
    np.testing.assert_array_equal(pixels[..., 2], 0.0)
    four = np.zeros((2, 2, 5), np.float32)
    four[..., :4], four[..., 4] = 0.125, 0.5  # w0 … w3, sky
    write_weights_textures(layer, "/World/Four", four, channel_names(4))
    spec, pixels = read_exr(texture_path(layer, "/World/Four", 1))
    assert spec.channelnames == ("R", "G", "B")
    assert spec.get_string_attribute("usdprobe:channels") == "sky,-,-"
    np.testing.assert_array_equal(pixels[..., 0], 0.5)
    np.testing.assert_array_equal(pixels[..., 1:], 0.0)
    assert list(read_weights_texture(texture_path(layer, "/World/Four", 1))) == ["sky"]


def test_a_texture_bake_digest_changes_with_the_texture_format(monkeypatch):
    from usdprobe.bake import fingerprints
    from usdprobe.bake.options import BakeOptions
    from usdprobe.sink import texture_file

    texture, vertex = BakeOptions(mode="texture"), BakeOptions()
    before = fingerprints.options_digest(texture), fingerprints.options_digest(vertex)
    monkeypatch.setattr(texture_file, "TEXTURE_FORMAT", texture_file.TEXTURE_FORMAT + 1)
    assert fingerprints.options_digest(texture) != before[0]  # old files are re-made
    assert fingerprints.options_digest(vertex) == before[1]  # vertex bakes keep theirs


@pytest.mark.parametrize("type_name", ["TexCoord2dArray", "TexCoord2hArray", "Double2Array"])
def test_double_and_half_uvs_bake_as_float_ones_with_the_same_values(tmp_path, type_name):
    # UVs are kept as stored (float64 for double ones, float32 for half and float: exact),
    # and every use converts them exactly: a double or half UV set holding the same values as
    # a float one bakes the same texture, bit for bit.
    half = "2h" in type_name
    st = uv_of(GRID).astype(np.float16 if half else np.float32)
    results = []
    for kind in (type_name, "TexCoord2fArray"):
        stage, prim = plane_scene(tmp_path / kind, uv_kind=None)
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", getattr(Sdf.ValueTypeNames, kind),
                                                     "vertex")
        values = st.astype(np.float64 if "Double" in kind or "2d" in kind else
                           np.float16 if "2h" in kind else np.float32)
        pv.Set([tuple(map(float, uv)) for uv in values])
        uv = read_uv_primvar(prim, bake_time(None), "st")
        assert uv.values.dtype == (np.float64 if values.dtype == np.float64 else np.float32)
        np.testing.assert_array_equal(uv.values, st.astype(np.float64))
        results.append(bake(prim, size=16)[0])
    np.testing.assert_array_equal(results[0].channels, results[1].channels)
    assert results[0].texels == results[1].texels == 16 * 16


@pytest.mark.parametrize("uv_kind", ["vertex", "faceVarying", "faceVarying-indexed"])
def test_triangles_made_on_demand_bake_the_texture_of_the_whole_arrays(tmp_path, uv_kind):
    # The bake hands texture mode its uniform faces' triangles as rows made on demand
    # (`MeshArrays.fans`, `corner_fans`): the texture is that of the whole triangle arrays.
    from usdprobe.core.topology import UniformFans
    from usdprobe.source.meshes import read_mesh_arrays

    stage, prim = plane_scene(tmp_path, uv_kind, probes="two")
    code = bake_time(None)
    xforms = UsdGeom.XformCache(code)
    probes, _ = read_probes(stage, code, "ignore", xforms)
    surface = read_surface(prim, code, xforms)
    rule = get_rule("urp")
    volumes = [probes.volumes[i] for i in rule.select(surface, probes, None).chosen]
    arrays = read_mesh_arrays(prim, code)
    assert isinstance(arrays.fans(), UniformFans) and isinstance(arrays.corner_fans(), UniformFans)
    lazy = bake_texture(prim, code, surface.points, arrays.corner_fans, arrays.fans(), volumes,
                        rule, 32, 4, "st", len(arrays.indices))
    whole = bake_texture(prim, code, surface.points, arrays.corners(), arrays.triangles(),
                         volumes, rule, 32, 4, "st")
    np.testing.assert_array_equal(lazy.channels, whole.channels)
    assert lazy.report == whole.report
