"""Incremental bakes between runs, and which items a change dirties.

`incremental_bake` compares the fingerprints a previous bake stored in its output layer with
the stage's, re-bakes the dirty items and copies the others' bindings from the previous
output (``bake --incremental PREVIOUS``); the live engine (`usdprobe.live.engine`) uses the
same `compute_dirty` after each edit.

Which items a change dirties (`compute_dirty`), given fingerprints before and after:

1. options (rule, rotation, times, …) or usdprobe's version differ, or there are no previous
   fingerprints: every item;
2. an item that is new, or whose digest (world points, topology, instance placements, at every
   bake time) changed;
3. a probe that was added, removed or changed (box, transform, importance, blend distance,
   visibility): every item whose world bounds meet its old or its new world box — a probe
   that reaches neither cannot be a candidate of the item, before or after;
4. a rule with a stage-wide order whose keys tie within a tolerance (Forward+: URP's relative
   1e-6 on |diagonal|², SPEC §4): a changed probe can swap two unchanged ones; for every such
   pair, the items whose bounds meet both. (``urp`` ranks each item's own candidates only, and
   the SPEC §9 engines compare their keys exactly, so an order between two probes never
   depends on a third: rule 3 covers them.)

Policies: a bake item the stage no longer has loses its binding; an item that becomes
unreadable is skipped and its binding removed, as a full bake would not write one.
"""

from __future__ import annotations

import time as _time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd

from ..core.rules import Rule, get_rule
from ..errors import InputError
from ..sink.carry import copy_binding
from ..sink.layers import open_layer, write_layer_data
from ..sink.texture_file import intact
from ..source.binding_specs import StoredSpec, stored_binding
from ..source.changes import affected_items, changed_prims
from ..source.kinds import BakeItem
from ..source.layer_prints import input_layers, layer_prints, own_layers
from .executors import Executor, in_process
from .fingerprints import (
    Fingerprints,
    ItemPrint,
    fingerprint_entries,
    fingerprint_items,
    read_fingerprints,
)
from .options import BakeOptions
from .plan import Progress, TexturePlace, bake_items
from .report import BakedPrim, BakeReport, Note
from .run import bake_stage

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


def compute_dirty(old: Fingerprints | None, new: Fingerprints, rule: Rule) -> DirtySet:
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
        if rule.stage_order and any(rule.order.tolerant):  # exact orders never swap others
            for a, b in _reordered_pairs(old, new, set(changed), rule):
                for i in np.flatnonzero(meets(new.probes[a]) & meets(new.probes[b])):
                    reasons.setdefault(paths[i], f"order {a} {b}")
    return DirtySet(reasons, frozenset(set(old.items) - set(new.items)), tuple(changed))


def _stage_order(keys: dict[str, tuple[float, ...]], rule: Rule) -> list[str]:
    """Probe paths in ``rule``'s stage-wide order, from their stored order keys."""
    return rule.order.sort(sorted(keys), keys.__getitem__, lambda path: path)


def _reordered_pairs(old: Fingerprints, new: Fingerprints, changed: set[str],
                     rule: Rule) -> set[tuple[str, str]]:
    """Pairs of unchanged probes whose stage-wide order under ``rule`` flipped at some bake
    time."""
    frames = max((len(p.keys) for p in new.probes.values()), default=0)
    pairs: set[tuple[str, str]] = set()
    for f in range(frames):
        ranks = []
        for prints in (old.probes, new.probes):
            keys = {p: key for p, v in prints.items() if f < len(v.keys) and (key := v.keys[f]) is not None}
            ranks.append({p: r for r, p in enumerate(_stage_order(keys, rule))})
        common = sorted(p for p in ranks[0] if p in ranks[1] and p not in changed)
        if len(common) < 2:
            continue
        before = np.array([ranks[0][p] for p in common])
        after = np.array([ranks[1][p] for p in common])
        flipped = np.triu((before[:, None] < before[None, :]) != (after[:, None] < after[None, :]), 1)
        pairs.update((common[i], common[j]) for i, j in zip(*np.nonzero(flipped), strict=True))
    return pairs




