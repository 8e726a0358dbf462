"""`usdprobe view` pages in a real browser: Debian's headless Chromium, driven through the
DevTools protocol (tests/browser.py), rendering WebGL with SwiftShader.

What is checked against the layer (read here with pxr and `read_binding`, never through the
page): the colour of screenshot pixels at known surface points (the legend's colour of the
point's dominant probe), the weights a real mouse click shows, the values across the frames
of a ``--frames`` bake, texture-mode textures on the surface, native instances and
PointInstancer instances, and the decimation note. Screenshots are kept in the test's
temporary folder (``*.png``)."""

from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest
from browser import Browser, find_chromium
from pxr import Usd, UsdGeom

from tests.conftest import SAMPLES
from usdprobe.cli.app import main
from usdprobe.preview.colourspaces import linear_to_srgb8
from usdprobe.preview.palette import probe_palette, sky_grey
from usdprobe.source.binding_reader import read_binding

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install chromium); "
                             "the browser tests of usdprobe view need it")

EARLIEST = Usd.TimeCode.EarliestTime()
TOLERANCE = 3  # 8-bit levels: the GPU's sRGB encoding against the legend's, and MSAA


@pytest.fixture(scope="module")
def browser():
    with Browser(CHROMIUM, timeout=120) as chromium:
        yield chromium


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Bakes and their pages: the room (vertex and 64² texture), the engines sample (one
    time, and frames 1–3), and the room's page under a budget of 500 points."""
    out = tmp_path_factory.mktemp("pages")
    bakes = {"room": [str(SAMPLES / "room.usda")],
             "texture": [str(SAMPLES / "room.usda"), "--mode", "texture", "--texture-size", "64"],
             "engines": [str(SAMPLES / "engines.usda")],
             "frames": [str(SAMPLES / "engines.usda"), "--frames", "1:3"]}
    made = {}
    for name, (source, *options) in bakes.items():
        layer = out / f"{name}.probes.usda"
        assert main(["bake", source, "-o", str(layer), *options, "--quiet"]) == 0
        page = out / f"{name}.html"
        assert main(["view", str(layer), "-o", str(page)]) == 0
        made[name] = (layer, page)
    assert main(["view", str(made["room"][0]), "-o", str(out / "budget.html"), "--budget", "500"]) == 0
    made["budget"] = (made["room"][0], out / "budget.html")
    return made


@pytest.fixture
def open_page(browser):
    opened = []

    def open_(path, width=1100, height=760):
        page = browser.page(width, height)
        opened.append(page)
        page.goto(path.as_uri(), "window.usdprobeView.ready || window.usdprobeView.error", timeout=120)
        assert page.evaluate("window.usdprobeView.error") is None
        return page

    yield open_
    for page in opened:
        page.close()


# -- what the layer says, read here ------------------------------------------------------------

def mesh_surface(stage, path, time=EARLIEST):
    """World points (n, 3) and fan triangles (m, 3) of a mesh."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    points = np.array(mesh.GetPointsAttr().Get(time), dtype=np.float64)
    m = np.array(mesh.ComputeLocalToWorldTransform(time))
    counts = mesh.GetFaceVertexCountsAttr().Get(time)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(time))
    triangles, start = [], 0
    for c in counts:
        triangles += [(indices[start], indices[start + i], indices[start + i + 1]) for i in range(1, c - 1)]
        start += c
    return points @ m[:3, :3] + m[3, :3], np.array(triangles)


def bound_meshes(stage):
    return [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and p.HasAPI("ReflectionProbeBindingAPI")]


def dominant(weights: np.ndarray, sky: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(slot of the largest weight, or −1 where the sky's is larger; the margin to the next
    largest of weights and sky) — the page's 'dominant probe' colouring."""
    values = np.column_stack([weights, sky])
    order = np.sort(values, axis=1)
    margin = order[:, -1] - order[:, -2] if values.shape[1] > 1 else np.ones(len(sky))
    best = np.argmax(weights, axis=1) if weights.shape[1] else np.zeros(len(sky), int)
    best_w = weights.max(axis=1) if weights.shape[1] else np.full(len(sky), -np.inf)
    return np.where(sky > best_w, -1, best), margin


