"""What a stage's layers held at a bake: each used layer's content digest and a digest of
each of its prim specs, so that a later bake can tell which specs changed
(`usdprobe.source.changes` turns those into the composed prims and the bake items they reach).
Nothing here authors.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import xxhash
from pxr import Sdf, Usd

from ..tokens import is_binding_property


@dataclass(frozen=True, slots=True)
class LayerPrint:
    """One used layer (``identifier``: its `layer_key`): its content ``digest`` and, per prim
    spec path, a digest of that spec's own fields and properties (its children are specs of
    their own); ``specs`` None when they were not taken (a full bake takes the file's digest
    only: reading every spec again costs what reading the items does)."""

    identifier: str
    digest: str
    specs: dict[str, str] | None


def input_layers(stage: Usd.Stage, exclude: Iterable[Sdf.Layer] = ()) -> list[Sdf.Layer]:
    """The layers a stage composes (sublayers, references, payloads, clips), but for the
    session layer and ``exclude`` (the bake's own layer), in a stable order."""
    skip = {layer.identifier for layer in (*exclude, stage.GetSessionLayer())}
    layers = [layer for layer in stage.GetUsedLayers(includeClipLayers=True)
              if layer.identifier not in skip]
    return sorted(layers, key=layer_key)


def layer_key(layer: Sdf.Layer) -> str:
    """What names a layer between runs: its real path (a root layer opened as ``in.usdc`` and
    as ``/abs/in.usdc`` is one file), its identifier when it has no file or carries file format
    arguments (one file read two ways is two layers)."""
    identifier: str = layer.identifier
    return identifier if ":SDF_FORMAT_ARGS:" in identifier or not layer.realPath else layer.realPath


def own_layers(stage: Usd.Stage) -> list[Sdf.Layer]:
    """The layer a bake writes when it is its own (an anonymous output layer over the input),
    for `input_layers` to leave out; an input baked in place is the input."""
    layer = stage.GetEditTarget().GetLayer()
    return [layer] if layer.anonymous else []


def file_digest(layer: Sdf.Layer) -> str | None:
    """A digest of the layer's file when it is saved and unchanged in memory (a read of the
    file, at memory speed), else None (its prim specs tell what it holds)."""
    path = layer.realPath
    if not path or layer.dirty or layer.anonymous:
        return None
    h = xxhash.xxh3_128()
    with open(path, "rb") as file:
        while chunk := file.read(1 << 24):
            h.update(chunk)
    return "file:" + h.hexdigest()


def _value_bytes(value: object) -> bytes | memoryview:
    """The bytes a value hashes by: numeric Vt arrays and Gf values their buffer (no copy),
    anything else its text (small: tokens, strings, list ops). Never Python's ``hash`` (salted
    per process for strings) nor a repr that names an address (list ops'): the digests must
    agree between runs."""
    try:
        return memoryview(value)  # type: ignore[arg-type]
    except TypeError:
        text = repr(value)
        return (str(value) if " at 0x" in text else text).encode()


_PRIM_FIELDS_SKIPPED = frozenset({"properties", "primChildren", "variantSetNames"})
_ATTRIBUTE_FIELDS = ("typeName", "variability", "interpolation", "elementSize", "connectionPaths")


def spec_digests(layer: Sdf.Layer, skip: Callable[[str], bool] = is_binding_property) -> dict[str, str]:
    """Per prim spec of ``layer`` (variants included): a digest of its fields and of each of
    its properties (values, time samples, the metadata the bake reads) but for the properties
    ``skip`` names (the bake's own: an in-place input holds them)."""
    out: dict[str, str] = {"/": _layer_fields(layer)}
    prims: list[Sdf.Path] = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: prims.append(p) if p.IsPrimPath() or p.IsPrimVariantSelectionPath() else None)
    get_prim, get_property = layer.GetPrimAtPath, layer.GetPropertyAtPath
    samples, list_samples = layer.GetNumTimeSamplesForPath, layer.ListTimeSamplesForPath
    for path in prims:
        spec = get_prim(path)
        if spec is None:
            continue
        h = xxhash.xxh3_128()
        for key in sorted(spec.ListInfoKeys()):  # its order differs between runs
            if key not in _PRIM_FIELDS_SKIPPED:
                h.update(key.encode())
                h.update(_value_bytes(spec.GetInfo(key)))
        for name in spec.GetInfo("properties"):
            if skip(name):
                continue
            prop_path = path.AppendProperty(name)
            prop = get_property(prop_path)
            h.update(b"\0" + name.encode())
            if isinstance(prop, Sdf.AttributeSpec):
                h.update(_value_bytes(prop.default))
                for key in _ATTRIBUTE_FIELDS:
                    if prop.HasInfo(key):
                        h.update(key.encode())
                        h.update(_value_bytes(prop.GetInfo(key)))
                if samples(prop_path):
                    for time in list_samples(prop_path):
                        h.update(repr(time).encode())
                        h.update(_value_bytes(layer.QueryTimeSample(prop_path, time)))
            elif prop is not None:  # a relationship: its targets
                h.update(_value_bytes(prop.GetInfo("targetPaths")))
        out[str(path)] = h.hexdigest()
    return out


