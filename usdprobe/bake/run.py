"""The bake: read probes and surfaces, select and weigh with a rule, author the bindings.

`bake_stage` is the library's one entry point for baking; it writes into the stage's
current edit target and returns a `BakeReport`. The CLI adds files around it.

With several frames, every item is weighed at each frame against that frame's probes,
transforms and points; the frames are then merged into one binding (`merge_frames`).
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd

from ..core.area import area_weighted_mean
from ..core.rules import ENGINE_RULES, Rule, get_rule
from ..core.selection import ProbeSet
from ..core.surface import Surface
from ..errors import UnreadablePrimError, UsageError
from ..sink.binding import BindingValues, collapse, write_binding
from ..source.instances import PrototypeCache, prototype_problems, shadowed_instances
from ..source.items import Frame, ItemGeometry, read_frames, read_item
from ..source.kinds import BakeItem, ItemKind
from ..source.meshes import EmptyPoints
from ..source.walk import composition_problems, items_at, renderable_prims
from .fingerprints import Fingerprints, ItemPrint, item_print, options_digest, probe_prints
from .options import BakeOptions
from .report import BakedPrim, BakeReport, Note

# Prims are weighed and written in batches: one ChangeBlock per batch, and memory bounded
# by the weights a batch holds (a few big meshes fill one as 64 small ones do).
_BATCH = 64
_BATCH_POINTS = 1 << 20

Progress = Callable[[int, int], None]


@dataclass(frozen=True, slots=True)
class ItemResult:
    """One bake item weighed: what `write_binding` writes, and how the report lists it."""

    kind: ItemKind
    binding: BindingValues
    texture: dict | None = None
    fingerprint: ItemPrint | None = None  # with options.fingerprints


class _Bake:
    """A bake's state once the stage is read: frames, items, rule, output helpers.

    `bake_stage` computes and writes items in batches; `usdprobe.bake.executors` computes the same
    items in other processes (each building its own `_Bake` on its own stage) and writes
    the results here.
    """

    def __init__(self, stage: Usd.Stage, options: BakeOptions,
                 paths: Collection[str] | None = None,
                 known: Sequence[tuple[str, str]] | None = None):
        options.validate()
        self.stage, self.options = stage, options
        self.rule = get_rule(options.rule)
        self.started = _time.perf_counter()
        codes = options.time_codes()
        # SPEC §9 rules honour rotation whatever --rotation says (the CLI refuses it with them).
        rotation = "honor" if options.rule in ENGINE_RULES else options.rotation
        report = BakeReport(options.rule, rotation,
                            "earliest" if options.time is None else options.time, scale=options.scale)
        if options.frames is not None:
            report.time = "frames"
            report.frames = list(options.frames)
        self.frames = read_frames(stage, codes, options.rotation, options.scale)
        self.prints: dict[str, ItemPrint] = {}
        # SPEC §9: what the rule leaves out or reads otherwise than authored, per frame too
        rule_issues = [i for f in self.frames for i in (self.rule.probe_issues(f.probes)
                                                         if self.rule.probe_issues else ())]
        for issue in [*(i for f in self.frames for i in f.issues), *rule_issues]:
            notes = report.probes_excluded if issue.excluded else report.probe_warnings
            if all((n.path, n.reason) != (issue.path, issue.reason) for n in notes):
                notes.append(Note(issue.path, issue.reason))
        report.probes = list(dict.fromkeys(v.path for f in self.frames for v in f.probes.volumes))

        if known is not None:  # (path, kind) pairs from a process that walked the stage
            items = items_at(stage, known)
        else:
            # Which prims exist is read at the first time code; a prim hidden there is
            # baked if it is shown at a later one.
            items, skipped = renderable_prims(stage, codes[0], codes[1:])
            if options.instancing == "uninstance":
                items, skipped = uninstance(stage, codes[0], items, skipped,
                                            self.frames[0].prototypes, codes[1:])
            items, skipped, shadowed = uninstance_shadowed(stage, codes[0], items, skipped, codes[1:])
            report.notes.extend(shadowed)
            if paths is not None:
                wanted = {str(p) for p in paths}
                items = [i for i in items if str(i.prim.GetPath()) in wanted]
                skipped = [s for s in skipped if s.path in wanted]
            report.skipped.extend(Note(s.path, s.reason)
                                  for s in skipped + composition_problems(stage))
        self.items, self.report = items, report
        self.layer_time = _layer_time(stage)
        self.textures = _Textures(options, stage) if options.mode == "texture" else None
        if self.textures and any(not i.kind.per_point for i in items):
            report.notes.append(
                "texture mode: native instance roots and PointInstancers keep per-instance "
                "constant weights, as in vertex mode (one texture per prototype cannot hold "
                "weights that depend on where each instance is); use --instancing uninstance "
                "for per-texel weights on instanced meshes")
        report.timings["read"] = _time.perf_counter() - self.started
        report.timings["weigh"] = report.timings["write"] = 0.0

    def compute(self, item: BakeItem) -> ItemResult | Note:
        """One item's result, or the reason it is skipped (only an `UnreadablePrimError`
        skips; any other exception is a bug and propagates, noted with the prim's path)."""
        uv = self.options.uv if self.textures else None
        timed = self.options.frames is not None
        try:
            geometries = [_read_or_empty(item, frame, uv, timed) for frame in self.frames]
            # Hashed while the arrays are still in the CPU's cache (the reader just checked
            # them): the hash is memory-bound, ~15 % cheaper here than after weighing.
            fingerprint = item_print(item, geometries) if self.options.fingerprints else None
            if uv:  # the UVs hashed (a float64 copy) are not needed again: not held while texels bake
                geometries = [g if isinstance(g, str) else dataclasses.replace(g, inputs=())
                              for g in geometries]
            per_frame = [None if isinstance(g, str) else
                         _bind(g, self.rule, frame, self.options.max_probes, self.textures)
                         for g, frame in zip(geometries, self.frames, strict=True)]
            per_frame = _sky_only_where_empty(per_frame)
        except UnreadablePrimError as exc:
            return Note(item.path, str(exc))
        except Exception as exc:
            exc.add_note(f"while baking {item.path} ({item.kind})")
            raise
        del geometries  # the mesh's arrays go before its texture files are written
        times = [self.layer_time(f.code.GetValue()) for f in self.frames] if timed else [None]
        texture = per_frame[0][3]
        if texture is not None and not isinstance(texture, dict):  # a TextureResult
            assert self.textures is not None
            texture = self.textures.write(item.path, texture)
        binding = merge_frames(item.path, self.rule.name, times, [w[:3] for w in per_frame],
                               textures=tuple(texture.get("assets", ())) if texture else (),
                               layout=self.options.primvars)
        return ItemResult(item.kind, binding, texture, fingerprint)

    def write(self, results: Sequence[ItemResult | Note]) -> None:
        """Author a batch of results in one ChangeBlock and list them in the report."""
        t0 = _time.perf_counter()
        with Sdf.ChangeBlock():
            for result in results:
                if isinstance(result, Note):
                    self.report.skipped.append(result)
                    continue
                if result.fingerprint is not None:
                    self.prints[result.binding.path] = result.fingerprint
                binding = result.binding
                interpolation = write_binding(self.stage, binding)
                if result.texture and "perPoint" in result.texture:
                    self.report.notes.append(f"{binding.path}: texture mode: "
                                             f"{result.texture['perPoint']}; per-point weights instead")
                self.report.baked.append(BakedPrim(binding.path, result.kind,
                                                   max(len(v[2]) for v in binding.values),
                                                   binding.probes,
                                                   interpolation, result.texture))
        self.report.timings["write"] += _time.perf_counter() - t0

    def finish(self, extra_problems: Sequence[tuple[str, str]] = ()) -> BakeReport:
        problems = dict.fromkeys([*extra_problems,
                                  *prototype_problems([f.prototypes for f in self.frames])])
        self.report.skipped.extend(Note(path, reason) for path, reason in problems)
        if self.options.fingerprints:
            skipped = {n.path: n.reason for n in self.report.skipped}
            for item in self.items:  # an unreadable item's print is that of its reason
                if item.path not in self.prints and item.path in skipped:
                    self.prints[item.path] = item_print(item, [skipped[item.path]] * len(self.frames))
            self.report.fingerprints = Fingerprints(options_digest(self.options), dict(self.prints),
                                                    probe_prints(self.frames, self.options.rule))
        self.report.timings["total"] = _time.perf_counter() - self.started
        return self.report


