"""Stage 2 of a bake: weigh items of a plan — read each at every bake time, let the rule
select and weigh, merge the frames into one binding (SPEC §5).

`weigh` returns one small frozen record per item: an `ItemResult` (the binding to write, the
texture outcome, the fingerprint) or a `Note` (why it is skipped). Only an
`UnreadablePrimError` skips an item; any other exception is a bug and propagates, noted
with the prim's path. Texture files are written here, where their pixels are (a parallel
worker writes its own); the binding is written by `usdprobe.bake.write`.
"""

from __future__ import annotations

import dataclasses
from array import array
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core.area import area_weighted_mean
from ..core.selection import ProbeSet
from ..core.surface import Surface
from ..core.texels import TextureResult, texture_weights
from ..errors import UnreadablePrimError
from ..sink.binding import BindingValues, collapse
from ..source.items import Frame, ItemGeometry, read_item
from ..source.kinds import BakeItem, ItemKind
from ..source.meshes import EmptyPoints
from ..source.uv import read_uv_primvar
from .fingerprints import ItemPrint, item_print
from .plan import BakePlan, TexturePlace
from .report import Note


@dataclass(frozen=True, slots=True)
class FrameWeights:
    """One item's binding at one bake time: probe paths in slot order, weights (n, k) and
    sky (n,): one row per point, per instance, or one for an instance root."""

    probes: tuple[str, ...]
    weights: np.ndarray
    sky: np.ndarray


@dataclass(frozen=True, slots=True)
class TextureFiles:
    """A texture bake's files for one prim: their layer-relative asset paths (file 0 first),
    the channels each holds, and what the rasterisation found (the report's entry)."""

    assets: tuple[str, ...]
    channels: tuple[tuple[str, ...], ...]
    found: dict
    overlap_share: float = 0.0  # of the covered texels under more than one UV triangle

    def entry(self) -> dict:
        """The prim's ``texture`` entry of the ``--json`` report."""
        return {"asset": self.assets[0], "assets": list(self.assets),
                "channels": [list(held) for held in self.channels], **self.found}


@dataclass(frozen=True, slots=True)
class PerPointFallback:
    """A texture bake of a prim without a usable UV set: per-point weights instead (SPEC §5 v2)."""

    reason: str

    def entry(self) -> dict:
        return {"perPoint": self.reason}


TextureOutcome = TextureFiles | PerPointFallback


@dataclass(frozen=True, slots=True)
class ItemResult:
    """One bake item weighed: the binding `usdprobe.bake.write` writes, and how the report
    lists it."""

    kind: ItemKind
    binding: BindingValues
    texture: TextureOutcome | None = None
    fingerprint: ItemPrint | None = None  # when the plan gathers fingerprints


Outcome = ItemResult | Note


def weigh(plan: BakePlan, items: Sequence[BakeItem]) -> list[Outcome]:
    """``items`` of ``plan`` weighed, in order."""
    return [weigh_item(plan, item) for item in items]


def weigh_item(plan: BakePlan, item: BakeItem) -> Outcome:
    """One item's result, or the reason it is skipped."""
    options = plan.options
    uv = options.uv if plan.textures else None
    timed = options.frames is not None
    try:
        geometries = [_read_or_empty(item, frame, uv, timed) for frame in plan.frames]
        # Hashed while the arrays are still in the CPU's cache (the reader just checked
        # them): the hash is memory-bound, ~15 % cheaper here than after weighing.
        fingerprint = item_print(item, geometries) if plan.fingerprints else None
        if uv:  # the UVs hashed (a float64 copy) are not needed again: not held while texels bake
            geometries = [g if isinstance(g, str) else dataclasses.replace(g, inputs=())
                          for g in geometries]
        per_frame = [None if isinstance(g, str) else _bind(plan, g, frame)
                     for g, frame in zip(geometries, plan.frames, strict=True)]
        bound = _sky_only_where_empty(per_frame)
    except UnreadablePrimError as exc:
        return Note(item.path, str(exc))
    except Exception as exc:
        exc.add_note(f"while baking {item.path} ({item.kind})")
        raise
    del geometries  # the mesh's arrays go before its texture files are written
    texture: TextureOutcome | TextureResult | None = bound[0][1]
    if isinstance(texture, TextureResult):
        assert plan.textures is not None
        texture = _write_textures(plan.textures, item.path, texture)
    times = [plan.layer_time(f.code.GetValue()) for f in plan.frames] if timed else [None]
    binding = merge_frames(item.path, plan.rule.name, times, [weights for weights, _ in bound],
                           textures=texture.assets if isinstance(texture, TextureFiles) else (),
                           layout=options.primvars)
    return ItemResult(item.kind, binding, texture, fingerprint)


def _read_or_empty(item: BakeItem, frame: Frame, uv: str | None, timed: bool) -> ItemGeometry | str:
    """`read_item`, or the reason for a mesh with no points at this frame of a ``--frames``
    bake (what a fingerprint records for that frame)."""
    try:
        return read_item(item, frame, uv)
    except EmptyPoints as exc:
        if not timed:
            raise
        return str(exc)


# One item at one frame: its weights, and in texture mode its texture (not yet written).
Bound = tuple[FrameWeights, TextureResult | PerPointFallback | None]


