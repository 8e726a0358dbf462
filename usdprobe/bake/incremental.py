"""Incremental bakes: recompute only the bindings an edit dirtied, live or between two runs.

Shaped like a chain of Hydra filtering scene indices (research/usd.md §4), in plain Python::

    ObjectsChanged ──> dirty locators ──> fingerprints ──> dirty items ──> bake_stage(paths)
    (LiveBake._changed)  per path: item,   per item and     digest changed,   into the session
                         probe, subtree    probe (hashes,   or meeting a      layer or the
                                           world bounds)    changed probe     edit target

* `LiveBake` listens to a stage's ObjectsChanged notices, turns each changed path into
  dirty items (a mesh's points, topology or transform, an ancestor's transform, a resync of a
  subtree) or a probe re-read, and on `LiveBake.refresh` re-bakes only the items whose result
  can differ; it ignores the notices its own writes cause (a re-entrancy flag, and binding
  properties are filtered by name whoever writes them).
* `incremental_bake` does the same between runs: it compares the fingerprints a previous bake
  stored in its output layer with the stage's, re-bakes the dirty items and copies the others'
  bindings from the previous output (`bake --incremental PREVIOUS`).

Which items a change dirties (`compute_dirty`), given fingerprints before and after:

1. options (rule, rotation, times, …) or usdprobe's version differ, or there are no previous
   fingerprints: every item;
2. an item that is new, or whose digest (world points, topology, instance placements, at every
   bake time) changed;
3. a probe that was added, removed or changed (box, transform, importance, blend distance,
   visibility): every item whose world bounds meet its old or its new world box — a probe
   that reaches neither cannot be a candidate of the item, before or after;
4. ``urp-forward-plus`` only: the stage-wide order is a sort with tolerant ties (relative 1e-6
   on |diagonal|², SPEC §4), which is not transitive, so a changed probe can swap two
   unchanged ones; for every such pair, the items whose bounds meet both. (``urp`` ranks each
   item's own candidates only, so rule 3 covers it.)

Policies: a bake item the stage no longer has loses its binding in the engine's layer; an
item that becomes unreadable is skipped and its binding removed, as a full bake would not
write one. A notice is never answered by authoring inside the callback: `LiveBake` records
the dirty state and calls ``on_dirty`` so the host (usdview) schedules `LiveBake.refresh`.
"""

from __future__ import annotations

import bisect
import time as _time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade

from ..core.selection import forward_plus_order
from ..errors import InputError, UsageError
from ..sink.carry import (
    BINDING_PROPERTIES,
    clear_binding,
    copy_binding,
)
from ..sink.layers import open_layer
from ..source.scene import BakeItem, has_probe_api, renderable_prims
from .fingerprints import (
    Fingerprints,
    FrameReader,
    ItemPrint,
    bake_items,
    fingerprint_items,
    frame_readers,
    item_print,
    options_digest,
    probe_prints,
    read_fingerprints,
    write_fingerprints,
)
from .report import BakedPrim, BakeReport, Note
from .run import BakeOptions, Progress, bake_stage, uninstance

__all__ = ["DirtySet", "LiveBake", "Refresh", "bake_with_fingerprints", "compute_dirty",
           "fingerprint_items", "incremental_bake", "write_fingerprints"]

FORWARD_PLUS = "urp-forward-plus"

# Properties whose value no rule reads: edits to them dirty nothing. (The UV primvar of a
# texture bake and the skinning primvars are read, so primvars are judged one by one.)
_IGNORED_PROPERTIES = frozenset({
    "extent", "normals", "doubleSided", "orientation", "subdivisionScheme", "interpolateBoundary",
    "faceVaryingLinearInterpolation", "triangleSubdivisionRule", "cornerIndices",
    "cornerSharpnesses", "creaseIndices", "creaseLengths", "creaseSharpnesses",
    "reflectionProbe:cubemap", "reflectionProbe:intensity", "reflectionProbe:boxProjection",
    "proxyPrim", *BINDING_PROPERTIES,
})
_IGNORED_PREFIXES = ("material:binding", "primvars:displayColor", "primvars:displayOpacity",
                     "primvars:normals", "primvars:reflectionProbe:", "inputs:", "outputs:", "info:")
