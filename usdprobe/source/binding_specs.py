"""A binding as one layer's specs hold it, digested as the writer digested it
(`usdprobe.core.binding_digest`): an incremental bake reuses a previous output's binding only
when this digest equals the one that bake recorded, so a hand edit, a flipped bit or a removed
attribute in PREVIOUS is re-baked, never copied. Reads specs only (no stage, no composition):
what is copied is what is checked."""

from __future__ import annotations

import numpy as np
from pxr import Sdf

from ..core.binding_digest import Primvar, binding_digest
from ..tokens import BINDING_API, PROBES_REL, RULE, WEIGHTS_TEXTURE, is_binding_property


def stored_digest(layer: Sdf.Layer, path: Sdf.Path) -> str | None:
    """The digest of the binding at ``path`` in ``layer``, or None when there is none there
    (no ReflectionProbeBindingAPI, no explicit targets, or a property the writer never
    authors: a weights value that is not a float array, an indexed primvar)."""
    spec = layer.GetPrimAtPath(path)
    if spec is None or BINDING_API not in spec.GetInfo("apiSchemas").GetAddedOrExplicitItems():
        return None
    rel = layer.GetRelationshipAtPath(path.AppendProperty(PROBES_REL))
    rule = layer.GetAttributeAtPath(path.AppendProperty(RULE))
    if rel is None or not rel.targetPathList.isExplicit or rule is None or \
            not isinstance(rule.default, str):
        return None
    primvars: list[Primvar] = []
    assets: list[tuple[str, str]] = []
    blocked: list[str] = []
    for name in spec.GetInfo("properties"):
        if name in (PROBES_REL, RULE) or not is_binding_property(name):
            continue
        attr = layer.GetAttributeAtPath(path.AppendProperty(name))
        if attr is None:  # a relationship of a binding name: never written
            return None
        default = attr.default if attr.HasInfo("default") else None
        samples = layer.ListTimeSamplesForPath(attr.path)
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
    return binding_digest([str(t) for t in rel.targetPathList.explicitItems], rule.default,
                          primvars, assets, blocked)


def texture_assets(layer: Sdf.Layer, path: Sdf.Path) -> list[str]:
    """The weights texture files the binding at ``path`` in ``layer`` names, as authored."""
    spec = layer.GetPrimAtPath(path)
    if spec is None:
        return []
    out = []
    for name in spec.GetInfo("properties"):
        if name.startswith(WEIGHTS_TEXTURE) and is_binding_property(name):
            attr = layer.GetAttributeAtPath(path.AppendProperty(name))
            if attr is not None and isinstance(attr.default, Sdf.AssetPath):
                out.append(attr.default.path)
    return out
