"""The rules registry, URP and Forward+ weights, and the selection keys (SPEC §4;
probes.md §1.4, §2.1 and §13 items 6–17).

Every expected number is derived by hand from the formulas of SPEC §4:
probe weight a = clamp(min dᵢ / bd, 0, 1); URP: dominance by importance, then
g₀ − g₁ < −1e-4 on |diagonal|²; wᵢ = min(aᵢ, 1 − aⱼ) for the dominated probe; T = w₀ + w₁;
w /= max(T, 1); written w = w if w > 0.01 else 0; sky = 1 − T if T < 0.99 else 0 (T before
the division). Forward+: front to back w = min(a, 1 − T) while T < 0.99.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from boxes import box

from usdprobe.core.order import same_size, tie_groups
from usdprobe.core.rules import RULES, forward_plus_weights, get_rule, urp_weights
from usdprobe.core.selection import ProbeSet, rank_probes
from usdprobe.core.surface import Surface
from usdprobe.core.volumes import probe_volume
from usdprobe.errors import UsageError

EXACT = dict(rtol=0, atol=1e-12)


def sized(size, centre=(5, 5, 5), bd=1.0, importance=1, path="/P"):
    """Axis-aligned probe of the given size around centre."""
    m = np.eye(4)
    m[3, :3] = centre
    v, issue = probe_volume(path, m, size, (0, 0, 0), importance, bd)
    assert issue is None
    return v


def pts(*p):
    return np.asarray(p, dtype=np.float64).reshape(-1, 3)


def surface(points, triangles=None, path="/Mesh"):
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if triangles is None:
        triangles = np.arange(len(points) - len(points) % 3).reshape(-1, 3)
    return Surface(path, points, np.asarray(triangles, dtype=np.int64).reshape(-1, 3))


def rect(x0, x1, y0, y1, z):
    """Points and triangles of the rectangle [x0,x1]×[y0,y1] at height z."""
    p = [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]
    return np.asarray(p, float), np.array([[0, 1, 2], [0, 2, 3]])


URP = get_rule("urp")
FPLUS = get_rule("urp-forward-plus")


# ---------------------------------------------------------------- registry


def test_registry_names():
    assert set(RULES) >= {"urp", "urp-forward-plus"}
    assert URP.name == "urp" and URP.weigh is urp_weights
    assert FPLUS.name == "urp-forward-plus" and FPLUS.weigh is forward_plus_weights
    assert URP.description and FPLUS.description


def test_unknown_rule_names_the_available_ones():
    with pytest.raises(UsageError) as info:
        get_rule("x")
    assert str(info.value) == ("unknown rule 'x'; available: urp, urp-forward-plus, hdrp, godot, "
                               "eevee, bevy")


# ---------------------------------------------------------------- urp: one probe


def test_urp_single_probe_formulas():
    # Box [0,10]³ bd 1; a = x for x ≤ 1 at y = z = 5.
    # a = 1 → w 1, sky 0; a = 0.5 → 0.5, 0.5; a = 0.995 (≥ 0.99) → 0.995, sky 0 (§13.12);
    # a = 0.985 → sky 0.015; a = 0.99 exactly → sky 0 (not < 0.99);
    # a = 0.005 (≤ 0.01) → written 0, sky 0.995; a = 0.01 exactly → written 0 (not > 0.01);
    # outside → 0, sky 1.
    v = box((0, 0, 0), (10, 10, 10))
    p = pts((5, 5, 5), (0.5, 5, 5), (0.995, 5, 5), (0.985, 5, 5), (0.99, 5, 5),
            (0.005, 5, 5), (0.01, 5, 5), (-1, 5, 5))
    w, sky = urp_weights(p, [v])
    assert w.shape == (8, 1) and sky.shape == (8,)
    np.testing.assert_allclose(w[:, 0], [1, 0.5, 0.995, 0.985, 0.99, 0, 0, 0], **EXACT)
    np.testing.assert_allclose(sky, [0, 0.5, 0, 0.015, 0, 0.995, 0.99, 1], **EXACT)


def test_urp_no_probe():
    p = pts((0, 0, 0), (1, 2, 3), (np.nan, 0, 0))
    for rule in (URP, FPLUS):
        w, sky = rule.weigh(p, [])
        assert w.shape == (3, 0)
        np.testing.assert_array_equal(sky, [1, 1, 1])


def test_urp_rejects_three_probes():
    v = box((0, 0, 0), (10, 10, 10))
    with pytest.raises(ValueError):
        urp_weights(pts((5, 5, 5)), [v, v, v])


# ---------------------------------------------------------------- urp: two probes


def test_urp_identical_boxes_interior_split_evenly():
    # §13.6: equal importance, equal diag² → tie: raw weights 1, 1; T = 2 → ÷2 → 0.5, 0.5;
    # T ≥ 0.99 → sky 0.
    a, b = box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")
    w, sky = urp_weights(pts((5, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.5, 0.5]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_urp_identical_boxes_near_a_shared_face():
    # §13.7: 0.3 from the shared face → a = 0.3 each, tie, T = 0.6 ≤ 1 → no renormalisation:
    # 0.3 / 0.3, sky 1 − 0.6 = 0.4. Batched with the interior point and an outside one.
    a, b = box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")
    w, sky = urp_weights(pts((0.3, 5, 5), (5, 5, 5), (11, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.3, 0.3], [0.5, 0.5], [0, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0.4, 0, 1], **EXACT)


def test_urp_tie_normalises_only_above_one():
    # Same box, bd 0.5 vs bd 1, at x = 0.6: a₀ = clamp(1.2) = 1, a₁ = 0.6; tie → T = 1.6 →
    # 1/1.6 = 0.625, 0.6/1.6 = 0.375; sky 0.
    a = box((0, 0, 0), (10, 10, 10), bd=0.5, path="/A")
    b = box((0, 0, 0), (10, 10, 10), bd=1.0, path="/B")
    w, sky = urp_weights(pts((0.6, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.625, 0.375]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


NEST_OUTER = ((0, 0, 0), (20, 20, 20))  # bd 2, diag² 1200, volume 8000
NEST_INNER = ((8, 8, 8), (12, 12, 12))  # bd 1, diag² 48, volume 64


def _nested(outer_importance=1):
    outer = box(*NEST_OUTER, bd=2.0, importance=outer_importance, path="/Outer")
    inner = box(*NEST_INNER, bd=1.0, path="/Inner")
    return ProbeSet((outer, inner))


def test_urp_nested_equal_importance():
    # §13.8. Select: equal importance → smaller volume (inner, 64 < 8000) is slot 0.
    probes = _nested()
    mesh = surface(pts((10, 10, 10), (8.5, 10, 10), (10, 10.5, 10)))
    slots = URP.select(mesh, probes, None).chosen
    assert slots == (1, 0)
    volumes = [probes.volumes[i] for i in slots]
    # (10,10,10): inner d = 2 → a 1; outer d = 10 / 2 → a 1. Inner dominates (48 − 1200 <
    # −1e-4): w_inner = 1, w_outer = min(1, 1 − 1) = 0; T = 1 → sky 0.
    # (8.5,10,10): inner d = 0.5 → 0.5; outer 1; w_inner 0.5, w_outer = min(1, 0.5) = 0.5.
    # (8.3,10,10): inner 0.3, outer min(1, 0.7) = 0.7; T = 1 → sky 0.
    w, sky = URP.weigh(pts((10, 10, 10), (8.5, 10, 10), (8.3, 10, 10)), volumes)
    np.testing.assert_allclose(w, [[1, 0], [0.5, 0.5], [0.3, 0.7]], **EXACT)
    np.testing.assert_allclose(sky, [0, 0, 0], **EXACT)


def test_urp_nested_dominant_slot_one():
    # The same pair in the other slot order (outer slot 0): probe 1 dominates by size, so
    # w₀ = min(a₀, 1 − a₁): at (8.5,10,10) → outer 0.5, inner 0.5; at (10,10,10) → 0, 1.
    probes = _nested()
    w, sky = urp_weights(pts((8.5, 10, 10), (10, 10, 10)), list(probes.volumes))
    np.testing.assert_allclose(w, [[0.5, 0.5], [0, 1]], **EXACT)
    np.testing.assert_allclose(sky, [0, 0], **EXACT)


def test_urp_importance_beats_size():
    # §13.9: outer importance 2 → it ranks first (slot 0) and dominates: at (10,10,10)
    # w_outer = 1, w_inner = min(1, 1 − 1) = 0; at (8.5,10,10) outer 1, inner min(0.5, 0) = 0.
    probes = _nested(outer_importance=2)
    mesh = surface(pts((10, 10, 10), (8.5, 10, 10), (10, 10.5, 10)))
    slots = URP.select(mesh, probes, None).chosen
    assert slots == (0, 1)
    w, sky = URP.weigh(pts((10, 10, 10), (8.5, 10, 10)), [probes.volumes[i] for i in slots])
    np.testing.assert_allclose(w, [[1, 0], [1, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0, 0], **EXACT)


def test_urp_importance_dominance_ignores_size():
    # Outer importance 2 in slot 1, inner (importance 1, much smaller) in slot 0: probe 1
    # dominates by importance although probe 0 is smaller: w₀ = min(1, 1 − 1) = 0, w₁ = 1.
    probes = _nested(outer_importance=2)
    w, _ = urp_weights(pts((10, 10, 10)), [probes.volumes[1], probes.volumes[0]])
    np.testing.assert_allclose(w, [[0, 1]], **EXACT)


@pytest.mark.parametrize("delta, dominated", [(9e-5, False), (2e-4, True)])
def test_urp_dominance_tolerance(delta, dominated):
    # §13.10: A = 10³ (diag² 300); B has sides (√(100 + δ), 10, 10) → diag² = 300 + δ.
    # At the common centre both a = 1. δ = 0.00009 ≤ 1e-4 → tie → 0.5 / 0.5; δ = 0.0002 →
    # A (smaller) dominates: A 1, B min(1, 0) = 0, in either slot order.
    a = sized((10, 10, 10), path="/A")
    b = sized((math.sqrt(100 + delta), 10, 10), path="/B")
    assert b.diagonal_squared - a.diagonal_squared == pytest.approx(delta, abs=1e-10)
    w, sky = urp_weights(pts((5, 5, 5)), [a, b])
    w_swapped, _ = urp_weights(pts((5, 5, 5)), [b, a])
    if dominated:
        np.testing.assert_allclose(w, [[1, 0]], **EXACT)
        np.testing.assert_allclose(w_swapped, [[0, 1]], **EXACT)
    else:
        np.testing.assert_allclose(w, [[0.5, 0.5]], **EXACT)
        np.testing.assert_allclose(w_swapped, [[0.5, 0.5]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_urp_small_weight_not_written_but_counted_in_t():
    # Identical boxes (tie), x = 0.008: a₀ = 0.008 / 1 = 0.008, a₁ = 0.008 / 0.016 = 0.5.
    # T = 0.508 (not > 1, no division); written w₀ = 0 (≤ 0.01), w₁ = 0.5;
    # sky = 1 − T = 0.492 (the skipped 0.008 still counts in T).
    a = box((0, 0, 0), (10, 10, 10), bd=1.0, path="/A")
    b = box((0, 0, 0), (10, 10, 10), bd=0.016, path="/B")
    w, sky = urp_weights(pts((0.008, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0, 0.5]], **EXACT)
    np.testing.assert_allclose(sky, [0.492], **EXACT)


def test_urp_sampling_hole_of_the_oracle():
    # §13.11: tie with w₀ = 0.008, w₁ = 0.992 (bd₁ = 0.008 / 0.992): T = 1 → sky 0, no
    # effective division; written 0 and 0.992 — 0.8 % of the energy is lost, as in Unity.
    a = box((0, 0, 0), (10, 10, 10), bd=1.0, path="/A")
    b = box((0, 0, 0), (10, 10, 10), bd=0.008 / 0.992, path="/B")
    w, sky = urp_weights(pts((0.008, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0, 0.992]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_urp_sky_threshold_on_t_before_division():
    # Tie, x = 0.4975 in both (bd 1): a = 0.4975 each, T = 0.995 ≥ 0.99 → sky 0,
    # weights 0.4975 each (no division since T < 1).
    a, b = box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")
    w, sky = urp_weights(pts((0.4975, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.4975, 0.4975]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_urp_one_probe_outside_acts_as_single():
    # Two disjoint boxes; at a point inside only A (a = 0.985) the pair gives A 0.985,
    # B 0, sky 0.015 — the same as the single-probe formula.
    a = box((0, 0, 0), (10, 10, 10), path="/A")
    b = box((20, 0, 0), (30, 10, 10), path="/B")
    w, sky = urp_weights(pts((0.985, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.985, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0.015], **EXACT)


def test_urp_nan_points_get_sky():
    a, b = box((0, 0, 0), (10, 10, 10), path="/A"), box((0, 0, 0), (10, 10, 10), path="/B")
    w, sky = urp_weights(pts((np.nan, 5, 5)), [a, b])
    np.testing.assert_array_equal(w, [[0, 0]])
    np.testing.assert_array_equal(sky, [1])


def test_urp_blend_zero_pair():
    # Hard edges (SPEC v2 §4): strictly inside both → 1, 1 → tie → 0.5/0.5; on A's face x = 0
    # (inside B) → A 1 (face), B 1 → 0.5/0.5; on A's corner (0,0,0), which is on B's edge
    # y = z = 0 → A 0, B 1; inside A only → A 1.
    a = box((0, 0, 0), (10, 10, 10), bd=0.0, path="/A")
    b = box((-5, 0, 0), (5, 10, 10), bd=0.0, path="/B")
    w, sky = urp_weights(pts((2, 5, 5), (0, 5, 5), (0, 0, 0), (7, 5, 5)), [a, b])
    np.testing.assert_allclose(w, [[0.5, 0.5], [0.5, 0.5], [0, 1], [1, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0, 0, 0, 0], **EXACT)


# ---------------------------------------------------------------- urp: selection


def test_urp_select_candidates_by_bounds():
    probes = ProbeSet((box((0, 0, 0), (10, 10, 10), path="/A"),
                       box((20, 0, 0), (30, 10, 10), path="/B")))
    inside_b = surface(pts((21, 1, 1), (22, 1, 1), (21, 2, 1)))
    nowhere = surface(pts((50, 1, 1), (51, 1, 1), (50, 2, 1)))
    # The mesh's bounds [10,11]×… touch A's face x = 10 (closed) → A is a candidate.
    touching = surface(pts((10, 1, 1), (11, 1, 1), (10, 2, 1)))
    assert URP.select(inside_b, probes, None).chosen == (1,)
    assert URP.select(nowhere, probes, None).chosen == ()
    assert URP.select(touching, probes, None).chosen == (0,)


def test_urp_select_keeps_the_first_two():
    # Three nested boxes, equal importance: volumes 64 < 1000 < 8000 → slots inner, mid.
    probes = ProbeSet((box((0, 0, 0), (20, 20, 20), path="/Big"),
                       box((8, 8, 8), (12, 12, 12), path="/Small"),
                       box((5, 5, 5), (15, 15, 15), path="/Mid")))
    mesh = surface(pts((10, 10, 10), (10.5, 10, 10), (10, 10.5, 10)))
    assert URP.select(mesh, probes, None).chosen == (1, 2)
    assert URP.select(mesh, probes, 1).chosen == (1,)
    assert URP.select(mesh, probes, 5).chosen == (1, 2)


# ---------------------------------------------------------------- ranking keys


def test_rank_importance_decides_and_no_area_is_computed():
    # Importance 2 beats importance 1 although it is larger: order (big, small); the area
    # key is never needed → Ranking.areas is empty.
    probes = ProbeSet((box((8, 8, 8), (12, 12, 12), path="/Small"),
                       box((0, 0, 0), (20, 20, 20), importance=2, path="/Big")))
    p, t = rect(9, 11, 9, 11, 10)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas == {}


def test_rank_equal_importance_smaller_volume_first():
    probes = ProbeSet((box((0, 0, 0), (20, 20, 20), path="/A"),
                       box((8, 8, 8), (12, 12, 12), path="/B"),
                       box((5, 5, 5), (15, 15, 15), path="/C")))
    p, t = rect(9, 11, 9, 11, 10)
    ranking = rank_probes(surface(p, t), probes, [0, 1, 2])
    assert ranking.order == (1, 2, 0)  # 64 < 1000 < 8000
    assert ranking.areas == {}


def test_rank_volume_tie_larger_area_inside_first():
    # P = [0, 10(1 + 5e-7)]×[0,10]² (volume 1000·(1 + 5e-7): within 1e-6 of Q's → tie) and
    # Q = [5,15]×[0,10]² (volume 1000). The rectangle x ∈ [2,10], y ∈ [0,10] at z = 5 has
    # 8·10 = 80 inside P and 5·10 = 50 inside Q → P first, although its volume is larger and
    # its path sorts last.
    big = 10 * (1 + 5e-7)
    probes = ProbeSet((box((5, 0, 0), (15, 10, 10), path="/A_Q"),
                       box((0, 0, 0), (big, 10, 10), path="/Z_P")))
    assert probes.volumes[1].volume > probes.volumes[0].volume
    assert same_size(probes.volumes[1].volume, probes.volumes[0].volume)
    p, t = rect(2, 10, 0, 10, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas[1] == pytest.approx(80, abs=1e-9)
    assert ranking.areas[0] == pytest.approx(50, abs=1e-9)


def test_rank_volume_just_outside_the_tie_decides():
    # Volumes 1000 and 1000·(1 + 2e-6): not within 1e-6 → the smaller volume wins even
    # though the other holds more area; areas not computed.
    probes = ProbeSet((box((0, 0, 0), (10 * (1 + 2e-6), 10, 10), path="/A"),
                       box((5, 0, 0), (15, 10, 10), path="/B")))
    p, t = rect(2, 10, 0, 10, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas == {}


def test_rank_area_tie_path_ascending():
    # Identical boxes, the same mesh inside both (area 4 each) → path: /a before /b.
    probes = ProbeSet((box((0, 0, 0), (10, 10, 10), path="/b"),
                       box((0, 0, 0), (10, 10, 10), path="/a")))
    # Both boxes hold the mesh's bounds wholly: equal areas (its total) without computing them.
    p, t = rect(1, 3, 1, 3, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas == {}
    # The rectangle x ∈ [−1, 3] straddles the face x = 0: 3·2 = 6 inside each, computed.
    p, t = rect(-1, 3, 1, 3, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas[0] == pytest.approx(6, abs=1e-12)
    assert ranking.areas[1] == pytest.approx(6, abs=1e-12)


def test_rank_area_within_relative_tie_goes_to_path():
    # Q = [0,10]³ holds the whole 10×10 face z = 5 (100); P = [0, 10 − 4e-6]×… holds
    # 100·(1 − 4e-7) — areas within 1e-6 → tie → path. P's volume 1000·(1 − 4e-7) also ties.
    probes = ProbeSet((box((0, 0, 0), (10, 10, 10), path="/b_Q"),
                       box((0, 0, 0), (10 - 4e-6, 10, 10), path="/a_P")))
    p, t = rect(0, 10, 0, 10, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas[0] == pytest.approx(100, abs=1e-9)
    assert ranking.areas[1] == pytest.approx(100 - 4e-5, abs=1e-9)


def test_rank_all_levels_at_once():
    # Five candidates:
    #   0 /e  importance 3, volume 8000                         → 1st (importance)
    #   1 /d  importance 1, [0,10]³ (1000), area of rect inside = 80 (x ∈ [2,10])
    #   2 /c  importance 1, [5,15]×[0,10]² (1000), area 50       → after /d (area)
    #   3 /b  importance 1, [0,10]³ again, area 80               → tie with /d → path: /b, /d
    #   4 /a  importance 1, [8,12]³ (64)                         → first of importance 1
    # Expected: /e, /a, /b, /d, /c.
    probes = ProbeSet((box((0, 0, 0), (20, 20, 20), importance=3, path="/e"),
                       box((0, 0, 0), (10, 10, 10), path="/d"),
                       box((5, 0, 0), (15, 10, 10), path="/c"),
                       box((0, 0, 0), (10, 10, 10), path="/b"),
                       box((8, 8, 8), (12, 12, 12), path="/a")))
    p, t = rect(2, 10, 0, 10, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1, 2, 3, 4])
    assert ranking.order == (0, 4, 3, 1, 2)
    assert set(ranking.areas) == {1, 2, 3}  # only the probes tied on importance and volume
    assert ranking.areas[1] == pytest.approx(80, abs=1e-9)
    assert ranking.areas[2] == pytest.approx(50, abs=1e-9)


def sheet(x0, x1, y0, y1, z=5.0, n=10, faces=True, path="/Sheet"):
    """The rectangle [x0,x1]×[y0,y1] at height z as n × n quads (each (x1−x0)(y1−y0)/n²): a
    mesh surface whose uniform faces give `Surface.polygons` (``faces=False``: the same fan
    triangles given as a triangle soup, polygons of 3 corners)."""
    from usdprobe.source.meshes import MeshArrays

    u, v = np.meshgrid(np.linspace(x0, x1, n + 1), np.linspace(y0, y1, n + 1))
    points = np.stack([u.ravel(), v.ravel(), np.full(u.size, z)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    quads = np.stack([a, a + 1, a + n + 2, a + n + 1], axis=1).astype(np.int32)
    arrays = MeshArrays(points.astype(np.float32), np.full(n * n, 4, np.int32), quads.ravel(),
                        np.zeros(0, np.int32))
    if not faces:
        return Surface(path, points, arrays.triangles().astype(np.int64))
    return Surface(path, points, make_triangles=arrays.triangles, make_faces=arrays.face_columns)


def _sheet_boxes(a_lo_x):
    # Three 10 × 10 × 10 boxes (volumes tie), equal importance, paths /a < /c < /d: /c and /d
    # hold the unit sheet [0,1]² at z = 5 wholly; /a starts at x = a_lo_x and cuts it.
    return ProbeSet((box((a_lo_x, -4.5, 0), (a_lo_x + 10, 5.5, 10), path="/a"),
                     box((-4.5, -4.5, 0), (5.5, 5.5, 10), path="/c"),
                     box((-4, -4, 0), (6, 6, 10), path="/d")))


def test_rank_whole_boxes_fill_the_places_without_clipping():
    # /a = [0.55, 10.55] in x holds 0.45 of the sheet's area 1: the 5 × 10 quads of 0.01 with
    # x ≤ 0.5 lie wholly beyond its plane x = 0.55. Against the ceiling of the total area
    # (each flat quad: 2 triangles × (0.1 · 0.1)/2 = 0.01, 100 quads: 1, plus 1e-9 for
    # rounding), 0.5 ≥ 4e-6 · 1, so the two boxes holding the sheet wholly fill both places
    # by path, and nothing is clipped or recorded.
    from usdprobe.core.area import AreaBeyond

    probes = _sheet_boxes(0.55)
    mesh = sheet(0, 1, 0, 1)
    beyond = AreaBeyond(mesh.polygons, (mesh.lo, mesh.hi))
    assert beyond.ceiling == pytest.approx(1.0, abs=1e-8)
    assert beyond.areas(probes.volumes, most=1000) == pytest.approx([0.5, 0, 0], abs=1e-12)
    assert beyond.areas(probes.volumes, most=3) == pytest.approx([0.03, 0, 0], abs=1e-12)
    assert beyond.short_of_whole(probes.volumes) == [True, False, False]
    ranking = rank_probes(mesh, probes, [0, 1, 2], slots=2)
    assert ranking.order == (1, 2)
    assert ranking.areas == {}
    assert URP.select(sheet(0, 1, 0, 1), probes, None).chosen == (1, 2)
    # The same sheet as a triangle soup: the fan triangles are the polygons; same order.
    soup = sheet(0, 1, 0, 1, faces=False)
    assert soup.polygons.shape == (3, 3, 200)
    soup_beyond = AreaBeyond(soup.polygons, (soup.lo, soup.hi))
    assert soup_beyond.ceiling == pytest.approx(1.0, abs=1e-8)
    assert soup_beyond.areas(probes.volumes[:1], most=1000) == pytest.approx([0.5], abs=1e-12)
    assert rank_probes(soup, probes, [0, 1, 2], slots=2) == ranking
    # Without slots every place is wanted: /a is clipped and comes last with its 0.45.
    full = rank_probes(sheet(0, 1, 0, 1), probes, [0, 1, 2])
    assert full.order == (1, 2, 0)
    assert full.areas[0] == pytest.approx(0.45, abs=1e-12)


def test_area_ceiling_of_a_tilted_triangle():
    # The triangle (0,0,0), (1,0,0), (0,1,1): area ½|(1,0,0) × (0,1,1)| = ½√2 ≈ 0.7071; its
    # box is 1 × 1 × 1, so the ceiling is (1 + 1 + 1)/2 = 1.5 (≥ the area, as it must be).
    from usdprobe.core.area import AreaBeyond

    tri = surface(pts((0, 0, 0), (1, 0, 0), (0, 1, 1)))
    beyond = AreaBeyond(tri.polygons, (tri.lo, tri.hi))
    assert beyond.ceiling == pytest.approx(1.5, abs=1e-8)
    # A box from x = 0.5 leaves nothing wholly beyond (the triangle reaches x = 0): area 0.
    cut = box((0.5, -1, -1), (2, 2, 2))
    # A box from x = −2 to −1 has the whole triangle beyond its plane x = −1: ½√2.
    away = box((-2, -1, -1), (-1, 2, 2))
    assert beyond.areas([cut, away]) == pytest.approx([0.0, math.sqrt(0.5)], abs=1e-12)
    assert beyond.short_of_whole([cut, away]) == [False, True]


def test_rank_sliver_cut_within_the_tie_goes_to_path():
    # /a starts at x = 5e-7: it holds 1 − 5e-7 of the sheet, within 1e-6 of the whole
    # boxes' 1 → a tie on area → path: /a, /c. No quad lies wholly beyond x = 5e-7 (the area
    # beyond is 0), so /a is clipped to find it.
    probes = _sheet_boxes(5e-7)
    ranking = rank_probes(sheet(0, 1, 0, 1), probes, [0, 1, 2], slots=2)
    assert ranking.order == (0, 1)
    assert ranking.areas[0] == pytest.approx(1 - 5e-7, abs=1e-12)


def test_rank_cut_past_the_tie_but_inside_the_margin_is_clipped():
    # /a from x = 2e-6 holds 1 − 2e-6: not within 1e-6 of 1 → after the whole boxes (/c, /d).
    # The area beyond (0) does not show it, so the clip does: its area is recorded.
    probes = _sheet_boxes(2e-6)
    ranking = rank_probes(sheet(0, 1, 0, 1), probes, [0, 1, 2], slots=2)
    assert ranking.order == (1, 2)
    assert ranking.areas[0] == pytest.approx(1 - 2e-6, abs=1e-12)


def test_rank_zero_area_prim_ties_every_box():
    # The sheet collapsed onto the line y = 0.5: every quad has area 0, so /a (which cuts it)
    # and the whole boxes all hold 0 → one tie → path: /a, /c.
    probes = _sheet_boxes(0.55)
    mesh = sheet(0, 1, 0.5, 0.5)
    from usdprobe.core.area import AreaBeyond

    beyond = AreaBeyond(mesh.polygons, (mesh.lo, mesh.hi))
    assert beyond.ceiling == 0.0 and beyond.short_of_whole(probes.volumes) == [False] * 3
    assert rank_probes(mesh, probes, [0, 1, 2], slots=2).order == (0, 1)


def test_rank_one_whole_box_then_equal_halves_by_path():
    # /c holds the sheet wholly (1); /b = [−9.5, 0.5] and /a = [0.5, 10.5] in x each hold half
    # (0.5, equal) → /c first, then the tie between /a and /b by path: /a.
    probes = ProbeSet((box((-9.5, -4.5, 0), (0.5, 5.5, 10), path="/b"),
                       box((0.5, -4.5, 0), (10.5, 5.5, 10), path="/a"),
                       box((-4.5, -4.5, 0), (5.5, 5.5, 10), path="/c")))
    ranking = rank_probes(sheet(0, 1, 0, 1), probes, [0, 1, 2], slots=2)
    assert ranking.order == (2, 1)
    assert ranking.areas[0] == pytest.approx(0.5, abs=1e-12)
    assert ranking.areas[1] == pytest.approx(0.5, abs=1e-12)


def test_same_size():
    assert same_size(1000, 1000 * (1 + 1e-6))
    assert not same_size(1000, 1000 * (1 + 2e-6))
    assert same_size(0.0, 0.0)
    assert not same_size(0.0, 1e-300)


# ---------------------------------------------------------------- Forward+ weights


def _nested_three():
    # A ⊂ B ⊂ C, equal importance, each a = 0.6 at x = 0.6, y, z ∈ [5, 5.1] (the x face at
    # 0 is common; the other faces are ≥ 4.9 away).
    a = box((0, 0, 0), (10, 10, 10), path="/A")          # diag² 300
    b = box((0, -5, -5), (20, 15, 15), path="/B")        # diag² 1200
    c = box((0, -10, -10), (30, 20, 20), path="/C")      # diag² 2700
    return a, b, c


def test_forward_plus_fills_front_to_back():
    # §13.16: A 0.6 (T 0.6); B min(0.6, 0.4) = 0.4 (T 1.0); C: T ≥ 0.99 → 0; sky 0.
    a, b, c = _nested_three()
    w, sky = forward_plus_weights(pts((0.6, 5, 5)), [a, b, c])
    np.testing.assert_allclose(w, [[0.6, 0.4, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_forward_plus_stops_at_0_99():
    # §13.17: first 0.5 (box bd 1 at x = 0.5), then 0.495 (bd 1 at x = 0.495 from its own
    # face) → T = 0.995 ≥ 0.99 → the third probe (a = 1 there) gets 0 and sky is 0.
    p1 = box((0, 0, 0), (10, 10, 10), path="/1")
    p2 = box((0.005, 0, 0), (10, 10, 10), path="/2")  # d = 0.5 − 0.005 = 0.495
    p3 = box((-10, -10, -10), (20, 20, 20), path="/3")
    w, sky = forward_plus_weights(pts((0.5, 5, 5)), [p1, p2, p3])
    np.testing.assert_allclose(w, [[0.5, 0.495, 0]], **EXACT)
    np.testing.assert_allclose(sky, [0], **EXACT)


def test_forward_plus_below_0_99_gives_the_rest_to_the_sky():
    # 0.3 then min(0.2, 0.7) = 0.2 → T 0.5 → sky 0.5. No 0.01 threshold in Forward+:
    # a single a = 0.005 is written as 0.005, sky 0.995; a = 0.995 → sky 0.
    p1 = box((0, 0, 0), (10, 10, 10), path="/1")
    p2 = box((0.1, 0, 0), (10, 10, 10), path="/2")
    w, sky = forward_plus_weights(pts((0.3, 5, 5)), [p1, p2])
    np.testing.assert_allclose(w, [[0.3, 0.2]], **EXACT)
    np.testing.assert_allclose(sky, [0.5], **EXACT)
    w, sky = forward_plus_weights(pts((0.005, 5, 5), (0.995, 5, 5), (0.985, 5, 5)), [p1])
    np.testing.assert_allclose(w[:, 0], [0.005, 0.995, 0.985], **EXACT)
    np.testing.assert_allclose(sky, [0.995, 0, 0.015], **EXACT)


def test_forward_plus_batched_points_walk_independently():
    # Per point: (0.6,5,5) → 0.6, 0.4, 0 / sky 0; (15,5,5) outside A, in B at d = 5 → 1,
    # so B 1, C 0; (25,5,5) only in C (d = 5) → C 1; (40,5,5) nowhere → sky 1;
    # (NaN) → sky 1.
    a, b, c = _nested_three()
    w, sky = forward_plus_weights(
        pts((0.6, 5, 5), (15, 5, 5), (25, 5, 5), (40, 5, 5), (np.nan, 5, 5)), [a, b, c])
    np.testing.assert_allclose(w, [[0.6, 0.4, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0]],
                               **EXACT)
    np.testing.assert_allclose(sky, [0, 0, 0, 1, 1], **EXACT)


# ---------------------------------------------------------------- Forward+ order & select


def test_forward_plus_stage_order():
    # importance ↓, then diag² ↑ with a relative 1e-6 tie, then path ↑:
    #   0 /hi   importance 2, 100³ (huge)                      → first
    #   1 /b    importance 1, diag² 300
    #   2 /a    importance 1, diag² 300 + 0.00015 (rel 5e-7: ties with /b) → /a before /b
    #   3 /z    importance 1, diag² 300 − 0.0006 (rel 2e-6: smaller) → before /a and /b
    #   4 /low  importance 0, tiny                             → last
    vols = (sized((100, 100, 100), importance=2, path="/hi"),
            sized((10, 10, 10), path="/b"),
            sized((math.sqrt(100.00015), 10, 10), path="/a"),
            sized((math.sqrt(100 - 0.0006), 10, 10), path="/z"),
            sized((1, 1, 1), importance=0, path="/low"))
    assert FPLUS.probes(ProbeSet(vols)).order == (0, 3, 2, 1, 4)


def test_forward_plus_order_uses_diagonal_not_volume():
    # §13.14: A = 10×10×0.1 (volume 10, diag² 200.01), B = 3³ (volume 27, diag² 27):
    # Forward+ puts B first (smaller diag²); the URP CPU ranking puts A first (volume).
    a = sized((10, 10, 0.1), path="/A")
    b = sized((3, 3, 3), path="/B")
    probes = ProbeSet((a, b))
    assert FPLUS.probes(probes).order == (1, 0)
    p, t = rect(4.5, 5.5, 4.5, 5.5, 5)
    assert rank_probes(surface(p, t), probes, [0, 1]).order == (0, 1)


def test_forward_plus_select_binds_only_contributing_probes_in_order():
    # Stage order: E = [0.6, 2]×[0,10]² (diag² 201.96) first, then A (300), D (300: ties
    # with A, after it by path), B (1200), C (2700).
    # The mesh is the triangle at x = 0.6 on E's face x = 0.6: E overlaps its bounds
    # (closed) but weighs 0 at every point → not bound. A 0.6, B 0.4, then T = 1 → C 0 →
    # not bound. D is away from the mesh → not a candidate. Bound: (A, B) in that order.
    a, b, c = _nested_three()
    d = box((50, 50, 50), (60, 60, 60), path="/D")
    e = box((0.6, 0, 0), (2, 10, 10), path="/E")
    probes = ProbeSet((c, d, b, e, a))  # indices: C 0, D 1, B 2, E 3, A 4
    assert FPLUS.probes(probes).order == (3, 4, 1, 2, 0)
    mesh = surface(pts((0.6, 5, 5), (0.6, 5.1, 5), (0.6, 5, 5.1)))
    slots = FPLUS.select(mesh, probes, None).chosen
    assert slots == (4, 2)
    w, sky = FPLUS.weigh(mesh.points, [probes.volumes[i] for i in slots])
    np.testing.assert_allclose(w, [[0.6, 0.4]] * 3, **EXACT)
    np.testing.assert_allclose(sky, [0, 0, 0], **EXACT)


def test_forward_plus_select_binds_a_probe_used_by_any_point():
    # C contributes only at the point (25,5,5) (outside A and B): it is bound, after A, B.
    a, b, c = _nested_three()
    probes = ProbeSet((a, b, c))
    mesh = surface(pts((0.6, 5, 5), (25, 5, 5), (0.6, 5.1, 5)))
    assert FPLUS.select(mesh, probes, None).chosen == (0, 1, 2)


def test_forward_plus_max_probes_keeps_the_first_candidates():
    # Candidates in order A, B, C. max 1 → A only: A 0.6, sky 0.4; max 2 → A, B.
    a, b, c = _nested_three()
    probes = ProbeSet((c, b, a))
    mesh = surface(pts((0.6, 5, 5), (0.6, 5.1, 5), (0.6, 5, 5.1)))
    assert FPLUS.select(mesh, probes, 1).chosen == (2,)
    assert FPLUS.select(mesh, probes, 2).chosen == (2, 1)
    w, sky = FPLUS.weigh(mesh.points[:1], [probes.volumes[2]])
    np.testing.assert_allclose(w, [[0.6]], **EXACT)
    np.testing.assert_allclose(sky, [0.4], **EXACT)


def test_forward_plus_select_nothing():
    a, _, _ = _nested_three()
    probes = ProbeSet((a,))
    far = surface(pts((50, 5, 5), (51, 5, 5), (50, 6, 5)))
    assert FPLUS.select(far, probes, None).chosen == ()
    assert FPLUS.select(far, ProbeSet(()), None).chosen == ()


def test_empty_surface_binds_nothing():
    # A surface with no points has no bounds, so no probe can affect it (SPEC §2: such a
    # prim gets an empty relationship and sky 1). Both rules must agree; the probe here
    # contains the world origin.
    probes = ProbeSet((box((-1, -1, -1), (1, 1, 1), path="/Origin"),))
    empty = Surface("/Empty", np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    assert FPLUS.select(empty, probes, None).chosen == ()
    assert URP.select(empty, probes, None).chosen == ()


# ---------------------------------------------------------------- transitive near ties


def test_tie_groups_anchor_on_the_first_member():
    # 1, 1 + 0.6e-6, 1 + 1.2e-6: each within 1e-6 of its neighbour but not the first and
    # the last. Groups anchor on their first (smallest) member: {1, 1 + 0.6e-6}, {1 + 1.2e-6}.
    assert tie_groups([1.0, 1 + 0.6e-6, 1 + 1.2e-6]) == [0, 0, 1]
    assert tie_groups([5.0, 5.0, 7.0, 7 * (1 + 1e-6)]) == [0, 0, 1, 1]
    assert tie_groups([]) == []


def _chain_of_near_ties():
    # Volumes 1000, 1000(1 + 0.6e-6), 1000(1 + 1.2e-6) (x sizes 10, 10(1 + 0.6e-6), …):
    # a ~ b and b ~ c but not a ~ c, so the old pairwise comparator was not transitive.
    # Paths are the reverse of volume order; the mesh holds the same area (its total 4) in
    # each. Groups: {/c (1000), /b (1000·(1 + 0.6e-6))} by path → /b, /c; then /a.
    return ProbeSet((box((0, 0, 0), (10 * (1 + 1.2e-6), 10, 10), path="/a"),
                     box((0, 0, 0), (10 * (1 + 0.6e-6), 10, 10), path="/b"),
                     box((0, 0, 0), (10, 10, 10), path="/c")))


@pytest.mark.parametrize("given", list(itertools.permutations(range(3))))
def test_near_tied_volumes_rank_the_same_in_any_input_order(given):
    probes = _chain_of_near_ties()
    p, t = rect(1, 3, 1, 3, 5)
    assert rank_probes(surface(p, t), probes, list(given)).order == (1, 2, 0)


@pytest.mark.parametrize("given", list(itertools.permutations(range(4))))
def test_near_tied_areas_rank_the_same_in_any_input_order(given):
    # Four boxes of one volume (10 × 10 × 10, shifted in x) and the rectangle x ∈ [0, 10],
    # y ∈ [0, 10] at z = 5 (area 100). Box /w starts at x = 0 (area 100), /x at
    # 10·0.6e-6 (area 100(1 − 0.6e-6)), /y at 10·1.2e-6 (100(1 − 1.2e-6)), /z at 5 (50).
    # Largest first, groups anchored on their largest member: {/w, /x} by path, {/y}, {/z}.
    shifts = {"/y": 10 * 1.2e-6, "/z": 5.0, "/x": 10 * 0.6e-6, "/w": 0.0}
    probes = ProbeSet(tuple(box((s, 0, 0), (10 + s, 10, 10), path=p) for p, s in shifts.items()))
    p, t = rect(0, 10, 0, 10, 5)
    ranking = rank_probes(surface(p, t), probes, list(given))
    assert [probes.volumes[i].path for i in ranking.order] == ["/w", "/x", "/y", "/z"]
    assert ranking.areas[3] == pytest.approx(100, abs=1e-9)  # /w holds it wholly
    assert ranking.areas[1] == pytest.approx(50, abs=1e-9)


def test_forward_plus_order_near_ties_are_transitive():
    # |diag|² of 10 × 10 × 10 is 300; x sizes 10(1 + ε) give 300 + 200ε: ε = 0, 0.9e-6,
    # 1.8e-6 → relative steps 0.6e-6: /c ~ /b, /b ~ /a, not /c ~ /a. Groups {/c, /b}, {/a}.
    vols = (box((0, 0, 0), (10 * (1 + 1.8e-6), 10, 10), path="/a"),
            box((0, 0, 0), (10 * (1 + 0.9e-6), 10, 10), path="/b"),
            box((0, 0, 0), (10, 10, 10), path="/c"))
    for given in itertools.permutations(range(3)):
        shuffled = tuple(vols[i] for i in given)
        order = FPLUS.probes(ProbeSet(shuffled)).order
        assert [shuffled[i].path for i in order] == ["/b", "/c", "/a"]


# ---------------------------------------------------------------- area shortcuts


def test_area_ranking_skips_clipping_only_for_boxes_holding_the_bounds_or_missing_them():
    # The rectangle [1, 3]² at z = 5 (area 4). Boxes of equal volume 1000:
    #   /in  [0, 10]³ holds its bounds wholly   → total area 4 (no clipping)
    #   /mid [2, 12] × [0, 10]² holds x ∈ [2, 3] → 1·2 = 2 (clipped)
    # So /in first although its path sorts later.
    probes = ProbeSet((box((2, 0, 0), (12, 10, 10), path="/a_mid"),
                       box((0, 0, 0), (10, 10, 10), path="/z_in")))
    p, t = rect(1, 3, 1, 3, 5)
    ranking = rank_probes(surface(p, t), probes, [0, 1])
    assert ranking.order == (1, 0)
    assert ranking.areas == {1: pytest.approx(4, abs=1e-12), 0: pytest.approx(2, abs=1e-12)}


def test_containment_whole_none_part():
    from usdprobe.core.area import NONE, PART, WHOLE, containment

    v = box((0, 0, 0), (10, 10, 10))
    assert containment(v, np.array([0, 0, 0.0]), np.array([10, 10, 10.0])) == WHOLE  # closed
    assert containment(v, np.array([1, 1, 1.0]), np.array([2, 2, 2.0])) == WHOLE
    assert containment(v, np.array([11, 1, 1.0]), np.array([12, 2, 2.0])) == NONE
    assert containment(v, np.array([9, 1, 1.0]), np.array([12, 2, 2.0])) == PART
    assert containment(v, np.array([np.nan, 1, 1]), np.array([2, 2, 2.0])) == PART


def test_containments_of_a_mesh_s_candidates_at_once():
    # One pass over a mesh's tied candidates: aligned boxes as one by one, an oriented box
    # always PART (its area is clipped in its own frame).
    from usdprobe.core.area import NONE, PART, WHOLE, containments
    from usdprobe.core.volumes import probe_volume

    turned = np.eye(4)
    turned[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]  # 90° about z, around the origin
    oriented, _ = probe_volume("/turned", turned, np.array([40.0, 40, 40]), (0, 0, 0), 1, 1.0,
                               rotation="honor")
    assert oriented is not None and not oriented.aligned
    boxes = [box((0, 0, 0), (10, 10, 10)), box((3, 0, 0), (10, 10, 10)),
             box((5, 5, 5), (6, 6, 6)), box((11, 11, 11), (12, 12, 12)), oriented]
    lo, hi = np.array([1, 1, 1.0]), np.array([4, 4, 4.0])
    assert containments(boxes, lo, hi) == [WHOLE, PART, NONE, NONE, PART]
    assert containments(boxes, np.array([np.nan, 1, 1]), hi) == [PART] * 5
    assert containments([], lo, hi) == []
