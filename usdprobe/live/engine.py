"""The live engine: keeps a stage's bindings current in one layer while the stage is edited.

Shaped like a chain of Hydra filtering scene indices (research/usd.md §4), in plain Python::

    ObjectsChanged ──> dirty locators ──> fingerprints ──> dirty items ──> bake_stage(paths)
    (LiveBake._changed)  per path: item,   per item and     digest changed,   into the session
                         probe, subtree    probe (hashes,   or meeting a      layer or the
                                           world bounds)    changed probe     edit target

`LiveBake` listens to a stage's ObjectsChanged notices, turns each changed path into dirty
items (a mesh's points, topology or transform, an ancestor's transform, a resync of a
subtree) or a probe re-read, and on `LiveBake.refresh` re-bakes only the items whose result
can differ (`usdprobe.bake.incremental.compute_dirty`); it ignores the notices its own writes
cause (a re-entrancy flag, and binding properties are filtered by name whoever writes them).
A notice is never answered by authoring inside the callback: `LiveBake` records the dirty
state and calls ``on_dirty`` so the host (usdview) schedules `LiveBake.refresh`.
"""

from __future__ import annotations

import bisect
import time as _time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade

from ..bake.fingerprints import Fingerprints, ItemPrint, options_digest, probe_prints, read_item_print
from ..bake.incremental import DirtySet, compute_dirty
from ..bake.options import BakeOptions
from ..bake.plan import bake_items
from ..bake.report import BakeReport
from ..bake.run import bake_stage
from ..core.rules import RULE_PROPERTIES, get_rule
from ..errors import UsageError
from ..sink.binding import BINDING_PROPERTIES
from ..sink.carry import clear_binding
from ..source.instances import shadowed_instances
from ..source.items import read_frames
from ..source.kinds import BakeItem
from ..source.probes import has_probe_api
from ..source.walk import renderable_prims
from ..tokens import BOX_PROJECTION, CUBEMAP, INTENSITY, is_binding_property

HISTORY = 64  # refreshes kept in LiveBake.history

# Properties whose value no rule reads: edits to them dirty nothing. (The UV primvar of a
# texture bake and the skinning primvars are read, so primvars are judged one by one.)
_IGNORED_PROPERTIES = frozenset({
    "extent", "normals", "doubleSided", "orientation", "subdivisionScheme", "interpolateBoundary",
    "faceVaryingLinearInterpolation", "triangleSubdivisionRule", "cornerIndices",
    "cornerSharpnesses", "creaseIndices", "creaseLengths", "creaseSharpnesses",
    CUBEMAP, INTENSITY, BOX_PROJECTION,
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
        if options.instancing == "uninstance":
            raise UsageError("a live bake does not uninstance (that would edit the stage's "
                             "instancing); use instancing per-instance")
        self.stage = stage
        self.options = options
        self.layer = layer or stage.GetSessionLayer()
        self.on_dirty = on_dirty
        # The last refreshes only: a usdview session refreshes for hours.
        self.history: deque[Refresh] = deque(maxlen=HISTORY)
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

    def _refresh(self, pending: _Pending, first: bool = False) -> Refresh:
        started = _time.perf_counter()
        options = self.options
        frames = read_frames(self.stage, options.time_codes(), options.rotation, options.scale)
        if pending.traverse or first:
            codes = options.time_codes()
            items, _ = renderable_prims(self.stage, codes[0], codes[1:])
            items = self._shadow_free(items)
            self._items = {str(i.prim.GetPath()): i for i in items}
            self._sorted = sorted(self._items)
        uv = options.uv if options.mode == "texture" else None
        todo = self._items if pending.everything else {
            p: i for p, i in self._items.items() if p in pending.items or p not in self.prints.items}
        fresh = {p: read_item_print(i, frames, uv) for p, i in todo.items()}
        prints: dict[str, ItemPrint] = {p: fresh.get(p) or self.prints.items[p] for p in self._items}
        rule = get_rule(options.rule)
        new = Fingerprints(self.prints.options, prints, probe_prints(frames, rule))
        dirty = compute_dirty(None if first else self.prints, new, rule)
        report, cleared = self._write(dirty)
        self.prints = new
        result = Refresh(dirty, len(fresh), tuple(b.path for b in report.baked) if report else (),
                         tuple(cleared), _time.perf_counter() - started, report)
        self.history.append(result)
        return result

    def _shadow_free(self, items: list[BakeItem]) -> list[BakeItem]:
        """``items`` after uninstancing, in the engine's layer, the native instances whose
        prototype would show another binding than their root's (as a bake does, so that
        their meshes are fingerprinted and baked per point)."""
        if not shadowed_instances(items):
            return items
        stage, target = self.stage, self.stage.GetEditTarget()
        stage.SetEditTarget(_edit_target(stage, self.layer))
        self._writing = True
        try:
            return bake_items(stage, self.options)[0]
        finally:
            self._writing = False
            stage.SetEditTarget(target)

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
    rule = get_rule(options.rule)
    if name in rule.reads:
        return True  # e.g. godot skips a probe whose intensity is ≤ 0 (SPEC §9)
    if name in RULE_PROPERTIES:
        return False  # a property some rule reads, but not this one
    if name in _IGNORED_PROPERTIES or name.startswith(_IGNORED_PREFIXES) or is_binding_property(name):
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

