"""Big meshes are weighed, transformed and collapsed block by block (issue 15): the blocks
must give exactly what one pass over the whole array gives, across block boundaries too.

Expected values are hand-derived from SPEC §4: two identical boxes [0, 10]³ with blend
distance 1 tie (equal importance and size), so at a point 2 from every face a₀ = a₁ = 1,
w = (1, 1) / max(T = 2, 1) = (0.5, 0.5), sky 0; at a point 0.5 inside one face only,
a₀ = a₁ = 0.5, T = 1, w = (0.5, 0.5), sky = 0 (T ≥ 0.99); at 0.25 inside,
a = 0.25, T = 0.5, w = (0.25, 0.25), sky 0.5.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from boxes import box
from pxr import Usd

from usdprobe.core import surface as surface_module
from usdprobe.core.rules import RULES, get_rule
from usdprobe.core.surface import BLOCK_POINTS, Surface
from usdprobe.core.urp import urp_weights
from usdprobe.sink.binding import collapse
from usdprobe.source.probes import read_probes

N = 2 * BLOCK_POINTS + 7  # two whole blocks and a short one
SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def _points() -> np.ndarray:
    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 11, (N, 3))
    # Hand-derived points at both sides of each block boundary.
    for at in (BLOCK_POINTS - 1, BLOCK_POINTS, 2 * BLOCK_POINTS - 1, 2 * BLOCK_POINTS, N - 1):
        points[at] = (5, 5, 5)
    points[BLOCK_POINTS + 1] = (0.5, 5, 5)
    points[2 * BLOCK_POINTS + 1] = (0.25, 5, 5)
    return points


def test_urp_weights_by_blocks_are_the_formula_at_the_boundaries():
    a, b = box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")
    points = _points()
    w, sky = urp_weights(points, [a, b])
    for at in (BLOCK_POINTS - 1, BLOCK_POINTS, 2 * BLOCK_POINTS - 1, 2 * BLOCK_POINTS, N - 1):
        assert w[at].tolist() == [0.5, 0.5] and sky[at] == 0.0
    assert w[BLOCK_POINTS + 1].tolist() == [0.5, 0.5] and sky[BLOCK_POINTS + 1] == 0.0
    assert w[2 * BLOCK_POINTS + 1].tolist() == [0.25, 0.25] and sky[2 * BLOCK_POINTS + 1] == 0.5


def test_urp_weights_by_blocks_equal_one_pass(monkeypatch):
    # A tie (normalised where T > 1), a dominant pair and one probe: every branch.
    tie = [box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")]
    nested = [box((2, 2, 2), (6, 6, 6), bd=0.5, path="/S"), box((0, 0, 0), (10, 10, 10), path="/L")]
    one = [box((1, 1, 1), (9, 9, 9), bd=2.0)]
    points = _points()
    blocked = [urp_weights(points, volumes) for volumes in (tie, nested, one)]
    monkeypatch.setattr(surface_module, "BLOCK_POINTS", N + 1)  # one pass over the whole array
    for volumes, (w, sky) in zip((tie, nested, one), blocked, strict=True):
        whole_w, whole_sky = urp_weights(points, volumes)
        assert w.shape == whole_w.shape == (N, len(volumes))
        assert np.array_equal(w, whole_w) and np.array_equal(sky, whole_sky)


def test_transform_by_blocks_equals_one_product(monkeypatch):
    points = _points().astype(np.float32)
    matrix = np.eye(4)
    c, s = np.cos(0.3), np.sin(0.3)
    matrix[:3, :3] = [[c, 0, -s], [0, 2, 0], [s, 0, c]]
    matrix[3, :3] = (1.5, -2, 7)
    blocked = surface_module.transform_points(points, matrix)
    expected = points.astype(np.float64) @ matrix[:3, :3] + matrix[3, :3]
    assert np.allclose(blocked, expected, rtol=0, atol=1e-12)
    monkeypatch.setattr(surface_module, "BLOCK_POINTS", N + 1)
    assert np.array_equal(blocked, surface_module.transform_points(points, matrix))


def test_collapse_finds_a_difference_in_any_block():
    rows = np.zeros((N, 2), np.float32)
    assert collapse(rows)[1] == "constant" and collapse(rows)[0].shape == (1, 2)
    for at in (1, 8, 9, 72, BLOCK_POINTS, N - 1):
        changed = rows.copy()
        changed[at, 1] = 1e-7
        assert collapse(changed)[1] == "vertex", at
    nan = rows.copy()
    nan[N - 1, 0] = np.nan
    assert collapse(nan)[1] == "vertex"
    small = np.ones((100, 2), np.float32)  # compared in one pass
    assert collapse(small)[1] == "constant"
    small[99, 0] = 0.5
    assert collapse(small)[1] == "vertex"


def _quad_grid(side: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Jittered (side × side) points and the quads between them (as faceVertexIndices)."""
    u, v = np.meshgrid(np.arange(side), np.arange(side))
    points = np.stack([u.ravel(), rng.normal(0, 0.1, u.size), v.ravel()], 1).astype(np.float32)
    i, j = np.meshgrid(np.arange(side - 1), np.arange(side - 1))
    a = (j * side + i).ravel()
    return points, np.stack([a, a + 1, a + side + 1, a + side], 1).astype(np.int32).ravel()


