"""Input fingerprints: what every bake item and probe looked like to a bake, as hashes and bounds.

A fingerprint is the scene source's view of one input reduced to a digest (xxh3-128 of the
exact arrays the bake consumes: world points, topology, instance placements, probe boxes)
plus the world bounds the selection tests probes against; the options digest is a blake2b of
the options that shape a binding and usdprobe's version. Two bakes with equal fingerprints
for an item, and equal fingerprints for every probe that can reach it, bind it identically;
that is what `usdprobe.bake.incremental` relies on to re-bake only what changed.

Fingerprints are plain data: `Fingerprints.to_dict` / `from_dict` give the form stored in a
bake output's ``customLayerData["usdprobe:fingerprints"]``. Reading is per item and per time;
nothing here authors.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Collection, Container, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import xxhash
from pxr import Sdf, Usd, Vt

from .. import __version__
from ..core.rules import RULE_PROPERTIES, Rule, get_rule
from ..core.volumes import ProbeVolume
from ..errors import UnreadablePrimError
from ..source.items import Frame, ItemGeometry, read_frames, read_item
from ..source.kinds import BakeItem
from ..source.layer_prints import LayerPrint
from ..source.walk import renderable_prims
from ..tokens import BLEND_NEGATIVE, BLEND_POSITIVE, FALLOFF, INTENSITY, WEIGHT
from .options import BakeOptions, recorded_fields

CUSTOM_DATA_KEY = "usdprobe:fingerprints"
# 2: digests of the item reader's inputs (source.items); 3: items as arrays; 4: packed headers;
# 5: each rule's own order keys (urp's, the engines' float32 ones, SPEC §9 v3); 6: the input's
# layers (content and prim-spec digests) and each binding's digest as written
FORMAT_VERSION = 6
_EMPTY_LO, _EMPTY_HI = np.full(3, np.inf), np.full(3, -np.inf)


@dataclass(frozen=True, slots=True)
class ItemPrint:
    """One bake item's inputs: kind, digest, and world bounds (the union over the bake times);
    ``binding``: the digest of the binding the bake wrote for it (`core.binding_digest`),
    empty when it wrote none (the item was skipped); ``elements``: its binding's tuples
    (points, 1 or instances; the most over the bake times), as the report counts them."""

    kind: str
    digest: str
    lo: np.ndarray
    hi: np.ndarray
    binding: str = ""
    elements: int = 0


@dataclass(frozen=True, slots=True)
class ProbePrint:
    """One probe's inputs: digest of its volume at every bake time, the union of its world
    AABBs, and per time its stage-wide ordering keys — Forward+'s (importance, |diagonal|²),
    or an engine rule's own (SPEC §9) — None where
    it takes no part at that time."""

    digest: str
    lo: np.ndarray
    hi: np.ndarray
    keys: tuple[tuple[float, ...] | None, ...]


@dataclass(slots=True)
class Fingerprints:
    """Everything a bake's result depends on, per item and per probe, and the options' digest."""

    options: str
    items: dict[str, ItemPrint] = field(default_factory=dict)
    probes: dict[str, ProbePrint] = field(default_factory=dict)
    layers: dict[str, LayerPrint] = field(default_factory=dict)  # the input's, by identifier

    def to_dict(self) -> dict:
        """The customLayerData form: strings, arrays and small dictionaries only. Items are
        parallel columns (paths, digests, kinds, bounds): a dictionary entry per item costs
        USD ~10 µs to set and more to save and read. The text columns are single strings,
        one line per item: a string array costs usdc a token per element (10k items: 22 ms
        to set and save against 4 ms)."""
        paths = list(self.items)
        prints = list(self.items.values())
        bounds = np.concatenate([np.array([i.lo for i in prints]).reshape(-1, 3),
                                 np.array([i.hi for i in prints]).reshape(-1, 3)], axis=1)
        return {
            "version": FORMAT_VERSION,
            "options": self.options,
            "items": {"paths": _lines(paths), "digests": _lines([i.digest for i in prints]),
                      "kinds": _lines([i.kind for i in prints]),
                      "bindings": _lines([i.binding for i in prints]),
                      "elements": Vt.IntArray([i.elements for i in prints]),
                      "bounds": _vt(bounds)},
            "probes": self._probe_table(),
            "layers": self._layer_table(),
        }

    def _layer_table(self) -> dict:
        """The input's layers as columns too: identifiers and content digests, then every
        prim spec's path and digest, with the index of its layer."""
        layers = list(self.layers.values())
        tables = [lp.specs or {} for lp in layers]
        return {"identifiers": _lines([lp.identifier for lp in layers]),
                "digests": _lines([lp.digest for lp in layers]),
                "specsTaken": Vt.BoolArray([lp.specs is not None for lp in layers]),
                "specLayer": Vt.IntArray([i for i, t in enumerate(tables) for _ in t]),
                "specPaths": _lines([p for t in tables for p in t]),
                "specDigests": _lines([d for t in tables for d in t.values()])}

    def _probe_table(self) -> dict:
        """Probes as parallel arrays too: per probe its digest, bounds and, per bake time,
        whether it takes part (1, else NaN) and its order keys, all of one width (one rule's
        keys; none for a rule without an order, as bevy's sum)."""
        prints = list(self.probes.values())
        width = next((len(k) for v in prints for k in v.keys if k is not None), 0)
        frames = max((len(v.keys) for v in prints), default=0)
        absent = (np.nan,) * (width + 1)

        def at(v: ProbePrint, f: int) -> tuple[float, ...]:
            key = v.keys[f] if f < len(v.keys) else None
            return absent if key is None else (1.0, *key)

        keys = [x for v in prints for f in range(frames) for x in at(v, f)]
        return {"paths": Vt.StringArray(list(self.probes)),
                "digests": Vt.StringArray([v.digest for v in prints]),
                "bounds": _vt(np.array([np.concatenate([v.lo, v.hi]) for v in prints]).reshape(-1)),
                "keys": _vt(keys), "keyWidth": width, "frames": frames}

    @classmethod
    def from_dict(cls, data: dict) -> Fingerprints:
        """Inverse of `to_dict`; ValueError when ``data`` is not fingerprints of this format."""
        if not isinstance(data, dict) or data.get("version") != FORMAT_VERSION:
            raise ValueError(f"not usdprobe fingerprints of format {FORMAT_VERSION}")
        table = dict(data.get("items", {}))
        paths, digests, kinds, bindings = (_split_lines(table.get(k, ""))
                                           for k in ("paths", "digests", "kinds", "bindings"))
        bounds = np.asarray(table.get("bounds", ()), dtype=np.float64).reshape(-1, 6)
        if not len(paths) == len(digests) == len(kinds) == len(bounds):
            raise ValueError("fingerprint item arrays of different lengths")
        elements = list(table.get("elements", ()))
        if not len(bindings) == len(elements) == len(paths):
            raise ValueError("fingerprint item arrays of different lengths")
        items = {str(path): ItemPrint(str(kind), str(digest), box[:3].copy(), box[3:].copy(),
                                      binding, int(count))
                 for path, digest, kind, box, binding, count in zip(paths, digests, kinds, bounds,
                                                                    bindings, elements, strict=True)}
        table = dict(data.get("probes", {}))
        paths, digests = (list(table.get(k, ())) for k in ("paths", "digests"))
        width, frames = int(table.get("keyWidth", 0)), int(table.get("frames", 0))
        boxes = np.asarray(table.get("bounds", ()), dtype=np.float64).reshape(-1, 6)
        keys = np.asarray(table.get("keys", ()), dtype=np.float64).reshape(len(paths), frames,
                                                                           width + 1)
        if not len(paths) == len(digests) == len(boxes):
            raise ValueError("fingerprint probe arrays of different lengths")
        probes = {str(path): ProbePrint(str(digest), box[:3].copy(), box[3:].copy(),
                                        tuple(None if np.isnan(k[0]) else tuple(map(float, k[1:]))
                                              for k in rows))
                  for path, digest, box, rows in zip(paths, digests, boxes, keys, strict=True)}
        return cls(str(data["options"]), items, probes, _layers_from(dict(data.get("layers", {}))))


