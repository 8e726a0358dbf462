"""A binding as one layer's specs hold it, digested as the writer digested it
(`usdprobe.core.binding_digest`): an incremental bake reuses a previous output's binding only
when this digest equals the one that bake recorded, so a hand edit, a flipped bit or a removed
attribute in PREVIOUS is re-baked, never copied. Reads specs only (no stage, no composition):
what is copied is what is checked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf

from ..core.binding_digest import Primvar, binding_digest
from ..tokens import (
    BINDING_API,
    PROBES_REL,
    RULE,
    WEIGHTS,
    WEIGHTS_TEXTURE,
    is_binding_property,
    weight_slot,
)


@dataclass(frozen=True, slots=True)
class StoredSpec:
    """What one prim spec's binding holds, read in one pass: its ``digest``, its targets in
    slot order, the interpolation of its weights (``none`` without targets: the sky's then)
    and the texture files it names."""

    digest: str
    targets: tuple[str, ...]
    interpolation: str
    textures: tuple[str, ...]


def stored_digest(layer: Sdf.Layer, path: Sdf.Path) -> str | None:
    """The digest of the binding at ``path`` in ``layer`` (`stored_binding`), or None."""
    stored = stored_binding(layer, path)
    return stored.digest if stored is not None else None


def stored_binding(layer: Sdf.Layer, path: Sdf.Path) -> StoredSpec | None:
    """The binding at ``path`` in ``layer``, or None when there is none there (no
    ReflectionProbeBindingAPI, no explicit targets, or a property the writer never authors: a
    weights value that is not a float array, an indexed primvar)."""
    spec = layer.GetPrimAtPath(path)
    if spec is None or BINDING_API not in spec.GetInfo("apiSchemas").GetAddedOrExplicitItems():
        return None
    rel = layer.GetRelationshipAtPath(path.AppendProperty(PROBES_REL))
    rule = layer.GetAttributeAtPath(path.AppendProperty(RULE))
    if rel is None or not rel.targetPathList.isExplicit or rule is None or \
            not isinstance(rule.default, str):
        return None
    targets = tuple(str(t) for t in rel.targetPathList.explicitItems)
    primvars: list[Primvar] = []
    assets: list[tuple[str, str]] = []
    blocked: list[str] = []
    get_attribute, list_samples = layer.GetAttributeAtPath, layer.ListTimeSamplesForPath
    for name in spec.GetInfo("properties"):
        if name in (PROBES_REL, RULE) or "reflectionProbe:" not in name or \
                not is_binding_property(name):
            continue
        attr = get_attribute(path.AppendProperty(name))
        if attr is None:  # a relationship of a binding name: never written
            return None
        default = attr.default if attr.HasInfo("default") else None
        samples = list_samples(attr.path)
        if isinstance(default, Sdf.ValueBlock) and not samples:
            blocked.append(name)
        elif name.startswith(WEIGHTS_TEXTURE) and isinstance(default, Sdf.AssetPath) and not samples:
            assets.append((name, default.path))
        elif attr.typeName == Sdf.ValueTypeNames.FloatArray:
            values = [(None, default)] if default is not None else []
            values += [(t, layer.QueryTimeSample(attr.path, t)) for t in samples]
            if not values or any(v is None or isinstance(v, Sdf.ValueBlock) for _, v in values):
                return None
            primvars.append((name, str(attr.GetInfo("interpolation")),
                             int(attr.GetInfo("elementSize")),
                             [(t, np.asarray(v, dtype=np.float32)) for t, v in values]))
        else:  # an indexed primvar's :indices, another type: the writer's output holds none
            return None
    digest = binding_digest(targets, rule.default, primvars, assets, blocked)
    interpolations = {name: interpolation for name, interpolation, _, _ in primvars}
    interpolation = "none" if not targets else \
        interpolations.get(WEIGHTS) or interpolations.get(weight_slot(0), "none")
    return StoredSpec(digest, targets, interpolation,
                      tuple(asset for _, asset in sorted(assets)))