# Prim metadata that no rule reads (a change of any other field dirties the subtree).
_IGNORED_PRIM_FIELDS = frozenset({"customData", "documentation", "comment", "kind", "assetInfo",
                                  "displayName", "hidden", "displayGroupOrder", "specifier"})
_IGNORED_LAYER_FIELDS = frozenset({"customLayerData", "documentation", "comment", "defaultPrim",
                                   "startTimeCode", "endTimeCode", "framesPerSecond", "upAxis",
                                   "metersPerUnit", "kilogramsPerUnit", "owner", "colorConfiguration",
                                   "colorManagementSystem"})


# --------------------------------------------------------------------------- dirty sets


@dataclass(frozen=True, slots=True)
class DirtySet:
    """The items to re-bake, each with the first reason found (``options``, ``new``,
    ``inputs``, ``probe <path>`` or ``order <path> <path>``), the items that are gone, and the
    probes that changed."""

    reasons: dict[str, str]
    removed: frozenset[str] = frozenset()
    probes: tuple[str, ...] = ()

    @property
    def paths(self) -> frozenset[str]:
        return frozenset(self.reasons)

    def counts(self) -> dict[str, int]:
        """Dirty items per kind of reason."""
        counts: dict[str, int] = {}
        for reason in self.reasons.values():
            key = reason.split(" ", 1)[0]
            counts[key] = counts.get(key, 0) + 1
        return counts


@dataclass(frozen=True, slots=True)
class _OrderKey:
    """What `forward_plus_order` reads of a volume."""

    path: str
    importance: int
    diagonal_squared: float


def compute_dirty(old: Fingerprints | None, new: Fingerprints, rule: str) -> DirtySet:
    """The items of ``new`` whose binding can differ from the one baked with ``old`` (see the
    module docstring for the rules)."""
    if old is None or old.options != new.options:
        why = "options" if old is not None else "options (no previous fingerprints)"
        return DirtySet({p: why for p in new.items},
                        frozenset(set(old.items) - set(new.items)) if old else frozenset())
    reasons: dict[str, str] = {}
    for path, now in new.items.items():
        before = old.items.get(path)
        if before is None:
            reasons[path] = "new"
        elif before.digest != now.digest or before.kind != now.kind:
            reasons[path] = "inputs"
    def digest(prints, path):
        return prints[path].digest if path in prints else None

    changed = sorted(p for p in set(old.probes) | set(new.probes)
                     if digest(old.probes, p) != digest(new.probes, p))
    paths = list(new.items)
    if paths and changed:
        lo = np.array([new.items[p].lo for p in paths])
        hi = np.array([new.items[p].hi for p in paths])

        def meets(box) -> np.ndarray:
            return np.all(lo <= box.hi, axis=1) & np.all(hi >= box.lo, axis=1)

        for probe in changed:
            hit = np.zeros(len(paths), bool)
            for prints in (old.probes, new.probes):
                if probe in prints:
                    hit |= meets(prints[probe])
            for i in np.flatnonzero(hit):
                reasons.setdefault(paths[i], f"probe {probe}")
        if rule == FORWARD_PLUS:
            for a, b in _reordered_pairs(old, new, set(changed)):
                for i in np.flatnonzero(meets(new.probes[a]) & meets(new.probes[b])):
                    reasons.setdefault(paths[i], f"order {a} {b}")
    return DirtySet(reasons, frozenset(set(old.items) - set(new.items)), tuple(changed))


