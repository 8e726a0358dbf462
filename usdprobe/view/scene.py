"""What `usdprobe view` shows, gathered from a stage as plain arrays and records.

`gather_scene` reads, through the stage readers of ``source/`` and nothing else: every bake
item at every frame of the bake (its world triangles, decimated to the budget), the binding
as the layer stores it (`read_binding`, never recomputed: a point's values on the page are
the layer's), texture-mode weights files, each probe's volume as its rule draws it and where
its blend is full, the validation findings of the stage and, per bound prim, the same
explanation as ``usdprobe inspect``. A stage without bindings is baked into its session
layer first (`bake_on_the_fly`), in memory.

Budget: the page holds at most ``budget`` points, summed over prims and frames. Above it
every prim keeps the same share of its points (vertex clustering, `usdprobe.view.decimate`);
the points kept are real points with their own stored values. Instances are decimated in
their prototype, once, then placed. Textures hold at most `TEXELS_PER_POINT` × budget
texels together; above it each is sampled every 2nd, 4th, … texel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import assert_never

import numpy as np
from pxr import Usd, UsdGeom

from ..bake.options import BakeOptions
from ..bake.recorded import stage_recorded_options
from ..core.rules import get_rule
from ..core.texels import triangle_uvs
from ..errors import UnreadablePrimError
from ..preview.colourspaces import DEFAULT_RENDERING_SPACE
from ..preview.explain import Explanation, explain_read_surface
from ..preview.layer import bake_on_the_fly, has_bindings, inner_segments, volume_segments
from ..preview.palette import probe_palette, sky_grey
from ..source.binding_reader import binding_targets, binding_times, read_binding
from ..source.instances import PrototypePart, instancer_placements, place, place_all
from ..source.items import Frame, read_frame, read_item, surface_point_count
from ..source.kinds import BakeItem, ItemKind
from ..source.meshes import is_left_handed
from ..source.uv import read_uv_primvar
from ..source.walk import bake_time, renderable_prims
from ..source.weights_texture import WeightsTexture, read_prim_texture
from ..tokens import BINDING_API, RULE
from ..validation.facts import CheckOptions
from ..validation.files import prim_of, validate_stage
from . import DEFAULT_BUDGET
from .decimate import Decimated, all_points, cluster

LEFT_OUT_GREY = (0.05, 0.05, 0.05)  # linear: a probe that takes part at no frame (no weights)
TEXELS_PER_POINT = 4  # the texel budget of texture-mode prims, per point of the budget
# Explanations (``inspect``'s) computed per page: each costs an exact clipping of the
# prim's triangles against its candidates' boxes; beyond, the page names the command.
EXPLAIN_LIMIT = 2000
EXPLAIN_INSTANCES = 64  # of those, at most this many per PointInstancer (its first instances)


@dataclass(frozen=True, slots=True)
class ViewOptions:
    """How to gather: ``bake`` for a stage without bindings (and to explain one whose bake
    recorded no options), at most ``budget`` points."""

    bake: BakeOptions = BakeOptions()
    budget: int = DEFAULT_BUDGET

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ValueError(f"budget {self.budget}: must be a whole number ≥ 1")


@dataclass(frozen=True, slots=True)
class ProbeShape:
    """One probe at one frame: its volume as the rule weighs it and where its blend is full,
    world segments (m, 2, 3); None where it takes no part (``reason``) at that frame."""

    outer: np.ndarray | None
    inner: np.ndarray | None
    reason: str = ""


@dataclass
class ShownProbe:
    path: str
    colour: np.ndarray  # (3,) linear Rec.709
    importance: int | None = None
    blend_distance: float | None = None
    shape: str = "box"
    volume: float | None = None
    frames: list[ProbeShape] = field(default_factory=list)
    on_stage: bool = True  # False: a binding names it, but no probe of the stage is there


@dataclass(frozen=True, slots=True)
class PrimFrame:
    """A bound prim at one frame, as drawn: vertices and triangles, and the binding rows
    they show (a vertex shows row ``vertex_rows[v]``, the stored tuple of element
    ``row_elements[r]``: a point, or an instance; None: the identity)."""

    positions: np.ndarray  # (v, 3) float32, world
    triangles: np.ndarray  # (t, 3) into positions
    weights: np.ndarray  # (r, k) float32, exactly as stored
    sky: np.ndarray  # (r,) float32
    vertex_rows: np.ndarray | None = None
    row_elements: np.ndarray | None = None
    uv: np.ndarray | None = None  # (v, 2) float32: texture mode
    explanations: dict[int, dict] = field(default_factory=dict)  # element → inspect's JSON
    loose: np.ndarray | None = None  # vertices no triangle uses after decimation: drawn as points


@dataclass
class ShownPrim:
    path: str
    kind: ItemKind
    targets: list[int]  # page probe index of each binding slot
    rule: str
    elements: int  # binding tuples at the first frame: points, 1, or instances
    points: int  # points of its surfaces (all frames), before decimation
    shown: int = 0  # vertices the page holds for it (all frames)
    double_sided: bool = True
    frames: list[PrimFrame | None] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    texture: WeightsTexture | None = None
    texture_step: int = 1  # texels sampled every ``texture_step`` along each axis
    explain_missing: bool = False  # some explanations were left out (`EXPLAIN_LIMIT`)


@dataclass
class ViewScene:
    """Everything one page shows (`gather_scene` makes it, `render_page` renders it): the
    probes, the prims as decimated to ``budget``, the findings, what is not shown and why,
    and the counts before and after decimation."""

    source: str
    options: BakeOptions  # the bake's (recorded, or those it was baked on the fly with)
    baked_on_the_fly: bool
    up_axis: str
    meters_per_unit: float
    times: list[str]  # one label per frame
    probes: list[ShownProbe]
    sky: np.ndarray
    prims: list[ShownPrim]
    findings: list[dict]
    skipped: list[tuple[str, str]]
    notes: list[str]
    budget: int
    points: int  # Σ points before decimation
    shown: int  # Σ vertices on the page
    texels: int = 0
    shown_texels: int = 0
    colour_space: str = DEFAULT_RENDERING_SPACE


def gather_scene(stage: Usd.Stage, source: str, options: ViewOptions = ViewOptions()) -> ViewScene:
    """Everything the page shows of ``stage`` (``source``: the input's name, for the page
    and the findings). Bakes into the session layer when the stage has no binding."""
    baked_before = has_bindings(stage)
    bake = _bake_options(stage, options.bake) if baked_before else options.bake
    findings = _findings(stage, source, bake, baked_before)
    baked_on_the_fly = False if baked_before else bake_on_the_fly(stage, bake)
    rule = get_rule(bake.rule)
    codes, labels = _time_codes(stage, bake)
    items, skipped = renderable_prims(stage, codes[0], codes[1:])
    frames = [read_frame(stage, code, bake.rotation, bake.scale) for code in codes]
    probes, index = _probes(frames, items, rule)
    total = sum(surface_point_count(item, frame) for frame in frames for item in items)
    ratio = min(1.0, options.budget / total) if total else 1.0
    builder = _Builder(bake, ratio, labels)
    prims = [p for p in (builder.prim(item, frames, index) for item in items) if p is not None]
    texels, shown_texels = _fit_textures(prims, options.budget * TEXELS_PER_POINT)
    scene = ViewScene(
        source, bake, baked_on_the_fly, str(UsdGeom.GetStageUpAxis(stage)),
        float(UsdGeom.GetStageMetersPerUnit(stage)), labels, probes, sky_grey(), prims,
        findings, [(s.path, s.reason) for s in skipped] + builder.unread, [], options.budget,
        total, sum(p.shown for p in prims), texels, shown_texels)
    scene.notes = _notes(scene, builder)
    return scene


def _bake_options(stage: Usd.Stage, given: BakeOptions) -> BakeOptions:
    """The options a baked stage was baked with: its record, else ``given`` with the rule its
    bindings name."""
    recorded = stage_recorded_options(stage)
    if recorded is not None:
        return recorded
    for prim in Usd.PrimRange.Stage(stage):
        if BINDING_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
            attr = prim.GetAttribute(RULE)
            name = str(attr.Get() or "") if attr else ""
            if name and name != given.rule:
                get_rule(name)  # an unknown rule: say so (UsageError)
                return BakeOptions(rule=name, time=given.time, max_probes=given.max_probes,
                                   rotation=given.rotation, scale=given.scale)
            break
    return given


def _findings(stage: Usd.Stage, source: str, bake: BakeOptions, baked: bool) -> list[dict]:
    """The validation findings of the stage as given (before a bake on the fly)."""
    check = CheckOptions(rotation=bake.rotation, scale=bake.scale, rule=None if baked else bake.rule)
    found, _ = validate_stage(stage, source, check)
    return [{"code": f.code, "severity": f.severity, "path": f.path, "prim": prim_of(f.path),
             "message": f.message} for f in found]


def _time_codes(stage: Usd.Stage, bake: BakeOptions) -> tuple[list[Usd.TimeCode], list[str]]:
    """The bake's frames (recorded, else the time samples of the bindings), or its time."""
    times: list[float] = list(bake.frames or ())
    if not times:
        found: set[float] = set()
        for prim in Usd.PrimRange.Stage(stage):
            if BINDING_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
                found.update(binding_times(prim))
        times = sorted(found)
    if times:
        return [Usd.TimeCode(t) for t in times], [f"{t:g}" for t in times]
    code = bake_time(bake.time)
    return [code], ["earliest" if bake.time is None else f"{bake.time:g}"]


