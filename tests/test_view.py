"""`usdprobe view`, in Python: what the page holds (the layer's values, decimated to the
budget, textures, frames, instances), the page itself (self-contained, its buffers), the
command's errors and its atomic write. The page in a real browser: test_view_browser.py."""

from __future__ import annotations

import base64
import hashlib
import json
import re
import zlib
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd, UsdGeom

from tests.conftest import SAMPLES, SHARED
from tests.scenes import add_grid, add_probe, new_stage, wrap_with_probes
from usdprobe.bake.options import BakeOptions
from usdprobe.cli.app import main
from usdprobe.preview.layer import preview_stage
from usdprobe.preview.palette import probe_palette
from usdprobe.sink.layers import open_layer, open_stage
from usdprobe.source.binding_reader import read_binding
from usdprobe.source.items import read_frame, read_item
from usdprobe.source.kinds import ItemKind
from usdprobe.source.walk import renderable_prims
from usdprobe.view import page as page_module
from usdprobe.view.decimate import cluster
from usdprobe.view.page import THREE_VERSION, VENDOR, render_page
from usdprobe.view.scene import LEFT_OUT_GREY, ViewOptions, gather_scene

ROOM = SAMPLES / "room.usda"
ENGINES = SAMPLES / "engines.usda"
VENDOR_DIR = Path(page_module.__file__).parent / "vendor"


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """The sample room baked (vertex), texture-baked (64²), and the engines sample baked over
    three frames and at one time."""
    out = tmp_path_factory.mktemp("view")
    runs = {"room": [str(ROOM), "-o", str(out / "room.probes.usda")],
            "texture": [str(ROOM), "-o", str(out / "tex.probes.usda"), "--mode", "texture",
                        "--texture-size", "64"],
            "frames": [str(ENGINES), "-o", str(out / "frames.probes.usda"), "--frames", "1:3"],
            "engines": [str(ENGINES), "-o", str(out / "engines.probes.usda")]}
    for args in runs.values():
        assert main(["bake", *args, "--quiet"]) == 0
    return {name: Path(args[2]) for name, args in runs.items()}


def scene_of(path: Path, **options):
    stage = open_stage(open_layer(str(path)))
    return stage, gather_scene(stage, str(path), ViewOptions(**options))


EARLIEST = Usd.TimeCode.EarliestTime()


def world_points(stage, path, time=EARLIEST):
    prim = stage.GetPrimAtPath(path)
    points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(time), dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
    return points @ m[:3, :3] + m[3, :3]


def stored_of(stage, prim, time=EARLIEST):
    """The binding as the layer stores it, one row per point or instance."""
    return read_binding(stage.GetPrimAtPath(prim.path), time, prim.elements)


def shown_rows(frame):
    """Element (point or instance) of each stored row."""
    return np.arange(len(frame.sky)) if frame.row_elements is None else frame.row_elements


def test_every_bound_prim_holds_the_layers_values(baked):
    stage, scene = scene_of(baked["room"])
    assert not scene.baked_on_the_fly and scene.times == ["earliest"]
    assert len(scene.prims) == 10 and {p.kind for p in scene.prims} == {ItemKind.MESH}
    probes = [p.path for p in scene.probes]
    for prim in scene.prims:
        (frame,) = prim.frames
        stored = stored_of(stage, prim)
        assert [probes[i] for i in prim.targets] == list(stored.targets)
        rows = shown_rows(frame)
        # float32 as the primvars store them: equal, not close
        assert np.array_equal(frame.weights, stored.weights[rows].astype(np.float32))
        assert np.array_equal(frame.sky, stored.sky[rows].astype(np.float32))
        assert frame.positions == pytest.approx(world_points(stage, prim.path)[rows], abs=1e-6)
        explanation = frame.explanations[0]
        assert explanation["prim"] == prim.path and explanation["rule"] == "urp"
        assert [c["probe"] for c in explanation["candidates"] if c["selected"]] == \
            sorted(stored.targets, key=lambda t: next(c["rank"] for c in explanation["candidates"]
                                                      if c["probe"] == t))


