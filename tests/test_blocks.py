"""Big meshes are weighed, transformed and collapsed block by block (issue 15): the blocks
must give exactly what one pass over the whole array gives, across block boundaries too.

Expected values are hand-derived from SPEC §4: two identical boxes [0, 10]³ with blend
distance 1 tie (equal importance and size), so at a point 2 from every face a₀ = a₁ = 1,
w = (1, 1) / max(T = 2, 1) = (0.5, 0.5), sky 0; at a point 0.5 inside one face only,
a₀ = a₁ = 0.5, T = 1, w = (0.5, 0.5), sky = 0 (T ≥ 0.99); at 0.25 inside,
a = 0.25, T = 0.5, w = (0.25, 0.25), sky 0.5.
"""

from __future__ import annotations

import numpy as np
from boxes import box

from usdprobe.core import surface as surface_module
from usdprobe.core import urp
from usdprobe.core.urp import BLOCK_POINTS, urp_weights
from usdprobe.sink.binding import collapse

N = 2 * BLOCK_POINTS + 7  # two whole blocks and a short one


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
    monkeypatch.setattr(urp, "BLOCK_POINTS", N + 1)  # one pass over the whole array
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
    monkeypatch.setattr(surface_module, "_BLOCK_POINTS", N + 1)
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
