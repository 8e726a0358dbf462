"""The registry of engine rules: which probes a prim binds, the weights per point, and why.

A rule has three parts so that every output (vertex, texture, instances) and ``inspect``
share them: ``select`` decides the probes of a prim once, from its surface; ``weigh`` turns
points and the selected volumes (in slot order) into effective weights (n, k) and a sky
weight (n,); ``explain`` orders every candidate and says which key placed it (a rule
without one gets `explain_by_selection`). Add a rule by adding a `Rule` to `RULES`; the
bake, inspect and the CLI look rules up by name only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from .choice import Choice, Placement
from .engines import bevy, eevee, godot, hdrp
from .engines.mapping import guide_segments as engine_guide_segments
from .selection import ProbeSet
from .surface import Surface
from .urp import (  # noqa: F401  (re-exported: the URP kernels' public names)
    DOMINANCE_EPSILON,
    SAMPLE_THRESHOLD,
    SKY_THRESHOLD,
    forward_plus_explain,
    forward_plus_select,
    forward_plus_weights,
    urp_explain,
    urp_select,
    urp_weights,
)
from .volumes import ProbeVolume, VolumeIssue

Selector = Callable[[Surface, ProbeSet, "int | None"], tuple[int, ...]]
Weigher = Callable[[np.ndarray, Sequence[ProbeVolume]], tuple[np.ndarray, np.ndarray]]
# (surface, probes, max probes, area inside per candidate) -> the rule's explanation
Explainer = Callable[[Surface, ProbeSet, "int | None", dict[int, float]], Choice]
ProbeIssues = Callable[[ProbeSet], list[VolumeIssue]]


@dataclass(frozen=True, slots=True)
class Rule:
    """A named engine rule; ``description`` is what users read in ``--help``."""

    name: str
    description: str
    select: Selector
    weigh: Weigher
    explain: Explainer | None = None  # default: explain_by_selection
    # The rule's own reports on the stage's probes (left out, or read otherwise than authored).
    probe_issues: ProbeIssues | None = None




def explain_by_selection(rule: Rule, surface: Surface, probes: ProbeSet,
                         max_probes: int | None) -> Choice:
    """A rule's choice explained from its halves alone: the bound probes in slot order, then
    the other candidates by path."""
    chosen = rule.select(surface, probes, max_probes)
    w, sky = rule.weigh(surface.points, [probes.volumes[i] for i in chosen])
    rest = sorted((i for i in probes.overlapping(surface.lo, surface.hi) if i not in chosen),
                  key=lambda i: probes.volumes[i].path)
    placements = [Placement(i, "rule", f"slot {s} of {rule.name}", float(w[:, s].max(initial=0.0)))
                  for s, i in enumerate(chosen)]
    placements += [Placement(i, "-", f"not bound by {rule.name}", None) for i in rest]
    return Choice(tuple(placements), tuple(chosen), sky, ())


def explain_choice(rule: Rule, surface: Surface, probes: ProbeSet, max_probes: int | None,
                   areas: dict[int, float]) -> Choice:
    """``rule``'s explanation of the prim's binding (its own, or `explain_by_selection`)."""
    if rule.explain is None:
        return explain_by_selection(rule, surface, probes, max_probes)
    return rule.explain(surface, probes, max_probes, areas)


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
        urp_explain,
        sphere_as_box_issues,
    ),
    "urp-forward-plus": Rule(
        "urp-forward-plus",
        "Unity URP Forward+: every overlapping probe, front to back in the stage's "
        "importance/size order, until the weights reach 0.99.",
        forward_plus_select,
        forward_plus_weights,
        forward_plus_explain,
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
                               _engine.weigh, _engine.explain, _engine.probe_issues)


def engine_record(volume: ProbeVolume, rule: str | None):
    """The probe as engine rule ``rule`` maps it (SPEC §9; cached on the volume), or None: a
    urp rule, a probe without §9 fields, or one the engine leaves out."""
    engine = ENGINE_RULE_OBJECTS.get(rule or "")
    return engine.records([volume])[0] if engine is not None and volume.fields else None


def guide_segments(volume: ProbeVolume, rule: str) -> np.ndarray | None:
    """World segments (m, 2, 3) drawing the volume an engine rule weighs (None: a urp rule,
    whose volume is the ProbeVolume's box, or a probe the rule leaves out)."""
    record = engine_record(volume, rule)
    return None if record is None else engine_guide_segments(record)


def reach_bounds(volume: ProbeVolume, rule: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of everything a probe can weigh under ``rule`` (None: under any rule), for
    dirty sets."""
    lo, hi = volume.world_lo, volume.world_hi
    if volume.fields is None:
        return lo, hi
    for name in ENGINE_RULE_OBJECTS if rule is None else (rule,):
        record = engine_record(volume, name)
        if record is not None:
            lo, hi = np.minimum(lo, record.world_lo), np.maximum(hi, record.world_hi)
    return lo, hi


def get_rule(name: str) -> Rule:
    """The rule called ``name``; an unknown name names the available ones."""
    try:
        return RULES[name]
    except KeyError:
        raise UsageError(f"unknown rule {name!r}; available: {', '.join(RULES)}") from None
