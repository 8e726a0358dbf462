"""Explain one prim's probe selection: every candidate with the keys the rule ranked it by.

`explain_prim` reads the stage as a bake does (same probes, same surface, same rule) and
returns an `Explanation`, a plain record that renders as JSON (SPEC §8) or as a text table
that says which key decided each place. Unlike the bake, which computes the area inside a
box only when importance and volume tie, the explanation computes it for every candidate.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from pxr import Sdf, Usd

from ..bake.options import BakeOptions
from ..core.area import areas_inside_boxes, column_areas
from ..core.rules import get_rule
from ..core.selection import ProbeSet
from ..core.surface import Surface
from ..errors import UnreadablePrimError, UsageError
from ..source.items import Frame, read_frame, read_item
from ..source.walk import bake_time, renderable_prims

_INSTANCE_INDEX = re.compile(r"^(?P<path>.+)\[(?P<index>\d+)\]$")


@dataclass(frozen=True, slots=True)
class Candidate:
    """One probe whose volume meets the prim's bounds, with its ranking keys and outcome."""

    probe: str
    importance: int
    volume: float
    area_inside: float
    diagonal_squared: float
    blend_distance: float
    rank: int  # 1 = first in the rule's order (slot 0 when selected)
    slot: int | None  # the binding slot, None when not selected
    selected: bool
    decided_by: str  # the key that put it ahead of the next candidate: importance, volume, ...
    reason: str  # that comparison in words
    max_weight: float | None  # the largest effective weight at a point (None: not weighed)

    def to_json(self) -> dict:
        return {"probe": self.probe, "importance": self.importance, "volume": self.volume,
                "areaInside": self.area_inside, "diagonalSquared": self.diagonal_squared,
                "blendDistance": self.blend_distance, "rank": self.rank, "slot": self.slot,
                "selected": self.selected, "decidedBy": self.decided_by, "reason": self.reason,
                "maxWeight": self.max_weight}


@dataclass(frozen=True, slots=True)
class Explanation:
    """Why a prim binds the probes it binds, under one rule and rotation mode."""

    prim: str
    kind: str  # mesh, instance or pointInstancer instance
    rule: str
    rotation: str
    time: str | float
    prim_area: float
    candidates: tuple[Candidate, ...]
    notes: tuple[str, ...] = field(default=())
    scale: str = "honor"

    def to_json(self) -> dict:
        return {"prim": self.prim, "kind": self.kind, "rule": self.rule, "rotation": self.rotation,
                "scale": self.scale,
                "time": self.time, "primArea": self.prim_area,
                "candidates": [c.to_json() for c in self.candidates], "notes": list(self.notes)}

    def to_text(self) -> str:
        lines = [f"{self.prim} ({self.kind}, surface area {self.prim_area:.4g})",
                 f"rule {self.rule}, rotation {self.rotation}, scale {self.scale}, time {self.time}"]
        if not self.candidates:
            lines.append("no probe volume meets the prim's bounds: sky only")
        else:
            headers = ("rank", "slot", "probe", "importance", "volume", "|diag|²", "area inside",
                       "max w", "why this place")
            rows = [(str(c.rank), "-" if c.slot is None else str(c.slot), c.probe, str(c.importance),
                     f"{c.volume:.6g}", f"{c.diagonal_squared:.6g}", f"{c.area_inside:.6g}",
                     "-" if c.max_weight is None else f"{c.max_weight:.3g}", c.reason)
                    for c in self.candidates]
            widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
            right = {0, 1, 3, 4, 5, 6, 7}

            def render(cells):
                return "  ".join(c.rjust(w) if i in right else c.ljust(w)
                                 for i, (c, w) in enumerate(zip(cells, widths, strict=True))).rstrip()

            lines += ["", render(headers), render(["-" * w for w in widths])]
            lines += [render(r) for r in rows]
            bound = [c.probe for c in sorted(self.candidates, key=lambda c: c.rank) if c.selected]
            lines += ["", f"binds: {', '.join(bound) if bound else 'nothing (sky only)'}"]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def explain_surface(surface: Surface, probes: ProbeSet, rule_name: str,
                    max_probes: int | None) -> tuple[tuple[Candidate, ...], tuple[str, ...]]:
    """The candidates of one surface in the rule's order, with the rule's reasons (no USD
    here); the area inside is computed for every candidate, whatever the rule needed."""
    rule = get_rule(rule_name)
    # Every candidate's area in one batch from the corner columns (the bake's own, bit for
    # bit `area_inside_box`): no (m, 3, 3) corners and no copy of them per candidate.
    columns = surface.corner_columns
    overlapping = probes.overlapping(surface.lo, surface.hi)
    areas = dict(zip(overlapping, areas_inside_boxes(columns, [probes.volumes[i] for i in overlapping]),
                     strict=True))
    choice = rule.explain_choice(surface, probes, max_probes, areas)
    notes = list(choice.notes)
    if len(choice.sky):
        notes.append(f"sky weight from {float(choice.sky.min()):.3g} to {float(choice.sky.max()):.3g}")
    candidates = []
    for rank, place in enumerate(choice.order, start=1):
        v = probes.volumes[place.probe]
        slot = choice.chosen.index(place.probe) if place.probe in choice.chosen else None
        area = areas[place.probe] if place.probe in areas else areas_inside_boxes(columns, [v])[0]
        candidates.append(Candidate(v.path, v.importance, v.volume, area,
                                    v.diagonal_squared, v.blend_distance, rank, slot,
                                    slot is not None, place.decided_by, place.reason,
                                    place.max_weight))
    return tuple(candidates), tuple(notes)