def _reordered_pairs(old: Fingerprints, new: Fingerprints, changed: set[str]) -> set[tuple[str, str]]:
    """Pairs of unchanged probes whose Forward+ order flipped at some bake time."""
    frames = max((len(p.keys) for p in new.probes.values()), default=0)
    pairs: set[tuple[str, str]] = set()
    for f in range(frames):
        ranks = []
        for prints in (old.probes, new.probes):
            keys = [_OrderKey(p, *v.keys[f]) for p, v in sorted(prints.items())
                    if f < len(v.keys) and v.keys[f] is not None]
            ranks.append({keys[i].path: r for r, i in enumerate(forward_plus_order(keys))})
        common = sorted(p for p in ranks[0] if p in ranks[1] and p not in changed)
        if len(common) < 2:
            continue
        before = np.array([ranks[0][p] for p in common])
        after = np.array([ranks[1][p] for p in common])
        flipped = np.triu((before[:, None] < before[None, :]) != (after[:, None] < after[None, :]), 1)
        pairs.update((common[i], common[j]) for i, j in zip(*np.nonzero(flipped), strict=True))
    return pairs


# --------------------------------------------------------------------------- between runs


def bake_with_fingerprints(stage: Usd.Stage, options: BakeOptions | None = None,
                           progress: Progress | None = None,
                           previous: str | Sdf.Layer | None = None) -> BakeReport:
    """A bake that stores its input fingerprints in the edit target's layer, so that its
    output can serve as PREVIOUS of a later ``--incremental`` bake; with ``previous``, an
    `incremental_bake` over it. (What ``usdprobe bake`` runs.)"""
    options = options or BakeOptions()
    if previous is not None:
        return incremental_bake(stage, previous, options, progress)
    report = bake_stage(stage, options, progress)
    t0 = _time.perf_counter()
    write_fingerprints(stage.GetEditTarget().GetLayer(), fingerprint_items(stage, options))
    report.timings["fingerprint"] = _time.perf_counter() - t0
    return report


def incremental_bake(stage: Usd.Stage, previous: str | Sdf.Layer, options: BakeOptions | None = None,
                     progress: Progress | None = None) -> BakeReport:
    """Bake into the stage's edit target, re-baking only the items whose inputs changed since
    ``previous`` (a bake output of the same input, or its path) and copying the other items'
    bindings from it; the result equals a full bake. Stores the new fingerprints.

    ``report.incremental`` counts the items re-baked (by reason) and reused. A ``previous``
    without fingerprints (an older usdprobe's output) re-bakes everything, with a note.
    """
    options = options or BakeOptions()
    options.validate()
    started = _time.perf_counter()
    previous_layer, previous_file = _previous_layer(previous)
    if options.instancing == "uninstance":
        uninstance(stage, options.time_codes()[0], later=options.time_codes()[1:])
    items, skipped = renderable_prims(stage, options.time_codes()[0], options.time_codes()[1:])
    new = fingerprint_items(stage, options, items)
    old = read_fingerprints(previous_layer)
    dirty = compute_dirty(old, new, options.rule)
    fingerprinted = _time.perf_counter() - started

    target = stage.GetEditTarget()
    layer = target.GetLayer()
    texture_layers = None
    if options.mode == "texture" and previous_file:
        texture_layers = (previous_file, options.texture_layer or layer.realPath,
                          options.texture_folder)
    reused, missing = [], []
    if previous_layer is not layer:
        with Sdf.ChangeBlock():
            for path in new.items:
                if path in dirty.reasons:
                    continue
                spec_path = target.MapToSpecPath(Sdf.Path(path))
                if copy_binding(previous_layer, Sdf.Path(path), layer, spec_path, texture_layers):
                    reused.append(path)
                else:  # skipped by the previous bake: bake again for its reason
                    missing.append(path)
    else:
        reused = [p for p in new.items if p not in dirty.reasons]
    report = bake_stage(stage, options, progress, paths=set(dirty.reasons) | set(missing))
    baked = {b.path: b for b in report.baked}
    kinds = {str(i.prim.GetPath()): i for i in items}
    report.baked = [baked[p] if p in baked else _reused_prim(kinds[p], options)
                    for p in new.items if p in baked or p in reused]
    reported = {n.path for n in report.skipped}
    report.skipped.extend(Note(s.path, s.reason) for s in skipped if s.path not in reported)
    write_fingerprints(layer, new)
    report.incremental = {
        "previous": previous_file or previous_layer.identifier,
        "rebaked": len(baked), "reused": len(reused), "removed": len(dirty.removed),
        "reasons": dirty.counts(), "probesChanged": list(dirty.probes),
    }
    if old is None:
        report.notes.append("the previous output holds no usdprobe fingerprints: everything was re-baked")
    report.timings["fingerprint"] = fingerprinted
    report.timings["total"] = _time.perf_counter() - started
    return report


