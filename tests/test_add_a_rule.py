"""A rule added from this file alone bakes, validates, inspects, previews and re-bakes
incrementally: the walk-through of ``docs/guides/add-a-rule.md`` (keep the two in step).

The rule, ``box-sum``, weighs every probe whose box reaches a point by URP's box weight a
(SPEC §4) and normalises the sum once it passes 1: wᵢ = aᵢ / max(1, Σa), sky = 1 − Σw.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import pytest
from pxr import Gf, Usd
from scenes import add_mesh, add_probe, new_stage

from usdprobe.cli.app import main
from usdprobe.core.box_rules import BoxOrder
from usdprobe.core.choice import Selection
from usdprobe.core.order import KeyOrder
from usdprobe.core.rules import Rule, register, unregister
from usdprobe.core.selection import ProbeSet
from usdprobe.core.surface import Surface
from usdprobe.core.volumes import ProbeVolume
from usdprobe.core.weights import probe_weight
from usdprobe.source.binding_reader import read_binding

# --- the rule: one kernel, one selection, its order, one Rule ---------------------------


def box_sum_weights(points: np.ndarray, volumes: Sequence[ProbeVolume]) -> tuple[np.ndarray, np.ndarray]:
    """wᵢ = aᵢ / max(1, Σa) and sky = 1 − Σw, per point (n, k) and (n,)."""
    a = np.zeros((len(points), len(volumes)))
    for slot, volume in enumerate(volumes):
        a[:, slot] = probe_weight(points, volume)
    w = a / np.maximum(a.sum(axis=1), 1.0)[:, None]
    return w, 1.0 - w.sum(axis=1)


# Probes ordered by importance (higher first), then volume (URP's relative tie), then path.
BOX_SUM_ORDER = BoxOrder("box-sum", KeyOrder(("importance", "volume"), (True, False), (False, True),
                                             "importance and volume"),
                         ("importance", "volume"), "box-sum")


def box_sum_select(surface: Surface, probes: ProbeSet, max_probes: int | None) -> Selection:
    """Every probe reaching the prim, in the rule's order, that weighs > 0 at a point."""
    rank = BOX_SUM_ORDER.probes(probes).rank
    candidates = sorted(probes.overlapping(surface.lo, surface.hi), key=rank.__getitem__)[:max_probes]
    w, sky = box_sum_weights(surface.points, [probes.volumes[i] for i in candidates])
    used = w.max(axis=0, initial=0.0) > 0 if len(w) else np.zeros(len(candidates), bool)
    return Selection(tuple(i for i, keep in zip(candidates, used, strict=True) if keep),
                     np.ascontiguousarray(w[:, used]), sky)


BOX_SUM = Rule("box-sum", "a normalised sum of URP box weights (the add-a-rule example)",
               box_sum_select, box_sum_weights, BOX_SUM_ORDER.probes, BOX_SUM_ORDER.order)


@pytest.fixture
def box_sum():
    register(BOX_SUM)
    try:
        yield BOX_SUM
    finally:
        unregister(BOX_SUM.name)


# --- a scene whose weights are worked out by hand ---------------------------------------

# A = [0, 10]³ and B = [5, 15] × [0, 10]², both blend 2, importance 1, volume 1000. On the
# line y = z = 5: a_A = clamp(min(x, 10 − x, 5) / 2) and a_B = clamp(min(x − 5, 15 − x, 5) / 2).
POINTS = [(3, 5, 5), (6, 5, 5), (12, 5, 5), (20, 5, 5)]
# x = 3: a = (1, 0); x = 6: (1, 0.5), Σ 1.5 → (2/3, 1/3); x = 12: (0, 1); x = 20: sky only.
EXPECTED_W = np.array([[1, 0], [2 / 3, 1 / 3], [0, 1], [0, 0]])
EXPECTED_SKY = np.array([0, 0, 0, 1.0])


def _scene(tmp_path, b_lo=(5, 0, 0), b_hi=(15, 10, 10)):
    stage = new_stage(tmp_path / "scene.usda")
    add_probe(stage, "/World/A", (0, 0, 0), (10, 10, 10), blend=2.0)
    add_probe(stage, "/World/B", b_lo, b_hi, blend=2.0)
    add_mesh(stage, "/World/Line", POINTS, [3, 3], [0, 1, 2, 1, 2, 3])
    stage.GetRootLayer().Save()
    return tmp_path / "scene.usda"