def test_probes_carry_their_rules_volumes_and_findings_link_to_prims(baked):
    _, scene = scene_of(baked["room"])
    table = next(p for p in scene.probes if p.path == "/World/Probes/Table")
    assert (table.importance, table.shape) == (2, "box")
    (shape,) = table.frames
    assert shape.outer.shape == (12, 2, 3) and shape.inner.shape == (12, 2, 3)
    outer_lo, inner_lo = shape.outer.reshape(-1, 3).min(axis=0), shape.inner.reshape(-1, 3).min(axis=0)
    assert inner_lo - outer_lo == pytest.approx(np.full(3, table.blend_distance))
    assert scene.findings and all(f["prim"] and f["path"].startswith(f["prim"]) for f in scene.findings)
    assert {f["code"] for f in scene.findings} >= {"RP010"}


def test_probe_colours_are_the_previews_and_left_out_probes_are_listed(baked, tmp_path):
    _, scene = scene_of(baked["room"])
    stage = Usd.Stage.Open(str(baked["room"]))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    palette = preview_stage(stage).palette
    assert {p.path: pytest.approx(tuple(p.colour)) for p in scene.probes} == palette
    # a probe with no volume (RP001) takes no part: listed with why, after the others
    path = tmp_path / "flat.usda"
    flat = new_stage(path)
    add_grid(flat, "/World/Floor")
    add_probe(flat, "/World/Good", (0, -1, 0), (10, 1, 10))
    add_probe(flat, "/World/Flat", (0, -1, 0), (0, 1, 10))
    flat.Save()
    _, scene = scene_of(path)
    assert [p.path for p in scene.probes] == ["/World/Good", "/World/Flat"]
    left_out = scene.probes[1]
    assert left_out.frames[0].outer is None and "size" in left_out.frames[0].reason
    assert tuple(left_out.colour) == LEFT_OUT_GREY
    assert tuple(scene.probes[0].colour) == pytest.approx(tuple(probe_palette(1)[0]))


def test_a_stage_without_bindings_is_baked_on_the_fly_and_left_alone(baked):
    before = hashlib.sha256(ROOM.read_bytes()).hexdigest()
    stage, scene = scene_of(ROOM)
    assert scene.baked_on_the_fly and "baked on the fly" in scene.notes[0]
    assert hashlib.sha256(ROOM.read_bytes()).hexdigest() == before
    assert not stage.GetRootLayer().dirty
    saved = Usd.Stage.Open(str(baked["room"]))
    for prim in scene.prims:
        stored = stored_of(saved, prim)
        assert np.array_equal(prim.frames[0].weights, stored.weights.astype(np.float32))


def test_above_the_budget_prims_are_decimated_to_real_points(baked):
    stage, scene = scene_of(baked["room"], budget=600)
    assert scene.points == 2392 and scene.shown <= 600
    assert any(n.startswith("decimated: ") and "600" in n for n in scene.notes)
    for prim in scene.prims:
        frame = prim.frames[0]
        rows = shown_rows(frame)
        assert len(rows) < prim.points
        stored = stored_of(stage, prim)
        assert np.array_equal(frame.weights, stored.weights[rows].astype(np.float32))
        assert frame.positions == pytest.approx(world_points(stage, prim.path)[rows], abs=1e-6)
        assert frame.triangles.max() < len(frame.positions)
    _, whole = scene_of(baked["room"], budget=2392)
    assert whole.shown == 2392 and not whole.notes


def test_frames_hold_each_frames_values(baked):
    stage, scene = scene_of(baked["frames"])
    assert scene.times == ["1", "2", "3"]
    ball = next(p for p in scene.prims if p.path == "/World/Ball")
    positions = [f.positions for f in ball.frames]
    assert not np.array_equal(positions[0], positions[2])  # the cube moves
    changed = False
    for prim in scene.prims:
        for time, frame in zip((1.0, 2.0, 3.0), prim.frames, strict=True):
            stored = stored_of(stage, prim, Usd.TimeCode(time))
            rows = shown_rows(frame)
            assert np.array_equal(frame.weights, stored.weights[rows].astype(np.float32)), (prim.path, time)
        changed |= not np.array_equal(prim.frames[0].weights, prim.frames[2].weights)
    assert changed