def _probes(frames: list[Frame], items: list[BakeItem], rule) -> tuple[list[ShownProbe], dict[str, int]]:
    """Every probe that takes part at any frame, then any other a binding names (the order,
    and so the colours, of `usdprobe preview`'s palette), then the probes left out at every
    frame (listed with why, in a dark grey); each frame's volumes."""
    order: list[str] = []
    for frame in frames:
        order += [v.path for v in frame.probes.volumes if v.path not in order]
    taking_part = set(order)
    for item in items:
        order += [t for t in binding_targets(item.prim) if t not in order]
    palette = list(probe_palette(len(order), DEFAULT_RENDERING_SPACE))
    for frame in frames:
        left_out = [i.path for i in frame.issues if i.excluded and i.path not in order]
        order += left_out
        palette += [LEFT_OUT_GREY] * len(left_out)
    on_stage = taking_part | {i.path for frame in frames for i in frame.issues if i.excluded}
    shown = [ShownProbe(path, np.asarray(palette[i]), on_stage=path in on_stage)
             for i, path in enumerate(order)]
    index = {path: i for i, path in enumerate(order)}
    for frame in frames:
        at = {v.path: i for i, v in enumerate(frame.probes.volumes)}
        excluded = {i.path: i.reason for i in frame.issues if i.excluded}
        for probe in shown:
            i = at.get(probe.path)
            if i is None:
                why = excluded.get(probe.path) or ("not a probe on this stage" if not probe.on_stage
                                                   else "takes no part at this time")
                probe.frames.append(ProbeShape(None, None, why))
                continue
            volume = frame.probes.volumes[i]
            if probe.importance is None:
                probe.importance, probe.blend_distance = volume.importance, volume.blend_distance
                probe.volume = volume.volume
                probe.shape = "sphere" if volume.fields is not None and volume.fields.sphere else "box"
            probe.frames.append(ProbeShape(volume_segments(frame.probes, i, rule),
                                           inner_segments(frame.probes, i, rule)))
    return shown, index


