"""Surface area of a triangle soup inside a probe box (SPEC §4, ranking key 3).

Exact by clipping, closed box (a triangle on a face counts). Areas derived by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from boxes import box

from usdprobe.core.area import area_inside_box, triangle_areas
from usdprobe.core.volumes import probe_volume

SQRT2, SQRT3 = math.sqrt(2.0), math.sqrt(3.0)


BOX = box((0, 0, 0), (10, 10, 10))


def tris(*triangles):
    return np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)


def square(x0, x1, y0, y1, z):
    """The rectangle [x0,x1]×[y0,y1] at height z as two triangles."""
    return tris([(x0, y0, z), (x1, y0, z), (x1, y1, z)], [(x0, y0, z), (x1, y1, z), (x0, y1, z)])


def test_triangle_areas():
    # 3-4-5 right triangle → 6; a degenerate (collinear) one → 0; the 3D triangle
    # (1,0,0),(0,1,0),(0,0,1) is equilateral with side √2 → √3/4·2 = √3/2.
    t = tris([(0, 0, 0), (3, 0, 0), (0, 4, 0)], [(0, 0, 0), (1, 1, 1), (2, 2, 2)],
             [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    np.testing.assert_allclose(triangle_areas(t), [6, 0, SQRT3 / 2], rtol=0, atol=1e-12)


def test_fully_inside():
    # Right triangle with legs 4 and 3 at z = 5, well inside → 6.
    t = tris([(1, 1, 5), (5, 1, 5), (1, 4, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(6, abs=1e-12)


def test_fully_outside():
    t = tris([(11, 1, 5), (15, 1, 5), (11, 4, 5)], [(1, 1, -5), (5, 1, -5), (1, 4, -5)])
    assert area_inside_box(t, BOX) == 0.0


def test_outside_although_its_bounds_overlap():
    # (9,12),(12,9),(12,12) at z = 5 lies in x + y ≥ 21 while the box has x + y ≤ 20 → 0,
    # although the triangle's bounds [9,12]² overlap the box (so it must be clipped).
    t = tris([(9, 12, 5), (12, 9, 5), (12, 12, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(0, abs=1e-12)


def test_half_inside():
    # Isosceles triangle (−2,1),(2,1),(0,5) at z = 5, area ½·4·4 = 8; the face x = 0 is its
    # axis of symmetry → 4 inside.
    t = tris([(-2, 1, 5), (2, 1, 5), (0, 5, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(4, abs=1e-12)


def test_crossing_a_box_corner_in_its_plane():
    # Triangle (8,8),(11,8),(8,11) at z = 5 (area 4.5). Inside: the square [8,10]² cut by
    # x + y ≤ 19, i.e. the pentagon (8,8),(10,8),(10,9),(9,10),(8,10):
    # 4 − the corner triangle (9,10),(10,10),(10,9) of area 0.5 → 3.5.
    t = tris([(8, 8, 5), (11, 8, 5), (8, 11, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(3.5, abs=1e-12)


def test_crossing_a_box_corner_in_3d():
    # Triangle (11,9,9),(9,11,9),(9,9,11) in the plane x+y+z = 29, equilateral with side
    # 2√2 → area 2√3. Points are (9,9,9) + 2·(u,v,w), u+v+w = 1; x ≤ 10 ⇔ u ≤ ½ etc., so
    # the part inside the corner (10,10,10) of the box is the medial triangle (three planes
    # clip it): ¼ of the area → √3/2.
    t = tris([(11, 9, 9), (9, 11, 9), (9, 9, 11)])
    assert area_inside_box(t, BOX) == pytest.approx(SQRT3 / 2, abs=1e-12)


def test_bigger_than_the_box_cutting_through_it():
    # (−10,−10),(40,−10),(−10,40) at z = 5 covers x + y ≤ 30 ⊃ [0,10]² → 100.
    t = tris([(-10, -10, 5), (40, -10, 5), (-10, 40, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(100, abs=1e-9)
    # A big triangle in the diagonal plane x = y: points (t, t, z); in (t, z) it covers
    # t + z ≤ 30 ⊃ [0,10]²; the section of the box is 10√2 wide and 10 high → 100√2.
    t = tris([(-20, -20, -20), (50, 50, -20), (-20, -20, 50)])
    assert area_inside_box(t, BOX) == pytest.approx(100 * SQRT2, abs=1e-9)


def test_triangles_on_a_face_count_fully():
    # Closed box: a triangle lying in the face z = 10 (or z = 0), within x, y → all of it.
    t = tris([(1, 1, 10), (5, 1, 10), (1, 4, 10)])
    assert area_inside_box(t, BOX) == pytest.approx(6, abs=1e-12)
    t = tris([(1, 1, 0), (5, 1, 0), (1, 4, 0)])
    assert area_inside_box(t, BOX) == pytest.approx(6, abs=1e-12)
    # On the face plane but straddling x = 0 (the half-inside triangle of above) → 4.
    t = tris([(-2, 1, 0), (2, 1, 0), (0, 5, 0)])
    assert area_inside_box(t, BOX) == pytest.approx(4, abs=1e-12)
    # On a face and covering it entirely and more → the face's 100.
    assert area_inside_box(square(-5, 15, -5, 15, 10), BOX) == pytest.approx(100, abs=1e-9)


def test_touching_only_along_an_edge_or_a_corner():
    # In the plane z = 10, y ∈ [10, 12]: meets the box only along the segment y = 10 → 0.
    t = tris([(2, 10, 10), (8, 10, 10), (5, 12, 10)])
    assert area_inside_box(t, BOX) == pytest.approx(0, abs=1e-12)
    # Meets the box at the single point (10,10,10).
    t = tris([(10, 10, 10), (12, 10, 10), (10, 12, 12)])
    assert area_inside_box(t, BOX) == pytest.approx(0, abs=1e-12)


def test_degenerate_triangles():
    empty = np.zeros((0, 3, 3))
    assert area_inside_box(empty, BOX) == 0.0
    collinear = tris([(1, 1, 1), (2, 2, 2), (3, 3, 3)], [(-1, 5, 5), (5, 5, 5), (11, 5, 5)])
    assert area_inside_box(collinear, BOX) == pytest.approx(0, abs=1e-12)
    # A NaN corner contributes nothing, the other triangle its 6.
    t = tris([(np.nan, 1, 5), (5, 1, 5), (1, 4, 5)], [(1, 1, 5), (5, 1, 5), (1, 4, 5)])
    assert area_inside_box(t, BOX) == pytest.approx(6, abs=1e-12)


def test_batched_soup_sums_every_case():
    # One call with all the cases above: 6 + 0 + 4 + 3.5 + √3/2 + 100 + 6 (face) = 119.5 + √3/2.
    t = np.concatenate([
        tris([(1, 1, 5), (5, 1, 5), (1, 4, 5)]),
        tris([(11, 1, 5), (15, 1, 5), (11, 4, 5)]),
        tris([(-2, 1, 5), (2, 1, 5), (0, 5, 5)]),
        tris([(8, 8, 5), (11, 8, 5), (8, 11, 5)]),
        tris([(11, 9, 9), (9, 11, 9), (9, 9, 11)]),
        tris([(-10, -10, 5), (40, -10, 5), (-10, 40, 5)]),
        tris([(1, 1, 10), (5, 1, 10), (1, 4, 10)]),
    ])
    assert area_inside_box(t, BOX) == pytest.approx(119.5 + SQRT3 / 2, abs=1e-9)


def test_grid_straddling_the_faces():
    # A 19×19 grid of unit squares (722 triangles) over [−4.5, 14.5]² at z = 5: the box
    # faces x, y ∈ {0, 10} cut through a row of squares each; inside is the section 10×10.
    edges = np.arange(-4.5, 15.0, 1.0)
    t = np.concatenate([square(x0, x0 + 1, y0, y0 + 1, 5) for x0 in edges[:-1]
                        for y0 in edges[:-1]])
    assert len(t) == 2 * 19 * 19
    assert area_inside_box(t, BOX) == pytest.approx(100, abs=1e-9)
    # The same grid at z = −1 (outside) adds nothing; at z = 0 (on the face) another 100.
    t2 = np.concatenate([t, t + [0, 0, -6], t + [0, 0, -5]])
    assert area_inside_box(t2, BOX) == pytest.approx(200, abs=1e-9)


def test_area_is_additive_over_adjacent_boxes():
    # [0,5]×[0,10]² and [5,10]×[0,10]² tile [0,10]³; their shared face has zero area for a
    # generic triangle, so the two areas add up to the whole box's. Random triangles.
    rng = np.random.default_rng(7)
    t = rng.uniform(-4, 14, size=(300, 3, 3))
    left, right = box((0, 0, 0), (5, 10, 10)), box((5, 0, 0), (10, 10, 10))
    whole = area_inside_box(t, BOX)
    assert 0 < whole < triangle_areas(t).sum()
    assert area_inside_box(t, left) + area_inside_box(t, right) == pytest.approx(whole, rel=1e-12)
    # A box far larger than the soup contains all of it.
    assert area_inside_box(t, box((-100,) * 3, (100,) * 3)) == pytest.approx(
        triangle_areas(t).sum(), rel=1e-12)


def test_rotated_probe_honor():
    # Box 10³ at the origin rotated 45° about Z: its section z = 0 is the diamond
    # |x| + |y| ≤ 5√2. The square [−5,5]² ∩ diamond is the square minus four corner triangles
    # with legs 10 − 5√2: 100 − 2·(10 − 5√2)² = 200√2 − 200. Rotation ignored: the whole 100.
    c = s = math.sqrt(0.5)
    m = np.eye(4)
    m[:3, :3] = [[c, s, 0], [-s, c, 0], [0, 0, 1]]
    honor, issue = probe_volume("/R", m, (10, 10, 10), (0, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    ignore, _ = probe_volume("/R", m, (10, 10, 10), (0, 0, 0), 1, 1.0, rotation="ignore")
    sq = square(-5, 5, -5, 5, 0)
    assert area_inside_box(sq, honor) == pytest.approx(200 * SQRT2 - 200, abs=1e-9)
    assert area_inside_box(sq, ignore) == pytest.approx(100, abs=1e-9)
    # The big triangle x ≥ 0, |y| ≤ 20 − x contains the right half of the diamond (whose
    # area is the box face's 10·10 = 100) → 50.
    t = tris([(0, -20, 0), (0, 20, 0), (20, 0, 0)])
    assert area_inside_box(t, honor) == pytest.approx(50, abs=1e-9)


def _rotated_y(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    rows = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    m = np.eye(4)
    m[:3, :3] = rows
    v, issue = probe_volume("/R", m, (10, 10, 10), (0, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    return v, rows


def test_rotated_probe_clipping_in_its_frame():
    # Box 10³ rotated 45° about Y at the origin, axes a0 = (c,0,−s), a1 = (0,1,0),
    # a2 = (s,0,c). A right triangle with legs 2 (along a1) and 3 (along a2) with its right
    # angle at 4·a0 (1 inside the +x face) → all 3 inside; at 6·a0 → outside, 0.
    v, (a0, a1, a2) = _rotated_y(45)
    t = tris([4 * a0, 4 * a0 + 2 * a1, 4 * a0 + 3 * a2])
    assert area_inside_box(t, v) == pytest.approx(3, abs=1e-9)
    assert area_inside_box(t + 2 * a0, v) == pytest.approx(0, abs=1e-12)
    # Past the rotated edge local y = 5: (4a0 + 4a1, 4a0 + 6a1, 4a0 + 4a1 + 3a2) has local
    # (y, z) = (4,0), (6,0), (4,3), a right triangle with legs 2 and 3 (area 3); the part
    # y > 5 is the similar triangle at scale ½ (area ¾) → 3 − ¾ = 2.25.
    t = tris([4 * a0 + 4 * a1, 4 * a0 + 6 * a1, 4 * a0 + 4 * a1 + 3 * a2])
    assert area_inside_box(t, v) == pytest.approx(2.25, abs=1e-9)


@pytest.mark.parametrize("deg", [10, 30, 45, 60, 80])
def test_rotated_probe_triangle_on_its_rotated_face(deg):
    # The same triangle with its right angle at 5·a0: it lies on the +x face (n·p = 5, the
    # closed box) within the face → counts fully, 3, as a triangle on an aligned face does.
    # (Rounding puts the frame coordinate at 5 ± 1e-16; the closed-box rule must not flip
    # between 0 and 3 on that noise.)
    v, (a0, a1, a2) = _rotated_y(deg)
    t = tris([5 * a0, 5 * a0 + 2 * a1, 5 * a0 + 3 * a2])
    assert area_inside_box(t, v) == pytest.approx(3, abs=1e-9)


def test_triangle_areas_equal_numpy_cross_and_norm_bit_for_bit():
    # The written-out cross product must round exactly as np.cross + np.linalg.norm do:
    # area ranking ties depend on these numbers.
    rng = np.random.default_rng(11)
    t = rng.normal(size=(5000, 3, 3)) * rng.uniform(1e-3, 1e3, (5000, 1, 1))
    reference = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    assert np.array_equal(triangle_areas(t), reference)


def test_box_areas_bounds_then_exact():
    # The rectangle [1, 3]² at z = 5 (two triangles, area 4) against three boxes:
    #   [0, 10]³ holds it wholly           → lower = upper = exact = 4;
    #   [2, 12] × [0, 10]² cuts it at x = 2 → exact 1·2 = 2; lower 0 (no triangle wholly
    #     inside), upper 4 (both straddle);
    #   [20, 30]³ misses it                → 0.
    from usdprobe.core.area import BoxAreas, corner_columns

    boxes = [BOX, box((2, 0, 0), (12, 10, 10)), box((20, 20, 20), (30, 30, 30))]
    areas = BoxAreas(corner_columns(square(1, 3, 1, 3, 5)), boxes)
    assert areas.lower == pytest.approx([4, 0, 0], abs=1e-12)
    assert areas.upper == pytest.approx([4, 4, 0], abs=1e-12)
    assert areas.exact([0, 1, 2]) == pytest.approx([4, 2, 0], abs=1e-12)
    assert areas.exact([1]) == pytest.approx([2], abs=1e-12)  # any subset, any order


def test_batched_areas_equal_one_box_at_a_time():
    # Several aligned and rotated boxes, partly overlapping a random soup: the batch gives
    # each box's area_inside_box bit for bit.
    from usdprobe.core.area import areas_inside_boxes, corner_columns

    rng = np.random.default_rng(5)
    t = rng.uniform(-4, 14, size=(400, 3, 3))
    c = s = math.sqrt(0.5)
    m = np.eye(4)
    m[:3, :3] = [[c, s, 0], [-s, c, 0], [0, 0, 1]]
    m[3, :3] = (5, 5, 5)
    rotated, _ = probe_volume("/R", m, (8, 6, 10), (0, 0, 0), 1, 1.0, rotation="honor")
    boxes = [BOX, box((5, 0, 0), (10, 10, 10)), rotated, box((-100,) * 3, (100,) * 3),
             box((50, 50, 50), (60, 60, 60))]
    assert areas_inside_boxes(corner_columns(t), boxes) == [area_inside_box(t, b) for b in boxes]