def _layer_fields(layer: Sdf.Layer) -> str:
    """A digest of the layer's own fields (stage metadata, sublayers and their offsets) but
    for the bake's record in customLayerData."""
    root = layer.pseudoRoot
    h = xxhash.xxh3_128()
    for key in sorted(root.ListInfoKeys()):
        if key not in ("customLayerData", "primChildren", "subLayers", "subLayerOffsets"):
            h.update(key.encode())
            h.update(_value_bytes(root.GetInfo(key)))
    h.update(repr(list(layer.subLayerPaths)).encode())
    h.update(repr([(o.offset, o.scale) for o in layer.subLayerOffsets]).encode())
    return h.hexdigest()


def layer_prints(layers: Iterable[Sdf.Layer], previous: Mapping[str, LayerPrint] | None = None,
                 skip: Callable[[str], bool] = is_binding_property, *,
                 specs: bool = True) -> dict[str, LayerPrint]:
    """The prints of ``layers``, with their spec digests unless ``specs`` is False. A layer
    whose file digest equals its ``previous`` print's (or one this process made) keeps that
    print's spec digests: they cannot have changed. A layer without a file digest (anonymous,
    or edited in memory) is known by its spec digests alone, or not at all (``unknown``)."""
    previous = previous or {}
    out = {}
    for layer in layers:
        digest = file_digest(layer)
        key = layer_key(layer)
        before = previous.get(key) or _recent.get(key)
        table: dict[str, str] | None = None
        if digest is not None and before is not None and before.digest == digest and \
                before.specs is not None:
            table = before.specs
        elif specs:
            table = spec_digests(layer, skip)
        if digest is None:
            digest = "unknown" if table is None else \
                "specs:" + xxhash.xxh3_128(repr(sorted(table.items())).encode()).hexdigest()
        out[key] = print_ = LayerPrint(key, digest, table)
        if digest.startswith("file:") and table is not None and skip is is_binding_property:
            _recent[key] = print_
            while len(_recent) > _RECENT:
                del _recent[next(iter(_recent))]
    return out


_RECENT = 256  # layers whose last print is kept (spec tables: ~100 bytes per prim spec)
_recent: dict[str, LayerPrint] = {}


def changed_specs(old: LayerPrint, new: LayerPrint) -> list[Sdf.Path]:
    """The prim specs added, removed or changed between two prints of one layer (both with
    their spec digests)."""
    before, after = old.specs or {}, new.specs or {}
    paths = set(before) | set(after)
    return [Sdf.Path(p) for p in sorted(paths) if before.get(p) != after.get(p)]