def bake_with_fingerprints(stage: Usd.Stage, options: BakeOptions | None = None,
                           progress: Progress | None = None,
                           previous: str | Sdf.Layer | None = None,
                           layer_data: dict | None = None, *, executor: Executor = in_process,
                           textures: TexturePlace | None = None) -> BakeReport:
    """A bake that stores its input fingerprints in the edit target's layer (with the
    ``layer_data`` entries), so that its output can serve as PREVIOUS of a later
    ``--incremental`` bake; with ``previous``, an `incremental_bake` over it. (What
    ``usdprobe bake`` runs.)"""
    options = options or BakeOptions()
    if previous is not None:
        return incremental_bake(stage, previous, options, progress, layer_data,
                                executor=executor, textures=textures)
    # The bake gathers the fingerprints in its own pass over the items (no second read).
    report = bake_stage(stage, options, progress, executor=executor, textures=textures,
                        fingerprints=True)
    # The layers' file digests only: a later incremental bake takes their spec digests.
    prints = replace(report.fingerprints,
                     layers=layer_prints(input_layers(stage, own_layers(stage)), specs=False))
    write_layer_data(stage.GetEditTarget().GetLayer(),
                     {**fingerprint_entries(prints), **(layer_data or {})})
    report.fingerprints = None
    return report


def incremental_bake(stage: Usd.Stage, previous: str | Sdf.Layer, options: BakeOptions | None = None,
                     progress: Progress | None = None, layer_data: dict | None = None, *,
                     executor: Executor = in_process,
                     textures: TexturePlace | None = None) -> BakeReport:
    """Bake into the stage's edit target, re-baking only the items whose inputs changed since
    ``previous`` (a bake output of the same input, or its path) and copying the other items'
    bindings from it; the result equals a full bake. Stores the new fingerprints (and the
    ``layer_data`` entries).

    Only the items that a changed prim spec of the input's layers can reach are read again
    (`usdprobe.source.changes`); the others keep their fingerprints. A binding is copied only
    when it is, digest for digest, the one the previous bake wrote (and its texture files
    exist); otherwise it is re-baked (reason ``binding``). ``report.incremental`` counts the
    items read, re-baked (by reason) and reused. A ``previous`` without fingerprints (an older
    usdprobe's output) re-bakes everything, with a note.
    """
    options = options or BakeOptions()
    rule = get_rule(options.rule)
    started = _time.perf_counter()
    previous_layer, previous_file = _previous_layer(previous)
    old = read_fingerprints(previous_layer)
    walked = bake_items(stage, options)  # may turn instancing off: before the diff
    items, skipped, _ = walked
    layers = layer_prints(input_layers(stage, own_layers(stage)), old.layers if old else None)
    changed = changed_prims(stage, old.layers, layers) if old and old.layers else None
    read = None if changed is None else affected_items(stage, items, changed)
    new = replace(fingerprint_items(stage, options, items, known=old.items if old else None,
                                    read=read), layers=layers)
    dirty = compute_dirty(old, new, rule)
    reasons = dict(dirty.reasons)
    stored: dict[str, StoredSpec] = {}
    if old is not None:
        folders: dict[Path, bool] = {}
        for path in new.items:
            if path in reasons:
                continue
            recorded = old.items[path].binding
            found = _proven(previous_layer, previous_file, path, recorded, options, folders) \
                if recorded else None
            if found is not None:
                stored[path] = found
            else:  # skipped then and unchanged since (skipped again, with its reason), or edited
                reasons[path] = "binding" if recorded else "unbound"
    fingerprinted = _time.perf_counter() - started

    target = stage.GetEditTarget()
    layer = target.GetLayer()
    texture_layers = None
    if options.mode == "texture" and previous_file:
        texture_layers = (previous_file, textures.layer if textures else layer.realPath,
                          textures.folder if textures else None)
    reused = [p for p in new.items if p not in reasons]
    if previous_layer is not layer:
        with Sdf.ChangeBlock():
            for path in reused:
                copy_binding(previous_layer, Sdf.Path(path), layer,
                             target.MapToSpecPath(Sdf.Path(path)), texture_layers)
    report = bake_stage(stage, options, progress, paths=set(reasons), executor=executor,
                        textures=textures, fingerprints=True, walked=walked)
    baked = {b.path: b for b in report.baked}
    kinds = {i.path: i for i in items}
    report.baked = [baked[p] if p in baked else _reused_prim(kinds[p], new.items[p], stored[p])
                    for p in new.items if p in baked or p in reused]
    reported = {n.path for n in report.skipped}
    report.skipped.extend(Note(s.path, s.reason) for s in skipped if s.path not in reported)
    write_layer_data(layer, {**fingerprint_entries(_merged(new, old, report.fingerprints, reused)),
                             **(layer_data or {})})
    report.fingerprints = None
    counts = dict(Counter(r.split(" ", 1)[0] for r in reasons.values()))
    report.incremental = {
        "previous": previous_file or previous_layer.identifier,
        "read": len(new.items) if read is None or old is None else
        len(read | (set(new.items) - set(old.items))),
        "rebaked": len(baked), "reused": len(reused), "removed": len(dirty.removed),
        "reasons": counts, "probesChanged": list(dirty.probes),
    }
    if old is None:
        report.notes.append("the previous output holds no usdprobe fingerprints: everything was re-baked")
    report.timings["fingerprint"] = fingerprinted
    report.timings["total"] = _time.perf_counter() - started
    return report


