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
from .volumes import ProbeVolume

Selector = Callable[[Surface, ProbeSet, "int | None"], tuple[int, ...]]
Weigher = Callable[[np.ndarray, Sequence[ProbeVolume]], tuple[np.ndarray, np.ndarray]]
# (surface, probes, max probes, area inside per candidate) -> the rule's explanation
Explainer = Callable[[Surface, ProbeSet, "int | None", dict[int, float]], Choice]


@dataclass(frozen=True, slots=True)
class Rule:
    """A named engine rule; ``description`` is what users read in ``--help``."""

    name: str
    description: str
    select: Selector
    weigh: Weigher
    explain: Explainer | None = None  # default: explain_by_selection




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


RULES: dict[str, Rule] = {
    "urp": Rule(
        "urp",
        "Unity URP Forward/Deferred: the two best probes per prim (importance, volume, "
        "area inside), blended by the shader's dominance rule.",
        urp_select,
        urp_weights,
        urp_explain,
    ),
    "urp-forward-plus": Rule(
        "urp-forward-plus",
        "Unity URP Forward+: every overlapping probe, front to back in the stage's "
        "importance/size order, until the weights reach 0.99.",
        forward_plus_select,
        forward_plus_weights,
        forward_plus_explain,
    ),
}


def get_rule(name: str) -> Rule:
    """The rule called ``name``; an unknown name names the available ones."""
    try:
        return RULES[name]
    except KeyError:
        raise UsageError(f"unknown rule {name!r}; available: {', '.join(RULES)}") from None