class _Builder:
    """Builds each prim's frames; keeps what is shared between prims and frames (decimated
    prototypes, the explanation count)."""

    def __init__(self, bake: BakeOptions, ratio: float, labels: list[str]):
        self.bake, self.ratio, self.labels = bake, ratio, labels
        self.explained = 0
        self.unread: list[tuple[str, str]] = []
        self._parts: dict[int, tuple[PrototypePart, Decimated]] = {}

    def target(self, count: int) -> int:
        """A prim's share of the budget (at least one point)."""
        return count if self.ratio >= 1 else max(1, math.floor(count * self.ratio))

    def prim(self, item: BakeItem, frames: list[Frame], index: dict[str, int]) -> ShownPrim | None:
        prim = item.prim
        rule_attr = prim.GetAttribute(RULE)
        shown = ShownPrim(item.path, item.kind, [index[t] for t in binding_targets(prim)],
                          str(rule_attr.Get() or "") if rule_attr else "", 0, 0)
        if item.kind.per_point:
            sided = UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get()
            shown.double_sided = bool(sided)
        texture_mode = self.bake.mode == "texture"
        previous: tuple | None = None  # (points, triangles, decimation) of the last frame
        for frame, label in zip(frames, self.labels, strict=True):
            try:
                match item.kind:
                    case ItemKind.MESH | ItemKind.SKINNED_MESH:
                        built, previous = self._mesh(item, frame, shown, texture_mode, previous)
                    case ItemKind.INSTANCE:
                        built = self._instance(item, frame, shown)
                    case ItemKind.POINT_INSTANCER:
                        built = self._instancer(item, frame, shown)
                    case _:
                        assert_never(item.kind)
            except UnreadablePrimError as exc:
                shown.notes.append(f"at time {label}: not shown: {exc}")
                built = None
            shown.frames.append(built)
        if all(f is None for f in shown.frames):
            self.unread.append((item.path, shown.notes[0].split(": ", 1)[1] if shown.notes else
                                "nothing to draw"))
            return None
        return shown

    # -- the binding ------------------------------------------------------------------------

    def _binding(self, item: BakeItem, frame: Frame, count: int, shown: ShownPrim):
        stored = read_binding(item.prim, frame.code, count)
        if stored is None:
            raise UnreadablePrimError("its binding cannot be read (lengths that do not fit its "
                                      f"{count} {'points' if item.kind.per_point else 'instances'})")
        if not shown.elements:
            shown.elements = count
        return stored

    def _explain(self, path: str, kind: str, surface, frame: Frame, shown: ShownPrim,
                 label: str) -> dict | None:
        if self.explained >= EXPLAIN_LIMIT:
            shown.explain_missing = True
            return None
        self.explained += 1
        explanation: Explanation = explain_read_surface(path, kind, surface, frame, self.bake,
                                                        time=label)
        return explanation.to_json()

    # -- the kinds --------------------------------------------------------------------------

    def _mesh(self, item: BakeItem, frame: Frame, shown: ShownPrim, texture_mode: bool,
              previous: tuple | None):
        label = self.labels[len(shown.frames)]
        geometry = read_item(item, frame)
        surface = geometry.surfaces[0]
        assert surface is not None
        points = np.asarray(surface.points)
        triangles = surface.triangles
        binding = self._binding(item, frame, len(points), shown)
        uv = None
        vertex_point: np.ndarray | None = None
        if texture_mode and not shown.frames:
            try:
                uv, vertex_point, triangles = self._texture(item, frame, geometry, shown)
            except UnreadablePrimError as exc:  # drawn with its per-point weights instead
                shown.texture = None
                if not isinstance(exc, _NoTexture):
                    shown.notes.append(f"its weights texture is not shown: {exc}")
        if is_left_handed(item.prim):
            triangles = triangles[:, [0, 2, 1]]
        vertices = points if vertex_point is None else points[vertex_point]
        if previous is not None and len(previous[0]) == len(vertices) and \
                np.array_equal(previous[1], triangles):
            decimated = previous[2]  # same topology: the same points kept
        else:
            groups = None if uv is None else _uv_islands(uv, self.target(len(vertices)))
            decimated = cluster(vertices, triangles, self.target(len(vertices)), groups) \
                if self.ratio < 1 else all_points(len(vertices), triangles)
        kept_points = decimated.keep if vertex_point is None else vertex_point[decimated.keep]
        elements, rows = (np.unique(kept_points, return_inverse=True) if vertex_point is not None
                          else (kept_points, None))
        shown.points += len(points)
        shown.shown += len(elements)  # (points: a texture prim's seams hold a point twice)
        identity = len(elements) == len(points) and rows is None
        built = PrimFrame(
            positions=vertices[decimated.keep].astype(np.float32),
            triangles=decimated.triangles,
            weights=binding.weights[elements].astype(np.float32),
            sky=binding.sky[elements].astype(np.float32),
            vertex_rows=None if rows is None else rows.reshape(-1),
            row_elements=None if identity else elements,
            uv=None if uv is None else uv[decimated.keep],
            explanations=_only(0, self._explain(item.path, item.kind.label, surface, frame, shown,
                                                label)),
            loose=self._loose(decimated.count, decimated.triangles))
        return built, (vertices, triangles, decimated)

    def _texture(self, item: BakeItem, frame: Frame, geometry, shown: ShownPrim):
        """(uv (v, 2), point of each vertex (v,), triangles into the vertices) of a texture
        prim: a vertex per distinct (point, UV) pair; the prim's weights texture is read."""
        texture = read_prim_texture(item.prim, frame.code, len(shown.targets))
        arrays = geometry.arrays
        if texture is None or arrays is None:
            raise _NoTexture()
        corners = arrays.corners()
        triangles = arrays.indices[corners] if len(corners) else np.zeros((0, 3), np.int64)
        uv = read_uv_primvar(item.prim, frame.code, self.bake.uv, len(arrays.indices))
        corner_uv = triangle_uvs(uv, corners, triangles, len(arrays.points)).reshape(-1, 2)
        key = np.column_stack([triangles.reshape(-1).astype(np.float64), corner_uv.astype(np.float64)])
        unique, inverse = np.unique(key, axis=0, return_inverse=True)
        shown.texture = texture
        return (unique[:, 1:].astype(np.float32), unique[:, 0].astype(np.int64),
                inverse.reshape(-1, 3).astype(np.int64))

    def _instance(self, item: BakeItem, frame: Frame, shown: ShownPrim) -> PrimFrame:
        label = self.labels[len(shown.frames)]
        parts = frame.prototypes.parts(item.prim)
        if not parts:
            raise UnreadablePrimError("its prototype has no renderable mesh at this time")
        matrix = np.array(frame.xforms.GetLocalToWorldTransform(item.prim))
        binding = self._binding(item, frame, 1, shown)
        points, triangles = place_all(self._decimated(parts), matrix[None])
        shown.points += sum(len(p.points) for p in parts)
        shown.shown += len(points)
        explanation = None
        if self.explained < EXPLAIN_LIMIT:
            explanation = self._explain(item.path, item.kind.label, place(parts, item.path, matrix),
                                        frame, shown, label)
        else:
            shown.explain_missing = True
        return PrimFrame(points.astype(np.float32), triangles, binding.weights[:1].astype(np.float32),
                         binding.sky[:1].astype(np.float32), np.zeros(len(points), np.int64),
                         np.zeros(1, np.int64), explanations=_only(0, explanation),
                         loose=self._loose(len(points), triangles))

    def _instancer(self, item: BakeItem, frame: Frame, shown: ShownPrim) -> PrimFrame:
        label = self.labels[len(shown.frames)]
        matrices, proto_indices, shown_mask, parts = instancer_placements(
            item.prim, frame.code, frame.xforms, frame.prototypes)
        count = len(proto_indices)
        binding = self._binding(item, frame, count, shown)
        visible = np.asarray(shown_mask[:count], dtype=bool)
        all_positions, all_triangles, all_rows = [], [], []
        offset = 0
        for k, proto in enumerate(parts):
            instances = np.flatnonzero(visible & (proto_indices == k))
            if not len(instances) or not proto:
                continue
            decimated = self._decimated(proto)
            if not any(len(p.triangles) for p in decimated):
                # Too many instances for the budget to draw their prototype: each instance
                # a point where it is placed (the page draws a frame without triangles so).
                decimated = (PrototypePart(np.zeros((1, 3)), np.zeros((0, 3), np.int64), np.eye(4)),)
                if not any("drawn as points" in n for n in shown.notes):
                    shown.notes.append("instances drawn as points: the budget leaves too few points "
                                       "to draw their prototypes")
            points, triangles = place_all(decimated, matrices[instances])
            per_instance = len(points) // len(instances)
            all_positions.append(points)
            all_triangles.append(triangles + offset)
            all_rows.append(np.repeat(instances, per_instance))
            offset += len(points)
            shown.points += len(instances) * sum(len(p.points) for p in proto)
        positions = np.concatenate(all_positions) if all_positions else np.zeros((0, 3))
        shown.shown += len(positions)
        explanations: dict[int, dict] = {}
        for i in np.flatnonzero(visible).tolist():
            proto = parts[proto_indices[i]]
            if not proto:
                continue
            if len(explanations) >= EXPLAIN_INSTANCES:
                shown.explain_missing = True
                break
            explanation = self._explain(f"{item.path}[{i}]", item.kind.label,
                                        place(proto, f"{item.path}[{i}]", matrices[i]), frame, shown,
                                        label)
            if explanation is None:
                break
            explanations[i] = explanation
        rows = np.concatenate(all_rows) if all_rows else np.zeros(0, np.int64)
        triangles = np.concatenate(all_triangles) if all_triangles else np.zeros((0, 3), np.int64)
        return PrimFrame(positions.astype(np.float32), triangles, binding.weights.astype(np.float32),
                         binding.sky.astype(np.float32), rows, explanations=explanations,
                         loose=self._loose(len(positions), triangles))

    def _loose(self, vertices: int, triangles: np.ndarray) -> np.ndarray | None:
        """The vertices no triangle uses, when the budget decimated (a mesh down to a point or
        two, instances as points): the page draws them as points; None when there are none."""
        if self.ratio >= 1:
            return None
        used = np.zeros(vertices, dtype=bool)
        used[np.asarray(triangles, dtype=np.int64).reshape(-1)] = True
        loose = np.flatnonzero(~used)
        return loose if len(loose) else None

    def _decimated(self, parts) -> tuple[PrototypePart, ...]:
        """The prototype's parts with their points decimated to the budget's share, each
        distinct part once (nested instancers repeat the same arrays)."""
        if self.ratio >= 1:
            return tuple(parts)
        out = []
        for part in parts:
            key = id(part.points)
            cached = self._parts.get(key)
            if cached is None or cached[0].points is not part.points:
                d = cluster(part.points, part.triangles, self.target(len(part.points)))
                cached = (part, d)
                self._parts[key] = cached
            d = cached[1]
            out.append(PrototypePart(np.asarray(part.points)[d.keep], d.triangles, part.to_root))
        return tuple(out)


