"""Stage 1 of a bake: the plan — what is baked, at which times, with which rule and probes.

`plan_bake` reads the stage once: the frames (probes, transforms and prototype caches per
bake time), the bake items (the walk, after turning instancing off where the options or the
stage need it) and the report's skeleton (probes, what the walk and the rule leave out).
`usdprobe.bake.weigh` then weighs items of the plan and `usdprobe.bake.write` writes them.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pxr import Usd

from ..core.rules import Rule, get_rule
from ..core.selection import ProbeSet
from ..errors import UnreadablePrimError, UsageError
from ..sink.binding import BindingWriter
from ..sink.instancing import turn_off_instancing
from ..source.instances import PrototypeCache, shadowed_instances
from ..source.items import Frame, read_frames
from ..source.kinds import BakeItem, ItemKind
from ..source.walk import (
    SkippedPrim,
    composition_problems,
    items_at,
    layer_stack_problems,
    renderable_prims,
)
from .fingerprints import ItemPrint
from .options import BakeOptions
from .report import BakeReport, Note

Progress = Callable[[int, int], None]
Walked = tuple[list[BakeItem], list[SkippedPrim], list[str]]  # `bake_items`: items, skipped, notes


@dataclass(frozen=True, slots=True)
class TexturePlace:
    """Where a texture bake's files go: ``layer`` is the file the assets are relative to (the
    output layer), ``folder`` where they are written (None: beside ``layer``,
    `usdprobe.sink.texture_file.texture_folder`)."""

    layer: str
    folder: str | None = None


@dataclass(slots=True)
class BakePlan:
    """Everything the later stages need, read once; ``report`` (and ``prints``) fill as
    results are written.

    ``items`` are the bake items in stage order; ``frames`` one per bake time; ``textures``
    where a texture bake writes its files (None in vertex mode); ``fingerprints``: results
    carry the item fingerprints `--incremental` needs.
    """

    stage: Usd.Stage
    options: BakeOptions
    rule: Rule
    frames: list[Frame]
    items: list[BakeItem]
    report: BakeReport
    textures: TexturePlace | None = None
    fingerprints: bool = False
    layer_time: Callable[[float], float] = field(default=lambda t: t)
    started: float = field(default_factory=_time.perf_counter)
    # What writing keeps across batches: the binding templates, the fingerprints gathered
    # (the items' and the digests of the bindings written).
    bindings: BindingWriter = field(default_factory=BindingWriter)
    prints: dict[str, ItemPrint] = field(default_factory=dict)
    binding_digests: dict[str, str] = field(default_factory=dict)


def plan_bake(stage: Usd.Stage, options: BakeOptions, *, paths: Collection[str] | None = None,
              known: Sequence[tuple[str, str]] | None = None, textures: TexturePlace | None = None,
              fingerprints: bool = False, walked: Walked | None = None,
              probes: Sequence[ProbeSet] | None = None) -> BakePlan:
    """The plan of a bake of ``stage`` with ``options``.

    ``paths`` limits it to those bake items; ``known`` ((path, kind) pairs found by a process
    that walked the stage) takes them as they are, without a walk and without edits to the
    stage (a parallel worker). Otherwise the walk may turn instancing off in the stage's edit
    target (``--instancing uninstance``, or a native instance whose prototype would show
    another binding than its root's). ``walked``: what `bake_items` gave a caller that
    walked the stage already (an incremental bake), taken instead of a second walk.
    ``probes``: the probes at each bake time when the caller read them (a tile job, whose
    masked stage holds its items only). ``textures``: where a texture bake's files go
    (default: beside the edit target's layer).
    """
    started = _time.perf_counter()
    rule = get_rule(options.rule)
    codes = options.time_codes()
    report = BakeReport(options.rule, options.rotation_for(rule),
                        "earliest" if options.time is None else options.time, scale=options.scale)
    if options.frames is not None:
        report.time = "frames"
        report.frames = list(options.frames)
    frames = read_frames(stage, codes, options.rotation, options.scale, probes)
    note_probe_issues(report, rule, frames)

    if known is not None:
        items = items_at(stage, known)
    else:
        items, skipped, notes = walked or bake_items(stage, options, frames[0].prototypes)
        report.notes.extend(notes)
        if paths is not None:
            wanted = {str(p) for p in paths}
            items = [i for i in items if i.path in wanted]
            skipped = [s for s in skipped if s.path in wanted]
        report.skipped.extend(Note(s.path, s.reason) for s in skipped + composition_problems(stage))
        report.warnings.extend(Note(where, why) for where, why in layer_stack_problems(stage))
    if options.mode == "texture":
        textures = textures or TexturePlace(_edit_layer_file(stage))
        if any(not i.kind.per_point for i in items):
            report.notes.append(
                "texture mode: native instance roots and PointInstancers keep per-instance "
                "constant weights, as in vertex mode (one texture per prototype cannot hold "
                "weights that depend on where each instance is); use --instancing uninstance "
                "for per-texel weights on instanced meshes")
    else:
        textures = None
    report.timings["read"] = _time.perf_counter() - started
    report.timings["weigh"] = report.timings["write"] = 0.0
    return BakePlan(stage, options, rule, frames, items, report, textures, fingerprints,
                    _layer_time(stage), started)


def note_probe_issues(report: BakeReport, rule: Rule, frames: Sequence[Frame]) -> None:
    """The probes that take part, and (once each) every probe left out or read otherwise
    than authored, by the reader or by the rule (SPEC §9), at any bake time."""
    rule_issues = [i for f in frames for i in rule.probes(f.probes).issues]
    for issue in [*(i for f in frames for i in f.issues), *rule_issues]:
        notes = report.probes_excluded if issue.excluded else report.probe_warnings
        if all((n.path, n.reason) != (issue.path, issue.reason) for n in notes):
            notes.append(Note(issue.path, issue.reason))
    report.probes = list(dict.fromkeys(v.path for f in frames for v in f.probes.volumes))


def bake_items(stage: Usd.Stage, options: BakeOptions, prototypes: PrototypeCache | None = None
               ) -> Walked:
    """The bake items of ``stage`` (SPEC §5), the prims the walk skips, and notes on the
    instances turned off: with ``--instancing uninstance`` every instance root that holds
    renderable meshes, and always those whose prototype would show another binding than the
    root's (`shadowed_instances`). Which prims exist is read at the first bake time; a prim
    hidden there is baked if it is shown at a later one. Instancing is turned off in the
    stage's edit target."""
    codes = options.time_codes()
    code, later = codes[0], codes[1:]
    items, skipped = renderable_prims(stage, code, later)
    if options.instancing == "uninstance":
        prototypes = prototypes or PrototypeCache(code)
        while roots := [i.prim for i in items
                        if i.kind is ItemKind.INSTANCE and _holds_meshes(prototypes, i.prim)]:
            turn_off_instancing(roots)
            items, skipped = renderable_prims(stage, code, later)
    notes: list[str] = []
    while shadowed := shadowed_instances(items):
        turn_off_instancing([prim for prim, _ in shadowed])
        notes.extend(f"{prim.GetPath()}: uninstanced and baked per point, because its "
                     f"prototype {reason}, which would override the instance's constant weights"
                     for prim, reason in shadowed)
        items, skipped = renderable_prims(stage, code, later)
    return items, skipped, notes


def _holds_meshes(prototypes: PrototypeCache, root: Usd.Prim) -> bool:
    """Whether uninstancing ``root`` gives meshes to bake: it has renderable parts, or they
    cannot be read through the instance (instances nested too deep: read per mesh then)."""
    try:
        return bool(prototypes.parts(root))
    except UnreadablePrimError:
        return True


def _edit_layer_file(stage: Usd.Stage) -> str:
    layer = stage.GetEditTarget().GetLayer().realPath
    if not layer:
        raise UsageError("texture mode needs to know where the output layer lives: bake "
                         "into a layer saved on disk, or give where the textures go")
    return str(Path(layer))


def _layer_time(stage: Usd.Stage) -> Callable[[float], float]:
    """Stage time → time in the edit target's layer (identity for the root layer)."""
    offset = stage.GetEditTarget().GetMapFunction().timeOffset
    if offset.IsIdentity():
        return lambda t: t
    inverse = offset.GetInverse()
    return lambda t: inverse * t
