"""Fan triangulation from each face's first corner (SPEC §4: "polygons fan-triangulated
from their first vertex"). `fan_triangulate` returns *corner* indices (positions in
faceVertexIndices); point indices are ``face_vertex_indices[corners]``.
"""

from __future__ import annotations

import numpy as np
import pytest

from usdprobe.core.area import area_inside_box, triangle_areas
from usdprobe.core.topology import TopologyError, UniformFans, fan_triangulate
from usdprobe.core.volumes import probe_volume


def test_triangle_is_itself():
    np.testing.assert_array_equal(fan_triangulate([3], [0, 1, 2], 3), [[0, 1, 2]])


def test_quad_fans_from_the_first_corner():
    # Corners 0..3 → (0,1,2), (0,2,3).
    np.testing.assert_array_equal(fan_triangulate([4], [0, 1, 2, 3], 4), [[0, 1, 2], [0, 2, 3]])


def test_pentagon_fans_from_the_first_corner():
    # c = 5 → c − 2 = 3 triangles (0,1,2), (0,2,3), (0,3,4).
    np.testing.assert_array_equal(fan_triangulate([5], [0, 1, 2, 3, 4], 5),
                                  [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_mixed_faces_use_their_own_start_corner():
    # Faces of 3, 4, 5 corners start at corners 0, 3, 7.
    counts = [3, 4, 5]
    indices = [0, 1, 2, 2, 1, 3, 4, 4, 3, 5, 6, 7]
    corners = fan_triangulate(counts, indices, 8)
    np.testing.assert_array_equal(corners, [
        [0, 1, 2],
        [3, 4, 5], [3, 5, 6],
        [7, 8, 9], [7, 9, 10], [7, 10, 11],
    ])
    # Point indices through faceVertexIndices.
    np.testing.assert_array_equal(np.asarray(indices)[corners][3:], [[4, 3, 5], [4, 5, 6],
                                                                       [4, 6, 7]])


def test_result_is_corners_not_points():
    # faceVertexIndices (3,2,1,0): corners are still (0,1,2), (0,2,3); the fan's points are
    # (3,2,1), (3,1,0) — shared first point 3.
    indices = np.array([3, 2, 1, 0])
    corners = fan_triangulate([4], indices, 4)
    np.testing.assert_array_equal(corners, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(indices[corners], [[3, 2, 1], [3, 1, 0]])


def test_holes_are_skipped():
    # Hole face 1 (the quad) gives no triangles; faces 0 and 2 keep their corners.
    corners = fan_triangulate([3, 4, 3], [0, 1, 2, 0, 2, 3, 4, 1, 3, 4], 5, hole_indices=[1])
    np.testing.assert_array_equal(corners, [[0, 1, 2], [7, 8, 9]])
    # Every face a hole → no triangles.
    corners = fan_triangulate([3, 4, 3], [0, 1, 2, 0, 2, 3, 4, 1, 3, 4], 5,
                              hole_indices=[0, 1, 2])
    assert corners.shape == (0, 3)


def test_faces_with_fewer_than_three_corners_give_nothing():
    # A 2-corner and a 0-corner face, then a triangle starting at corner 2.
    corners = fan_triangulate([2, 0, 3], [0, 1, 0, 1, 2], 3)
    np.testing.assert_array_equal(corners, [[2, 3, 4]])


def test_empty_mesh():
    corners = fan_triangulate([], [], 0)
    assert corners.shape == (0, 3)


def test_fan_area_matches_the_polygon():
    # A unit-side regular hexagon has area 3√3/2; its 4 fan triangles must sum to that,
    # and a box containing it sees all of it.
    ang = np.arange(6) * np.pi / 3
    points = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(6)]) + [5, 5, 5]
    indices = np.arange(6)
    corners = fan_triangulate([6], indices, 6)
    assert len(corners) == 4
    t = points[indices[corners]]
    assert triangle_areas(t).sum() == pytest.approx(3 * np.sqrt(3) / 2, abs=1e-12)
    m = np.eye(4)
    m[3, :3] = 5
    v, _ = probe_volume("/P", m, (10, 10, 10), (0, 0, 0), 1, 1.0)
    assert area_inside_box(t, v) == pytest.approx(3 * np.sqrt(3) / 2, abs=1e-12)


@pytest.mark.parametrize("counts, indices, n, message", [
    ([3, 3], [0, 1, 2, 0, 1], 3, r"faceVertexCounts sums to 6 but faceVertexIndices has 5"),
    ([4], [0, 1, 2], 4, r"faceVertexCounts sums to 4 but faceVertexIndices has 3"),
    ([3, -1], [0, 1], 3, r"faceVertexCounts has negative"),
    ([3], [0, 1, 7], 3, r"faceVertexIndices holds 7, outside the 3 points"),
    ([3], [0, -1, 2], 3, r"faceVertexIndices holds -1"),
    ([3], [0, 1, 2], 0, r"outside the 0 points"),
])
def test_inconsistent_arrays_raise(counts, indices, n, message):
    with pytest.raises(TopologyError, match=message):
        fan_triangulate(counts, indices, n)


def test_topology_error_is_an_unreadable_prim_error():
    # Only UnreadablePrimError means "skip the prim with this reason" (every other error is a bug).
    from usdprobe.errors import UnreadablePrimError, UsdProbeError

    assert issubclass(TopologyError, UnreadablePrimError)
    assert issubclass(UnreadablePrimError, UsdProbeError)


@pytest.mark.parametrize("corners", [3, 4, 5, 8])
def test_uniform_fans_give_the_rows_of_fan_triangulate_on_demand(corners):
    # Texture mode indexes triangles a chunk at a time: slices and index arrays of the lazy
    # rows equal those of the whole array, as corner and as point indices.
    rng = np.random.default_rng(corners)
    faces = 37
    counts = np.full(faces, corners)
    indices = rng.integers(0, 50, faces * corners).astype(np.int32)
    whole = fan_triangulate(counts, indices, 50)
    lazy, points = UniformFans(faces, corners), UniformFans(faces, corners, indices)
    assert len(lazy) == len(whole) == faces * (corners - 2)
    pick = rng.integers(0, len(whole), 200)
    for key in (slice(None), slice(5, 61), slice(len(whole) - 3, len(whole) + 9), pick):
        np.testing.assert_array_equal(lazy[key], whole[key])
        assert lazy[key].dtype == whole.dtype
        np.testing.assert_array_equal(points[key], indices[whole[key]])
        assert points[key].dtype == indices.dtype
