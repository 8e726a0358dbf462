"""What changed in a stage's layers since a bake: each used layer's content digest, a digest
of each of its prim specs, and which composed prims depend on the specs that changed.

An incremental bake compares these with the ones the previous bake stored
(`usdprobe.bake.incremental`): a layer whose content digest is unchanged changed nothing; in a
changed layer, only the prim specs whose digest differs (added or removed ones included)
changed, and USD's own dependency tracking (the stage's Pcp cache) says which composed prims
compose them — through references, inherits, payloads or instancing, as the bake reads them.
Nothing here authors.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import xxhash
from pxr import Pcp, Sdf, Usd

from ..tokens import is_binding_property


@dataclass(frozen=True, slots=True)
class LayerPrint:
    """One used layer: its content ``digest`` and, per prim spec path, a digest of that spec's
    own fields and properties (its children are specs of their own)."""

    identifier: str
    digest: str
    specs: dict[str, str]


def input_layers(stage: Usd.Stage, exclude: Iterable[Sdf.Layer] = ()) -> list[Sdf.Layer]:
    """The layers a stage composes (sublayers, references, payloads, clips), but for the
    session layer and ``exclude`` (the bake's own layer), in a stable order."""
    skip = {layer.identifier for layer in (*exclude, stage.GetSessionLayer())}
    layers = [layer for layer in stage.GetUsedLayers(includeClipLayers=True)
              if layer.identifier not in skip]
    return sorted(layers, key=lambda layer: layer.identifier)


def content_digest(layer: Sdf.Layer) -> str:
    """A digest of what the layer holds: its file's bytes when it is saved and unchanged in
    memory (a read of the file, at memory speed), else its text."""
    path = layer.realPath
    if path and not layer.dirty and not layer.anonymous:
        h = xxhash.xxh3_128()
        with open(path, "rb") as file:
            while chunk := file.read(1 << 24):
                h.update(chunk)
        return "file:" + h.hexdigest()
    return "text:" + xxhash.xxh3_128(layer.ExportToString().encode()).hexdigest()


def _value_bytes(value: object) -> bytes:
    """The bytes a value hashes by: Vt arrays hash their contents in C++ (``hash``), anything
    else its repr (small: tokens, matrices, list ops)."""
    try:
        return hash(value).to_bytes(8, "little", signed=True)
    except TypeError:
        return repr(value).encode()


_PRIM_FIELDS_SKIPPED = frozenset({"properties", "primChildren", "variantSetNames"})
_ATTRIBUTE_FIELDS = ("typeName", "variability", "interpolation", "elementSize", "connectionPaths")


def spec_digests(layer: Sdf.Layer, skip: Callable[[str], bool] = is_binding_property) -> dict[str, str]:
    """Per prim spec of ``layer`` (variants included): a digest of its fields and of each of
    its properties (values, time samples, the metadata the bake reads) but for the properties
    ``skip`` names (the bake's own: an in-place input holds them)."""
    out: dict[str, str] = {}
    prims: list[Sdf.Path] = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: prims.append(p) if p.IsPrimOrPrimVariantSelectionPath() else None)
    get_prim, get_property = layer.GetPrimAtPath, layer.GetPropertyAtPath
    samples, list_samples = layer.GetNumTimeSamplesForPath, layer.ListTimeSamplesForPath
    for path in prims:
        spec = get_prim(path)
        if spec is None:
            continue
        h = xxhash.xxh3_128()
        for key in spec.ListInfoKeys():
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
                h.update(repr(prop.targetPathList).encode())
        out[str(path)] = h.hexdigest()
    return out


def layer_prints(layers: Iterable[Sdf.Layer], previous: dict[str, LayerPrint] | None = None,
                 skip: Callable[[str], bool] = is_binding_property) -> dict[str, LayerPrint]:
    """The prints of ``layers``; a layer whose content digest equals its ``previous`` print's
    keeps that print's spec digests (they cannot have changed)."""
    previous = previous or {}
    out = {}
    for layer in layers:
        digest = content_digest(layer)
        before = previous.get(layer.identifier)
        specs = before.specs if before is not None and before.digest == digest else \
            spec_digests(layer, skip)
        out[layer.identifier] = LayerPrint(layer.identifier, digest, specs)
    return out


def changed_specs(old: LayerPrint, new: LayerPrint) -> list[Sdf.Path]:
    """The prim specs added, removed or changed between two prints of one layer."""
    paths = set(old.specs) | set(new.specs)
    return [Sdf.Path(p) for p in sorted(paths) if old.specs.get(p) != new.specs.get(p)]


def dependent_prims(stage: Usd.Stage, layer: Sdf.Layer, specs: Iterable[Sdf.Path]) -> set[Sdf.Path]:
    """The composed prims (prototype paths included) whose opinions come from ``specs`` of
    ``layer``, or from their descendants, as the stage's composition caches record it.

    `Usd.Stage._GetPcpCache` is the one USD API that answers this (usdview's own change
    processing asks it too); it is private to USD's Python bindings, and only here.
    """
    cache = stage._GetPcpCache()
    found: set[Sdf.Path] = set()
    for spec in specs:
        site = spec.StripAllVariantSelections()
        for dependency in cache.FindSiteDependencies(layer, site, Pcp.DependencyTypeAnyIncludingVirtual,
                                                     True, True, True):
            found.add(dependency.indexPath)
        found.add(site)  # a spec no prim index holds yet (a new prim) still names its path
    return found