def bake_stage(stage: Usd.Stage, options: BakeOptions = BakeOptions(),
               progress: Progress | None = None,
               paths: Collection[str] | None = None) -> BakeReport:
    """Bake reflection-probe weights for every renderable prim of ``stage``.

    Opinions go into the stage's current edit target. A prim that cannot be read is
    skipped with its reason and the rest still bakes. ``progress(done, total)`` is called
    after each batch of prims. ``paths`` limits the bake to those bake items (mesh, instance
    root or PointInstancer paths); the others are neither weighed nor written. With
    ``options.jobs`` > 1 the items are weighed in that many processes (`usdprobe.bake.executors`).
    """
    if options.jobs > 1 or options.executor != "process":
        from .executors import bake_in_parallel

        return bake_in_parallel(stage, options, progress, paths)
    bake = _Bake(stage, options, paths)
    items = bake.items
    results: list[ItemResult | Note] = []
    held = 0  # weight rows the batch holds
    t0 = _time.perf_counter()
    for done, item in enumerate(items, 1):
        result = bake.compute(item)
        results.append(result)
        if isinstance(result, ItemResult):
            held += sum(len(w) for _, w, _ in result.binding.values)
        if len(results) == _BATCH or held >= _BATCH_POINTS or done == len(items):
            bake.report.timings["weigh"] += _time.perf_counter() - t0
            bake.write(results)
            results, held = [], 0
            if progress:
                progress(done, len(items))
            t0 = _time.perf_counter()
    return bake.finish()


