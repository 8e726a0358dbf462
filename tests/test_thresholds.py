"""Unity's thresholds, each pinned by a hand-derived case just either side of it, so that a
change of 0.01, 0.99, 1e-4 (dominance) or RP012's 1e-4 tolerance fails here, not only in the
outside conformance set.

The box is [0, 10]³ with blend distance 1; a point at x = d (y = z = 5) has a = d (SPEC §4).
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, UsdGeom, Vt

from tests.scenes import add_mesh, add_probe, new_stage
from usdprobe.core.rules import get_rule
from usdprobe.core.volumes import probe_volume
from usdprobe.validation.facts import CheckOptions
from usdprobe.validation.files import validate_stage


def _box(path="/P", lo=(0, 0, 0), hi=(10, 10, 10), importance=1, blend=1.0):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = np.eye(4)
    m[3, :3] = (lo + hi) / 2
    volume, _ = probe_volume(path, m, hi - lo, np.zeros(3), importance, blend, "ignore")
    return volume


def _at(*xs):
    return np.array([[x, 5.0, 5.0] for x in xs])


@pytest.mark.parametrize("rule", ["urp", "urp-forward-plus"])
def test_sample_threshold_keeps_0_015_and_drops_0_005(rule):
    w, sky = get_rule(rule).weigh(_at(0.015, 0.005), [_box()])
    if rule == "urp":  # URP: a probe is sampled only when its weight > 0.01
        np.testing.assert_allclose(w[:, 0], [0.015, 0.0])
    else:  # Forward+ takes min(a, 1 - T) of every probe it walks
        np.testing.assert_allclose(w[:, 0], [0.015, 0.005])
    np.testing.assert_allclose(sky, [0.985, 0.995])


@pytest.mark.parametrize("rule", ["urp", "urp-forward-plus"])
def test_sky_threshold_gives_0_015_below_0_99_and_0_above(rule):
    w, sky = get_rule(rule).weigh(_at(0.985, 0.995), [_box()])
    np.testing.assert_allclose(w[:, 0], [0.985, 0.995])
    np.testing.assert_allclose(sky, [0.015, 0.0], atol=1e-12)


def test_forward_plus_stops_walking_once_t_reaches_0_99():
    # Probe A gives a = 0.995 at x = 0.995 (T = 0.995 ≥ 0.99): B, full there, gets nothing;
    # at x = 0.985 T = 0.985 < 0.99, so B fills the rest, 0.015.
    a, b = _box("/A"), _box("/B", lo=(-10, 0, 0), hi=(20, 10, 10), blend=0.0)
    w, sky = get_rule("urp-forward-plus").weigh(_at(0.995, 0.985), [a, b])
    np.testing.assert_allclose(w, [[0.995, 0.0], [0.985, 0.015]], atol=1e-12)
    np.testing.assert_allclose(sky, [0.0, 0.0], atol=1e-12)


def test_dominance_needs_a_diagonal_difference_above_1e_4():
    # Equal importance; the second box's |diagonal|² is larger by 0.5e-4 (no dominance: the
    # two add up and are normalised) or by 2e-4 (probe 0 dominates: probe 1 gets 1 − a0).
    a = _box("/A")
    g = a.diagonal_squared
    for extra, dominated in ((0.5e-4, False), (2e-4, True)):
        side = np.sqrt((g + extra) / 3)
        b = _box("/B", lo=(5 - side / 2,) * 3, hi=(5 + side / 2,) * 3)
        assert abs(b.diagonal_squared - g - extra) < 1e-9
        w, _ = get_rule("urp").weigh(_at(5.0), [a, b])  # both a = 1 at the centre
        np.testing.assert_allclose(w[0], [1.0, 0.0] if dominated else [0.5, 0.5])


def _bound_stage(tmp_path, total_extra: float):
    """A mesh whose hand-written binding sums to 1 + total_extra at its first point."""
    stage = new_stage(tmp_path / "bound.usda")
    add_probe(stage, "/P", (-5, -5, -5), (5, 5, 5))
    mesh = add_mesh(stage, "/M", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [3], [0, 1, 2])
    prim = mesh.GetPrim()
    prim.ApplyAPI("ReflectionProbeBindingAPI")
    prim.CreateRelationship("reflectionProbe:probes").SetTargets([Sdf.Path("/P")])
    api = UsdGeom.PrimvarsAPI(prim)
    weights = api.CreatePrimvar("reflectionProbe:weights", Sdf.ValueTypeNames.FloatArray,
                                UsdGeom.Tokens.vertex, 1)
    weights.Set(Vt.FloatArray([0.5, 0.5, 0.5]))
    sky = api.CreatePrimvar("reflectionProbe:skyWeight", Sdf.ValueTypeNames.FloatArray,
                            UsdGeom.Tokens.vertex)
    sky.Set(Vt.FloatArray([0.5 + total_extra, 0.5, 0.5]))
    prim.CreateAttribute("reflectionProbe:rule", Sdf.ValueTypeNames.Token, False).Set("urp")
    return stage


@pytest.mark.parametrize(("extra", "reported"), [(5e-5, False), (2e-4, True)])
def test_rp012_sum_tolerance_is_1e_4(tmp_path, extra, reported):
    findings, _ = validate_stage(_bound_stage(tmp_path, extra), "bound.usda", CheckOptions())
    assert any(f.code == "RP012" and "sum to" in f.message for f in findings) == reported