def test_fan_columns_equal_the_triangle_gather():
    # The tie-break's corner columns straight from quads must be the fan triangles' own
    # values in their order, bit for bit, or the areas (and the ranking) could move.
    from usdprobe.core.surface import Surface
    from usdprobe.source.meshes import MeshArrays

    rng = np.random.default_rng(5)
    points, indices = _quad_grid(40, rng)
    counts = np.full(len(indices) // 4, 4, np.int32)
    world = surface_module.transform_points(points, np.diag([2.0, 1.0, 0.5, 1.0]))
    arrays = MeshArrays(points, counts, indices, np.zeros(0, np.int32))
    quick = Surface("/Q", world, make_triangles=arrays.triangles, make_faces=arrays.face_columns)
    gathered = Surface("/Q", world, make_triangles=arrays.triangles)
    assert quick.corner_columns.shape == (3, 3, 2 * len(counts))
    assert np.array_equal(quick.corner_columns, gathered.corner_columns)
    # All triangles and all pentagons (any uniform face size) too.
    for c in (3, 5):
        faces = rng.integers(0, len(points), (300, c)).astype(np.int32)
        uniform = MeshArrays(points, np.full(300, c, np.int32), faces.ravel(), np.zeros(0, np.int32))
        assert uniform.fan_columns(world).shape == (3, 3, 300 * (c - 2))
        assert np.array_equal(uniform.fan_columns(world),
                              Surface("/U", world, make_triangles=uniform.triangles).corner_columns)
    # Not all the same size, or a hole: the faces give no shortcut and the gather is used.
    mixed = MeshArrays(points, np.concatenate([counts[:-2], [3, 5]]).astype(np.int32), indices,
                       np.zeros(0, np.int32))
    holed = MeshArrays(points, counts, indices, np.array([7], np.int32))
    assert mixed.fan_columns(world) is None and holed.fan_columns(world) is None
    with_hole = Surface("/H", world, make_triangles=holed.triangles, make_faces=holed.face_columns)
    assert with_hole.corner_columns.shape == (3, 3, 2 * (len(counts) - 1))


def test_face_fan_areas_equal_the_fan_columns_areas():
    # The tie-break's areas straight from uniform faces must be `column_areas` of their fan
    # triangles bit for bit (the ranking compares them within 1e-6, and the clipped sums
    # start from them), for triangles, quads and pentagons.
    from usdprobe.core.area import column_areas, face_fan_areas, fan_areas, fan_columns
    from usdprobe.core.surface import Surface
    from usdprobe.source.meshes import MeshArrays

    rng = np.random.default_rng(8)
    points, indices = _quad_grid(30, rng)
    world = surface_module.transform_points(points, np.diag([2.0, 1.0, 0.5, 1.0]))
    for c in (3, 4, 5):
        faces = (indices if c == 4 else rng.integers(0, len(points), 300 * c)).astype(np.int32)
        arrays = MeshArrays(points, np.full(len(faces) // c, c, np.int32), faces,
                            np.zeros(0, np.int32))
        polygons = arrays.face_columns(world)
        assert polygons.shape == (3, c, len(faces) // c)
        by_face = face_fan_areas(polygons)
        assert by_face.shape == (c - 2, len(faces) // c)
        assert np.array_equal(fan_areas(by_face), column_areas(fan_columns(polygons)))
        quick = Surface("/U", world, make_triangles=arrays.triangles, make_faces=arrays.face_columns)
        gathered = Surface("/U", world, make_triangles=arrays.triangles)
        assert np.array_equal(quick.polygons, polygons)
        assert np.array_equal(quick.corner_columns, gathered.corner_columns)
        assert np.array_equal(fan_areas(face_fan_areas(quick.polygons)),
                              column_areas(gathered.corner_columns))


@pytest.mark.parametrize("rule_name", sorted(RULES))
def test_every_rule_weighs_each_point_on_its_own(rule_name):
    # Texture mode weighs a mesh's texels a chunk at a time, so every rule's weigh must give
    # a block of points exactly what it gives those points within the whole array (and
    # Forward+ and the engine rules, which reuse the weights their select computed for the
    # whole array, the same as a fresh walk over a block). The engine sample's probes carry
    # every rule's properties (§9), and the points fill their bounds.
    stage = Usd.Stage.Open(str(SAMPLES / "engines.usda"))
    rule = get_rule(rule_name)
    rotation = "ignore" if rule_name.startswith("urp") else "honor"
    probes, _ = read_probes(stage, Usd.TimeCode.Default(), rotation)
    lo = np.min([v.world_lo for v in probes.volumes], axis=0)
    hi = np.max([v.world_hi for v in probes.volumes], axis=0)
    points = np.random.default_rng(9).uniform(lo - 0.5, hi + 0.5, (BLOCK_POINTS + 4321, 3))
    surface = Surface("/M", points)
    chosen = rule.select(surface, probes, None).chosen
    volumes = [probes.volumes[i] for i in chosen]
    assert len(volumes) >= 1
    whole_w, whole_sky = rule.weigh(points, volumes)
    assert (whole_sky < 1).any()  # the points are weighed, not all sky
    for block in (slice(0, 1000), slice(BLOCK_POINTS - 7, BLOCK_POINTS + 9), slice(5000, None)):
        w, sky = rule.weigh(points[block].copy(), volumes)
        assert np.array_equal(w, whole_w[block]) and np.array_equal(sky, whole_sky[block])


@pytest.mark.parametrize("rule_name", sorted(RULES))
def test_every_rule_weighs_a_big_mesh_by_blocks_as_in_one_pass(rule_name, monkeypatch):
    # Forward+ and the engine rules walk a big mesh 32,768 points at a time (their
    # (k, 3, n) temporaries were ~200 MB on a million points): bit for bit one pass.
    stage = Usd.Stage.Open(str(SAMPLES / "engines.usda"))
    rule = get_rule(rule_name)
    probes, _ = read_probes(stage, Usd.TimeCode.Default(),
                            "ignore" if rule_name.startswith("urp") else "honor")
    lo = np.min([v.world_lo for v in probes.volumes], axis=0)
    hi = np.max([v.world_hi for v in probes.volumes], axis=0)
    points = np.random.default_rng(4).uniform(lo - 0.5, hi + 0.5, (2 * BLOCK_POINTS + 77, 3))

    def bake():
        surface = Surface("/M", points.copy())
        chosen = rule.select(surface, probes, None).chosen
        volumes = [probes.volumes[i] for i in chosen]
        return chosen, *rule.weigh(surface.points, volumes), *rule.weigh(points.copy(), volumes)

    blocked = bake()
    monkeypatch.setattr(surface_module, "BLOCK_POINTS", len(points) + 1)
    whole = bake()
    assert blocked[0] == whole[0] and len(blocked[0]) >= 1
    for b, w in zip(blocked[1:], whole[1:], strict=True):
        assert np.array_equal(b, w)


def test_area_weighted_mean_by_blocks_equals_one_pass(monkeypatch):
    # An instance's area mean is made per triangle a block at a time (no (m, 3, 3) corners
    # of a big prototype): the same bits as one pass. Hand-derived: triangles of area 1
    # (0,0,0)(1,0,0)(0,2,0) and 2 (0,0,0)(2,0,0)(0,2,0) with corner means 0.25 and 0.5
    # give (1 · 0.25 + 2 · 0.5) / 3 = 5/12.
    from usdprobe.core import area

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [2, 0, 0.0]])
    values = np.array([[0.0], [0.75], [0.0], [1.5]])
    triangles = np.array([[0, 1, 2], [0, 3, 2]])
    assert area.area_weighted_mean(values, points, triangles)[0] == pytest.approx(5 / 12, abs=1e-15)
    rng = np.random.default_rng(2)
    points = rng.random((5000, 3))
    triangles = rng.integers(0, 5000, (3 * area.MEAN_BLOCK + 11, 3))
    values = rng.random((5000, 3))
    blocked = area.area_weighted_mean(values, points, triangles)
    monkeypatch.setattr(area, "MEAN_BLOCK", len(triangles) + 1)
    assert np.array_equal(blocked, area.area_weighted_mean(values, points, triangles))
