"""The SPEC §9 engine rules on hand-derived numbers (no USD): research/engines.md's worked
examples H1, H2, G1, G2, E1, E2, V1, V2, and per rule a point on a face, in the blend band,
outside; spheres; per-face blends; rotated and scaled probes; boxOffset; ties by path.

Every expected value is derived by hand from SPEC §9 (the derivation is in the comment).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from engine_probes import bake_points, by_path, probe

from usdprobe.core.rules import RULES as ALL_RULES
from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet

EXACT = dict(rtol=0, atol=1e-12)
RULES = sorted(r.name for r in ALL_RULES.values() if r.honours_rotation)  # SPEC §9


def weights_at(rule, point, volumes, max_probes=None):
    w, sky = by_path(rule, [point], volumes, max_probes)
    return {k: float(v[0]) for k, v in w.items()}, float(sky[0])


# ------------------------------------------------------------ engines.md worked examples


def test_h1_hdrp_smaller_volume_first():
    a = probe("/A", (0, 0, 0), (10, 10, 10), 2)
    b = probe("/B", (3, 0, 0), (4, 4, 4), 1)
    paths, w, sky = bake_points("hdrp", [(4.25, 0, 0)], [a, b])
    assert paths == ["/B", "/A"]  # volume 64 before 1000
    np.testing.assert_allclose(w, [[0.84375, 0.15625]], **EXACT)
    np.testing.assert_allclose(sky, [0.0], **EXACT)


def test_h1_hdrp_importance_first():
    a = probe("/A", (0, 0, 0), (10, 10, 10), 2, importance=2)
    b = probe("/B", (3, 0, 0), (4, 4, 4), 1)
    paths, w, sky = bake_points("hdrp", [(4.25, 0, 0)], [a, b])
    assert paths == ["/A", "/B"]
    np.testing.assert_allclose(w, [[0.31640625, 0.68359375]], **EXACT)
    np.testing.assert_allclose(sky, [0.0], **EXACT)


def test_h2_hdrp_sphere_weight_and_per_face_blend():
    s = probe("/S", bd=1, shape="sphere", radius=3, weight=0.8)
    b = probe("/B", (3, 0, 0), (4, 4, 4), 1, importance=2, blend_negative=(2, 1, 1))
    w, sky = by_path("hdrp", [(2.4, 0, 0), (0, 2.6, 0)], [s, b])
    np.testing.assert_allclose(w["/B"], [0.784, 0.0], **EXACT)
    np.testing.assert_allclose(w["/S"], [0.216, 0.2816], **EXACT)
    np.testing.assert_allclose(sky, [0.0, 0.7184], **EXACT)


def test_g1_g2_godot_running_max():
    a = probe("/A", (0, 0, 0), (10, 10, 10), 1)
    b = probe("/B", (3, 0, 0), (4, 4, 4), 1)
    paths, w, sky = bake_points("godot", [(4.25, 0, 0), (1.5, 0.5, 0.5)], [a, b])
    assert paths == ["/B", "/A"]  # |e| 3.46 before 8.66
    # G1: b_B = b_A = 0.75² = 0.5625 → w_A = 0, the sky shows through; G2: b_B = 0.5², b_A = 1.
    np.testing.assert_allclose(w, [[0.5625, 0.0], [0.25, 0.75]], **EXACT)
    np.testing.assert_allclose(sky, [0.4375, 0.0], **EXACT)


def test_e1_e2_eevee_expected_pick():
    s = probe("/S", shape="sphere", radius=2, falloff=0.2)  # ellipsoid, k = 5, volume 8
    c = probe("/C", size=(10, 10, 10), falloff=0.5)  # cuboid, k = 2, volume 125
    paths, w, sky = bake_points("eevee", [(1.8, 0, 0), (3.2, 3.2, 0)], [s, c])
    assert paths == ["/S", "/C"]
    np.testing.assert_allclose(w, [[0.5, 0.5], [0.0, 0.72]], **EXACT)
    np.testing.assert_allclose(sky, [0.0, 0.28], **EXACT)


def test_v1_v2_bevy_sum_and_normalisation():
    a = probe("/A", size=(10, 10, 10), falloff=0.2)
    b = probe("/B", (3, 0, 0), (4, 4, 4), falloff=0.25)
    paths, w, sky = bake_points("bevy", [(4.25, 0, 0), (4.6, 0, 0)], [a, b])
    assert paths == ["/A", "/B"]  # by path
    # V1: 0.375 + 0.75 = 1.125 ≥ 0.9999 → ÷ T; V2: 0.2 + 0.4 = 0.6 → sky 0.4.
    np.testing.assert_allclose(w, [[0.375 / 1.125, 0.75 / 1.125], [0.2, 0.4]], **EXACT)
    np.testing.assert_allclose(sky, [0.0, 0.4], **EXACT)


# ------------------------------------------------------------ one box, size 10, blend 1


# (rule, point, weight): box centred at 0, half-extent 5, blendDistance 1.
ONE_BOX = [
    # hdrp: α = min face distance / 1; w = α²(3 − 2α)
    ("hdrp", (0, 0, 0), 1.0), ("hdrp", (4.5, 0, 0), 0.5), ("hdrp", (5, 0, 0), 0.0),
    ("hdrp", (6, 0, 0), 0.0), ("hdrp", (4.8, 0, 0), 0.2 ** 2 * 2.6),
    # godot: a = (|l| − e + d)/d, b = (∏ sat(1 − a))²; corner (0.5³)²
    ("godot", (0, 0, 0), 1.0), ("godot", (4.5, 0, 0), 0.25), ("godot", (5, 0, 0), 0.0),
    ("godot", (6, 0, 0), 0.0), ("godot", (4.5, 4.5, 4.5), 0.015625),
    # eevee: f = min(1, 1/5) = 0.2, k = 5, s = sat(5 − 5·g)
    ("eevee", (0, 0, 0), 1.0), ("eevee", (4.5, 0, 0), 0.5), ("eevee", (5, 0, 0), 0.0),
    ("eevee", (6, 0, 0), 0.0), ("eevee", (4.5, 4.5, 4.5), 0.5),
    # bevy: f = 1/10, w = sat((1 − 2|v|)/0.2)
    ("bevy", (0, 0, 0), 1.0), ("bevy", (4.5, 0, 0), 0.5), ("bevy", (5, 0, 0), 0.0),
    ("bevy", (6, 0, 0), 0.0), ("bevy", (4.5, 4.5, 4.5), 0.5),
]


@pytest.mark.parametrize("rule,point,expected", ONE_BOX)
def test_one_box_inside_band_face_outside(rule, point, expected):
    w, sky = weights_at(rule, point, [probe("/P")])
    assert w["/P"] == pytest.approx(expected, abs=1e-12)
    assert sky == pytest.approx(1.0 - expected, abs=1e-12)


@pytest.mark.parametrize("rule", RULES)
def test_a_probe_that_weighs_nothing_is_not_bound(rule):
    paths, w, sky = bake_points(rule, [(6, 0, 0), (7, 1, 0)], [probe("/P")])
    assert paths == [] and w.shape == (2, 0)
    np.testing.assert_array_equal(sky, [1.0, 1.0])


def test_godot_blend_zero_is_a_hard_edge_faces_included():
    w, _ = by_path("godot", [(5, 0, 0), (5.001, 0, 0), (0, 0, 0)], [probe("/P", bd=0)])
    np.testing.assert_array_equal(w["/P"], [1.0, 0.0, 1.0])


# ------------------------------------------------------------ spheres


@pytest.mark.parametrize("rule,point,expected", [
    ("hdrp", (2.5, 0, 0), 0.5),  # L − (r − b) = 0.5 → α = 0.5 → smoothstep 0.5
    ("hdrp", (0, 0, 3), 0.0),  # on the sphere
    ("hdrp", (2.5, 2.5, 0), 0.0),  # inside the bounding box, outside the sphere
    ("eevee", (2.5, 0, 0), 0.5),  # h = 3, f = 1/3, k = 3: 3 − 3·(2.5/3)
    ("eevee", (2.5, 2.5, 0), 0.0),  # |u| = 1.18 > 1
    ("godot", (2.5, 0, 0), 0.25),  # bounding box 6: a = 0.5 → 0.5²
    ("godot", (2.5, 2.5, 0), 0.0625),  # (0.5 · 0.5)²
    ("bevy", (2.5, 0, 0), 0.5),  # box 6, f = 1/6: (1 − 5/6)/(1/3)
    ("urp", (2.5, 0, 0), 0.5),  # box 6: distance 0.5 / blend 1
])
def test_sphere_probe(rule, point, expected):
    w, sky = weights_at(rule, point, [probe("/S", bd=1, shape="sphere", radius=3)])
    assert w["/S"] == pytest.approx(expected, abs=1e-12)


def test_eevee_ellipsoid_follows_scale():
    # radius 2, scale (2, 1, 1): h = (4, 2, 2), falloff 0.5 → k = 2; g = 0.75 → 0.5
    s = probe("/S", shape="sphere", radius=2, falloff=0.5, scale=(2, 1, 1))
    w, _ = by_path("eevee", [(3, 0, 0), (0, 1.5, 0), (0, 0, 2.1)], [s])
    np.testing.assert_allclose(w["/S"], [0.5, 0.5, 0.0], **EXACT)


def test_hdrp_sphere_before_box_of_equal_volume():
    # sphere r = 5 has HDRP volume (2r)³ = 1000 = the 10³ box's
    box = probe("/A", size=(10, 10, 10))
    sphere = probe("/B", shape="sphere", radius=5)
    paths, _, _ = bake_points("hdrp", [(0, 0, 0), (4.9, 0, 0)], [box, sphere])
    assert paths == ["/B", "/A"]


# ------------------------------------------------------------ per-face blends


def test_hdrp_per_face_blends():
    p = probe("/P", blend_positive=(2, 1, 1), blend_negative=(1, 1, 0.5))
    # +X: 1/2 → 0.5; −X: 1/1 → 1; −Z at 4.75: 0.25/0.5 → 0.5; +Z 0.25/1 → α 0.25
    w, _ = by_path("hdrp", [(4, 0, 0), (-4, 0, 0), (0, 0, -4.75), (0, 0, 4.75)], [p])
    np.testing.assert_allclose(w["/P"], [0.5, 1.0, 0.5, 0.25 ** 2 * 2.5], **EXACT)


@pytest.mark.parametrize("rule", ["godot", "eevee", "bevy"])
def test_per_face_blends_and_weight_are_ignored_elsewhere(rule):
    plain = probe("/P")
    extra = probe("/P", blend_positive=(3, 3, 3), blend_negative=(0, 0, 0), weight=0.2)
    points = [(4.5, 0, 0), (-4.7, 1, 0), (0, 0, 0)]
    np.testing.assert_array_equal(by_path(rule, points, [plain])[0]["/P"],
                                  by_path(rule, points, [extra])[0]["/P"])


def test_hdrp_weight_multiplies():
    w, sky = weights_at("hdrp", (0, 0, 0), [probe("/P", weight=0.8)])
    assert w["/P"] == pytest.approx(0.8) and sky == pytest.approx(0.2)


# ------------------------------------------------------------ rotation and scale


@pytest.mark.parametrize("rule,expected", [
    # box (10, 2, 2) rotated 90° about Z: local x runs along world y.
    ("hdrp", 0.5),  # local x: 0.5 from the face → α 0.5
    ("godot", 0.25),  # local x: a = 0.5 → 0.5²; local y a = 0 → 1
    ("eevee", 0.5),  # falloff 0.2, h = (5, 1, 1): 5 − 5·0.9
    ("bevy", 0.5),  # f_x = 1/10: (1 − 0.9)/0.2; f_y = 1/2: 1
])
def test_rotated_probe(rule, expected):
    p = probe("/P", size=(10, 2, 2), rotate_z=90, falloff=0.2 if rule == "eevee" else None)
    w, _ = by_path(rule, [(0, 4.5, 0), (4.5, 0, 0)], [p])
    np.testing.assert_allclose(w["/P"], [expected, 0.0], atol=1e-12)


@pytest.mark.parametrize("rule,points,expected", [
    ("hdrp", [(4.5, 0, 0), (6, 0, 0)], [0.5, 0.0]),  # scale ignored: still half-extent 5
    ("godot", [(9, 0, 0), (11, 0, 0)], [0.25, 0.0]),  # world half 10, blend 1 → 2 world
    ("eevee", [(9.5, 0, 0), (0, 0, 9)], [0.5, 1.0]),  # h = 10, f = 1/10, k = 10: 10 − 10·g
    ("bevy", [(9.5, 0, 0), (11, 0, 0)], [0.5, 0.0]),  # S = 20, ramp blendDistance = 1 world
])
def test_scaled_probe(rule, points, expected):
    w, _ = by_path(rule, points, [probe("/P", scale=(2, 2, 2))])
    np.testing.assert_allclose(w["/P"], expected, atol=1e-12)


# ------------------------------------------------------------ boxOffset


def test_box_offset_moves_hdrp_and_godot_boxes():
    # hdrp: c = t + offset along the unit axes (scale ignored); godot: c = offset·M (scaled)
    hdrp = probe("/P", offset=(1, 0, 0), scale=(2, 1, 1))
    assert weights_at("hdrp", (5.5, 0, 0), [hdrp])[0]["/P"] == pytest.approx(0.5)
    godot = probe("/P", offset=(1, 0, 0), scale=(2, 1, 1))
    assert weights_at("godot", (11, 0, 0), [godot])[0]["/P"] == pytest.approx(0.25)


@pytest.mark.parametrize("rule", ["eevee", "bevy"])
def test_box_offset_ignored_and_reported(rule):
    moved = probe("/P", offset=(3, 0, 0))
    assert weights_at(rule, (4.5, 0, 0), [moved])[0]["/P"] == pytest.approx(0.5)
    issues = get_rule(rule).probes(ProbeSet((moved,))).issues
    assert [(i.path, i.excluded) for i in issues] == [("/P", False)]
    assert "boxOffset (3, 0, 0) is ignored" in issues[0].reason


@pytest.mark.parametrize("rule", ["godot", "bevy"])
def test_sphere_under_box_only_rule_is_reported(rule):
    issues = get_rule(rule).probes(ProbeSet((probe("/S", shape="sphere", radius=2),))).issues
    assert any("bounding box" in i.reason and not i.excluded for i in issues)


@pytest.mark.parametrize("rule", RULES)
def test_sheared_probe_takes_no_part(rule):
    m = np.eye(4)
    m[1, 0] = 0.5  # y row leans into x: not a rotation
    sheared = probe("/P", m=m)
    assert bake_points(rule, [(0, 0, 0)], [sheared])[0] == []
    issues = get_rule(rule).probes(ProbeSet((sheared,))).issues
    assert any(i.excluded and "sheared" in i.reason for i in issues)


def test_godot_skips_probes_without_intensity():
    assert bake_points("godot", [(0, 0, 0)], [probe("/P", intensity=0.0)])[0] == []


# ------------------------------------------------------------ order, ties, limits


@pytest.mark.parametrize("rule", RULES)
def test_ties_are_broken_by_path(rule):
    a, b = probe("/A"), probe("/B")
    paths, w, sky = bake_points(rule, [(4.5, 0, 0), (4.5, 0.2, 0)], [b, a])
    assert paths[0] == "/A"


def test_eevee_breaks_volume_ties_by_centre_before_path():
    left = probe("/Z", centre=(0, 0, 0))
    right = probe("/A", centre=(1, 0, 0))
    paths, _, _ = bake_points("eevee", [(4.5, 0, 0), (-4.5, 0, 0), (5.5, 0, 0)], [right, left])
    assert paths == ["/Z", "/A"]  # x = 0 before x = 1, though "/A" < "/Z"


def test_volumes_compare_exactly_in_float32():
    """SPEC §9 v3: HDRP sorts the bits of float32 8·e₀e₁e₂. A z size larger by 1e-7 relative
    is another float32 (10.000001): the smaller box comes first whatever the paths; larger by
    1e-8 it rounds to the same float32 10: a tie, and the path decides."""
    a = probe("/B", size=(10, 10, 10))
    b = probe("/A", size=(10, 10, 10 * (1 + 1e-7)))
    assert bake_points("hdrp", [(0, 0, 0)], [a, b])[0] == ["/B"]
    same = probe("/A", size=(10, 10, 10 * (1 + 1e-8)))
    assert bake_points("hdrp", [(0, 0, 0)], [a, same])[0] == ["/A"]


def test_max_probes_keeps_the_first_and_weighs_again():
    a = probe("/A", (0, 0, 0), (10, 10, 10), 2)
    b = probe("/B", (3, 0, 0), (4, 4, 4), 1)
    paths, w, sky = bake_points("hdrp", [(4.25, 0, 0)], [a, b], max_probes=1)
    assert paths == ["/B"]
    np.testing.assert_allclose(w, [[0.84375]], **EXACT)
    np.testing.assert_allclose(sky, [0.15625], **EXACT)


@pytest.mark.parametrize("rule", RULES)
def test_weights_and_sky_sum_to_one_everywhere(rule):
    rng = np.random.default_rng(16)
    volumes = [probe(f"/P{i}", tuple(rng.uniform(-4, 4, 3)), tuple(rng.uniform(1, 8, 3)),
                     float(rng.uniform(0, 2)), int(rng.integers(0, 3)),
                     rotate_z=float(rng.uniform(0, 90)), scale=tuple(rng.uniform(0.5, 2, 3)),
                     shape="sphere" if i % 3 == 0 else "box", radius=float(rng.uniform(1, 4)),
                     blend_positive=tuple(rng.uniform(0, 2, 3)), weight=float(rng.uniform(0, 1)),
                     falloff=None if i % 2 else float(rng.uniform(0.05, 1)))
               for i in range(12)]
    points = rng.uniform(-8, 8, (4000, 3))
    paths, w, sky = bake_points(rule, points, volumes)
    assert len(paths) > 3
    assert np.all(w >= 0) and np.all(w <= 1 + 1e-12) and np.all(sky >= -1e-12)
    np.testing.assert_allclose(w.sum(axis=1) + sky, 1.0, atol=1e-12)
    # the binding holds exactly the probes with a non-zero weight somewhere
    assert np.all(w.max(axis=0) > 0)


def test_tolerant_order_is_transitive_and_ignores_input_order():
    from usdprobe.core.order import KeyOrder

    order2 = KeyOrder(("x", "y"), (False, False), (True, True), "x and y")

    # Relative steps of 0.6e-6: 0 ~ 1, 1 ~ 2, but not 0 ~ 2. Groups anchor on their first
    # (smallest) member: {c, b} (by path), then {a}; the second key breaks no tie here.
    keys = {"/a": (1 + 1.2e-6, 0.0), "/b": (1 + 0.6e-6, 5.0), "/c": (1.0, 9.0)}
    names = sorted(keys)
    for given in itertools.permutations(range(3)):
        order = order2.sort(list(given), lambda i: keys[names[i]], lambda i: names[i])
        assert [names[i] for i in order] == ["/b", "/c", "/a"]
    # A later key orders within a group; a clear first key beats it.
    keys2 = {"/p": (2.0, 1.0), "/q": (2.0 * (1 + 0.5e-6), 0.0), "/r": (1.0, 7.0)}
    names2 = sorted(keys2)
    order = order2.sort([0, 1, 2], lambda i: keys2[names2[i]], lambda i: names2[i])
    assert [names2[i] for i in order] == ["/r", "/q", "/p"]


def test_engine_order_near_ties_are_exact_whatever_the_stage_order():
    # Godot orders by float32 |size/2| compared exactly (SPEC §9 v3): x sizes 10(1 + ε),
    # ε = 0, 1.8e-6, 3.6e-6, are three float32 keys, smallest first, in whatever order the
    # stage lists the probes (v2's relative 1e-6 grouped /c with /b).
    from usdprobe.core.selection import ProbeSet

    vols = (probe("/a", size=(10 * (1 + 3.6e-6), 10, 10)),
            probe("/b", size=(10 * (1 + 1.8e-6), 10, 10)),
            probe("/c", size=(10, 10, 10)))
    for given in itertools.permutations(range(3)):
        shuffled = ProbeSet(tuple(vols[i] for i in given))
        ordered = get_rule("godot").probes(shuffled).order
        assert [shuffled.volumes[i].path for i in ordered] == ["/c", "/b", "/a"]