def pure_points(stage, path):
    """Points whose every incident triangle has one dominant probe (with a margin), not on
    the mesh's boundary, each with a click position 15 % in from it towards the centre of
    one of its triangles: (point, its world position, click position, dominant target)."""
    points, triangles = mesh_surface(stage, path)
    stored = read_binding(stage.GetPrimAtPath(path), EARLIEST, len(points))
    best, margin = dominant(stored.weights, stored.sky)
    targets = list(stored.targets)
    label = np.array([("sky" if b < 0 else targets[b]) for b in best], dtype=object)
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [0, 2]]]),
                    axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = set(unique[counts == 1].ravel().tolist())
    out = []
    for v in range(len(points)):
        around = triangles[(triangles == v).any(axis=1)]
        if not len(around) or v in boundary:
            continue
        corners = np.unique(around)
        if len(set(label[corners])) == 1 and margin[corners].min() >= 0.05:
            centre = points[around[0]].mean(axis=0)
            out.append((v, points[v], 0.85 * points[v] + 0.15 * centre, label[v]))
    return out, stored


def projections(page, world_points) -> list[dict]:
    return page.evaluate(f"{json.dumps([list(map(float, p)) for p in world_points])}"
                         ".map(p => window.usdprobeView.project(p))")


def same_prim_around(page, x, y, path, reach=2) -> bool:
    """Whether every ray within ``reach`` pixels of (x, y) meets ``path`` first."""
    offsets = [(dx, dy) for dx in (-reach, 0, reach) for dy in (-reach, 0, reach)]
    hits = page.evaluate(f"{json.dumps(offsets)}.map(([dx, dy]) => "
                         f"window.usdprobeView.hitPrim({x} + dx, {y} + dy))")
    return all(h == path for h in hits)


def legend_rgb(page) -> dict[str, np.ndarray]:
    entries = page.evaluate("window.usdprobeView.legend()")["entries"]
    return {e["path"] or "sky": np.array(e["rgb"]) for e in entries}


def shown_values(page) -> dict:
    """What the selection panel shows: its prim, point/instance, weights per probe and sky."""
    return page.evaluate("""(() => {
        const box = document.getElementById('pick');
        const weights = {};
        for (const td of box.querySelectorAll('td.weight')) {
            weights[td.dataset.probe] = Number(td.dataset.value);
        }
        const sky = box.querySelector('td.sky');
        return {path: box.dataset.path, element: Number(box.dataset.element), time: box.dataset.time,
                weights, sky: sky ? Number(sky.dataset.value) : null, text: box.innerText};
    })()""")


def assert_shows(values, stored, row):
    assert values["weights"].keys() == set(stored.targets)
    for slot, target in enumerate(stored.targets):
        assert values["weights"][target] == pytest.approx(stored.weights[row, slot], abs=1e-6)
    assert values["sky"] == pytest.approx(stored.sky[row], abs=1e-6)


# -- the tests -------------------------------------------------------------------------------

def test_the_room_page_opens_offline_without_console_errors(pages, open_page, tmp_path):
    page = open_page(pages["room"][1])
    assert page.errors() == []
    assert page.console == [], [(e.level, e.text) for e in page.console]
    outside = [u for u in page.requests if not u.startswith(("file:", "blob:", "data:"))]
    assert outside == []  # three.js and the data are in the page
    assert page.evaluate("window.usdprobeView.firstFrameMs") > 0
    assert page.evaluate("window.usdprobeView.prims().filter(p => p.visible).length") == 10
    assert page.evaluate("document.querySelectorAll('#findings .finding').length") == 3
    page.screenshot(tmp_path / "room.png")