def _previous_layer(previous: str | Sdf.Layer) -> tuple[Sdf.Layer, str | None]:
    if isinstance(previous, Sdf.Layer):
        return previous, previous.realPath or None
    try:
        layer = open_layer(str(previous), anonymous=True)
    except InputError as exc:
        raise InputError(f"--incremental {exc} (give a previous bake output)") from None
    return layer, str(Path(previous).resolve())


def _reused_prim(item: BakeItem, options: BakeOptions) -> BakedPrim:
    """The report entry of a binding copied from the previous output (as the bake reports it)."""
    prim = item.prim
    rel = prim.GetRelationship("reflectionProbe:probes")
    probes = tuple(str(t) for t in rel.GetTargets()) if rel else ()
    weights = UsdGeom.PrimvarsAPI(prim).GetPrimvar("reflectionProbe:weights")
    interpolation = str(weights.GetInterpolation()) if probes and weights else "none"
    code = options.time_codes()[0]
    if item.kind == "instance":
        points = 1
    elif item.kind == "pointInstancer":
        points = len(UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get(code) or [])
    else:
        points = len(UsdGeom.Mesh(prim).GetPointsAttr().Get(code) or [])
    texture = None
    asset = prim.GetAttribute("primvars:reflectionProbe:weightsTexture")
    if asset and asset.HasAuthoredValue():
        texture = {"asset": asset.Get().path, "reused": True}
    return BakedPrim(str(prim.GetPath()), item.kind, points, probes, interpolation, texture)


# --------------------------------------------------------------------------- live


@dataclass
class _Pending:
    """Dirty locators gathered from notices since the last refresh."""

    items: set[str] = field(default_factory=set)  # items to fingerprint again
    probes: bool = False  # re-read the probes
    traverse: bool = False  # which prims are bake items may have changed
    everything: bool = False  # an unknown dependency changed: fingerprint every item

    def __bool__(self) -> bool:
        return bool(self.items) or self.probes or self.traverse or self.everything


@dataclass(frozen=True, slots=True)
class Refresh:
    """What one `LiveBake.refresh` did."""

    dirty: DirtySet
    fingerprinted: int  # items whose fingerprint was recomputed
    rebaked: tuple[str, ...]
    cleared: tuple[str, ...]  # bindings removed (items gone or now skipped)
    seconds: float
    report: BakeReport | None = None

    @property
    def paths(self) -> frozenset[str]:
        return self.dirty.paths


