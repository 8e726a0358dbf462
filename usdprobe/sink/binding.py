"""The sink: the only module that writes bake results into USD (SPEC §2 binding, §5).

Writes go through the Sdf API on the stage's edit target, so callers can batch them in one
`Sdf.ChangeBlock` (one change notice however many prims are written).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, Vt

from ..tokens import BINDING_API, PROBES_REL, RULE, SKY_WEIGHT, WEIGHTS, WEIGHTS_TEXTURE

BINDING_PROPERTIES = (PROBES_REL, RULE, WEIGHTS, SKY_WEIGHT, WEIGHTS_TEXTURE)  # what a bake owns


@dataclass(frozen=True, slots=True)
class BindingValues:
    """What one prim's binding holds: targets in slot order and weights per element.

    ``values`` holds (time, weights (n, k), sky (n,)) tuples: a single one with time None is
    written as defaults; otherwise each is a time sample (time in the edit target's layer).
    """

    path: str
    probes: tuple[str, ...]
    rule: str
    values: tuple[tuple[float | None, np.ndarray, np.ndarray], ...]
    texture: str | None = None  # texture mode: asset path of the weights EXR, layer-relative


def collapse(values: np.ndarray) -> tuple[np.ndarray, str]:
    """(float32 values, interpolation): one row and ``constant`` when every row agrees."""
    v = np.asarray(values, dtype=np.float32)
    if not len(v):  # a frame where the mesh has no points
        return v.reshape(0, v.shape[1] if v.ndim > 1 else 1), "vertex"
    rows = v.reshape(len(v), -1)
    # Most per-point rows differ early: on long arrays compare a few rows first.
    if len(rows) > 64 and (rows[1:8] != rows[0]).any():
        return rows, "vertex"
    if (rows != rows[0]).any():
        return rows, "vertex"
    return rows[:1].copy(), "constant"


def _attribute_spec(prim_spec: Sdf.PrimSpec, name: str, type_name,
                    variability=Sdf.VariabilityVarying, fresh: bool = False) -> Sdf.AttributeSpec:
    """A new spec: a previous bake's default, time samples and metadata never linger.
    ``fresh``: the prim spec was just created, so there is nothing to remove."""
    if not fresh:
        spec = prim_spec.layer.GetAttributeAtPath(prim_spec.path.AppendProperty(name))
        if spec is not None:
            prim_spec.RemoveProperty(spec)
    return Sdf.AttributeSpec(prim_spec, name, type_name, variability, declaresCustom=False)


def _apply_binding_api(prim_spec: Sdf.PrimSpec) -> None:
    ops = prim_spec.GetInfo("apiSchemas")
    if BINDING_API in ops.GetAddedOrExplicitItems():
        return
    if ops.isExplicit:
        ops.explicitItems = list(ops.explicitItems) + [BINDING_API]
    else:
        ops.prependedItems = list(ops.prependedItems) + [BINDING_API]
    prim_spec.SetInfo("apiSchemas", ops)


def _write_primvar(prim_spec: Sdf.PrimSpec, name: str, samples, element_size: int,
                   fresh: bool = False) -> str:
    """Write (time, values) samples of one primvar; ``constant`` only if every sample is.

    Samples that all hold the same values are written once, as the default.
    """
    samples = [(t, np.asarray(v, dtype=np.float32)) for t, v in samples]
    if len(samples) > 1 and all(np.array_equal(v, samples[0][1]) for _, v in samples[1:]):
        samples = [(None, samples[0][1])]
    collapsed = [collapse(values) for _, values in samples]
    constant = all(interp == "constant" for _, interp in collapsed)
    interpolation = "constant" if constant else "vertex"
    spec = _attribute_spec(prim_spec, name, Sdf.ValueTypeNames.FloatArray, fresh=fresh)
    layer = prim_spec.layer
    for (time, values), (rows, _) in zip(samples, collapsed, strict=True):
        array = Vt.FloatArray.FromNumpy((rows if constant else values).reshape(-1))
        if time is None:
            spec.default = array
        else:
            layer.SetTimeSample(spec.path, time, array)
    spec.SetInfo("interpolation", interpolation)
    # Even 1: a prim that references a baked prim (same layer stack) would inherit its size.
    spec.SetInfo("elementSize", element_size)
    return interpolation


def write_binding(stage: Usd.Stage, binding: BindingValues) -> str:
    """Author ReflectionProbeBindingAPI on the prim at ``binding.path`` in the edit target.

    A prim no probe affects gets an empty relationship, blocked weights and a constant sky
    weight of 1. Every property the binding does not use is blocked, not left unauthored
    (SPEC §2): the opinions also reach every prim that references this one in the same
    layer stack, and a weaker layer's or a referenced prim's values must not show through.
    Returns the interpolation written for weights (``none`` when there are no probes). Uses
    only the Sdf API, so it is safe inside a ChangeBlock.
    """
    target = stage.GetEditTarget()
    layer = target.GetLayer()
    spec_path = target.MapToSpecPath(Sdf.Path(binding.path))
    prim_spec = layer.GetPrimAtPath(spec_path)
    fresh = prim_spec is None  # a new spec has no properties to replace (the usual case)
    if fresh:
        prim_spec = Sdf.CreatePrimInLayer(layer, spec_path)
        prim_spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[BINDING_API]))
    else:
        _apply_binding_api(prim_spec)

    rel = None if fresh else layer.GetRelationshipAtPath(spec_path.AppendProperty(PROBES_REL))
    if rel is None:
        rel = Sdf.RelationshipSpec(prim_spec, PROBES_REL, custom=False)
    rel.targetPathList.ClearEditsAndMakeExplicit()
    rel.targetPathList.explicitItems = [Sdf.Path(p) for p in binding.probes]

    rule = _attribute_spec(prim_spec, RULE, Sdf.ValueTypeNames.Token, Sdf.VariabilityUniform,
                           fresh=fresh)
    rule.default = binding.rule

    k = len(binding.probes)
    if k:
        interpolation = _write_primvar(prim_spec, WEIGHTS, [(t, w) for t, w, _ in binding.values],
                                       k, fresh)
    else:
        interpolation = "none"
        spec = _attribute_spec(prim_spec, WEIGHTS, Sdf.ValueTypeNames.FloatArray, fresh=fresh)
        spec.default = Sdf.ValueBlock()
    _write_primvar(prim_spec, SKY_WEIGHT, [(t, sky) for t, _, sky in binding.values], 1, fresh)
    spec = _attribute_spec(prim_spec, WEIGHTS_TEXTURE, Sdf.ValueTypeNames.Asset, fresh=fresh)
    if binding.texture:
        spec.default = Sdf.AssetPath(binding.texture)
        spec.SetInfo("interpolation", "constant")
    else:  # a vertex bake: no texture, from a previous bake or a referenced prim
        spec.default = Sdf.ValueBlock()
    return interpolation
