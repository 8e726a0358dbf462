"""The SPEC §9 checks RP016–RP019: what a rule reads otherwise than authored, or not at all.

Each asks the rule validated for (``facts.rule``, ``validate --rule``) for its traits
(`usdprobe.core.rules.Rule`); each docstring is the user-facing description.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from pxr import Usd

from ..core.probe_fields import SHAPES
from ..core.rules import RULES
from ..tokens import (
    BLEND_NEGATIVE,
    BLEND_POSITIVE,
    BOX_OFFSET,
    FALLOFF,
    PROBE_API,
    RADIUS,
    SHAPE,
    WEIGHT,
)
from .findings import ERROR, INFO, WARNING
from .registry import check
from .values import format_values, vector_value

if TYPE_CHECKING:
    from .facts import StageFacts

Issue = tuple[str, str]


def _authored(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    """The authored value of a §9 property, or None (unauthored or wrongly typed: RP009)."""
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    from .values import authored_type_problem, schema_property_specs

    expected = schema_property_specs(PROBE_API).get(name)
    if expected is not None and authored_type_problem(attr, expected):
        return None
    return attr.Get(time)






def _shape(prim: Usd.Prim, facts: StageFacts) -> str:
    value = _authored(prim, SHAPE, facts.time)
    return str(value) if value in SHAPES else "box"


@check("RP016", "SphereAsBox", WARNING, "probe")
def sphere_under_box_rule(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Sphere probe under a box-only rule: baked as its bounding box.

    ``urp``, ``urp-forward-plus``, ``godot`` and ``bevy`` have box probes only, so a
    ``reflectionProbe:shape = "sphere"`` probe bakes as the box (2r, 2r, 2r) around its centre.
    Fix: bake with ``--rule hdrp`` or ``--rule eevee``, or author a box that fits the room.
    """
    if facts.rule.box_only and _shape(prim, facts) == "sphere":
        radius = _authored(prim, RADIUS, facts.time)
        r = 5.0 if radius is None else float(radius)
        yield str(prim.GetPath()), (f"sphere probe (radius {r:g}) under rule {facts.rule.name}, which has "
                                    f"box probes only: baked as its bounding box ({2 * r:g}, "
                                    f"{2 * r:g}, {2 * r:g}); use --rule "
                                    f"{' or '.join(r.name for r in RULES.values() if not r.box_only)} "
                                    "for spheres")


@check("RP017", "BoxOffsetIgnored", WARNING, "probe")
def box_offset_under_centred_rule(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """boxOffset ≠ 0 under ``eevee`` or ``bevy``: ignored, volume centred on the prim origin.

    EEVEE and Bevy capture at the centre of the influence volume and have no offset.
    Fix: move the probe prim to the box centre and set ``reflectionProbe:boxOffset`` to (0, 0, 0).
    """
    if not facts.rule.centred_on_origin:
        return
    offset = vector_value(_authored(prim, BOX_OFFSET, facts.time))
    if offset is not None and np.any(offset != 0):
        yield (f"{prim.GetPath()}.{BOX_OFFSET}",
               f"boxOffset {format_values(offset)} is ignored by rule {facts.rule.name}: the volume "
               "is centred on the prim origin; move the prim to the box centre and set boxOffset "
               "to (0, 0, 0)")


@check("RP018", "EnginePropertyIgnored", INFO, "probe")
def engine_property_ignored(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """An engine-rule property (radius, per-face blends, weight, falloff) authored that the rule
    ignores (names it).

    Per-face blends and ``weight`` are read by ``hdrp`` only, ``falloff`` by ``eevee`` and
    ``bevy`` only, ``radius`` only when ``shape`` is ``sphere``.
    Fix: none needed for a rule you do not target; remove the property if no rule needs it.
    """
    sphere = _shape(prim, facts) == "sphere"
    for name in (RADIUS, BLEND_POSITIVE, BLEND_NEGATIVE, WEIGHT, FALLOFF):
        if _authored(prim, name, facts.time) is None:
            continue
        if name == RADIUS:
            if not sphere:
                yield f"{prim.GetPath()}.{name}", f"{name} is authored but shape is box: it is ignored"
        elif name not in facts.rule.reads:
            readers = [r.name for r in RULES.values() if name in r.reads]
            yield (f"{prim.GetPath()}.{name}",
                   f"{name} is authored but rule {facts.rule.name} ignores it (read by "
                   f"{', '.join(readers)} only)")


def _bad_number(value, lo: float, hi: float, open_lo: bool) -> bool:
    v = float(value)
    if not math.isfinite(v):
        return True
    return (v <= lo if open_lo else v < lo) or v > hi


@check("RP019", "BadEngineProperty", ERROR, "probe")
def engine_property_values(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """``shape`` not ``box``/``sphere``, radius ≤ 0, a per-face blend < 0, weight ∉ [0, 1],
    falloff ∉ (0, 1].

    The bake reads an unknown shape as ``box``, clamps weight into [0, 1] and falloff into
    (0, 1]; a sphere with radius ≤ 0 takes no part.
    Fix: ``uniform token reflectionProbe:shape = "sphere"``, ``float reflectionProbe:radius = 3``,
    ``float reflectionProbe:weight = 0.8``, ``float reflectionProbe:falloff = 0.2``.
    """
    path, t = str(prim.GetPath()), facts.time
    shape = _authored(prim, SHAPE, t)
    if shape is not None and shape not in SHAPES:
        yield f"{path}.{SHAPE}", f"shape is {shape!r}; valid: box, sphere (baked as box)"
    radius = _authored(prim, RADIUS, t)
    if radius is not None and _bad_number(radius, 0.0, math.inf, True):
        yield f"{path}.{RADIUS}", f"radius {float(radius):g} must be > 0"
    for name in (BLEND_POSITIVE, BLEND_NEGATIVE):
        blend = vector_value(_authored(prim, name, t))
        if blend is not None and not np.all(blend >= 0):
            yield f"{path}.{name}", f"{name.split(':')[1]} {format_values(blend)}: every face must be ≥ 0"
    weight = _authored(prim, WEIGHT, t)
    if weight is not None and _bad_number(weight, 0.0, 1.0, False):
        yield f"{path}.{WEIGHT}", f"weight {float(weight):g} must be in [0, 1] (baked clamped)"
    falloff = _authored(prim, FALLOFF, t)
    if falloff is not None and _bad_number(falloff, 0.0, 1.0, True):
        yield f"{path}.{FALLOFF}", f"falloff {float(falloff):g} must be in (0, 1] (baked clamped)"


@check("RP021", "TooManyProbes", WARNING, "probe", stage_wide=True)
def probe_within_engine_limit(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """More probes than the engine holds: EEVEE keeps at most 127 local probes (128 slots, the
    world probe among them); those past the 127th in its order are dropped by the engine.

    The bake does not emulate the limit (every probe is weighed), so where a dropped probe
    reaches, EEVEE shows something else than the bake.
    Fix: merge or remove probes until the stage has at most as many as the engine holds.
    """
    limit = facts.rule.probe_limit
    if limit is None or len(facts.probes.volumes) <= limit:
        return
    view = facts.rule.probes(facts.probes)
    path = str(prim.GetPath())
    place = next((rank for rank, i in enumerate(view.order) if facts.probes.volumes[i].path == path), None)
    if place is not None and place >= limit:
        yield path, (f"rule {facts.rule.name} holds at most {limit} local probes and this one is "
                     f"number {place + 1} of {len(view.order)} in its order "
                     f"({facts.rule.order.text}): the engine drops it, the bake weighs it; "
                     f"keep at most {limit} probes")