def _sky_only_where_empty(per_frame: list[Bound | None]) -> list[Bound]:
    """Frames where a mesh has no points (None) are sky only (SPEC §5 v2 frames: sky 1,
    weights 0): one constant tuple when every other frame's binding is constant, else no
    tuples (a vertex primvar of a mesh without points is empty)."""
    found = [f for f in per_frame if f is not None]
    if len(found) == len(per_frame):
        return found
    if not found:
        raise EmptyPoints("points is empty at every bake time")
    constant = all(collapse(np.column_stack([w.weights, w.sky]))[1] == "constant" for w, _ in found)
    rows = 1 if constant else 0
    empty = FrameWeights((), np.zeros((rows, 0)), np.ones(rows))
    return [f if f is not None else (empty, None) for f in per_frame]


def _bind(plan: BakePlan, geometry: ItemGeometry, frame: Frame) -> Bound:
    """One item at one frame (SPEC §5): a per-point kind per point (and per texel in texture
    mode); otherwise one tuple per surface (an instance root, each PointInstancer instance),
    the area-weighted mean over its meshes."""
    item, probes, rule, limit = geometry.item, frame.probes, plan.rule, plan.options.max_probes
    if item.kind.per_point:
        surface = geometry.surfaces[0]
        assert surface is not None
        selection = rule.select(surface, probes, limit)
        chosen = selection.chosen
        # float32 at once (what the layer stores): half the memory while a texture bakes.
        bound = FrameWeights(tuple(probes.volumes[i].path for i in chosen),
                             selection.weights.astype(np.float32), selection.sky.astype(np.float32))
        texture = None
        if plan.textures is not None and chosen:
            texture = _bake_texture(plan, geometry, frame, surface, chosen)
        return bound, texture
    return _weigh_means(plan, geometry.surfaces, probes), None


def _weigh_means(plan: BakePlan, surfaces: Sequence[Surface | None], probes: ProbeSet) -> FrameWeights:
    """One tuple per surface (the area-weighted mean over its points; a surface not drawn,
    None, is sky only), in the union of their probes in order of first use. A tuple is kept
    as its mean values and their union slots in flat arrays until the end: a million
    PointInstancer instances held as one small record each cost ~1 KB an instance."""
    union: dict[str, int] = {}
    slots_of: dict[tuple[int, ...], tuple[int, ...]] = {}  # chosen probes → their union slots
    counts, columns = array("q"), array("q")
    values, sky = array("d"), array("d")
    for surface in surfaces:
        if surface is None:  # not drawn: sky only
            counts.append(0)
            sky.append(1.0)
            continue
        selection = plan.rule.select(surface, probes, plan.options.max_probes)
        mean = area_weighted_mean(np.column_stack([selection.weights, selection.sky]),
                                  surface.points, surface.triangles)
        slots = slots_of.get(selection.chosen)
        if slots is None:
            slots = slots_of[selection.chosen] = tuple(
                union.setdefault(probes.volumes[j].path, len(union)) for j in selection.chosen)
        counts.append(len(slots))
        columns.extend(slots)
        values.extend(mean[:-1].tolist())
        sky.append(float(mean[-1]))
    n = len(counts)
    weights = np.zeros((n, len(union)))
    rows = np.repeat(np.arange(n), np.frombuffer(counts, np.int64)) if n else np.zeros(0, int)
    weights[rows, np.frombuffer(columns, np.int64)] = np.frombuffer(values, np.float64)
    return FrameWeights(tuple(union), weights, np.frombuffer(sky, np.float64).copy())


def _bake_texture(plan: BakePlan, geometry: ItemGeometry, frame: Frame, surface: Surface,
                  chosen: tuple[int, ...]) -> TextureResult | PerPointFallback:
    o, arrays, rule, probes = plan.options, geometry.arrays, plan.rule, frame.probes
    assert arrays is not None
    try:
        uv = read_uv_primvar(geometry.item.prim, frame.code, o.uv, len(arrays.indices))
        # The triangles as rows made a chunk at a time (uniform faces): not held whole.
        volumes = [probes.volumes[i] for i in chosen]
        return texture_weights(uv, arrays.corner_fans, surface.points, arrays.fans(),
                               lambda points: rule.weigh(points, volumes), len(chosen),
                               o.texture_size, o.padding)
    except UnreadablePrimError as exc:  # SPEC §5 v2: no usable UV set: per-point instead
        return PerPointFallback(str(exc))


def _write_textures(place: TexturePlace, path: str, result: TextureResult) -> TextureFiles:
    from ..sink.texture_file import pack_channels, write_weights_textures  # OpenImageIO

    assets = write_weights_textures(place.layer, path, result.channels, result.names, place.folder)
    return TextureFiles(tuple(assets), tuple(held for _, held in pack_channels(result.names)),
                        result.report, result.overlap_share)


def _union_slots(entries: Sequence[tuple[tuple[str, ...], np.ndarray]]
                 ) -> tuple[tuple[str, ...], list[np.ndarray]]:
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
                 per_frame: Sequence[FrameWeights], textures: tuple[str, ...] = (),
                 layout: str = "packed") -> BindingValues:
    """One binding from per-frame weights: the relationship holds the union of the frames'
    probes in order of first use, each frame's weights expanded to it."""
    if len(per_frame) == 1:  # one frame (the usual bake): its probes are the union
        union, weights = tuple(per_frame[0].probes), [per_frame[0].weights]
    else:
        union, weights = _union_slots([(f.probes, f.weights) for f in per_frame])
    # float32 now: what the layer stores anyway, and half the memory while a batch waits.
    values = tuple((t, w.astype(np.float32, copy=False), np.asarray(f.sky, np.float32))
                   for t, w, f in zip(times, weights, per_frame, strict=True))
    return BindingValues(path, union, rule, values, textures, layout)