def _proven(layer: Sdf.Layer, layer_file: str | None, path: str, recorded: str,
            options: BakeOptions, folders: dict[Path, bool]) -> StoredSpec | None:
    """The binding of ``path`` in the previous output ``layer`` when it is the one its bake
    recorded: the same digest (`usdprobe.source.binding_specs`), and every texture file it
    names on disk, in a folder that still holds what was written (``folders`` remembers each
    folder's verdict); else None."""
    stored = stored_binding(layer, Sdf.Path(path))
    if stored is None or stored.digest != recorded:
        return None
    if options.mode == "texture":
        base = Path(layer_file).parent if layer_file else Path.cwd()
        for asset in stored.textures:
            file = base / asset
            if file.parent not in folders:
                folders[file.parent] = intact(file.parent)
            if not (folders[file.parent] and file.is_file()):
                return None
    return stored


def _merged(new: Fingerprints, old: Fingerprints | None, baked: Fingerprints | None,
            reused: list[str]) -> Fingerprints:
    """The fingerprints to store: the re-baked items' from their bake (with the digests of the
    bindings it wrote), the reused ones' with the digest of the binding copied."""
    items = dict(new.items)
    if baked is not None:
        items.update((p, print_) for p, print_ in baked.items.items() if p in items)
    if old is not None:
        for path in reused:
            items[path] = replace(items[path], binding=old.items[path].binding)
    return replace(new, items=items)


def _previous_layer(previous: str | Sdf.Layer) -> tuple[Sdf.Layer, str | None]:
    if isinstance(previous, Sdf.Layer):
        return previous, previous.realPath or None
    try:
        layer = open_layer(str(previous), anonymous=True)
    except InputError as exc:
        raise InputError(f"--incremental {exc} (give a previous bake output)") from None
    return layer, str(Path(previous).resolve())


def _reused_prim(item: BakeItem, print_: ItemPrint, stored: StoredSpec) -> BakedPrim:
    """The report entry of a binding copied from the previous output (as the bake reports it)."""
    texture = {"asset": stored.textures[0], "reused": True} if stored.textures else None
    return BakedPrim(item.path, item.kind, print_.elements, stored.targets, stored.interpolation,
                     texture)
