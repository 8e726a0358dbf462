"""The bake: read probes and surfaces, select and weigh with a rule, author the bindings.

`bake_stage` is the library's one entry point for baking; it writes into the stage's
current edit target and returns a `BakeReport`. The CLI adds files around it.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from .area import area_weighted_mean
from .author import BindingValues, write_binding
from .errors import UsageError
from .instances import PrototypeCache, instance_matrices, place
from .report import BakedPrim, BakeReport, Note
from .rules import Rule, get_rule
from .scene import BakeItem, bake_time, read_probes, read_surface, renderable_prims
from .selection import ProbeSet
from .surface import Surface
from .volumes import ROTATION_MODES

INSTANCING_MODES = ("per-instance", "uninstance")

# Prims are weighed and written in batches: one ChangeBlock per batch, bounded memory.
_BATCH = 256

Progress = Callable[[int, int], None]


@dataclass(frozen=True, slots=True)
class BakeOptions:
    """How to bake. ``time`` None means the stage's earliest time code."""

    rule: str = "urp"
    rotation: str = "ignore"
    time: float | None = None
    max_probes: int | None = None
    instancing: str = "per-instance"

    def validate(self) -> None:
        get_rule(self.rule)
        if self.instancing not in INSTANCING_MODES:
            raise UsageError(f"unknown instancing mode {self.instancing!r}; "
                             f"available: {', '.join(INSTANCING_MODES)}")
        if self.rotation not in ROTATION_MODES:
            raise UsageError(f"unknown rotation mode {self.rotation!r}; "
                             f"available: {', '.join(ROTATION_MODES)}")
        if self.max_probes is not None and self.max_probes < 1:
            raise UsageError(f"max probes {self.max_probes} must be at least 1")


def bake_stage(stage: Usd.Stage, options: BakeOptions = BakeOptions(),
               progress: Progress | None = None) -> BakeReport:
    """Bake reflection-probe weights for every renderable mesh of ``stage``.

    Opinions go into the stage's current edit target. A prim that cannot be read is
    skipped with its reason and the rest still bakes. ``progress(done, total)`` is called
    after each batch of prims.
    """
    options.validate()
    rule = get_rule(options.rule)
    started = _time.perf_counter()
    code = bake_time(options.time)
    report = BakeReport(options.rule, options.rotation,
                        "earliest" if options.time is None else options.time)
    xforms = UsdGeom.XformCache(code)

    probes, issues = read_probes(stage, code, options.rotation, xforms)
    report.probes = [v.path for v in probes.volumes]
    for issue in issues:
        (report.probes_excluded if issue.excluded else report.probe_warnings).append(
            Note(issue.path, issue.reason))
    items, skipped = renderable_prims(stage, code)
    prototypes = PrototypeCache(code)
    if options.instancing == "uninstance":
        items, skipped = _uninstance(stage, code, items, skipped, prototypes)
    report.skipped.extend(Note(s.path, s.reason) for s in skipped)
    report.timings["read"] = _time.perf_counter() - started

    baker = _ItemBaker(rule, probes, options, code, xforms, prototypes)
    weigh_time = write_time = 0.0
    for first in range(0, len(items), _BATCH):
        t0 = _time.perf_counter()
        batch = []
        for item in items[first:first + _BATCH]:
            try:
                batch.append((item.kind, baker.bind(item)))
            except ValueError as exc:
                report.skipped.append(Note(str(item.prim.GetPath()), str(exc)))
        t1 = _time.perf_counter()
        with Sdf.ChangeBlock():
            for kind, binding in batch:
                interpolation = write_binding(stage, binding)
                report.baked.append(BakedPrim(binding.path, kind, len(binding.sky),
                                              binding.probes, interpolation))
        write_time += _time.perf_counter() - t1
        weigh_time += t1 - t0
        if progress:
            progress(min(first + _BATCH, len(items)), len(items))
    report.skipped.extend(Note(path, reason) for path, reason in prototypes.problems)
    report.timings["weigh"] = weigh_time
    report.timings["write"] = write_time
    report.timings["total"] = _time.perf_counter() - started
    return report


