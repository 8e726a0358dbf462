"""Probe volumes in world space (SPEC §3) and the overlap test of the broadphase (SPEC §4).

Matrices are 4×4 with row vectors, as Gf gives them: a point p maps to p·M, row 3 is the
translation, and rotation about +Y by θ has rows (c, 0, −s), (0, 1, 0), (s, 0, c); about +Z
rows (c, s, 0), (−s, c, 0), (0, 0, 1) (checked against Gf.Matrix4d.SetRotate).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet
from usdprobe.core.volumes import ProbeVolume, VolumeIssue, overlaps_aabb, probe_volume
from usdprobe.core.weights import probe_weight

C45 = S45 = math.sqrt(0.5)
R2 = math.sqrt(2.0)


def matrix(rows=None, translation=(0, 0, 0)):
    m = np.eye(4)
    m[:3, :3] = np.eye(3) if rows is None else rows
    m[3, :3] = translation
    return m


def rot_y(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def aligned(lo, hi, bd=1.0, path="/P"):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v, issue = probe_volume(path, matrix(translation=(lo + hi) / 2), hi - lo, (0, 0, 0), 1, bd)
    assert issue is None
    return v


# ---------------------------------------------------------------- ignore mode


def test_identity_box_is_centred_at_the_translation():
    # t = (1, 2, 3), s = 1, size (10, 4, 2) → [t − size/2, t + size/2].
    v, issue = probe_volume("/P", matrix(translation=(1, 2, 3)), (10, 4, 2), (0, 0, 0), 3, 0.5)
    assert issue is None and isinstance(v, ProbeVolume)
    np.testing.assert_allclose(v.world_lo, [-4, 0, 2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [6, 4, 4], rtol=0, atol=1e-12)
    assert v.volume == pytest.approx(80, abs=1e-12)  # 10·4·2
    assert v.diagonal_squared == pytest.approx(120, abs=1e-12)  # 100 + 16 + 4
    assert v.importance == 3 and v.blend_distance == 0.5 and v.path == "/P"


def test_ignore_uses_parent_non_uniform_scale_and_offset():
    # Rows scaled by s = (2, 3, 4), t = (1, 2, 3), boxSize (1, 1, 1), boxOffset (1, 1, 1):
    # centre = t + s⊙offset = (3, 5, 7), size = s⊙boxSize = (2, 3, 4).
    m = matrix(np.diag([2.0, 3.0, 4.0]), (1, 2, 3))
    v, issue = probe_volume("/P", m, (1, 1, 1), (1, 1, 1), 1, 1.0)
    assert issue is None
    np.testing.assert_allclose(v.world_lo, [2, 3.5, 5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [4, 6.5, 9], rtol=0, atol=1e-12)
    assert v.volume == pytest.approx(24, abs=1e-12)
    assert v.diagonal_squared == pytest.approx(29, abs=1e-12)  # 4 + 9 + 16


def test_ignore_drops_rotation_but_keeps_row_lengths():
    # Scale (2, 1, 3) then 45° about Y: rows are 2·(c,0,−s), (0,1,0), 3·(s,0,c), whose lengths
    # are still (2, 1, 3). Ignore mode: centre t + s⊙offset = (10,0,0) + (2,1,3)⊙(1,0,0)
    # = (12, 0, 0), size (2,1,3)⊙(4,4,4) = (8, 4, 12), axis-aligned.
    rows = np.diag([2.0, 1.0, 3.0]) @ rot_y(45)
    v, issue = probe_volume("/P", matrix(rows, (10, 0, 0)), (4, 4, 4), (1, 0, 0), 1, 1.0)
    assert issue is None  # ignore mode never reports rotation itself (that is RP011's job)
    assert v.aligned
    np.testing.assert_allclose(v.world_lo, [8, -2, -6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [16, 2, 6], rtol=0, atol=1e-12)
    assert v.volume == pytest.approx(384, abs=1e-9)  # 8·4·12


def test_default_rotation_mode_is_ignore():
    m = matrix(rot_y(45))
    v, _ = probe_volume("/P", m, (10, 2, 4), (0, 0, 0), 1, 1.0)
    np.testing.assert_allclose(v.world_lo, [-5, -1, -2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [5, 1, 2], rtol=0, atol=1e-12)


def test_unknown_rotation_mode():
    with pytest.raises(ValueError, match="unknown rotation mode 'sideways'"):
        probe_volume("/P", np.eye(4), (1, 1, 1), (0, 0, 0), 1, 1.0, rotation="sideways")


# ---------------------------------------------------------------- honor mode


def _rotated_45_y():
    # Box (10, 2, 4) rotated 45° about Y, at t = (1, 2, 3); half extents (5, 1, 2).
    m = matrix(rot_y(45), (1, 2, 3))
    honor, issue = probe_volume("/R", m, (10, 2, 4), (0, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    ignore, issue = probe_volume("/R", m, (10, 2, 4), (0, 0, 0), 1, 1.0, rotation="ignore")
    assert issue is None
    return honor, ignore


def test_honor_45_about_y_world_bounds():
    # Axes a0 = (c,0,−s), a1 = (0,1,0), a2 = (s,0,c), half (5,1,2). World reach on x:
    # 5c + 2s = 7/√2; on y: 1; on z: 5s + 2c = 7/√2. Centre = t.
    honor, _ = _rotated_45_y()
    reach = np.array([7 / R2, 1, 7 / R2])
    np.testing.assert_allclose(honor.world_lo, np.array([1, 2, 3]) - reach, rtol=0, atol=1e-12)
    np.testing.assert_allclose(honor.world_hi, np.array([1, 2, 3]) + reach, rtol=0, atol=1e-12)
    np.testing.assert_allclose(honor.centre, [1, 2, 3], rtol=0, atol=1e-12)
    assert not honor.aligned


def test_honor_keeps_volume_and_diagonal():
    # A rotation changes neither the size (10, 2, 4) nor volume 80 nor diag² 120.
    honor, ignore = _rotated_45_y()
    assert honor.volume == pytest.approx(80, abs=1e-9)
    assert ignore.volume == pytest.approx(80, abs=1e-9)
    assert honor.diagonal_squared == pytest.approx(120, abs=1e-9)
    np.testing.assert_allclose(honor.size, [10, 2, 4], rtol=0, atol=1e-12)


def test_honor_weight_in_the_rotated_frame():
    honor, ignore = _rotated_45_y()
    t = np.array([1.0, 2.0, 3.0])
    a0, a2 = np.array([C45, 0, -S45]), np.array([S45, 0, C45])
    pts = np.array([
        t,                           # local (0,0,0): d = (5,1,2) → min 1 → a 1
        t + 4.5 * a0,                # local (4.5,0,0): d = (0.5,1,2) → 0.5
        t + 4.5 * a0 + 1.7 * a2,     # local (4.5,0,1.7): d = (0.5,1,0.3) → 0.3
        t + np.array([4.9, 0, 0]),   # local (4.9c, 0, 4.9s) ≈ (3.46,0,3.46): |z| > 2 → 0
    ])
    np.testing.assert_allclose(probe_weight(pts, honor), [1, 0.5, 0.3, 0], rtol=0, atol=1e-12)
    # The same points with rotation ignored (AABB t ± (5,1,2)): the last one is at
    # d = (0.1, 1, 2) → 0.1; t + 4.5·a0 = t + (3.18, 0, −3.18) is outside on z → 0.
    np.testing.assert_allclose(probe_weight(pts[[0, 1, 3]], ignore), [1, 0, 0.1],
                               rtol=0, atol=1e-12)


def test_honor_box_offset_is_transformed_by_the_matrix():
    # 90° about Z has rows (0,1,0), (−1,0,0), (0,0,1); t = (10,0,0), offset (1,0,0):
    # centre = offset·M = (0,1,0) + t = (10,1,0). With ignore it is t + s⊙offset = (11,0,0).
    m = matrix(rot_z(90), (10, 0, 0))
    honor, issue = probe_volume("/P", m, (2, 2, 2), (1, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    np.testing.assert_allclose(honor.centre, [10, 1, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose((honor.world_lo + honor.world_hi) / 2, [10, 1, 0],
                               rtol=0, atol=1e-12)
    ignore, _ = probe_volume("/P", m, (2, 2, 2), (1, 0, 0), 1, 1.0, rotation="ignore")
    np.testing.assert_allclose(ignore.centre, [11, 0, 0], rtol=0, atol=1e-12)


def test_honor_with_scale_and_rotation():
    # Scale (2,1,1) then 45° about Y: axes are the unit rows, size s⊙boxSize = (2, 1, 1).
    rows = np.diag([2.0, 1.0, 1.0]) @ rot_y(45)
    v, issue = probe_volume("/P", matrix(rows), (1, 1, 1), (0, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    np.testing.assert_allclose(v.size, [2, 1, 1], rtol=0, atol=1e-12)
    assert v.volume == pytest.approx(2, abs=1e-12)
    np.testing.assert_allclose(v.axes, rot_y(45), rtol=0, atol=1e-12)


def test_honor_with_shear_is_reported_and_aligned():
    # Rows (1,0,0), (1,1,0), (0,0,1): rows 0 and 1 are not orthogonal → sheared. Reported,
    # not excluded, volume as in ignore: s = (1, √2, 1), size s⊙(2,2,2) = (2, 2√2, 2).
    rows = np.array([[1.0, 0, 0], [1, 1, 0], [0, 0, 1]])
    v, issue = probe_volume("/S", matrix(rows), (2, 2, 2), (0, 0, 0), 1, 1.0, rotation="honor")
    assert isinstance(issue, VolumeIssue)
    assert issue.excluded is False and issue.path == "/S" and "shear" in issue.reason
    assert v is not None and v.aligned
    np.testing.assert_allclose(v.world_lo, [-1, -R2, -1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [1, R2, 1], rtol=0, atol=1e-12)
    assert v.volume == pytest.approx(8 * R2, abs=1e-12)


def test_shear_is_not_reported_when_rotation_is_ignored():
    rows = np.array([[1.0, 0, 0], [1, 1, 0], [0, 0, 1]])
    v, issue = probe_volume("/S", matrix(rows), (2, 2, 2), (0, 0, 0), 1, 1.0)
    assert issue is None and v.aligned


# ---------------------------------------------------------------- excluded probes


@pytest.mark.parametrize("rotation", ["ignore", "honor"])
@pytest.mark.parametrize("size, rows", [
    ((10, 0, 10), np.eye(3)),             # zero box side
    ((10, -1, 10), np.eye(3)),            # negative box side
    ((10, 10, 10), np.diag([1.0, 0, 1])),  # zero scale on an axis → world size 0
    ((10, np.nan, 10), np.eye(3)),        # not a number
])
def test_size_not_positive_is_excluded(size, rows, rotation):
    v, issue = probe_volume("/Bad", matrix(rows), size, (0, 0, 0), 1, 1.0, rotation=rotation)
    assert v is None
    assert isinstance(issue, VolumeIssue)
    assert issue.excluded is True and issue.path == "/Bad" and "size" in issue.reason


@pytest.mark.parametrize("bd", [-1.0, -1e-9, np.nan])
def test_negative_blend_is_excluded(bd):
    v, issue = probe_volume("/Bad", np.eye(4), (10, 10, 10), (0, 0, 0), 1, bd)
    assert v is None
    assert issue.excluded is True and issue.path == "/Bad" and "blend" in issue.reason.lower()


def test_blend_zero_is_accepted():
    v, issue = probe_volume("/P", np.eye(4), (10, 10, 10), (0, 0, 0), 1, 0.0)
    assert issue is None and v.blend_distance == 0.0


# ---------------------------------------------------------------- overlap tests


def test_overlap_closed_intervals_touching_counts():
    v = aligned((0, 0, 0), (10, 10, 10))
    # Sharing the face x = 10, an edge, a single corner: all touch (closed intervals).
    assert overlaps_aabb(v, np.array([10.0, 0, 0]), np.array([11.0, 1, 1]))
    assert overlaps_aabb(v, np.array([10.0, 10, 0]), np.array([11.0, 11, 1]))
    assert overlaps_aabb(v, np.array([10.0, 10, 10]), np.array([11.0, 11, 11]))
    assert overlaps_aabb(v, np.array([-1.0, -1, -1]), np.array([0.0, 0, 0]))
    # A degenerate (flat) AABB lying on the face.
    assert overlaps_aabb(v, np.array([2.0, 2, 10]), np.array([3.0, 3, 10]))
    # Just past the face, and separated on one axis only.
    assert not overlaps_aabb(v, np.array([10 + 1e-9, 0, 0]), np.array([11.0, 1, 1]))
    assert not overlaps_aabb(v, np.array([2.0, 2, -3]), np.array([3.0, 3, -1e-9]))
    # Containment either way.
    assert overlaps_aabb(v, np.array([2.0, 2, 2]), np.array([3.0, 3, 3]))
    assert overlaps_aabb(v, np.array([-5.0, -5, -5]), np.array([15.0, 15, 15]))


def test_an_edge_cross_edge_axis_alone_can_separate_an_oriented_box():
    """The separating-axis test needs its nine edge × edge axes. A 2 × 2 × 2 box rotated 45°
    about x, then 45° about y (rows R₀ = (√½, 0, −√½), R₁ = (½, √½, ½), R₂ = (½, −√½, ½)),
    centred at (−2.5, 0, −2.5), overlaps the AABB [−1, 1]³ on all six face axes: on world x
    and z its centre −2.5 with radius √½ + ½ + ½ = 1.707 reaches −0.793; on R₁ and R₂ its
    centre −2.5 with radius 1 meets the AABB's radius 1.707. On n = eᵧ × R₀ ∝ (1, 0, 1)/√2 the
    AABB spans [−√2, √2] and the box −5/√2 ± (0 + √½ + √½) = [−4.95, −2.12]: a 0.707 gap."""
    m = np.eye(4)
    h = np.sqrt(0.5)
    m[:3, :3] = [[h, 0, -h], [0.5, h, 0.5], [0.5, -h, 0.5]]
    m[3, :3] = (-2.5, 0, -2.5)
    box, issue = probe_volume("/P", m, (2, 2, 2), (0, 0, 0), 1, 0.5, "honor")
    assert issue is None and not box.aligned
    assert not overlaps_aabb(box, np.full(3, -1.0), np.full(3, 1.0))
    # Moved 0.8 towards the AABB along n the gap closes: they meet.
    m[3, :3] += 0.8 * np.array([1.0, 0, 1.0]) / np.sqrt(2)
    box, _ = probe_volume("/P", m, (2, 2, 2), (0, 0, 0), 1, 0.5, "honor")
    assert overlaps_aabb(box, np.full(3, -1.0), np.full(3, 1.0))


def _diamond():
    # Box 10³ at the origin rotated 45° about Z: in xy it is |x| + |y| ≤ 5√2 ≈ 7.07,
    # z ∈ [−5, 5]; its world AABB is [−5√2, 5√2]² × [−5, 5].
    m = matrix(rot_z(45))
    honor, issue = probe_volume("/D", m, (10, 10, 10), (0, 0, 0), 1, 1.0, rotation="honor")
    assert issue is None
    ignore, _ = probe_volume("/D", m, (10, 10, 10), (0, 0, 0), 1, 1.0, rotation="ignore")
    return honor, ignore


def test_sat_rejects_an_aabb_near_the_corner_of_the_rotated_box():
    honor, ignore = _diamond()
    lo, hi = np.array([6.0, 6, 0]), np.array([7.0, 7, 1])
    # The AABBs overlap (6 < 7.07) but the nearest AABB corner (6,6) has |x|+|y| = 12 > 7.07.
    assert np.all(honor.world_hi >= lo) and np.all(honor.world_lo <= hi)
    assert not overlaps_aabb(honor, lo, hi)
    # Corner (3,3): |x|+|y| = 6 < 7.07 → inside the diamond → overlap.
    assert overlaps_aabb(honor, np.array([3.0, 3, 0]), np.array([4.0, 4, 1]))
    # [4,6]²: corner (4,4) has 8 > 7.07 → no overlap when honoured; the unrotated box
    # [−5,5]³ of ignore mode does overlap it.
    assert not overlaps_aabb(honor, np.array([4.0, 4, 0]), np.array([6.0, 6, 1]))
    assert overlaps_aabb(ignore, np.array([4.0, 4, 0]), np.array([6.0, 6, 1]))
    # An AABB past the diamond's tip on x (7.07 < 7.2) is out in both senses.
    assert not overlaps_aabb(honor, np.array([7.2, -0.1, 0]), np.array([8.0, 0.1, 1]))
    # An AABB around the tip (7.0 < 7.07) overlaps.
    assert overlaps_aabb(honor, np.array([7.0, -0.1, 0]), np.array([8.0, 0.1, 1]))


def test_sat_along_a_diagonal_of_a_doubly_rotated_box():
    # Box 10³ rotated 45° about Y then 45° about Z (rows rot_y·rot_z). Along n = (1,1,1)/√3
    # the box reaches h = Σ 5·|aᵢ·n| (its support); a tiny cube centred at (h + 0.5)·n is
    # beyond that plane (its own reach along n is 0.05·√3 < 0.5) → separated. The ray from
    # the centre along n leaves the box at r = 5 / max|aᵢ·n|, so a cube at (r − 0.2)·n is
    # inside → overlap. Both AABBs overlap in the first case (the AABB reach exceeds h).
    rows = rot_y(45) @ rot_z(45)
    v, issue = probe_volume("/E", matrix(rows), (10, 10, 10), (0, 0, 0), 1, 1.0,
                            rotation="honor")
    assert issue is None
    n = np.ones(3) / math.sqrt(3)
    proj = np.abs(v.axes @ n)
    far = n * (5 * proj.sum() + 0.5)
    near = n * (5 / proj.max() - 0.2)
    assert np.all(v.world_hi >= far + 0.05)  # the broadphase alone cannot reject it
    assert not overlaps_aabb(v, far - 0.05, far + 0.05)
    assert overlaps_aabb(v, near - 0.05, near + 0.05)


def test_probeset_overlapping_refines_oriented_boxes():
    honor, _ = _diamond()
    plain = aligned((20, 20, 20), (30, 30, 30), path="/Far")
    ps = ProbeSet((honor, plain))
    assert ps.overlapping(np.array([6.0, 6, 0]), np.array([7.0, 7, 1])) == []
    assert ps.overlapping(np.array([3.0, 3, 0]), np.array([4.0, 4, 1])) == [0]
    assert ps.overlapping(np.array([0.0, 0, 0]), np.array([20.0, 20, 20])) == [0, 1]
    # Touching the far box at its corner (20,20,20) counts.
    assert ps.overlapping(np.array([19.0, 19, 19]), np.array([20.0, 20, 20])) == [1]


def test_probeset_of_nothing():
    ps = ProbeSet(())
    assert len(ps) == 0
    assert ps.overlapping(np.zeros(3), np.ones(3)) == []
    assert get_rule("urp-forward-plus").probes(ps).order == ()


def test_honor_blend_zero_and_mirrored_frame():
    # A mirror (row 0 = −x) is no shear: the frame is kept, the box [−5,5]³ about t = (1,0,0)
    # is symmetric, so world bounds are t ± 5. With bd 0 (SPEC v2 §4): strictly inside → 1, on
    # a face → 1, outside → 0, on a corner → 0.
    m = matrix(np.diag([-1.0, 1, 1]), (1, 0, 0))
    v, issue = probe_volume("/M", m, (10, 10, 10), (0, 0, 0), 1, 0.0, rotation="honor")
    assert issue is None
    np.testing.assert_allclose(v.world_lo, [-4, -5, -5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.world_hi, [6, 5, 5], rtol=0, atol=1e-12)
    p = np.array([[1.0, 0, 0], [5.999, 0, 0], [6.0, 0, 0], [-4.5, 0, 0], [6.0, 5, -5]])
    np.testing.assert_array_equal(probe_weight(p, v), [1, 1, 1, 0, 0])


def test_honor_rotated_probe_selected_by_exact_overlap():
    # The diamond of _diamond(): a mesh in [6,7]² overlaps its AABB only → not a candidate
    # for either rule; a mesh in [3,4]² is.
    from usdprobe.core.rules import get_rule
    from usdprobe.core.surface import Surface

    honor, _ = _diamond()
    probes = ProbeSet((honor,))
    tri = np.array([[0, 1, 2]])
    corner = Surface("/C", np.array([[6.0, 6, 0], [7, 6, 0], [6, 7, 1]]), tri)
    inside = Surface("/I", np.array([[3.0, 3, 0], [4, 3, 0], [3, 4, 1]]), tri)
    for name in ("urp", "urp-forward-plus"):
        rule = get_rule(name)
        assert rule.select(corner, probes, None).chosen == ()
        assert rule.select(inside, probes, None).chosen == (0,)
