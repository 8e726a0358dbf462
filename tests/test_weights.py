"""The per-point probe weight a (SPEC §4; probes.md §1.2 and §13 items 1–5).

a = clamp(min(d₀, d₁, d₂) / blendDistance, 0, 1) inside the box, 0 outside, where dᵢ is
the distance to the nearer face on axis i; blendDistance 0 is a hard edge (SPEC v2: 1
strictly inside and on faces and edges, 0 outside and on the 8 corners). Every expected
value below is derived by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from boxes import box

from usdprobe.core.weights import face_distance, probe_weight

UNIT10 = ((0, 0, 0), (10, 10, 10))


def test_half_a_blend_distance_from_a_face():
    # §13.1: d = (0.5, 5, 5) → min 0.5, / bd 1 → 0.5 (sky would take the other 0.5).
    v = box(*UNIT10)
    assert probe_weight(np.array([[0.5, 5, 5]]), v) == pytest.approx([0.5], abs=1e-12)


def test_oracle_item_1_batched():
    # §13.1 in one call: centre d = 5 ≥ bd → 1; on the face d = 0 → 0; outside d < 0 → 0.
    v = box(*UNIT10)
    pts = np.array([[0.5, 5, 5], [5, 5, 5], [0, 5, 5], [-0.1, 5, 5]])
    np.testing.assert_allclose(probe_weight(pts, v), [0.5, 1.0, 0.0, 0.0], rtol=0, atol=1e-12)


def test_every_face_ramps_the_same():
    # 0.25 from each of the six faces, bd 1 → 0.25 each (the ramp is per nearer face).
    v = box(*UNIT10)
    pts = np.array([[0.25, 5, 5], [9.75, 5, 5], [5, 0.25, 5],
                    [5, 9.75, 5], [5, 5, 0.25], [5, 5, 9.75]])
    np.testing.assert_allclose(probe_weight(pts, v), [0.25] * 6, rtol=0, atol=1e-12)


def test_corner_takes_the_min_not_the_product():
    # §13.2: d = (0.5, 0.5, 0.5) → min 0.5 → 0.5 (a product rule would give 0.125).
    v = box(*UNIT10)
    assert probe_weight(np.array([[0.5, 0.5, 0.5]]), v) == pytest.approx([0.5], abs=1e-12)
    # Mixed distances (0.2, 0.7, 0.4) → min 0.2.
    assert probe_weight(np.array([[0.2, 9.3, 0.4]]), v) == pytest.approx([0.2], abs=1e-12)


def test_ramp_is_linear_in_the_blend_distance():
    # bd 2: d = 0.5 → 0.25, d = 1 → 0.5, d = 1.5 → 0.75, d = 2 → 1, d = 3 → clamp 1.
    v = box(*UNIT10, bd=2.0)
    pts = np.array([[0.5, 5, 5], [1, 5, 5], [1.5, 5, 5], [2, 5, 5], [3, 5, 5]])
    np.testing.assert_allclose(probe_weight(pts, v), [0.25, 0.5, 0.75, 1.0, 1.0],
                               rtol=0, atol=1e-12)


def test_blend_larger_than_half_the_box():
    # §13.3: box [0,2]³, bd 4 → at the centre d = 1 → 1/4; never more anywhere.
    v = box((0, 0, 0), (2, 2, 2), bd=4.0)
    assert probe_weight(np.array([[1.0, 1.0, 1.0]]), v) == pytest.approx([0.25], abs=1e-12)
    grid = np.stack(np.meshgrid(*[np.linspace(0, 2, 21)] * 3), axis=-1).reshape(-1, 3)
    a = probe_weight(grid, v)
    assert a.max() == pytest.approx(0.25, abs=1e-12)
    assert a.min() == 0.0  # the grid includes the faces


def test_non_uniform_box_caps_at_half_the_thin_side():
    # §13.5: box [0,10]×[0,1]×[0,10], bd 1: d_y ≤ 0.5 → max a = 0.5, reached at y = 0.5.
    v = box((0, 0, 0), (10, 1, 10))
    assert probe_weight(np.array([[5, 0.5, 5]]), v) == pytest.approx([0.5], abs=1e-12)
    assert probe_weight(np.array([[5, 0.25, 5]]), v) == pytest.approx([0.25], abs=1e-12)
    grid = np.stack(np.meshgrid(np.linspace(0, 10, 11), np.linspace(0, 1, 11),
                                np.linspace(0, 10, 11)), axis=-1).reshape(-1, 3)
    assert probe_weight(grid, v).max() == pytest.approx(0.5, abs=1e-12)


def test_blend_zero_is_a_hard_edge_strictly_inside_and_outside():
    # SPEC §4: bd 0 → per axis d/0 = +inf inside, −inf outside; min +inf → 1, any −inf → 0.
    v = box(*UNIT10, bd=0.0)
    pts = np.array([[5, 5, 5], [1e-9, 5, 5], [9.999, 0.001, 5], [10.5, 5, 5],
                    [-1e-9, 5, 5], [5, 5, 12]])
    np.testing.assert_array_equal(probe_weight(pts, v), [1.0, 1.0, 1.0, 0.0, 0.0, 0.0])


def test_blend_zero_faces_weigh_one():
    # On a face one axis is 0/0 = NaN, the GPU's min (minNum) drops it, the other two are
    # +inf → saturate(+inf) = 1. All six faces of [0,10]³.
    v = box(*UNIT10, bd=0.0)
    pts = np.array([[0, 5, 5], [10, 5, 5], [5, 0, 5], [5, 10, 5], [5, 5, 0], [5, 5, 10]])
    np.testing.assert_array_equal(probe_weight(pts, v), [1.0] * 6)


def test_blend_zero_edges_weigh_one():
    # On an edge two axes are NaN, the third +inf → 1 (all three kinds of edge).
    v = box(*UNIT10, bd=0.0)
    pts = np.array([[0, 0, 5], [10, 10, 5], [0, 5, 10], [10, 5, 0], [5, 0, 0], [5, 10, 10]])
    np.testing.assert_array_equal(probe_weight(pts, v), [1.0] * 6)


def test_blend_zero_corners_weigh_zero():
    # At a corner all three axes are NaN: min stays NaN and saturate(NaN) = 0. All 8 corners.
    v = box(*UNIT10, bd=0.0)
    corners = np.array([[x, y, z] for x in (0, 10) for y in (0, 10) for z in (0, 10)], float)
    np.testing.assert_array_equal(probe_weight(corners, v), [0.0] * 8)


def test_blend_zero_on_a_face_plane_but_outside_weighs_zero():
    # x = 0 is a face plane (NaN) but z = 11 is outside (−inf): minNum keeps −inf → 0; likewise
    # on the x = 0 and y = 0 planes with z = −1 (the continuation of an edge).
    v = box(*UNIT10, bd=0.0)
    pts = np.array([[0, 5, 11], [0, 0, -1], [10, 10, 10.5]])
    np.testing.assert_array_equal(probe_weight(pts, v), [0.0, 0.0, 0.0])


def test_blend_zero_on_the_faces_of_an_offset_box():
    # Box [-3,1]×[2,4]×[10,20] (exact binary sizes): a face, an edge, a corner, inside.
    v = box((-3, 2, 10), (1, 4, 20), bd=0.0)
    pts = np.array([[1, 3, 15], [-3, 4, 15], [1, 4, 20], [0, 3, 11]])
    np.testing.assert_array_equal(probe_weight(pts, v), [1.0, 1.0, 0.0, 1.0])


def test_blend_zero_oriented_box_faces():
    # --rotation honor, probe turned 90° about z (exact matrix), box 4×2×2 at the origin:
    # local x runs along world y, local y along world −x. World (0, 2, 0) is local (2, 0, 0),
    # on the +x face → 1; (1, 2, 0) is local (2, −1, 0), an edge → 1; (1, 2, 1) is local
    # (2, −1, 1), a corner → 0; (0, 2.5, 0) is outside → 0; the origin is inside → 1.
    from usdprobe.core.volumes import probe_volume

    m = np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    v, issue = probe_volume("/P", m, (4, 2, 2), (0, 0, 0), 1, 0.0, rotation="honor")
    assert issue is None and not v.aligned
    pts = np.array([[0, 2, 0], [1, 2, 0], [1, 2, 1], [0, 2.5, 0], [0, 0, 0]], float)
    np.testing.assert_array_equal(probe_weight(pts, v), [1.0, 1.0, 0.0, 0.0, 1.0])


def test_nan_points_weigh_zero():
    # A NaN coordinate has no distance to the box: weight 0 (both with and without blend).
    pts = np.array([[np.nan, 5, 5], [5, 5, 5], [5, np.nan, np.nan]])
    for bd in (1.0, 0.0):
        a = probe_weight(pts, box(*UNIT10, bd=bd))
        np.testing.assert_array_equal(a, [0.0, 1.0, 0.0])
        assert not np.isnan(a).any()


def test_infinite_points_weigh_zero():
    pts = np.array([[np.inf, 5, 5], [-np.inf, 5, 5]])
    np.testing.assert_array_equal(probe_weight(pts, box(*UNIT10)), [0.0, 0.0])


def test_empty_point_set():
    a = probe_weight(np.zeros((0, 3)), box(*UNIT10))
    assert a.shape == (0,)


def test_many_points_in_one_call_match_the_formula():
    # Points along x from -1 to 11 at y = z = 5: d(x) = min(x, 10 - x); a = clamp(d / 0.5).
    v = box(*UNIT10, bd=0.5)
    xs = np.linspace(-1, 11, 1201)
    pts = np.column_stack([xs, np.full_like(xs, 5), np.full_like(xs, 5)])
    expected = np.clip(np.minimum(xs, 10 - xs) / 0.5, 0, 1)
    a = probe_weight(pts, v)
    assert a.shape == (1201,)
    np.testing.assert_allclose(a, expected, rtol=0, atol=1e-12)


def test_offset_box():
    # Box [-3,1]×[2,4]×[10,20], bd 0.5: point (0.8, 3, 15) → d = (0.2, 1, 5) → 0.4.
    v = box((-3, 2, 10), (1, 4, 20), bd=0.5)
    assert probe_weight(np.array([[0.8, 3, 15]]), v) == pytest.approx([0.4], abs=1e-12)


def test_face_distance_is_signed():
    # Inside: distance to the nearest face; outside: negative (−0.5 at x = −0.5).
    v = box(*UNIT10)
    d = face_distance(np.array([[2, 5, 5], [-0.5, 5, 5], [5, 5, 5]]), v)
    np.testing.assert_allclose(d, [2.0, -0.5, 5.0], rtol=0, atol=1e-12)


def test_stored_float32_points_are_placed_against_float64_bounds():
    # Box [-0.1, 0.1]³ (float64 bounds), blend 0. The stored float32 point 0.1 is
    # 0.100000001490116…, just outside the face x = 0.1; the point float32(0.1) − 2⁻²⁸ is
    # just inside. Computed in float32 (numpy 1 casts the float64 bound down), the first
    # lands on the face and weighs 1; in float64, as SPEC §4's formula reads, it weighs 0.
    v = box((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1), bd=0.0)
    x = np.float32(0.1)
    assert float(x) > 0.1
    inside = np.nextafter(x, np.float32(0))
    assert float(inside) < 0.1
    points = np.array([[x, 0, 0], [inside, 0, 0]], dtype=np.float32)
    assert probe_weight(points, v).tolist() == [0.0, 1.0]
    d = face_distance(points, v)
    assert d.dtype == np.float64
    assert d[0] == pytest.approx(0.1 - float(x), abs=0) and d[0] < 0
    assert d[1] == 0.1 - float(inside) and d[1] > 0