def test_pixels_at_known_points_have_the_legend_colour_of_their_dominant_probe(pages, open_page, tmp_path):
    layer, html = pages["room"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    legend = legend_rgb(page)
    # the legend is the preview's palette: the probes of the stage, then the sky
    palette = probe_palette(len(legend) - 1)
    assert [tuple(v) for v in legend.values()] == \
        [tuple(linear_to_srgb8(c)) for c in palette] + [tuple(linear_to_srgb8(sky_grey()))]
    page.evaluate("window.usdprobeView.showGuides(false)")
    candidates = []
    for prim in bound_meshes(stage):
        path = str(prim.GetPath())
        found, _ = pure_points(stage, path)
        seen = projections(page, [f[1] for f in found])
        for (v, _, _, label), where in zip(found, seen, strict=True):
            if where["visible"]:
                candidates.append((path, v, where, label))
    pixels = page.screenshot(tmp_path / "dominant.png")
    checked = {}
    for path, v, where, label in candidates:
        x, y = int(where["x"]), int(where["y"])
        if not same_prim_around(page, x + 0.5, y + 0.5, path):
            continue  # beside an edge of what covers it
        got = pixels[y, x].astype(int)
        assert np.abs(got - legend[label]).max() <= TOLERANCE, (path, v, label, got, legend[label])
        checked.setdefault(label, []).append((path, v))
    assert sum(len(v) for v in checked.values()) >= 40
    assert len(checked) >= 4 and "sky" in checked, sorted(checked)


def test_sky_and_probe_weight_modes_colour_by_the_ramp(pages, open_page, tmp_path):
    """Weight 1 is the ramp's top (viridis #fde725), weight 0 its bottom (#440154)."""
    layer, html = pages["room"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    page.evaluate("window.usdprobeView.showGuides(false)")
    top, bottom = np.array([0xfd, 0xe7, 0x25]), np.array([0x44, 0x01, 0x54])
    for mode, probe in (("sky", None), ("weight", "/World/Probes/Table")):
        page.evaluate(f"window.usdprobeView.setMode({json.dumps(mode)}, {json.dumps(probe)})")
        assert page.evaluate("window.usdprobeView.legend().mode") == mode
        pixels = page.screenshot(tmp_path / f"{mode}.png")
        seen = set()
        for prim in bound_meshes(stage):
            path = str(prim.GetPath())
            points, triangles = mesh_surface(stage, path)
            stored = read_binding(prim, EARLIEST, len(points))
            if mode == "sky":
                value = stored.sky
            elif probe in stored.targets:
                value = stored.weights[:, list(stored.targets).index(probe)]
            else:
                value = np.zeros(len(points))
            for v, where in enumerate(projections(page, points)):
                around = np.unique(triangles[(triangles == v).any(axis=1)])
                if not len(around) or not where["visible"] or value[v] not in (0.0, 1.0) or \
                        not (value[around] == value[v]).all():
                    continue
                x, y = int(where["x"]), int(where["y"])
                if not same_prim_around(page, x + 0.5, y + 0.5, path):
                    continue
                expected = top if value[v] == 1 else bottom
                assert np.abs(pixels[y, x].astype(int) - expected).max() <= TOLERANCE, (mode, path, v)
                seen.add(float(value[v]))
        assert seen == {0.0, 1.0}, (mode, seen)


def test_a_finding_links_to_its_prim(pages, open_page):
    page = open_page(pages["room"][1])
    prim = page.evaluate("document.querySelector('#findings .finding').dataset.prim")
    page.evaluate("document.querySelector('#findings .finding button.link').click()")
    assert page.evaluate("document.querySelector('#pick h3').textContent") == prim
    assert prim.startswith("/World/Probes/")  # the room's findings are RP010 on its probes


def test_a_click_shows_the_points_stored_weights(pages, open_page):
    layer, html = pages["room"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    clicked = 0
    for prim in bound_meshes(stage):
        path = str(prim.GetPath())
        found, stored = pure_points(stage, path)
        found = found[::max(1, len(found) // 6)]
        for (v, _, _, _), where in zip(found, projections(page, [f[2] for f in found]), strict=True):
            if not where["visible"]:
                continue
            page.click(where["x"], where["y"])
            values = shown_values(page)
            assert (values["path"], values["element"]) == (path, v)
            assert_shows(values, stored, v)
            assert "Why" in values["text"] and "usdprobe inspect" in values["text"]
            clicked += 1
    assert clicked >= 15


def test_a_frames_bake_has_a_time_slider_and_shows_each_frames_values(pages, open_page, tmp_path):
    layer, html = pages["frames"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    assert page.evaluate("document.getElementById('time-section').hidden") is False
    assert page.evaluate("document.getElementById('time').max") == "2"
    times = (1.0, 2.0, 3.0)
    points, triangles = mesh_surface(stage, "/World/Ball", Usd.TimeCode(1))
    prim = stage.GetPrimAtPath("/World/Ball")
    stored = [read_binding(prim, Usd.TimeCode(t), len(points)) for t in times]
    changing = [v for v in range(len(points))
                if not np.allclose(stored[0].weights[v], stored[2].weights[v])]
    assert changing
    centre = points.mean(axis=0)
    target = None
    for v in changing:  # on one of the three faces at the corner, 20 % in towards the centre
        for axis in range(3):
            face = 0.8 * points[v] + 0.2 * centre
            face[axis] = points[v][axis]
            where = projections(page, [face])[0]
            if where["visible"]:
                target = (v, where)
                break
        if target:
            break
    assert target is not None
    v, where = target
    page.click(where["x"], where["y"])
    seen = []
    for f, time in enumerate(times):
        page.evaluate(f"(() => {{ const s = document.getElementById('time'); s.value = '{f}'; "
                      "s.dispatchEvent(new Event('input')); })()")
        values = shown_values(page)
        assert (values["path"], values["element"], values["time"]) == ("/World/Ball", v, f"{time:g}")
        assert_shows(values, stored[f], v)
        seen.append(values["weights"])
        page.screenshot(tmp_path / f"frame{f}.png")
    assert seen[0] != seen[2]
    assert page.evaluate("document.getElementById('time-label').textContent") == "time 3 (frame 3 of 3)"


def test_texture_mode_prims_show_their_textures(pages, open_page, tmp_path):
    layer, html = pages["texture"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    prims = {p["path"]: p for p in page.evaluate("window.usdprobeView.prims()")}
    for path in ("/World/Room/Floor", "/World/Props/Table/Geom", "/World/Props/Ball/Geom"):
        assert prims[path]["textured"] and prims[path]["mapped"], path
    assert not prims["/World/Room/Ceiling"]["textured"]  # no st: per point
    floor = stage.GetPrimAtPath("/World/Room/Floor")
    exr = floor.GetAttribute("primvars:reflectionProbe:weightsTexture").Get().resolvedPath
    texels = np.asarray(oiio.ImageBuf(exr).get_pixels(oiio.FLOAT))  # (64, 64, 3): w0, w1, sky
    targets = [str(t) for t in floor.GetRelationship("reflectionProbe:probes").GetTargets()]
    best, margin = dominant(texels[..., :2].reshape(-1, 2), texels[..., 2].reshape(-1))
    best, margin = best.reshape(64, 64), margin.reshape(64, 64)
    legend = legend_rgb(page)
    page.evaluate("window.usdprobeView.showGuides(false)")
    points, triangles = mesh_surface(stage, "/World/Room/Floor")
    st = np.array(UsdGeom.PrimvarsAPI(floor).GetPrimvar("st").Get(), dtype=np.float64)
    samples = []
    for tri in triangles:
        for weights in ((0.6, 0.2, 0.2), (0.2, 0.6, 0.2), (0.2, 0.2, 0.6)):
            uv = np.asarray(weights) @ st[tri]
            col, row = int(uv[0] * 64), int((1 - uv[1]) * 64)
            around = best[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2]
            if (around == best[row, col]).all() and margin[row, col] >= 0.05:
                samples.append((np.asarray(weights) @ points[tri], col, row))
    pixels = page.screenshot(tmp_path / "texture.png")
    checked = set()
    seen = projections(page, [s[0] for s in samples])
    for (_, col, row), where in zip(samples, seen, strict=True):
        if not where["visible"] or len(checked) >= 60:
            continue
        x, y = int(where["x"]), int(where["y"])
        if not same_prim_around(page, x + 0.5, y + 0.5, "/World/Room/Floor"):
            continue
        picked = page.evaluate(f"window.usdprobeView.pick({x + 0.5}, {y + 0.5})")
        texel = picked["texel"]
        # the page's texel under the pixel holds the EXR's values (half floats, exactly)
        expected = texel["weights"] + [texel["sky"]]
        assert texels[texel["row"], texel["col"]] == pytest.approx(expected, abs=1e-7)
        if (texel["col"], texel["row"]) != (col, row):
            continue  # the pixel centre fell into the next texel (same colour, but not this one)
        label = "sky" if best[row, col] < 0 else targets[best[row, col]]
        got = pixels[y, x].astype(int)
        assert np.abs(got - legend[label]).max() <= TOLERANCE, (col, row, label, got, legend[label])
        checked.add((label, col, row))
    assert len(checked) >= 20 and len({c[0] for c in checked}) >= 2


def instance_points(stage):
    """Sample points on the engines sample's instances: {(path, element): [world points]},
    the centres of each placed cube's triangles (A is a native instance, Scatter's elements a
    PointInstancer's instances)."""
    def faces(matrix, mesh):
        points, triangles = mesh_surface_local(mesh)
        world = points @ matrix[:3, :3] + matrix[3, :3]
        return [world[t].mean(axis=0) for t in triangles]

    out = {}
    crate = stage.GetPrimAtPath("/World/Crates/A")
    prototype = crate.GetPrototype()
    proto_mesh = next(p for p in Usd.PrimRange(prototype) if p.IsA(UsdGeom.Mesh))
    to_root = np.array(UsdGeom.XformCache(EARLIEST).ComputeRelativeTransform(proto_mesh, prototype)[0])
    placed = to_root @ np.array(UsdGeom.Xformable(crate).ComputeLocalToWorldTransform(EARLIEST))
    out[("/World/Crates/A", 0)] = faces(placed, proto_mesh)
    scatter = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Scatter"))
    cube = stage.GetPrimAtPath("/World/Scatter/Protos/Cube")
    world = np.array(scatter.ComputeLocalToWorldTransform(EARLIEST))
    default = Usd.TimeCode.Default()
    for i, m in enumerate(scatter.ComputeInstanceTransformsAtTime(default, default)):
        out[("/World/Scatter", i)] = faces(np.array(m) @ world, cube)
    return out


def mesh_surface_local(prim):
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get(EARLIEST), dtype=np.float64)
    counts = mesh.GetFaceVertexCountsAttr().Get(EARLIEST)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(EARLIEST))
    triangles, start = [], 0
    for c in counts:
        triangles += [(indices[start], indices[start + i], indices[start + i + 1]) for i in range(1, c - 1)]
        start += c
    return points, np.array(triangles)


def test_native_instances_and_point_instancer_instances_are_bound_and_coloured(pages, open_page, tmp_path):
    layer, html = pages["engines"]
    stage = Usd.Stage.Open(str(layer))
    page = open_page(html)
    legend = legend_rgb(page)
    page.evaluate("window.usdprobeView.showGuides(false)")
    samples = instance_points(stage)
    pixels = page.screenshot(tmp_path / "instances.png")
    checked = {}
    for (path, element), positions in samples.items():
        prim = stage.GetPrimAtPath(path)
        count = 1 if prim.IsInstance() else len(UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get())
        stored = read_binding(prim, EARLIEST, count)
        best, _ = dominant(stored.weights, stored.sky)
        label = "sky" if best[element] < 0 else stored.targets[best[element]]
        for where in projections(page, positions):
            if not where["visible"]:
                continue
            x, y = int(where["x"]), int(where["y"])
            if not same_prim_around(page, x + 0.5, y + 0.5, path, reach=1):
                continue
            got = pixels[y, x].astype(int)
            assert np.abs(got - legend[label]).max() <= TOLERANCE, (path, element, label, got)
            page.click(where["x"], where["y"])
            values = shown_values(page)
            assert (values["path"], values["element"]) == (path, element)
            assert_shows(values, stored, element)
            checked[(path, element)] = label
            break
    assert ("/World/Crates/A", 0) in checked
    assert {e for p, e in checked if p == "/World/Scatter"} == {0, 1, 2}


def test_above_the_budget_the_page_says_it_is_decimated(pages, open_page, tmp_path):
    page = open_page(pages["budget"][1])
    notes = page.evaluate("document.getElementById('notes').innerText")
    assert "decimated: " in notes and "of 2,392 points shown (budget 500" in notes
    shown = page.evaluate("window.usdprobeView.prims().reduce((n, p) => n + p.vertices, 0)")
    assert shown <= 500
    assert page.errors() == []
    page.screenshot(tmp_path / "budget.png")
    whole = open_page(pages["room"][1])
    assert "decimated" not in whole.evaluate("document.getElementById('notes').innerText")
