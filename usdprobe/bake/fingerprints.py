"""Input fingerprints: what every bake item and probe looked like to a bake, as hashes and bounds.

A fingerprint is the scene source's view of one input reduced to a digest (SHA-1 of the
exact arrays the bake consumes: world points, topology, instance placements, probe boxes)
plus the world bounds the selection tests probes against. Two bakes with equal fingerprints
for an item, and equal fingerprints for every probe that can reach it, bind it identically;
that is what `usdprobe.bake.incremental` relies on to re-bake only what changed.

Fingerprints are plain data: `Fingerprints.to_dict` / `from_dict` give the form stored in a
bake output's ``customLayerData["usdprobe:fingerprints"]``. Reading is per item and per time;
nothing here authors.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from .. import __version__
from ..core.selection import ProbeSet
from ..core.volumes import ProbeVolume
from ..source.instances import PrototypeCache, instancer_placements, place
from ..source.scene import BakeItem, read_mesh_arrays, read_mesh_surface, read_probes, renderable_prims

CUSTOM_DATA_KEY = "usdprobe:fingerprints"
FORMAT_VERSION = 1
_EMPTY_LO, _EMPTY_HI = np.full(3, np.inf), np.full(3, -np.inf)


@dataclass(frozen=True, slots=True)
class ItemPrint:
    """One bake item's inputs: kind, digest, and world bounds (the union over the bake times)."""

    kind: str
    digest: str
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True, slots=True)
class ProbePrint:
    """One probe's inputs: digest of its volume at every bake time, the union of its world
    AABBs, and per time its Forward+ ordering keys (importance, |diagonal|²), None where
    it takes no part at that time."""

    digest: str
    lo: np.ndarray
    hi: np.ndarray
    keys: tuple[tuple[int, float] | None, ...]


@dataclass(slots=True)
class Fingerprints:
    """Everything a bake's result depends on, per item and per probe, and the options' digest."""

    options: str
    items: dict[str, ItemPrint] = field(default_factory=dict)
    probes: dict[str, ProbePrint] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The customLayerData form: strings and double arrays only (USD dictionaries)."""
        return {
            "version": FORMAT_VERSION,
            "options": self.options,
            "items": {p: i.digest for p, i in self.items.items()},
            "kinds": {p: i.kind for p, i in self.items.items()},
            "bounds": {p: _vt(np.concatenate([i.lo, i.hi])) for p, i in self.items.items()},
            "probes": {p: {"digest": v.digest, "bounds": _vt(np.concatenate([v.lo, v.hi])),
                           "keys": _vt([x for k in v.keys for x in (k if k else (np.nan, np.nan))])}
                       for p, v in self.probes.items()},
        }

    @classmethod
    def from_dict(cls, data: dict) -> Fingerprints:
        """Inverse of `to_dict`; ValueError when ``data`` is not fingerprints of this format."""
        if not isinstance(data, dict) or data.get("version") != FORMAT_VERSION:
            raise ValueError(f"not usdprobe fingerprints of format {FORMAT_VERSION}")
        items = {}
        for path, digest in dict(data.get("items", {})).items():
            bounds = np.asarray(data["bounds"][path], dtype=np.float64)
            items[path] = ItemPrint(str(data["kinds"][path]), str(digest), bounds[:3], bounds[3:])
        probes = {}
        for path, entry in dict(data.get("probes", {})).items():
            bounds = np.asarray(entry["bounds"], dtype=np.float64)
            flat = np.asarray(entry["keys"], dtype=np.float64).reshape(-1, 2)
            keys = tuple(None if np.isnan(k[0]) else (int(k[0]), float(k[1])) for k in flat)
            probes[path] = ProbePrint(str(entry["digest"]), bounds[:3], bounds[3:], keys)
        return cls(str(data["options"]), items, probes)


def _vt(values) -> Vt.DoubleArray:
    return Vt.DoubleArray.FromNumpy(np.asarray(values, dtype=np.float64).reshape(-1))


def options_digest(options) -> str:
    """Digest of every bake option that shapes a binding, and of usdprobe's version (a new
    version may weigh differently, so its bakes never reuse an older one's)."""
    keys = ("rule", "rotation", "time", "max_probes", "instancing", "frames", "mode",
            "texture_size", "uv", "padding", "primvars")
    text = repr((__version__, *(getattr(options, k) for k in keys)))
    return hashlib.blake2b(text.encode(), digest_size=16).hexdigest()