def _layer_time(stage: Usd.Stage) -> Callable[[float], float]:
    """Stage time → time in the edit target's layer (identity for the root layer)."""
    offset = stage.GetEditTarget().GetMapFunction().timeOffset
    if offset.IsIdentity():
        return lambda t: t
    inverse = offset.GetInverse()
    return lambda t: inverse * t


def _union_slots(entries):
    """The union of the entries' probes in order of first use, and each entry's weights
    (n, k) expanded to it (weight 0 in the slots of probes it does not bind)."""
    union = list(dict.fromkeys(p for probes, _ in entries for p in probes))
    expanded = []
    for probes, weights in entries:
        full = np.zeros((len(weights), len(union)), dtype=weights.dtype)
        for slot, probe in enumerate(probes):
            full[:, union.index(probe)] = weights[:, slot]
        expanded.append(full)
    return tuple(union), expanded


def merge_frames(path: str, rule: str, times: Sequence[float | None],
                 per_frame: Sequence[tuple[tuple[str, ...], np.ndarray, np.ndarray]],
                 textures: tuple[str, ...] = (), layout: str = "packed") -> BindingValues:
    """One binding from per-frame (probes, weights, sky): the relationship holds the union
    of the frames' probes in order of first use, each frame's weights expanded to it."""
    if len(per_frame) == 1:  # one frame (the usual bake): its probes are the union
        union, weights = tuple(per_frame[0][0]), [per_frame[0][1]]
    else:
        union, weights = _union_slots([(probes, w) for probes, w, _ in per_frame])
    # float32 now: what the layer stores anyway, and half the memory while a batch waits.
    values = tuple((t, w.astype(np.float32, copy=False), np.asarray(sky, np.float32))
                   for t, w, (_, _, sky) in zip(times, weights, per_frame, strict=True))
    return BindingValues(path, union, rule, values, textures, layout)


def uninstance(stage: Usd.Stage, code: Usd.TimeCode, items=None, skipped=(),
               prototypes: PrototypeCache | None = None, later: Sequence[Usd.TimeCode] = ()):
    """Turn instancing off on every instance root that holds renderable meshes, nested
    ones included, so that they bake per point (``--instancing uninstance``); returns the
    new traversal (items, skipped)."""
    prototypes = prototypes or PrototypeCache(code)
    if items is None:
        items, skipped = renderable_prims(stage, code, later)
    while roots := [i.prim for i in items if i.kind is ItemKind.INSTANCE and prototypes.parts(i.prim)]:
        for prim in roots:
            prim.SetInstanceable(False)
        items, skipped = renderable_prims(stage, code, later)
    return items, skipped


def uninstance_shadowed(stage: Usd.Stage, code: Usd.TimeCode, items, skipped,
                        later: Sequence[Usd.TimeCode] = ()):
    """Turn instancing off on native instances whose prototype would show another binding
    than the instance root's (`shadowed_instances`: an internal reference to a baked source,
    or a prototype that holds a binding), so that their meshes bake per point with complete
    opinions of their own; returns (items, skipped, report notes)."""
    notes = []
    while shadowed := shadowed_instances(items):
        for prim, reason in shadowed:
            prim.SetInstanceable(False)
            notes.append(f"{prim.GetPath()}: uninstanced and baked per point, because its "
                         f"prototype {reason}, which would override the instance's constant "
                         "weights")
        items, skipped = renderable_prims(stage, code, later)
    return items, skipped, notes


def _read_or_empty(item: BakeItem, frame: Frame, uv: str | None, timed: bool) -> ItemGeometry | str:
    """`read_item`, or the reason for a mesh with no points at this frame of a ``--frames``
    bake (what a fingerprint records for that frame)."""
    try:
        return read_item(item, frame, uv)
    except EmptyPoints as exc:
        if not timed:
            raise
        return str(exc)


