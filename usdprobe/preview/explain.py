"""Explain one prim's probe selection: every candidate with the keys the rule ranked it by.

`explain_prim` reads the stage as a bake does (same probes, same surface, same rule) and
returns an `Explanation`, a plain record that renders as JSON (SPEC §8) or as a text table
that says which key decided each place. Unlike the bake, which computes the area inside a
box only when importance and volume tie, the explanation computes it for every candidate.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..bake.run import BakeOptions
from ..core.area import area_inside_box, triangle_areas
from ..core.rules import SKY_THRESHOLD, forward_plus_weights, get_rule
from ..core.selection import ProbeSet, rank_probes, same_size
from ..core.surface import Surface
from ..core.weights import probe_weight
from ..errors import UsageError
from ..source.instances import PrototypeCache, instance_matrices, place
from ..source.scene import bake_time, read_probes, read_surface, renderable_prims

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


def _fmt(value: float) -> str:
    return f"{value:.4g}"


def urp_reason(a, b, area_a: float, area_b: float) -> tuple[str, str]:
    """(key, words) for why probe volume ``a`` ranks ahead of ``b`` under URP's CPU keys."""
    if a.importance != b.importance:
        return "importance", f"importance {a.importance} > {b.importance}"
    if not same_size(a.volume, b.volume):
        return "volume", f"tie on importance; volume {_fmt(a.volume)} < {_fmt(b.volume)}"
    if not same_size(area_a, area_b):
        return "area", f"tie on importance and volume; area {_fmt(area_a)} > {_fmt(area_b)}"
    return "path", "tie on importance, volume and area; path"


def forward_plus_reason(a, b) -> tuple[str, str]:
    """(key, words) for why ``a`` comes before ``b`` in the stage's Forward+ order."""
    if a.importance != b.importance:
        return "importance", f"importance {a.importance} > {b.importance}"
    if not same_size(a.diagonal_squared, b.diagonal_squared):
        return "diagonal", (f"tie on importance; |diag|² {_fmt(a.diagonal_squared)} < "
                            f"{_fmt(b.diagonal_squared)}")
    return "path", "tie on importance and |diag|²; path"


def explain_surface(surface: Surface, probes: ProbeSet, rule_name: str,
                    max_probes: int | None) -> tuple[tuple[Candidate, ...], tuple[str, ...]]:
    """The candidates of one surface in the rule's order, with reasons (no USD here)."""
    rule = get_rule(rule_name)
    overlapping = probes.overlapping(surface.lo, surface.hi)
    triangles = surface.triangle_corners
    areas = {i: area_inside_box(triangles, probes.volumes[i]) for i in overlapping}
    chosen = rule.select(surface, probes, max_probes)
    notes: list[str] = []
    if rule_name == "urp-forward-plus":
        order = [i for i in probes.forward_plus_order if i in set(overlapping)]
        walked = order[:max_probes]
        w, sky = forward_plus_weights(surface.points, [probes.volumes[i] for i in walked])
        max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(walked)}
        notes.append("Forward+ walks the probes in the stage's order (importance ↓, |diag|² ↑, "
                     "path) while the running total T < 0.99; each takes min(a, 1 − T)")
        if max_probes is not None and len(order) > max_probes:
            notes.append(f"--max-probes {max_probes}: only the first {max_probes} candidates are walked")

        def reason_of(pos: int) -> tuple[str, str]:
            i = order[pos]
            if pos + 1 < len(order):
                key, words = forward_plus_reason(probes.volumes[i], probes.volumes[order[pos + 1]])
                words = f"{words} (ahead of {probes.volumes[order[pos + 1]].path})"
            else:
                key, words = "-", "last in the stage order"
            if i not in max_w:
                return key, f"{words}; beyond --max-probes"
            if max_w[i] == 0:
                a = probe_weight(surface.points, probes.volumes[i])
                why = ("a = 0 at every point" if not a.max(initial=0.0) > 0 else
                       f"the probes before it already reach T ≥ {SKY_THRESHOLD} where a > 0")
                return key, f"{words}; no weight: {why}"
            return key, words
    else:
        order = list(rank_probes(surface, probes, overlapping).order) if overlapping else []
        w, sky = rule.weigh(surface.points, [probes.volumes[i] for i in chosen])
        max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(chosen)}
        slots = 2 if max_probes is None else min(2, max_probes)

        def reason_of(pos: int) -> tuple[str, str]:
            i = order[pos]
            if pos + 1 < len(order):
                j = order[pos + 1]
                key, words = urp_reason(probes.volumes[i], probes.volumes[j], areas[i], areas[j])
                words = f"{words} (ahead of {probes.volumes[j].path})"
            else:
                key, words = "-", "last candidate"
            if pos >= slots:
                words += f"; not selected: urp keeps {slots}"
            return key, words
    if len(sky):
        notes.append(f"sky weight from {float(sky.min()):.3g} to {float(sky.max()):.3g}")
    candidates = []
    for pos, i in enumerate(order):
        v = probes.volumes[i]
        key, words = reason_of(pos)
        slot = chosen.index(i) if i in chosen else None
        candidates.append(Candidate(v.path, v.importance, v.volume, areas[i], v.diagonal_squared,
                                    v.blend_distance, pos + 1, slot, slot is not None, key, words,
                                    max_w.get(i)))
    return tuple(candidates), tuple(notes)


