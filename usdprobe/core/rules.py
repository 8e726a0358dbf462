"""The registry of engine rules: which probes a prim binds and the weights per point.

A rule has two halves so that every output (vertex, texture, instances) shares them:
``select`` decides the probes of a prim once, from its surface; ``weigh`` turns points and
the selected volumes (in slot order) into effective weights (n, k) and a sky weight (n,).
Add a rule by adding a `Rule` to `RULES`; the bake looks rules up by name only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from .engines import bevy, eevee, godot, hdrp
from .selection import ProbeSet, rank_probes
from .surface import Surface
from .volumes import ProbeVolume, VolumeIssue
from .weights import probe_weight

# URP GlobalIllumination.hlsl: a probe is sampled only above 0.01, the sky only below 0.99.
SAMPLE_THRESHOLD = 0.01
SKY_THRESHOLD = 0.99
# URP GlobalIllumination.hlsl: dominance on equal importance needs |Δ diag²| > 1e-4.
DOMINANCE_EPSILON = 1e-4

Selector = Callable[[Surface, ProbeSet, "int | None"], tuple[int, ...]]
Weigher = Callable[[np.ndarray, Sequence[ProbeVolume]], tuple[np.ndarray, np.ndarray]]
ProbeIssues = Callable[[ProbeSet], list[VolumeIssue]]


@dataclass(frozen=True, slots=True)
class Rule:
    """A named engine rule; ``description`` is what users read in ``--help``."""

    name: str
    description: str
    select: Selector
    weigh: Weigher
    # The rule's own reports on the stage's probes (left out, or read otherwise than authored).
    probe_issues: ProbeIssues | None = None


def _dominance(p0: ProbeVolume, p1: ProbeVolume) -> tuple[bool, bool]:
    """(probe 0 dominates, probe 1 dominates) as the URP shader decides it."""
    dv = p0.diagonal_squared - p1.diagonal_squared
    if p0.importance != p1.importance:
        return p0.importance > p1.importance, p1.importance > p0.importance
    return dv < -DOMINANCE_EPSILON, dv > DOMINANCE_EPSILON


def urp_weights(points: np.ndarray, volumes: Sequence[ProbeVolume]) -> tuple[np.ndarray, np.ndarray]:
    """Effective URP Forward/Deferred weights for at most two probes (SPEC §4 ``urp``)."""
    n = len(points)
    if not volumes:
        return np.zeros((n, 0)), np.ones(n)
    if len(volumes) == 1:
        a0 = probe_weight(points, volumes[0])
        w = np.where(a0 > SAMPLE_THRESHOLD, a0, 0.0)
        sky = np.where(a0 < SKY_THRESHOLD, 1.0 - a0, 0.0)
        return w[:, None], sky
    if len(volumes) != 2:
        raise ValueError(f"urp blends at most two probes, got {len(volumes)}")
    a0 = probe_weight(points, volumes[0])
    a1 = probe_weight(points, volumes[1])
    dom0, dom1 = _dominance(volumes[0], volumes[1])
    w0 = np.minimum(a0, 1.0 - a1) if dom1 else a0
    w1 = np.minimum(a1, 1.0 - a0) if dom0 else a1
    total = w0 + w1
    # The sky uses T before normalisation, and a skipped (≤ 0.01) probe still counts in T.
    w = np.empty((len(total), 2))
    w[:, 0], w[:, 1] = w0, w1
    if total.max(initial=0.0) > 1.0:  # only a tie can exceed 1 (a dominant probe caps T at 1)
        w /= np.maximum(total, 1.0)[:, None]
    w[w <= SAMPLE_THRESHOLD] = 0.0
    sky = np.where(total < SKY_THRESHOLD, 1.0 - total, 0.0)
    return w, sky


def urp_select(surface: Surface, probes: ProbeSet, max_probes: int | None) -> tuple[int, ...]:
    """The two best probes overlapping the prim's bounds, by URP's CPU ranking."""
    slots = 2 if max_probes is None else min(2, max_probes)
    candidates = probes.overlapping(surface.lo, surface.hi)
    if len(candidates) <= 1:
        return tuple(candidates[:slots])
    return rank_probes(surface, probes, candidates).order[:slots]


def forward_plus_weights(points: np.ndarray,
                         volumes: Sequence[ProbeVolume]) -> tuple[np.ndarray, np.ndarray]:
    """URP Forward+ front-to-back fill: w = min(a, 1 − T) while T < 0.99 (SPEC §4)."""
    n = len(points)
    total = np.zeros(n)
    w = np.zeros((n, len(volumes)))
    for slot, volume in enumerate(volumes):
        open_ = total < SKY_THRESHOLD  # URP stops the cluster loop once T ≥ 0.99
        if not open_.any():
            break
        a = probe_weight(points, volume)
        w[:, slot] = np.where(open_, np.minimum(a, 1.0 - total), 0.0)
        total += w[:, slot]
    sky = np.where(total < SKY_THRESHOLD, 1.0 - total, 0.0)
    return w, sky


def forward_plus_select(surface: Surface, probes: ProbeSet,
                        max_probes: int | None) -> tuple[int, ...]:
    """Candidates in the stage's Forward+ order that weigh > 0 at some point of the prim.

    ``max_probes`` keeps only the first N candidates (SPEC §4) before the walk.
    """
    rank = probes.forward_plus_rank
    candidates = sorted(probes.overlapping(surface.lo, surface.hi), key=rank.__getitem__)
    candidates = candidates[:max_probes]
    w, _ = forward_plus_weights(surface.points, [probes.volumes[i] for i in candidates])
    used = w.max(axis=0, initial=0.0) > 0 if len(w) else np.zeros(len(candidates), bool)
    return tuple(i for i, keep in zip(candidates, used, strict=True) if keep)


def sphere_as_box_issues(probes: ProbeSet) -> list[VolumeIssue]:
    """SPEC §9 RP016 for the urp rules: a sphere probe bakes as its bounding box."""
    return [VolumeIssue(v.path, f"sphere probe under a urp rule (box only): baked as its "
                                f"bounding box ({2 * v.fields.radius:g} on each side)", False)
            for v in probes.volumes if v.fields is not None and v.fields.sphere]


RULES: dict[str, Rule] = {
    "urp": Rule(
        "urp",
        "Unity URP Forward/Deferred: the two best probes per prim (importance, volume, "
        "area inside), blended by the shader's dominance rule.",
        urp_select,
        urp_weights,
        sphere_as_box_issues,
    ),
    "urp-forward-plus": Rule(
        "urp-forward-plus",
        "Unity URP Forward+: every overlapping probe, front to back in the stage's "
        "importance/size order, until the weights reach 0.99.",
        forward_plus_select,
        forward_plus_weights,
        sphere_as_box_issues,
    ),
}

# SPEC §9: engine rules that honour rotation (no --rotation/--scale) and read the §9 properties.
ENGINE_RULES = {
    hdrp.NAME: ("Unity HDRP: oriented box or sphere probes (scale ignored), smoothstep blend "
                "with per-face distances and weight, importance then volume order, front to "
                "back until the weights reach 1."),
    godot.NAME: ("Godot 4.5+ Forward+: oriented scaled boxes, squared per-axis blend, smallest "
                 "first, each probe adds what exceeds the running maximum."),
    eevee.NAME: ("Blender EEVEE Next 4.2+: cuboid or ellipsoid on the object matrix, linear "
                 "falloff, smallest first, the expectation of EEVEE's stochastic single pick."),
    bevy.NAME: ("Bevy 0.19+: oriented scaled boxes with per-axis falloff, summed; the "
                "environment takes the rest, or the sum is normalised once it reaches 1."),
}
ENGINE_RULE_OBJECTS = {m.RULE.name: m.RULE for m in (hdrp, godot, eevee, bevy)}
for _engine in ENGINE_RULE_OBJECTS.values():
    RULES[_engine.name] = Rule(_engine.name, ENGINE_RULES[_engine.name], _engine.select,
                               _engine.weigh, _engine.probe_issues)


def reach_bounds(volume: ProbeVolume) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of everything a probe can weigh under any rule (for dirty sets)."""
    lo, hi = volume.world_lo, volume.world_hi
    for module in (hdrp, godot, eevee, bevy):
        record = module.RULE.records([volume])[0] if volume.fields is not None else None
        if record is not None:
            lo, hi = np.minimum(lo, record.world_lo), np.maximum(hi, record.world_hi)
    return lo, hi


def get_rule(name: str) -> Rule:
    """The rule called ``name``; an unknown name names the available ones."""
    try:
        return RULES[name]
    except KeyError:
        raise UsageError(f"unknown rule {name!r}; available: {', '.join(RULES)}") from None