def _layers_from(table: dict) -> dict[str, LayerPrint]:
    identifiers, digests = _split_lines(table.get("identifiers", "")), _split_lines(table.get("digests", ""))
    taken = list(table.get("specsTaken", ()))
    owners = list(table.get("specLayer", ()))
    paths, specs = _split_lines(table.get("specPaths", "")), _split_lines(table.get("specDigests", ""))
    if not len(identifiers) == len(digests) == len(taken) or not len(owners) == len(paths) == len(specs):
        raise ValueError("fingerprint layer arrays of different lengths")
    tables: list[dict[str, str]] = [{} for _ in identifiers]
    for owner, path, digest in zip(owners, paths, specs, strict=True):
        tables[int(owner)][path] = digest
    return {i: LayerPrint(i, d, t if k else None)
            for i, d, t, k in zip(identifiers, digests, tables, taken, strict=True)}


def _lines(values: Sequence[str]) -> str:
    """One string of one line per value (paths, digests and kinds hold no newline)."""
    return "\n".join(values)


def _split_lines(text) -> list[str]:
    if not isinstance(text, str):
        raise ValueError("fingerprint item columns are not strings")
    return text.split("\n") if text else []


def _vt(values) -> Vt.DoubleArray:
    return Vt.DoubleArray.FromNumpy(np.asarray(values, dtype=np.float64).reshape(-1))