def explain_prim(stage: Usd.Stage, prim_path: str, options: BakeOptions | None = None) -> Explanation:
    """Explain the selection for ``prim_path``: a mesh, a native instance root, or one
    PointInstancer instance written ``/Path/To/Instancer[i]``.

    A path that is not on the stage, or names a prim the bake does not bind, is a UsageError
    that names it and says why.
    """
    options = options or BakeOptions()
    options.validate()
    code = bake_time(options.time)
    xforms = UsdGeom.XformCache(code)
    probes, issues = read_probes(stage, code, options.rotation, xforms, options.scale)
    surface, kind = _prim_surface(stage, prim_path, code, xforms)
    candidates, notes = explain_surface(surface, probes, options.rule, options.max_probes)
    notes += tuple(f"probe {i.path} {'excluded' if i.excluded else 'warning'}: {i.reason}"
                   for i in issues)
    area = float(triangle_areas(surface.triangle_corners).sum()) if len(surface.triangles) else 0.0
    return Explanation(prim_path, kind, options.rule, options.rotation,
                       "earliest" if options.time is None else options.time, area, candidates, notes,
                       options.scale)


def _prim_surface(stage: Usd.Stage, prim_path: str, code, xforms) -> tuple[Surface, str]:
    match = _INSTANCE_INDEX.match(prim_path)
    path, index = (match["path"], int(match["index"])) if match else (prim_path, None)
    if not Sdf.Path.IsValidPathString(path) or not Sdf.Path(path).IsAbsolutePath():
        raise UsageError(f"--prim {prim_path}: not an absolute prim path (e.g. /World/Room/Floor)")
    prim = stage.GetPrimAtPath(path)
    if not prim:
        raise UsageError(f"--prim {prim_path}: no such prim on the stage")
    items, skipped = renderable_prims(stage, code)
    item = next((i for i in items if i.prim.GetPath() == prim.GetPath()), None)
    if item is None:
        why = next((s.reason for s in skipped if s.path == path), None)
        if why is None and prim.IsInstanceProxy():
            why = "inside a native instance: the bake binds the instance root; inspect that"
        raise UsageError(f"--prim {prim_path}: the bake does not bind this {prim.GetTypeName() or 'prim'}"
                         f"{': ' + why if why else ' (only meshes, instance roots and PointInstancers)'}")
    prototypes = PrototypeCache(code)
    if item.kind == "mesh":
        if index is not None:
            raise UsageError(f"--prim {prim_path}: [i] selects a PointInstancer instance; {path} is a mesh")
        try:
            return read_surface(prim, code, xforms), "mesh"
        except ValueError as exc:
            raise UsageError(f"--prim {prim_path}: cannot be read: {exc}") from None
    if item.kind == "instance":
        matrix = np.array(xforms.GetLocalToWorldTransform(prim))
        return place(prototypes.parts(prim), path, matrix), "instance"
    instancer = UsdGeom.PointInstancer(prim)
    world = np.array(xforms.GetLocalToWorldTransform(prim))
    matrices, proto_indices, _ = instance_matrices(instancer, code, world)
    if index is None or index >= len(matrices):
        raise UsageError(f"--prim {prim_path}: a PointInstancer with {len(matrices)} instances; "
                         f"name one as {path}[i], i in 0..{max(len(matrices) - 1, 0)}")
    targets = instancer.GetPrototypesRel().GetForwardedTargets()
    proto = stage.GetPrimAtPath(targets[proto_indices[index]])
    return place(prototypes.parts(proto), prim_path, matrices[index]), "pointInstancer instance"
