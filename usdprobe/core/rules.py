"""The registry of rules: a `Rule` is one object — how it selects, weighs and explains, and
every trait the rest of usdprobe asks of it.

A rule selects a prim's probes once, from its surface (``select`` → `Selection`: probes and
weights); ``weigh`` weighs other points (texture mode's texels) with the probes selected;
``explain`` orders every candidate and says which key placed it; ``probes`` is what the rule
derives from a stage's probes once (order keys, stage order, reach, its own probe issues).
The traits are fields, so the CLI, the bake, fingerprints, incremental, preview, validation
and the live engine ask the rule and never test its name. Add a rule with `register`
(``docs/guides/add-a-rule.md`` walks through one).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..errors import UsageError
from ..tokens import BLEND_NEGATIVE, BLEND_POSITIVE, FALLOFF, INTENSITY, WEIGHT
from .arrays import FloatArray, FloatingArray
from .choice import Choice, Placement, RuleProbes, Selection
from .engines import bevy, eevee, godot, hdrp
from .order import KeyOrder
from .selection import ProbeSet
from .surface import Surface
from .urp import (
    FORWARD_PLUS,
    URP,
    forward_plus_explain,
    forward_plus_select,
    forward_plus_weights,
    urp_explain,
    urp_select,
    urp_weights,
)
from .volumes import ProbeVolume

Selector = Callable[[Surface, ProbeSet, "int | None"], Selection]
# (points (n, 3), the probes' volumes in slot order) -> (weights (n, k), sky (n,))
Weigher = Callable[[FloatingArray, Sequence[ProbeVolume]], tuple[FloatArray, FloatArray]]
# (surface, probes, max probes, area inside per candidate) -> the rule's explanation
Explainer = Callable[[Surface, ProbeSet, "int | None", dict[int, float]], Choice]


@dataclass(frozen=True, slots=True)
class Rule:
    """A named rule; ``description`` is what users read in ``--help``.

    Traits (asked by everything outside ``core/``):

    * ``order``: the probe keys the rule orders by before the path (and, for an area-ranked
      rule, before the area inside), and how they compare; RP010 warns on overlapping probes
      that tie on all of them. ``stage_order``: that order is stage-wide (Forward+, the
      engines), so a changed probe can swap two unchanged ones (incremental watches for it);
      otherwise each prim ranks its own candidates (``urp``: by area next).
    * ``honours_rotation``: the rule fixes the probe's frame itself (rotation always
      honoured; ``--rotation``/``--scale`` do not apply). ``ignores_scale``: it drops the
      probe's scale (RP011 warns on a scaled probe). ``box_only``: spheres bake as their
      bounding box (RP016). ``centred_on_origin``: boxOffset is ignored (RP017).
    * ``reads``: the probe properties beyond SPEC §2's box, importance and blend (and shape
      and radius, which every rule reads) that the rule reads: an edit to any other one
      (intensity or cubemap under ``urp``) re-bakes nothing, and RP018 names the SPEC §9
      properties authored that it does not read.
    * ``probe_limit``: how many probes the engine holds at most (EEVEE: 127 local probes);
      more are reported (RP021), not emulated.
    """

    name: str
    description: str
    select: Selector
    weigh: Weigher
    probes: Callable[[ProbeSet], RuleProbes]
    order: KeyOrder
    explain: Explainer | None = None  # None: `explain_by_selection`
    stage_order: bool = True
    honours_rotation: bool = False
    ignores_scale: bool = False
    box_only: bool = True
    centred_on_origin: bool = False
    reads: frozenset[str] = frozenset()
    probe_limit: int | None = None

    def explain_choice(self, surface: Surface, probes: ProbeSet, max_probes: int | None,
                       areas: dict[int, float]) -> Choice:
        """The rule's explanation of the prim's binding (``areas``: the area of the prim
        inside each candidate's box): its own, or `explain_by_selection`."""
        if self.explain is None:
            return explain_by_selection(self, surface, probes, max_probes)
        return self.explain(surface, probes, max_probes, areas)


def explain_by_selection(rule: Rule, surface: Surface, probes: ProbeSet,
                         max_probes: int | None) -> Choice:
    """A rule's choice explained from its selection alone: the bound probes in slot order,
    then the other candidates by path."""
    selection = rule.select(surface, probes, max_probes)
    chosen, w = selection.chosen, selection.weights
    rest = sorted((i for i in probes.overlapping(surface.lo, surface.hi) if i not in chosen),
                  key=lambda i: probes.volumes[i].path)
    placements = [Placement(i, "rule", f"slot {s} of {rule.name}", float(w[:, s].max(initial=0.0)))
                  for s, i in enumerate(chosen)]
    placements += [Placement(i, "-", f"not bound by {rule.name}", None) for i in rest]
    return Choice(tuple(placements), tuple(chosen), selection.sky, ())


#: Every registered rule by name, in the order registered (`register` adds one, `get_rule`
#: looks one up).
RULES: dict[str, Rule] = {}
DEFAULT_RULE = "urp"  # what a bake uses unless told otherwise
# The probe properties only some rules read (`Rule.reads`); every rule reads the others.
RULE_PROPERTIES = frozenset({BLEND_POSITIVE, BLEND_NEGATIVE, WEIGHT, FALLOFF, INTENSITY})


def register(rule: Rule) -> Rule:
    """Add ``rule`` to the registry (a name already there is a bug: two rules, one name)."""
    if rule.name in RULES:
        raise ValueError(f"rule {rule.name!r} is registered already")
    RULES[rule.name] = rule
    return rule


def unregister(name: str) -> None:
    """Remove the rule ``name`` (tests that register their own)."""
    RULES.pop(name, None)


def get_rule(name: str) -> Rule:
    """The rule called ``name``; an unknown name names the available ones."""
    try:
        return RULES[name]
    except KeyError:
        raise UsageError(f"unknown rule {name!r}; available: {', '.join(RULES)}") from None


register(Rule(
    "urp",
    "Unity URP Forward/Deferred: the two best probes per prim (importance, volume, "
    "area inside), blended by the shader's dominance rule.",
    urp_select, urp_weights, URP.probes, URP.order, urp_explain, stage_order=False))
register(Rule(
    "urp-forward-plus",
    "Unity URP Forward+: every overlapping probe, front to back in the stage's "
    "importance/size order, until the weights reach 0.99.",
    forward_plus_select, forward_plus_weights, FORWARD_PLUS.probes, FORWARD_PLUS.order,
    forward_plus_explain))

# SPEC §9: the engine rules fix the probe's frame themselves and read their own properties.
_ENGINES = (
    (hdrp, "Unity HDRP: oriented box or sphere probes (scale ignored), smoothstep blend "
           "with per-face distances and weight, importance then volume order, front to "
           "back until the weights reach 1.",
     dict(ignores_scale=True, box_only=False, reads=frozenset({BLEND_POSITIVE, BLEND_NEGATIVE, WEIGHT}))),
    (godot, "Godot 4.5+ Forward+: oriented scaled boxes, squared per-axis blend, smallest "
            "first, each probe adds what exceeds the running maximum.",
     dict(reads=frozenset({INTENSITY}))),
    (eevee, "Blender EEVEE Next 4.2+: cuboid or ellipsoid on the object matrix, linear "
            "falloff, smallest first, the expectation of EEVEE's stochastic single pick.",
     dict(box_only=False, centred_on_origin=True, reads=frozenset({FALLOFF}),
          probe_limit=eevee.MAX_LOCAL_PROBES)),
    (bevy, "Bevy 0.19+: oriented scaled boxes with per-axis falloff, summed; the "
           "environment takes the rest, or the sum is normalised once it reaches 1.",
     dict(centred_on_origin=True, reads=frozenset({FALLOFF}))),
)
for _module, _description, _traits in _ENGINES:
    _engine = _module.RULE
    register(Rule(_engine.name, _description, _engine.select, _engine.weigh, _engine.probes,
                  _engine.order, _engine.explain, honours_rotation=True,
                  **_traits))