def options_digest(options: BakeOptions) -> str:
    """Digest of every bake option that shapes a binding (`recorded_fields`), of usdprobe's
    version (a new version may weigh differently, so its bakes never reuse an older one's)
    and, in texture mode, of the texture file format (SPEC §5 v3 pads files to RGB: files of
    an earlier format are re-made)."""
    from ..sink.texture_file import TEXTURE_FORMAT

    texture = (TEXTURE_FORMAT,) if options.mode == "texture" else ()
    text = repr((__version__, *(getattr(options, name) for name, _ in recorded_fields()),
                 *texture))
    return hashlib.blake2b(text.encode(), digest_size=16).hexdigest()


class _Hasher:
    def __init__(self, kind: str):
        # xxh3: a change detector, not a seal — ~18 GB/s here against SHA-1's 1.2, so hashing
        # every point the bake reads costs a few percent of the bake, not a quarter.
        self._h = xxhash.xxh3_128(kind.encode())

    def add(self, *arrays) -> None:
        flat = [a if isinstance(a, np.ndarray) and a.flags.c_contiguous else np.ascontiguousarray(a)
                for a in arrays]
        # One header for all (dtypes and shapes tell where one array ends), then the bytes.
        self._h.update(_array_header(flat))
        for a in flat:
            if a.size:
                self._h.update(a.data)

    def text(self, value: str) -> None:
        self._h.update(value.encode())

    def hexdigest(self) -> str:
        return self._h.hexdigest()


def item_print(item: BakeItem, geometries: Sequence[ItemGeometry | str]) -> ItemPrint:
    """The fingerprint of one item from what `read_item` gave at each bake time (a string:
    the reason it could not be read then; it becomes dirty when it becomes readable)."""
    kind = str(item.kind)
    h = _Hasher(kind)
    if len(geometries) == 1 and not isinstance(geometries[0], str):  # one frame: its bounds
        h.add(*geometries[0].inputs)
        lo, hi = geometries[0].bounds
        return ItemPrint(kind, h.hexdigest(), lo, hi, elements=_elements(geometries[0]))
    lo, hi = _EMPTY_LO.copy(), _EMPTY_HI.copy()
    elements = 0
    for geometry in geometries:
        if isinstance(geometry, str):
            h.text(f"unreadable: {geometry}")
            continue
        h.add(*geometry.inputs)
        g_lo, g_hi = geometry.bounds
        lo, hi = np.minimum(lo, g_lo), np.maximum(hi, g_hi)
        elements = max(elements, _elements(geometry))
    return ItemPrint(kind, h.hexdigest(), lo, hi, elements=elements)


def _elements(geometry: ItemGeometry) -> int:
    """The binding's tuples at one time: the points of a per-point kind, else its surfaces."""
    surfaces = geometry.surfaces
    if geometry.item.kind.per_point and surfaces[0] is not None:
        return len(surfaces[0].points)
    return len(surfaces)


