"""The bake: read probes and surfaces, select and weigh with a rule, author the bindings.

`bake_stage` is the library's one entry point for baking; it writes into the stage's
current edit target and returns a `BakeReport`. The CLI adds files around it.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass

from pxr import Sdf, Usd, UsdGeom

from .author import BindingValues, write_binding
from .errors import UsageError
from .report import BakedPrim, BakeReport, Note
from .rules import get_rule
from .scene import bake_time, read_probes, read_surface, renderable_meshes
from .volumes import ROTATION_MODES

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

    def validate(self) -> None:
        get_rule(self.rule)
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
    meshes, skipped = renderable_meshes(stage, code)
    report.skipped.extend(Note(s.path, s.reason) for s in skipped)
    report.timings["read"] = _time.perf_counter() - started

    weigh_time = write_time = 0.0
    for first in range(0, len(meshes), _BATCH):
        t0 = _time.perf_counter()
        batch = []
        for prim in meshes[first:first + _BATCH]:
            try:
                surface = read_surface(prim, code, xforms)
            except ValueError as exc:
                report.skipped.append(Note(str(prim.GetPath()), str(exc)))
                continue
            chosen = rule.select(surface, probes, options.max_probes)
            volumes = [probes.volumes[i] for i in chosen]
            weights, sky = rule.weigh(surface.points, volumes)
            batch.append(BindingValues(surface.path, tuple(v.path for v in volumes),
                                       weights, sky, options.rule))
        t1 = _time.perf_counter()
        with Sdf.ChangeBlock():
            for binding in batch:
                interpolation = write_binding(stage, binding)
                report.baked.append(BakedPrim(binding.path, "mesh", len(binding.sky),
                                              binding.probes, interpolation))
        write_time += _time.perf_counter() - t1
        weigh_time += t1 - t0
        if progress:
            progress(min(first + _BATCH, len(meshes)), len(meshes))
    report.timings["weigh"] = weigh_time
    report.timings["write"] = write_time
    report.timings["total"] = _time.perf_counter() - started
    return report