class _Hasher:
    def __init__(self, kind: str):
        # SHA-1 for speed (1.2 GB/s here, vs 0.9 for BLAKE2b): a change detector, not a seal.
        self._h = hashlib.sha1(kind.encode())

    def add(self, *arrays) -> None:
        for a in arrays:
            a = np.ascontiguousarray(a)  # a view when it already is: hashed without a copy
            self._h.update(repr((a.dtype.str, a.shape)).encode())
            if a.size:
                self._h.update(memoryview(a).cast("B"))

    def text(self, value: str) -> None:
        self._h.update(value.encode())

    def hexdigest(self) -> str:
        return self._h.hexdigest()


@dataclass
class FrameReader:
    """What fingerprinting reads once per bake time (fresh caches: USD's never invalidate)."""

    code: Usd.TimeCode
    xforms: UsdGeom.XformCache
    prototypes: PrototypeCache
    probes: ProbeSet


def frame_readers(stage: Usd.Stage, options) -> list[FrameReader]:
    readers = []
    for code in options.time_codes():
        xforms = UsdGeom.XformCache(code)
        probes, _ = read_probes(stage, code, options.rotation, xforms)
        readers.append(FrameReader(code, xforms, PrototypeCache(code), probes))
    return readers


def bake_items(stage: Usd.Stage, options) -> list[BakeItem]:
    """The items a bake with ``options`` binds (the first bake time decides, as in the bake)."""
    codes = options.time_codes()
    items, _ = renderable_prims(stage, codes[0], codes[1:])
    return items


def item_print(item: BakeItem, frames: Sequence[FrameReader], uv: str | None = None) -> ItemPrint:
    """The fingerprint of one item over the bake times. An item that cannot be read gets the
    digest of its reason (it becomes dirty when it becomes readable) and empty bounds."""
    h = _Hasher(item.kind)
    lo, hi = _EMPTY_LO.copy(), _EMPTY_HI.copy()
    for frame in frames:
        try:
            for surface, extra in _surfaces(item, frame, uv):
                h.add(surface.points, *extra)
                if len(surface.points):
                    lo, hi = np.minimum(lo, surface.lo), np.maximum(hi, surface.hi)
        except ValueError as exc:
            h.text(f"unreadable: {exc}")
    return ItemPrint(item.kind, h.hexdigest(), lo, hi)


def _surfaces(item: BakeItem, frame: FrameReader, uv: str | None):
    """(surface, extra arrays) pairs: what `bake._bind` weighs for the item at one time."""
    prim = item.prim
    if item.kind == "mesh":
        # The points as stored and the matrix determine the world points: hashing those
        # skips the transform, and the matrix maps the local box to (conservative) bounds.
        arrays = read_mesh_arrays(prim, frame.code)
        matrix = np.array(frame.xforms.GetLocalToWorldTransform(prim))
        extra = [matrix, arrays.counts, arrays.indices, arrays.holes]
        if uv:
            extra.extend(_uv_arrays(prim, uv, frame.code))
        yield _LocalPoints(arrays.points, *_world_box(arrays.points, matrix)), extra
        return
    if item.kind == "skinnedMesh":
        surface, arrays = read_mesh_surface(prim, frame.code, frame.xforms, item.skin)
        extra = [arrays.counts, arrays.indices, arrays.holes]
        if uv:
            extra.extend(_uv_arrays(prim, uv, frame.code))
        yield surface, extra
        return
    if item.kind == "instance":
        parts = frame.prototypes.parts(prim)
        matrix = np.array(frame.xforms.GetLocalToWorldTransform(prim))
        yield place(parts, str(prim.GetPath()), matrix), [p.triangles for p in parts]
        return
    matrices, proto_indices, shown, parts = instancer_placements(prim, frame.code, frame.xforms,
                                                                 frame.prototypes)
    yield place((), str(prim.GetPath()), np.eye(4)), [matrices, proto_indices, shown,
                                                      np.array([len(parts)])]
    for i, matrix in enumerate(matrices):
        if shown[i] and 0 <= proto_indices[i] < len(parts) and parts[proto_indices[i]]:
            tris = [p.triangles for p in parts[proto_indices[i]]]
            yield place(parts[proto_indices[i]], f"{prim.GetPath()}[{i}]", matrix), tris