def _array_header(flat: Sequence[np.ndarray]) -> bytes:
    """The header `_Hasher.add` feeds before the arrays' bytes: their dtypes ("<f4…"), then
    each one's number of dimensions and shape as int64s (packed: a repr costs twice as much)."""
    sizes = [x for a in flat for x in (a.ndim, *a.shape)]
    codes = b"".join([_DTYPE_CODES.get(a.dtype) or _dtype_code(a.dtype) for a in flat])
    return codes + struct.pack(f"<{len(sizes)}q", *sizes)


_DTYPE_CODES: dict[np.dtype, bytes] = {}  # dtype.str builds a new string on every call


def _dtype_code(dtype: np.dtype) -> bytes:
    code = _DTYPE_CODES[dtype] = dtype.str.encode()
    return code


def read_item_print(item: BakeItem, frames: Sequence[Frame], uv: str | None = None) -> ItemPrint:
    """Read ``item`` at every frame and fingerprint it (without weighing it)."""
    geometries: list[ItemGeometry | str] = []
    for frame in frames:
        try:
            geometries.append(read_item(item, frame, uv))
        except UnreadablePrimError as exc:
            geometries.append(str(exc))
    return item_print(item, geometries)


def probe_prints(frames: Sequence[Frame], rule: Rule) -> dict[str, ProbePrint]:
    """Fingerprints of every probe taking part at any bake time; their bounds reach what the
    probe can weigh under ``rule`` and their keys are the rule's order keys (a bake's
    fingerprints are only compared with those of a bake of the same options)."""
    segments = [_probe_segments(frame.probes.volumes, rule.reads) for frame in frames]
    per_probe: dict[str, list[int | None]] = {}
    for f, frame in enumerate(frames):
        for i, volume in enumerate(frame.probes.volumes):
            per_probe.setdefault(volume.path, [None] * len(frames))[f] = i
    views = [rule.probes(frame.probes) for frame in frames]
    prints = {}
    for path, indices in per_probe.items():
        h = xxhash.xxh3_128(b"probe")
        lo, hi = _EMPTY_LO, _EMPTY_HI
        keys: list[tuple[float, ...] | None] = []
        for f, index in enumerate(indices):
            if index is None:
                h.update(b"absent")
                keys.append(None)
                continue
            i, view = index, views[f]
            h.update(segments[f][i])
            lo, hi = np.minimum(lo, view.reach_lo[i]), np.maximum(hi, view.reach_hi[i])
            keys.append(view.keys[i])
        prints[path] = ProbePrint(h.hexdigest(), lo, hi, tuple(keys))
    return prints


def _header(*shapes: tuple[int, ...]) -> np.ndarray:
    """`_Hasher.add`'s header of float64 arrays of ``shapes``, as bytes."""
    return np.frombuffer(_array_header([np.zeros(shape) for shape in shapes]), np.uint8)


_VOLUME_HEADER, _FIELDS_HEADER = _header((3,), (3,), (3, 3), (3,), (3,)), _header((34,))