class _NoTexture(UnreadablePrimError):
    """A prim of a texture bake without a weights texture (per-point fallback): drawn with
    its per-point weights, as any mesh."""


def _only(key: int, value: dict | None) -> dict[int, dict]:
    return {} if value is None else {key: value}


def _uv_islands(uv: np.ndarray, target: int) -> np.ndarray:
    """A group per UV cell, so that decimation never merges vertices whose UVs are far apart
    (the two sides of a seam)."""
    cells = max(1, int(math.sqrt(max(target, 1) / 16)))  # a few dozen points in a UV cell
    q = np.clip(np.floor(np.asarray(uv, dtype=np.float64) * cells), -cells, 2 * cells).astype(np.int64)
    return (q[:, 0] + cells) * (3 * cells + 1) + (q[:, 1] + cells)


def _fit_textures(prims: list[ShownPrim], budget: int) -> tuple[int, int]:
    """Sample the textures every 2nd, 4th, … texel until they fit ``budget`` together;
    returns (texels, texels kept)."""
    textured = [p for p in prims if p.texture is not None]
    texels = sum(p.texture.size ** 2 for p in textured if p.texture is not None)
    step = 1
    while texels and sum(math.ceil(p.texture.size / step) ** 2 for p in textured
                         if p.texture is not None) > budget:
        step *= 2
    for p in textured:
        p.texture_step = step
    return texels, sum(math.ceil(p.texture.size / step) ** 2 for p in textured if p.texture is not None)


def _notes(scene: ViewScene, builder: _Builder) -> list[str]:
    notes = []
    if scene.baked_on_the_fly:
        o = scene.options
        notes.append(f"{scene.source} holds no bindings: baked on the fly in memory (rule {o.rule}, "
                     f"rotation {o.rotation_for(get_rule(o.rule))}, scale {o.scale}); nothing was saved")
    if scene.shown < scene.points:
        notes.append(f"decimated: {scene.shown:,} of {scene.points:,} points shown (budget "
                     f"{scene.budget:,}, --budget POINTS); every point shown is a real point with "
                     "its stored values, the surface between them is coarser")
    if scene.shown_texels < scene.texels:
        notes.append(f"textures sampled: {scene.shown_texels:,} of {scene.texels:,} texels shown "
                     f"(at most {TEXELS_PER_POINT} × the budget)")
    if builder.explained >= EXPLAIN_LIMIT:
        notes.append(f"explanations for the first {EXPLAIN_LIMIT:,} prims and instances only; "
                     "run usdprobe inspect for the others")
    return notes