class LiveBake:
    """Keeps a stage's bindings current in one layer while the stage is edited.

    On creation it bakes every item into ``layer`` (default: the stage's session layer) and
    starts listening to ``Usd.Notice.ObjectsChanged``. Edits mark items dirty; `refresh`
    re-bakes them (``on_dirty(self)`` is called from the notice so that a host can schedule
    it; nothing is authored inside the callback). Use as a context manager, or `close`.
    """

    def __init__(self, stage: Usd.Stage, options: BakeOptions | None = None,
                 layer: Sdf.Layer | None = None,
                 on_dirty: Callable[[LiveBake], None] | None = None):
        options = options or BakeOptions()
        options.validate()
        if options.instancing == "uninstance":
            raise UsageError("a live bake does not uninstance (that would edit the stage's "
                             "instancing); use instancing per-instance")
        self.stage = stage
        self.options = options
        self.layer = layer or stage.GetSessionLayer()
        self.on_dirty = on_dirty
        self.history: list[Refresh] = []
        self._writing = False
        self._pending = _Pending()
        self._items: dict[str, BakeItem] = {}
        self._sorted: list[str] = []
        self.prints = Fingerprints(options_digest(options))
        self._key = None
        self.last = self._refresh(_Pending(everything=True, traverse=True, probes=True), first=True)
        self._key = Tf.Notice.Register(Usd.Notice.ObjectsChanged, self._changed, stage)

    # -- lifetime

    def close(self) -> None:
        """Stop listening (the bindings stay in the layer)."""
        if self._key is not None:
            self._key.Revoke()
            self._key = None

    def __enter__(self) -> LiveBake:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def own_writes(self) -> Iterator[None]:
        """Edits made inside are the host's own bookkeeping (colours, guides), not scene edits."""
        writing, self._writing = self._writing, True
        try:
            yield
        finally:
            self._writing = writing

    @property
    def pending(self) -> bool:
        """Whether edits wait for a `refresh`."""
        return bool(self._pending)

    # -- notices (scene index observer)

    def _changed(self, notice, sender) -> None:
        if self._writing:  # our own writes
            return
        for path in notice.GetResyncedPaths():
            self._note(path, True, notice)
        for path in notice.GetChangedInfoOnlyPaths():
            self._note(path, False, notice)
        if self._pending and self.on_dirty is not None:
            self.on_dirty(self)

    def _note(self, path: Sdf.Path, resync: bool, notice) -> None:
        if path.IsPropertyPath():
            if not _matters(path.name, self.options):
                return
            if path.name in (UsdGeom.Tokens.visibility, UsdGeom.Tokens.purpose):
                self._pending.traverse = True  # which prims are bake items may have changed
            self._locate(path.GetPrimPath(), resync=False)
        elif path == Sdf.Path.absoluteRootPath:
            fields = set(notice.GetChangedFields(path))
            if resync or fields - _IGNORED_LAYER_FIELDS:
                self._pending.everything = self._pending.traverse = self._pending.probes = True
        elif resync:
            self._locate(path, resync=True)
        else:
            fields = set(notice.GetChangedFields(path))
            if fields - _IGNORED_PRIM_FIELDS:  # no fields: an empty over was authored
                self._locate(path, resync=False)

    def _locate(self, prim_path: Sdf.Path, resync: bool) -> None:
        """Dirty locators for one changed prim: the items at or under it (its transform,
        visibility, a resync of the subtree), the item it is inside (an instancer's
        prototypes), the probes; a path reaching none of them is an unknown dependency
        (a skeleton, a prototype's source): every item is fingerprinted again."""
        pending = self._pending
        text = str(prim_path)
        hit = False
        under = self._items_under(text)
        if under:
            pending.items.update(under)
            hit = True
        for prefix in prim_path.GetAncestorsRange():
            if str(prefix) in self._items:
                pending.items.add(str(prefix))
                hit = True
        if any(p == text or p.startswith(text + "/") or text.startswith(p + "/")
               for p in self.prints.probes):
            pending.probes = hit = True
        prim = self.stage.GetPrimAtPath(prim_path)
        if prim and has_probe_api(prim):
            pending.probes = hit = True
        if resync:
            # The traversal finds new bake items and drops removed ones; a probe may have
            # appeared or gone with the subtree. New geometry, transforms and scopes reach
            # nothing else; other new or removed prims (a skeleton, a prototype's source)
            # may be targets of an item's relationships: unknown.
            pending.traverse = pending.probes = True
            if prim and (prim.IsA(UsdGeom.Mesh) or prim.IsA(UsdGeom.PointInstancer) or prim.IsInstance()
                         or prim.GetTypeName() in ("Xform", "Scope", "")):
                hit = True
        if not hit and not (prim and _unrelated(prim)):
            pending.everything = pending.traverse = True

    def _items_under(self, text: str) -> list[str]:
        start = bisect.bisect_left(self._sorted, text)
        found = []
        for path in self._sorted[start:]:
            if path == text or path.startswith(text.rstrip("/") + "/"):
                found.append(path)
            elif path > text + "/\uffff":
                break
        return found

    # -- recompute (filter stages + sink)

    def refresh(self) -> Refresh:
        """Re-bake what the edits since the last refresh dirtied; returns what was done."""
        pending, self._pending = self._pending, _Pending()
        if not pending:
            result = Refresh(DirtySet({}), 0, (), (), 0.0)
        else:
            result = self._refresh(pending)
        self.last = result
        return result

    def rebuild(self) -> Refresh:
        """Fingerprint and re-bake everything (e.g. after options changed)."""
        self._pending = _Pending()
        self.prints = Fingerprints(options_digest(self.options))
        self.last = self._refresh(_Pending(everything=True, traverse=True, probes=True))
        return self.last

    def _refresh(self, pending: _Pending, first: bool = False) -> Refresh:
        started = _time.perf_counter()
        options = self.options
        frames: list[FrameReader] = frame_readers(self.stage, options)
        if pending.traverse or first:
            items = bake_items(self.stage, options)
            self._items = {str(i.prim.GetPath()): i for i in items}
            self._sorted = sorted(self._items)
        uv = options.uv if options.mode == "texture" else None
        todo = self._items if pending.everything else {
            p: i for p, i in self._items.items() if p in pending.items or p not in self.prints.items}
        fresh = {p: item_print(i, frames, uv) for p, i in todo.items()}
        prints: dict[str, ItemPrint] = {p: fresh.get(p) or self.prints.items[p] for p in self._items}
        new = Fingerprints(self.prints.options, prints, probe_prints(frames))
        dirty = compute_dirty(None if first else self.prints, new, options.rule)
        report, cleared = self._write(dirty)
        self.prints = new
        result = Refresh(dirty, len(fresh), tuple(b.path for b in report.baked) if report else (),
                         tuple(cleared), _time.perf_counter() - started, report)
        self.history.append(result)
        return result

    def _write(self, dirty: DirtySet) -> tuple[BakeReport | None, list[str]]:
        """The sink: bake the dirty items into the engine's layer, clear the bindings of items
        that are gone or now skipped. Our own notices are ignored meanwhile."""
        if not dirty.reasons and not dirty.removed:
            return None, []
        stage = self.stage
        target = stage.GetEditTarget()
        stage.SetEditTarget(_edit_target(stage, self.layer))
        self._writing = True
        try:
            report = None
            if dirty.reasons:
                report = bake_stage(stage, self.options, paths=dirty.paths)
            baked = {b.path for b in report.baked} if report else set()
            cleared = []
            gone = sorted(dirty.removed | (dirty.paths - baked))
            with Sdf.ChangeBlock():
                for path in gone:
                    spec_path = stage.GetEditTarget().MapToSpecPath(Sdf.Path(path))
                    if clear_binding(self.layer, spec_path):
                        cleared.append(path)
            return report, cleared
        finally:
            self._writing = False
            stage.SetEditTarget(target)


def _edit_target(stage: Usd.Stage, layer: Sdf.Layer) -> Usd.EditTarget:
    if layer == stage.GetSessionLayer() or layer == stage.GetRootLayer():
        return Usd.EditTarget(layer)
    return stage.GetEditTargetForLocalLayer(layer)


def _matters(name: str, options: BakeOptions) -> bool:
    """Whether an edit of the property ``name`` can change a binding."""
    if name in _IGNORED_PROPERTIES or name.startswith(_IGNORED_PREFIXES):
        return False
    if name.startswith("primvars:") and not name.startswith("primvars:skel:"):
        uv = f"primvars:{options.uv}"
        return options.mode == "texture" and (name == uv or name == uv + ":indices")
    return True


def _unrelated(prim: Usd.Prim) -> bool:
    """Prims no bake input can depend on (shading networks, cameras, lights)."""
    return bool(prim.IsA(UsdShade.Material) or prim.IsA(UsdShade.Shader)
                or prim.IsA(UsdShade.NodeGraph) or prim.IsA(UsdGeom.Camera)
                or prim.HasAPI(UsdLux.LightAPI))