def test_texture_prims_carry_their_weights_files(baked):
    stage, scene = scene_of(baked["texture"])
    textured = {p.path: p for p in scene.prims if p.texture is not None}
    assert set(textured) == {"/World/Room/Floor", "/World/Props/Table/Geom",
                             "/World/Props/Cabinet/Geom", "/World/Props/Ball/Geom"}
    floor = textured["/World/Room/Floor"]
    image = oiio.ImageBuf(floor.texture.files[0])
    assert image.spec().get_string_attribute("usdprobe:channels") == "w0,w1,sky"
    assert np.array_equal(floor.texture.values, np.asarray(image.get_pixels(oiio.FLOAT)))
    frame = floor.frames[0]
    # Floor's st is per point (vertex): one vertex per point, its UV as authored
    st = np.array(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Room/Floor")).GetPrimvar("st").Get())
    assert np.array_equal(frame.uv, st.astype(np.float32)[frame.vertex_rows])
    table = textured["/World/Props/Table/Geom"].frames[0]  # faceVarying: seams split points
    assert len(table.positions) > len(table.sky) == 494
    stored = stored_of(stage, textured["/World/Props/Table/Geom"])
    assert np.array_equal(table.weights, stored.weights[shown_rows(table)].astype(np.float32))


def test_a_padded_texture_is_read_by_its_channel_names(tmp_path):
    """One probe: the file holds w0, sky and a padding channel ('-', SPEC §5 v3)."""
    out = tmp_path / "one.probes.usda"
    assert main(["bake", str(ROOM), "-o", str(out), "--mode", "texture", "--texture-size", "32",
                 "--max-probes", "1", "--quiet"]) == 0
    _, scene = scene_of(out)
    floor = next(p for p in scene.prims if p.path == "/World/Room/Floor")
    image = oiio.ImageBuf(floor.texture.files[0])
    assert image.spec().get_string_attribute("usdprobe:channels") == "w0,sky,-"
    pixels = np.asarray(image.get_pixels(oiio.FLOAT))
    assert floor.texture.values.shape == (32, 32, 2)
    assert np.array_equal(floor.texture.values, pixels[:, :, :2])


def test_instances_and_point_instancers_are_bound_per_instance(baked):
    stage, scene = scene_of(baked["engines"])
    kinds = {p.path: p.kind for p in scene.prims}
    assert kinds["/World/Crates/A"] is ItemKind.INSTANCE
    assert kinds["/World/Scatter"] is ItemKind.POINT_INSTANCER
    crate = next(p for p in scene.prims if p.path == "/World/Crates/A").frames[0]
    assert len(crate.sky) == 1 and (crate.vertex_rows == 0).all() and len(crate.positions) == 8
    scatter = next(p for p in scene.prims if p.path == "/World/Scatter")
    frame = scatter.frames[0]
    stored = read_binding(stage.GetPrimAtPath("/World/Scatter"), Usd.TimeCode.EarliestTime(), 3)
    assert np.array_equal(frame.weights, stored.weights.astype(np.float32))
    assert sorted(set(frame.vertex_rows.tolist())) == [0, 1, 2]
    assert sorted(frame.explanations) == [0, 1, 2]
    assert frame.explanations[1]["prim"] == "/World/Scatter[1]"
    # each instance's vertices are its cube, placed where the instancer puts it
    instancer = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Scatter"))
    positions = np.array(instancer.GetPositionsAttr().Get(Usd.TimeCode.EarliestTime()))
    for i, centre in enumerate(positions):
        mine = frame.positions[frame.vertex_rows == i]
        assert (mine.min(axis=0) + mine.max(axis=0)) / 2 == pytest.approx(centre, abs=1e-5)


def test_a_budget_too_small_for_the_prototypes_draws_instances_as_points(baked):
    stage, scene = scene_of(baked["engines"], budget=40)
    scatter = next(p for p in scene.prims if p.path == "/World/Scatter")
    frame = scatter.frames[0]
    assert len(frame.triangles) == 0 and frame.loose.tolist() == [0, 1, 2]
    assert any("drawn as points" in n for n in scatter.notes)
    instancer = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Scatter"))
    assert frame.positions == pytest.approx(np.array(instancer.GetPositionsAttr().Get(EARLIEST)))
    assert frame.vertex_rows.tolist() == [0, 1, 2]
    _, whole = scene_of(baked["engines"])
    assert all(f.loose is None for p in whole.prims for f in p.frames)  # nothing decimated


def test_skinned_meshes_are_shown_at_their_posed_points(tmp_path):
    lbs = SHARED / "assets/openusd/testUsdSkelBakeSkinning/lbs.usda"
    if not lbs.exists():
        pytest.skip(f"{lbs} is not in ../shared/assets")
    # baked on the fly at time 15, where the skeleton bends the mesh away from its rest pose
    stage, scene = scene_of(wrap_with_probes(lbs, tmp_path / "lbs.wrap.usda"), bake=BakeOptions(time=15))
    skinned = {p.path: p for p in scene.prims if p.kind is ItemKind.SKINNED_MESH}
    assert skinned and scene.baked_on_the_fly and scene.times == ["15"]
    code = Usd.TimeCode(15)
    items, _ = renderable_prims(stage, code)
    frame = read_frame(stage, code, "ignore")
    for item in (i for i in items if i.path in skinned):
        posed = np.asarray(read_item(item, frame).surfaces[0].points)
        shown = skinned[item.path].frames[0]
        assert shown.positions == pytest.approx(posed[shown_rows(shown)], abs=1e-5)
        assert not np.allclose(posed, world_points(stage, item.path, code), atol=1e-3)  # not at rest


def test_clustering_keeps_the_first_point_of_each_cell():
    # Two pairs far apart, collinear (no area): the cell side is span / target^(1/3) = 4.05,
    # so the cells are x < 4.05 and x ≥ 4.05; their first points are 0 and 2.
    points = np.array([[0, 0, 0], [0.1, 0, 0], [5, 0, 0], [5.1, 0, 0]])
    triangles = np.array([[0, 1, 2], [1, 3, 2]])
    decimated = cluster(points, triangles, 2)
    assert decimated.keep.tolist() == [0, 2] and decimated.triangles.shape == (0, 3)
    # groups never merge: with two groups, at least one point each
    grouped = cluster(points, triangles, 1, groups=np.array([0, 1, 0, 1]))
    assert grouped.keep.tolist() == [0, 1]
    assert cluster(points, triangles, 4).keep.tolist() == [0, 1, 2, 3]


def test_clustering_a_grid_to_a_target():
    n = 60
    x, z = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    points = np.column_stack([x.ravel(), np.zeros(n * n), z.ravel()])
    q = np.arange(n * n).reshape(n, n)
    a, b, c, d = q[:-1, :-1].ravel(), q[:-1, 1:].ravel(), q[1:, 1:].ravel(), q[1:, :-1].ravel()
    triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    for target in (2000, 500, 50):
        decimated = cluster(points, triangles, target)
        assert 0.5 * target <= decimated.count <= target
        assert (np.diff(decimated.keep) > 0).all()
        assert decimated.triangles.max() < decimated.count and len(decimated.triangles)


# -- the page ---------------------------------------------------------------------------------

def parse_page(text: str) -> tuple[dict, list[np.ndarray]]:
    meta = json.loads(re.search(r'<script type="application/json" id="usdprobe-meta">(.*?)</script>',
                                text, re.DOTALL).group(1))
    data = re.search(r'<script type="application/octet-stream" id="usdprobe-data">(.*?)</script>',
                     text).group(1)
    blob = zlib.decompress(base64.b64decode(data))
    assert len(blob) == meta["dataBytes"]
    buffers = [np.frombuffer(blob, dtype=b["dtype"], count=b["length"], offset=b["offset"])
               for b in meta["buffers"]]
    assert all(b["offset"] % 8 == 0 for b in meta["buffers"])
    return meta, buffers


def positions_of(frame: dict, buffers) -> np.ndarray:
    """A frame's 16-bit positions, back in world units."""
    q = buffers[frame["positions"]].reshape(-1, 3).astype(np.float64)
    return np.asarray(frame["origin"]) + q / 65535 * np.asarray(frame["scale"])


def test_the_page_is_self_contained_and_its_buffers_are_the_scene(baked):
    _, scene = scene_of(baked["frames"])
    text = render_page(scene)
    assert not re.search(r"@@[A-Z_]+@@", text)  # every marker of the template filled
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", text):
        assert not re.search(r"\b(src|href)=", tag), tag  # nothing loaded from elsewhere
    meta, buffers = parse_page(text)
    assert meta["times"] == ["1", "2", "3"] and meta["generator"].endswith(f"three.js {THREE_VERSION}")
    scatter = next(p for p in meta["prims"] if p["path"] == "/World/Scatter")
    ball = next(p for p in scene.prims if p.path == "/World/Ball")
    record = next(p for p in meta["prims"] if p["path"] == "/World/Ball")
    for frame, shown in zip(record["frames"], ball.frames, strict=True):
        step = np.asarray(frame["scale"]) / 65535
        assert (np.abs(positions_of(frame, buffers) - shown.positions).max(axis=0) <= step / 2 + 1e-6).all()
        assert np.array_equal(buffers[frame["weights"]].reshape(shown.weights.shape), shown.weights)
        assert np.array_equal(buffers[frame["index"]].reshape(-1, 3), shown.triangles)
    # the floor does not move: its points are stored once for the three frames
    floor = next(p for p in meta["prims"] if p["path"] == "/World/Floor")
    assert len({f["positions"] for f in floor["frames"]}) == 1
    assert scatter["perInstance"] and scatter["frames"][0]["explanations"]["2"]["prim"] == "/World/Scatter[2]"


def test_vendored_three_is_pinned_minified_and_licensed():
    for name in VENDOR:
        text = (VENDOR_DIR / name).read_text(encoding="utf-8")
        assert not re.search(r"</script|<!--|<script", text, re.IGNORECASE), name
    core = (VENDOR_DIR / "three.core.min.js").read_text(encoding="utf-8")
    assert f'="{THREE_VERSION.split(".")[1]}"' in core[:2000]  # REVISION
    assert len(core.splitlines()) < 20  # the minified build
    licence = (VENDOR_DIR / "LICENSE").read_text(encoding="utf-8")
    assert "MIT License" in licence and "three.js authors" in licence


def test_a_script_that_would_end_its_element_is_refused():
    with pytest.raises(ValueError, match="cannot be inlined"):
        page_module._script_text("const a = '</script>';")
    assert "\\u003c/script>" in page_module._json_in_script({"path": "</script>"})


# -- the command ------------------------------------------------------------------------------

def test_view_writes_one_page(baked, tmp_path, capsys, monkeypatch):
    out = tmp_path / "room.html"
    assert main(["view", str(baked["room"]), "-o", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("view (from the stage's bindings): 10 prims, 6 probes, 2,392 points, ")
    assert line.endswith(f"→ {out} ({out.stat().st_size / 1e6:.1f} MB)")
    assert out.read_text(encoding="utf-8").startswith("<!doctype html>")
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(ROOM), "--budget", "100"]) == 0
    assert "baked on the fly" in capsys.readouterr().out
    assert (tmp_path / "room.view.html").is_file()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_help_lists_view(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "view" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["view", "--help"])
    text = capsys.readouterr().out
    assert "--budget POINTS" in text and "1,000,000" in text


@pytest.mark.parametrize("args,message", [
    (["view", "missing.usda"], "missing.usda: no such file"),
    (["view", "{room}", "-o", "nowhere/page.html"], "does not exist"),
    (["view", "{room}", "-o", "page.usda"], "a page is an .html file"),
    (["view", "{room}", "-o", "{folder}"], "a page is an .html file"),
    (["view", "{notusd}"], "not a USD file"),
])
def test_user_errors_exit_2_with_one_message(tmp_path, monkeypatch, capsys, args, message):
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "pages").mkdir()
    names = {"room": str(ROOM), "notusd": str(tmp_path / "notes.txt"), "folder": str(tmp_path / "pages")}
    monkeypatch.chdir(tmp_path)
    assert main([a.format(**names) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("usdprobe: error: ") and message in err[0]
    assert not list(tmp_path.glob("*.html"))


@pytest.mark.parametrize("value", ["0", "-5", "1.5", "many"])
def test_budget_must_be_a_whole_number_of_at_least_one(capsys, value):
    with pytest.raises(SystemExit) as exc:
        main(["view", str(ROOM), "--budget", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"budget '{value}' is not a whole number ≥ 1" in err[0]


def test_a_failed_write_keeps_the_previous_page(tmp_path, capsys, monkeypatch):
    out = tmp_path / "page.html"
    out.write_text("the previous page")

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("usdprobe.sink.page_file.os.replace", refuse)
    assert main(["view", str(ROOM), "-o", str(out)]) == 2
    assert "could not be written: No space left on device" in capsys.readouterr().err
    assert out.read_text() == "the previous page"
    assert [p.name for p in tmp_path.iterdir()] == ["page.html"]