def _binding(path, prim="/World/Line"):
    stage = Usd.Stage.Open(str(path))
    stored = read_binding(stage.GetPrimAtPath(prim), Usd.TimeCode.EarliestTime())
    assert stored is not None
    return stored


def test_a_new_rule_bakes_with_the_hand_derived_weights(box_sum, tmp_path):
    scene = _scene(tmp_path)
    out = tmp_path / "out.usda"
    assert main(["bake", str(scene), "-o", str(out), "--rule", "box-sum", "--quiet"]) == 0
    stored = _binding(out)
    assert stored.targets == ("/World/A", "/World/B")  # tie on importance and volume: path
    np.testing.assert_allclose(stored.weights, EXPECTED_W, atol=1e-7)
    np.testing.assert_allclose(stored.sky, EXPECTED_SKY, atol=1e-7)
    assert Usd.Stage.Open(str(out)).GetPrimAtPath("/World/Line").GetAttribute(
        "reflectionProbe:rule").Get() == "box-sum"


def test_a_new_rule_validates_inspects_and_previews(box_sum, tmp_path, capsys):
    scene = _scene(tmp_path)
    out = tmp_path / "out.usda"
    assert main(["bake", str(scene), "-o", str(out), "--rule", "box-sum", "--quiet"]) == 0
    capsys.readouterr()
    # validate reads the recorded rule: A and B tie on its order keys and overlap (RP010); a
    # fresh bake with it gives the stored weights (no RP013).
    assert main(["validate", str(out), "--check-bake", "--json"]) == 0
    codes = {(f["code"], f["path"]) for f in json.loads(capsys.readouterr().out)["findings"]}
    assert ("RP010", "/World/A") in codes and ("RP010", "/World/B") in codes
    assert not any(code in ("RP012", "RP013") for code, _ in codes)
    assert main(["inspect", str(scene), "--prim", "/World/Line", "--rule", "box-sum", "--json"]) == 0
    explained = json.loads(capsys.readouterr().out)
    assert [c["probe"] for c in explained["candidates"] if c["selected"]] == ["/World/A", "/World/B"]
    assert explained["rule"] == "box-sum" and explained["rotation"] == "ignore"
    preview = tmp_path / "preview.usda"
    assert main(["preview", str(scene), "-o", str(preview), "--rule", "box-sum"]) == 0
    shown = Usd.Stage.Open(str(preview))
    colours = shown.GetPrimAtPath("/World/Line").GetAttribute("primvars:displayColor").Get()
    assert len(colours) == len(POINTS)


def test_a_new_rule_rebakes_incrementally_what_a_probe_edit_reaches(box_sum, tmp_path, capsys):
    scene = _scene(tmp_path)
    stage = Usd.Stage.Open(str(scene))
    add_mesh(stage, "/World/Far", [(40, 0, 40), (41, 0, 40), (40, 0, 41)], [3], [0, 1, 2])
    stage.GetRootLayer().Save()
    first = tmp_path / "first.usda"
    assert main(["bake", str(scene), "-o", str(first), "--rule", "box-sum", "--quiet"]) == 0
    # Move B to x ∈ [25, 35]: the line's points are then in A only; the far triangle is in
    # neither box, before or after, and is reused.
    stage = Usd.Stage.Open(str(scene))
    stage.GetPrimAtPath("/World/B").GetAttribute("xformOp:translate").Set(Gf.Vec3d(30, 5, 5))
    stage.GetRootLayer().Save()
    second = tmp_path / "second.usda"
    assert main(["bake", str(scene), "-o", str(second), "--rule", "box-sum", "--incremental",
                 str(first), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["incremental"]["rebaked"] == 1 and report["incremental"]["reused"] == 1
    stored = _binding(second)
    assert stored.targets == ("/World/A",)
    np.testing.assert_allclose(stored.weights[:, 0], [1, 1, 0, 0], atol=1e-7)
    np.testing.assert_allclose(stored.sky, [0, 0, 1, 1], atol=1e-7)
    full = tmp_path / "full.usda"
    assert main(["bake", str(scene), "-o", str(full), "--rule", "box-sum", "--quiet"]) == 0
    assert _binding(full).targets == stored.targets
    np.testing.assert_array_equal(_binding(full).weights, stored.weights)


def test_an_unregistered_rule_is_unknown_again(tmp_path, capsys):
    scene = _scene(tmp_path)
    assert main(["bake", str(scene), "-o", str(tmp_path / "o.usda"), "--rule", "box-sum"]) == 2
    assert "unknown rule 'box-sum'" in capsys.readouterr().err