def _probe_segments(volumes: Sequence[ProbeVolume], reads: Collection[str] = RULE_PROPERTIES) -> list[bytes]:
    """What `_Hasher.add` feeds for each volume at one time (its values, then the §9 fields
    when it has them: two calls), stacked over all volumes in one numpy pass. The properties
    only some rules read count only when ``reads`` (the rule's) holds them: an edit of a
    probe's intensity under ``urp`` changes no fingerprint, and re-bakes nothing."""
    out = [b"".join(_segment(arrays) for arrays in _volume_values(v)) if v.fields is None else b""
           for v in volumes]
    stacked = [i for i, v in enumerate(volumes) if v.fields is not None]
    if not stacked:
        return out
    vs = [volumes[i] for i in stacked]
    fs = [v.fields for v in vs if v.fields is not None]
    p = len(vs)

    def rows(values, width: int) -> np.ndarray:
        return np.asarray(values, dtype=np.float64).reshape(p, width)

    scalars = rows([(v.importance, v.blend_distance, float(v.aligned)) for v in vs], 3)
    fields_scalars = rows([(f.blend_distance, float(f.sphere), f.radius, f.weight,
                            np.nan if f.falloff is None else f.falloff, f.intensity)
                           for f in fs], 6)
    digest = np.concatenate([rows([f.matrix for f in fs], 16), rows([f.box_size for f in fs], 3),
                             rows([f.box_offset for f in fs], 3),
                             rows([f.blend_positive for f in fs], 3),
                             rows([f.blend_negative for f in fs], 3), fields_scalars], axis=1)
    # The columns of `ProbeFields.digest_values`: matrix 0–15, boxSize 16–18, boxOffset 19–21,
    # per-face blends 22–24 and 25–27, then blend, sphere, radius, weight, falloff, intensity.
    unread = [(slice(22, 25), BLEND_POSITIVE), (slice(25, 28), BLEND_NEGATIVE),
              (slice(31, 32), WEIGHT), (slice(32, 33), FALLOFF), (slice(33, 34), INTENSITY)]
    for cells, name in unread:
        if name not in reads:
            digest[:, cells] = 0.0
    columns = [np.broadcast_to(_VOLUME_HEADER, (p, len(_VOLUME_HEADER))), scalars,
               rows([v.origin for v in vs], 3), rows([v.axes for v in vs], 9),
               rows([v.lo for v in vs], 3), rows([v.hi for v in vs], 3),
               np.broadcast_to(_FIELDS_HEADER, (p, len(_FIELDS_HEADER))), digest]
    table = np.concatenate([c if c.dtype == np.uint8 else c.view(np.uint8) for c in columns], axis=1)
    for i, row in zip(stacked, table, strict=True):
        out[i] = row.tobytes()
    return out


def _volume_values(v: ProbeVolume) -> list[tuple[np.ndarray, ...]]:
    """The arrays a probe's fingerprint hashes at one time, per `_Hasher.add` call."""
    calls: list[tuple[np.ndarray, ...]] = [
        (np.array([v.importance, v.blend_distance, float(v.aligned)]), v.origin, v.axes, v.lo, v.hi)]
    if v.fields is not None:  # SPEC §9 properties and the transform the engine rules read
        calls.append((v.fields.digest_values(),))
    return calls


def _segment(arrays: Sequence[np.ndarray]) -> bytes:
    """The bytes one `_Hasher.add` call feeds for ``arrays``."""
    flat = [np.ascontiguousarray(a) for a in arrays]
    return _array_header(flat) + b"".join(a.tobytes() for a in flat if a.size)


def fingerprint_items(stage: Usd.Stage, options: BakeOptions, items: Iterable[BakeItem] | None = None,
                      frames: Sequence[Frame] | None = None,
                      known: Mapping[str, ItemPrint] | None = None,
                      read: Container[str] | None = None) -> Fingerprints:
    """Fingerprints of ``items`` (default: every bake item) and of every probe of ``stage``
    (a bake gathers the same in its own pass: `bake_stage` with ``fingerprints``). With
    ``known`` prints (a previous bake's) and the paths to ``read``, an item in ``known`` but
    not in ``read`` keeps its known print unread: nothing it composes changed."""
    codes = options.time_codes()
    frames = read_frames(stage, codes, options.rotation, options.scale) if frames is None else frames
    if items is None:
        items, _ = renderable_prims(stage, codes[0], codes[1:])
    uv = options.uv if options.mode == "texture" else None
    kept = known if known is not None and read is not None else {}
    unread = read if read is not None else ()
    prints: dict[str, ItemPrint] = {}
    for item in items:
        before = kept.get(item.path)
        prints[item.path] = before if before is not None and item.path not in unread else \
            read_item_print(item, frames, uv)
    return Fingerprints(options_digest(options), prints, probe_prints(frames, get_rule(options.rule)))


def fingerprint_entries(prints: Fingerprints) -> dict:
    """The customLayerData entry that stores ``prints`` (`usdprobe.sink.layers.write_layer_data`)."""
    return {CUSTOM_DATA_KEY: prints.to_dict()}


def read_fingerprints(layer: Sdf.Layer) -> Fingerprints | None:
    """The fingerprints a bake stored in ``layer``, or None when it has none (or unreadable ones)."""
    data = layer.customLayerData.get(CUSTOM_DATA_KEY)
    if data is None:
        return None
    try:
        return Fingerprints.from_dict(dict(data))
    except (KeyError, TypeError, ValueError, IndexError):
        return None