def _sky_only_where_empty(per_frame: list) -> list:
    """Frames where a mesh has no points (None) are sky only (SPEC §5 v2 frames: sky 1,
    weights 0): one constant tuple when every other frame's binding is constant, else no
    tuples (a vertex primvar of a mesh without points is empty)."""
    if None not in per_frame:
        return per_frame
    found = [f for f in per_frame if f is not None]
    if not found:
        raise EmptyPoints("points is empty at every bake time")
    constant = all(collapse(np.column_stack([w, sky]))[1] == "constant" for _, w, sky, _ in found)
    rows = 1 if constant else 0
    return [f if f is not None else ((), np.zeros((rows, 0)), np.ones(rows), None)
            for f in per_frame]


def _bind(geometry: ItemGeometry, rule: Rule, frame: Frame, max_probes: int | None,
          textures: _Textures | None = None):
    """(probe paths, weights, sky, texture) of one item at one frame (SPEC §5): a per-point
    kind per point (and per texel in texture mode); otherwise one tuple per surface (an
    instance root, each PointInstancer instance), the area-weighted mean over its meshes."""
    item, probes = geometry.item, frame.probes
    if item.kind.per_point:
        surface = geometry.surfaces[0]
        assert surface is not None
        chosen, weights, sky = _weigh_points(surface, rule, probes, max_probes)
        texture = None
        if textures is not None and chosen:
            texture = textures.bake(item.prim, frame, surface, geometry.arrays,
                                    [probes.volumes[i] for i in chosen], rule)
        return tuple(probes.volumes[i].path for i in chosen), weights, sky, texture
    rows = []
    for surface in geometry.surfaces:
        if surface is None:
            rows.append(((), np.zeros((1, 0)), np.ones(1)))  # not drawn: sky only
            continue
        chosen, mean, sky = _weigh_mean(surface, rule, probes, max_probes)
        rows.append((tuple(probes.volumes[j].path for j in chosen), mean, sky))
    union, weights = _union_slots([(paths, mean) for paths, mean, _ in rows])
    stacked = np.concatenate(weights) if rows else np.zeros((0, len(union)))
    return union, stacked, np.array([sky[0] for _, _, sky in rows]), None


class _Textures:
    """Texture mode (SPEC §5): one EXR per mesh beside the layer the bake writes."""

    def __init__(self, options: BakeOptions, stage: Usd.Stage):
        self.options = options
        layer = options.texture_layer or stage.GetEditTarget().GetLayer().realPath
        if not layer:
            raise UsageError("texture mode needs to know where the output layer lives: bake "
                             "into a layer saved on disk, or give texture_layer")
        self.layer = layer

    def bake(self, prim, frame: Frame, surface: Surface, arrays, volumes, rule: Rule):
        """The prim's `TextureResult` (written by `write`), or ``{"perPoint": reason}``."""
        from .texture import bake_texture

        o = self.options
        try:
            # The triangles as rows made a chunk at a time (uniform faces): not held whole.
            return bake_texture(prim, frame.code, surface.points, arrays.corner_fans,
                                arrays.fans(), volumes, rule, o.texture_size, o.padding, o.uv,
                                len(arrays.indices))
        except UnreadablePrimError as exc:  # SPEC §5 v2: no usable UV set: per-point instead
            return {"perPoint": str(exc)}

    def write(self, path: str, result) -> dict:
        """Write a `TextureResult`'s files; the report's texture entry."""
        from ..sink.texture_file import pack_channels, write_weights_textures  # OpenImageIO

        assets = write_weights_textures(self.layer, path, result.channels, result.names,
                                        self.options.texture_folder)
        return {"asset": assets[0], "assets": assets,
                "channels": [list(held) for _, held in pack_channels(result.names)], **result.report}


def _weigh(surface: Surface, rule: Rule, probes: ProbeSet, max_probes: int | None):
    chosen = rule.select(surface, probes, max_probes)
    weights, sky = rule.weigh(surface.points, [probes.volumes[i] for i in chosen])
    return chosen, weights, sky


def _weigh_points(surface: Surface, rule: Rule, probes: ProbeSet, max_probes: int | None):
    """`_weigh`, with the weights as float32 at once (what the layer stores): half the memory
    while a texture bakes. (Whole, not in blocks: Forward+ and the engine rules hand the
    weights their select computed to their weigh, for the same points array.)"""
    chosen, weights, sky = _weigh(surface, rule, probes, max_probes)
    return chosen, weights.astype(np.float32), sky.astype(np.float32)


def _weigh_mean(surface: Surface, rule: Rule, probes: ProbeSet, max_probes: int | None):
    chosen, weights, sky = _weigh(surface, rule, probes, max_probes)
    mean = area_weighted_mean(np.column_stack([weights, sky]), surface.points, surface.triangles)
    return chosen, mean[None, :-1], mean[-1:]