@dataclass(frozen=True, slots=True)
class _LocalPoints:
    """A mesh's stored points with the world bounds they map to (what item_print needs)."""

    points: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def _world_box(points: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of the local AABB's corners: exact without rotation, a superset with it."""
    # One column at a time: reducing interleaved xyz rows is several times slower.
    lo = np.array([points[:, i].min() for i in range(3)], dtype=np.float64)
    hi = np.array([points[:, i].max() for i in range(3)], dtype=np.float64)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    world = corners @ matrix[:3, :3] + matrix[3, :3]
    return world.min(axis=0), world.max(axis=0)


def _uv_arrays(prim: Usd.Prim, uv: str, code: Usd.TimeCode) -> list[np.ndarray]:
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(uv)
    if not primvar:
        return [np.array([0])]
    values = primvar.Get(code)
    indices = primvar.GetIndices(code)
    return [np.asarray(values if values is not None else [], dtype=np.float64),
            np.asarray(indices if indices is not None else [], dtype=np.int64),
            np.frombuffer(str(primvar.GetInterpolation()).encode(), dtype=np.uint8)]


def probe_prints(frames: Sequence[FrameReader]) -> dict[str, ProbePrint]:
    """Fingerprints of every probe taking part at any bake time."""
    per_probe: dict[str, list[ProbeVolume | None]] = {}
    for f, frame in enumerate(frames):
        for volume in frame.probes.volumes:
            per_probe.setdefault(volume.path, [None] * len(frames))[f] = volume
    prints = {}
    for path, volumes in per_probe.items():
        h = _Hasher("probe")
        lo, hi = _EMPTY_LO.copy(), _EMPTY_HI.copy()
        keys = []
        for v in volumes:
            if v is None:
                h.text("absent")
                keys.append(None)
                continue
            h.add(np.array([v.importance, v.blend_distance, float(v.aligned)]), v.origin, v.axes,
                  v.lo, v.hi)
            lo, hi = np.minimum(lo, v.world_lo), np.maximum(hi, v.world_hi)
            keys.append((v.importance, v.diagonal_squared))
        prints[path] = ProbePrint(h.hexdigest(), lo, hi, tuple(keys))
    return prints


def fingerprint_items(stage: Usd.Stage, options, items: Iterable[BakeItem] | None = None,
                      frames: Sequence[FrameReader] | None = None) -> Fingerprints:
    """Fingerprints of every bake item (or of ``items``) and every probe of ``stage``."""
    frames = frame_readers(stage, options) if frames is None else frames
    items = bake_items(stage, options) if items is None else items
    uv = options.uv if options.mode == "texture" else None
    prints = {str(i.prim.GetPath()): item_print(i, frames, uv) for i in items}
    return Fingerprints(options_digest(options), prints, probe_prints(frames))


def write_fingerprints(layer: Sdf.Layer, prints: Fingerprints) -> None:
    """Store ``prints`` in ``layer``'s customLayerData under ``usdprobe:fingerprints``."""
    data = dict(layer.customLayerData)
    data[CUSTOM_DATA_KEY] = prints.to_dict()
    layer.customLayerData = data


def read_fingerprints(layer: Sdf.Layer) -> Fingerprints | None:
    """The fingerprints a bake stored in ``layer``, or None when it has none (or unreadable ones)."""
    data = layer.customLayerData.get(CUSTOM_DATA_KEY)
    if data is None:
        return None
    try:
        return Fingerprints.from_dict(dict(data))
    except (KeyError, TypeError, ValueError):
        return None