def explain_prim(stage: Usd.Stage, prim_path: str, options: BakeOptions | None = None) -> Explanation:
    """Explain the selection for ``prim_path``: a mesh, a native instance root, or one
    PointInstancer instance written ``/Path/To/Instancer[i]``.

    A path that is not on the stage, or names a prim the bake does not bind, is a UsageError
    that names it and says why.
    """
    options = options or BakeOptions()
    frame = read_frame(stage, bake_time(options.time), options.rotation, options.scale)
    surface, kind = _prim_surface(stage, prim_path, frame)
    return explain_read_surface(prim_path, kind, surface, frame, options)


def explain_read_surface(prim_path: str, kind: str, surface: Surface, frame: Frame,
                         options: BakeOptions, time: str | float | None = None) -> Explanation:
    """The `Explanation` of a surface already read at ``frame`` (``kind`` in words; ``time``
    what the explanation says it is at, default the options' time)."""
    candidates, notes = explain_surface(surface, frame.probes, options.rule, options.max_probes)
    notes += tuple(f"probe {i.path} {'excluded' if i.excluded else 'warning'}: {i.reason}"
                   for i in frame.issues)
    area = float(column_areas(surface.corner_columns).sum()) if len(surface.triangles) else 0.0
    if time is None:
        time = "earliest" if options.time is None else options.time
    return Explanation(prim_path, kind, options.rule, options.rotation_for(get_rule(options.rule)),
                       time, area, candidates, notes, options.scale)


def _prim_surface(stage: Usd.Stage, prim_path: str, frame: Frame) -> tuple[Surface, str]:
    """The surface the bake weighs for ``prim_path`` (a bake item, or ``Instancer[i]``)."""
    match = _INSTANCE_INDEX.match(prim_path)
    path, index = (match["path"], int(match["index"])) if match else (prim_path, None)
    if not Sdf.Path.IsValidPathString(path) or not Sdf.Path(path).IsAbsolutePath():
        raise UsageError(f"--prim {prim_path}: not an absolute prim path (e.g. /World/Room/Floor)")
    prim = stage.GetPrimAtPath(path)
    if not prim:
        raise UsageError(f"--prim {prim_path}: no such prim on the stage")
    items, skipped = renderable_prims(stage, frame.code)
    item = next((i for i in items if i.prim.GetPath() == prim.GetPath()), None)
    if item is None:
        why = next((s.reason for s in skipped if s.path == path), None)
        if why is None and prim.IsInstanceProxy():
            why = "inside a native instance: the bake binds the instance root; inspect that"
        raise UsageError(f"--prim {prim_path}: the bake does not bind this {prim.GetTypeName() or 'prim'}"
                         f"{': ' + why if why else ' (only meshes, instance roots and PointInstancers)'}")
    try:
        geometry = read_item(item, frame)
    except UnreadablePrimError as exc:
        raise UsageError(f"--prim {prim_path}: cannot be read: {exc}") from None
    if not item.kind.per_instance:
        if index is not None:
            raise UsageError(f"--prim {prim_path}: [i] selects a PointInstancer instance; "
                             f"{path} is a {item.kind.label}")
        surface = geometry.surfaces[0]
        assert surface is not None
        return surface, item.kind.label
    count = len(geometry.surfaces)
    if index is None or index >= count:
        raise UsageError(f"--prim {prim_path}: a PointInstancer with {count} instances; "
                         f"name one as {path}[i], i in 0..{max(count - 1, 0)}")
    instance = geometry.surfaces[index]
    if instance is None:
        raise UsageError(f"--prim {prim_path}: this instance is not drawn (hidden by "
                         "invisibleIds/inactiveIds, or its prototype has no mesh): sky only")
    return instance, item.kind.label