def _uninstance(stage, code, items, skipped, prototypes):
    """Turn instancing off on every instance root that holds renderable meshes, nested
    ones included, so that they bake per point; returns the new traversal."""
    while roots := [i.prim for i in items if i.kind == "instance" and prototypes.parts(i.prim)]:
        for prim in roots:
            prim.SetInstanceable(False)
        items, skipped = renderable_prims(stage, code)
    return items, skipped


class _ItemBaker:
    """Selects and weighs one bake item with the rule: a mesh per point, an instance root or
    each PointInstancer instance by the area-weighted mean over its meshes (SPEC §5)."""

    def __init__(self, rule: Rule, probes: ProbeSet, options: BakeOptions, code, xforms,
                 prototypes: PrototypeCache):
        self.rule, self.probes, self.options = rule, probes, options
        self.code, self.xforms, self.prototypes = code, xforms, prototypes

    def bind(self, item: BakeItem) -> BindingValues:
        path = str(item.prim.GetPath())
        if item.kind == "mesh":
            surface = read_surface(item.prim, self.code, self.xforms)
            probes, weights, sky = self._weigh(surface)
        elif item.kind == "instance":
            parts = self.prototypes.parts(item.prim)
            if not parts:
                raise ValueError("native instance whose prototype has no renderable mesh")
            matrix = np.array(self.xforms.GetLocalToWorldTransform(item.prim))
            probes, weights, sky = self._weigh_mean(place(parts, path, matrix))
        else:
            probes, weights, sky = self._weigh_instancer(item.prim)
        paths = tuple(self.probes.volumes[i].path for i in probes)
        return BindingValues(path, paths, weights, sky, self.rule.name)

    def _weigh(self, surface: Surface):
        chosen = self.rule.select(surface, self.probes, self.options.max_probes)
        weights, sky = self.rule.weigh(surface.points, [self.probes.volumes[i] for i in chosen])
        return chosen, weights, sky

    def _weigh_mean(self, surface: Surface):
        chosen, weights, sky = self._weigh(surface)
        mean = area_weighted_mean(np.column_stack([weights, sky]), surface.points, surface.triangles)
        return chosen, mean[None, :-1], mean[-1:]

    def _weigh_instancer(self, prim):
        from pxr import UsdGeom

        instancer = UsdGeom.PointInstancer(prim)
        world = np.array(self.xforms.GetLocalToWorldTransform(prim))
        matrices, proto_indices, shown = instance_matrices(instancer, self.code, world)
        targets = instancer.GetPrototypesRel().GetForwardedTargets()
        stage = prim.GetStage()
        parts = [self.prototypes.parts(stage.GetPrimAtPath(t)) for t in targets]
        if len(proto_indices) and (proto_indices.min() < 0 or proto_indices.max() >= len(parts)):
            raise ValueError(f"protoIndices holds {int(proto_indices.max())}, but the "
                             f"instancer has {len(parts)} prototype(s)")
        union: list[int] = []  # probes of all instances, in order of first use
        rows = []
        for i, matrix in enumerate(matrices):
            if not shown[i] or not parts[proto_indices[i]]:
                rows.append(((), np.zeros(0), 1.0))
                continue
            surface = place(parts[proto_indices[i]], f"{prim.GetPath()}[{i}]", matrix)
            chosen, mean, sky = self._weigh_mean(surface)
            union.extend(p for p in chosen if p not in union)
            rows.append((chosen, mean[0], float(sky[0])))
        weights = np.zeros((len(rows), len(union)))
        for i, (chosen, mean, _) in enumerate(rows):
            for slot, probe in enumerate(chosen):
                weights[i, union.index(probe)] = mean[slot]
        return tuple(union), weights, np.array([r[2] for r in rows])
