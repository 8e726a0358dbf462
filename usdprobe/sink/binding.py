"""The sink: the only module that writes bake results into USD (SPEC §2 binding, §5).

Writes go through the Sdf API on the stage's edit target, so callers can batch them in one
`Sdf.ChangeBlock` (one change notice however many prims are written).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, Vt

from ..core.arrays import Array, Float32Array
from ..core.binding_digest import binding_digest
from ..tokens import (
    BINDING_API,
    INDICES_SUFFIX,
    PRIMVAR_LAYOUTS,
    PROBES_REL,
    RULE,
    SKY_WEIGHT,
    WEIGHTS,
    WEIGHTS_TEXTURE,
    is_binding_property,
    weight_slot,
    weights_texture,
)

# What a bake owns with fixed names; the slots layout and texture files add indexed names
# (`usdprobe.tokens.is_binding_property` knows them all).
BINDING_PROPERTIES = (PROBES_REL, RULE, WEIGHTS, SKY_WEIGHT, WEIGHTS_TEXTURE)


@dataclass(frozen=True, slots=True)
class BindingValues:
    """What one prim's binding holds: targets in slot order and weights per element.

    ``values`` holds (time, weights (n, k), sky (n,)) tuples: a single one with time None is
    written as defaults; otherwise each is a time sample (time in the edit target's layer).
    """

    path: str
    probes: tuple[str, ...]
    rule: str
    values: tuple[tuple[float | None, Float32Array, Float32Array], ...]
    textures: tuple[str, ...] = ()  # texture mode: asset paths of the weights EXRs, layer-relative
    layout: str = "packed"  # PRIMVAR_LAYOUTS: packed `weights`, one primvar per slot, or both


def collapse(values: Array) -> tuple[Float32Array, str]:
    """(float32 values, interpolation): one row and ``constant`` when every row agrees."""
    v = np.asarray(values, dtype=np.float32)
    if not len(v):  # a frame where the mesh has no points
        return v.reshape(0, v.shape[1] if v.ndim > 1 else 1), "vertex"
    rows = v.reshape(len(v), -1)
    if len(rows) <= _WHOLE_COMPARE:
        return (rows, "vertex") if (rows != rows[0]).any() else (rows[:1].copy(), "constant")
    # Most per-point rows differ early (and sky often only late): compare in growing blocks
    # and stop at the first difference, never holding a mask the size of the values.
    start, size = 1, 8
    while start < len(rows):
        if (rows[start:start + size] != rows[0]).any():
            return rows, "vertex"
        start, size = start + size, min(size * 8, 1 << 16)
    return rows[:1].copy(), "constant"


_WHOLE_COMPARE = 4096  # rows compared in one pass: below this, a loop costs more than it saves


def _attribute_spec(prim_spec: Sdf.PrimSpec, name: str, type_name: Sdf.ValueTypeName,
                    variability: Sdf.Variability = Sdf.VariabilityVarying,
                    fresh: bool = False) -> Sdf.AttributeSpec:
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
    if BINDING_API in ops.deletedItems:  # blocked by an earlier bake (`block_bindings`)
        ops.deletedItems = [i for i in ops.deletedItems if i != BINDING_API]
    if ops.isExplicit:
        ops.explicitItems = list(ops.explicitItems) + [BINDING_API]
    else:
        ops.prependedItems = list(ops.prependedItems) + [BINDING_API]
    prim_spec.SetInfo("apiSchemas", ops)


@dataclass(frozen=True, slots=True)
class PrimvarValues:
    """One binding primvar as it is written: its values per time (None: the default; a
    primvar whose samples all agree is written once, as the default), each a flat float32
    array, its interpolation and element size."""

    name: str
    element_size: int
    interpolation: str  # "vertex" or "constant"
    samples: tuple[tuple[float | None, Float32Array], ...]


# What bindings authored from one template share (`BindingPlan.shape`): targets, rule, layout,
# each primvar's (name, interpolation, sample times), the properties blocked.
Shape = tuple[tuple[str, ...], str, str, tuple[tuple[str, str, tuple[float | None, ...]], ...],
              tuple[str, ...]]


@dataclass(frozen=True, slots=True)
class BindingPlan:
    """Everything one prim's binding writes, decided once (`plan_binding`): the primvars in
    the order they are authored, the texture assets, the binding properties blocked, and the
    interpolation of the weights (``none`` without probes). Both ways of authoring
    (`author_binding` and the templates) write exactly this, and the report reads its
    interpolation from here."""

    binding: BindingValues
    primvars: tuple[PrimvarValues, ...]
    blocked: tuple[str, ...]
    interpolation: str

    def digest(self) -> str:
        """`usdprobe.core.binding_digest` of what this plan writes (the reader's
        `usdprobe.source.binding_specs.stored_digest` gives the same from the specs)."""
        b = self.binding
        return binding_digest(b.probes, b.rule,
                              [(p.name, p.interpolation, p.element_size, p.samples) for p in self.primvars],
                              [(weights_texture(i), asset) for i, asset in enumerate(b.textures)],
                              self.blocked)

    @property
    def shape(self) -> Shape:
        """What two bindings must share to be authored from one template: every spec and
        field but the primvars' values."""
        b = self.binding
        return (b.probes, b.rule, b.layout,
                tuple((p.name, p.interpolation, tuple(t for t, _ in p.samples)) for p in self.primvars),
                self.blocked)


def _primvar_values(name: str, samples: Sequence[tuple[float | None, Array]], element_size: int,
                    constant: bool | None = None) -> PrimvarValues:
    """One primvar's (time, values) samples as written: ``constant`` only if every sample is
    (or as ``constant`` says, for primvars that must share one interpolation)."""
    samples = [(t, np.asarray(v, dtype=np.float32)) for t, v in samples]
    if len(samples) > 1 and all(np.array_equal(v, samples[0][1]) for _, v in samples[1:]):
        samples = [(None, samples[0][1])]
    collapsed = [collapse(values) for _, values in samples]
    if constant is None:
        constant = all(interp == "constant" for _, interp in collapsed)
    arrays = tuple((time, (rows if constant else values).reshape(-1))
                   for (time, values), (rows, _) in zip(samples, collapsed, strict=True))
    return PrimvarValues(name, element_size, "constant" if constant else "vertex", arrays)


def _all_constant(samples: Iterable[tuple[float | None, Array]]) -> bool:
    """Whether every sample's rows agree (what `collapse` would write as ``constant``)."""
    return all(collapse(np.asarray(v, dtype=np.float32))[1] == "constant" for _, v in samples)


def plan_binding(binding: BindingValues, before: set[str]) -> BindingPlan:
    """What ``binding`` writes (SPEC §2): the layout's primvars (``packed``: ``weights`` with
    ``elementSize`` = targets; ``slots``: ``weight0 … weight{k-1}``, each with the
    interpolation of ``skyWeight``; or both), ``skyWeight``, and a block for every binding
    property it does not write that the prim composes now (``before``: the ``:indices`` of a
    primvar it writes included, which USD would apply to the new values) — ``weights`` and
    ``weightsTexture`` always."""
    if binding.layout not in PRIMVAR_LAYOUTS:
        raise ValueError(f"unknown primvar layout {binding.layout!r}; available: "
                         f"{', '.join(PRIMVAR_LAYOUTS)}")
    k = len(binding.probes)
    sky_samples = [(t, sky) for t, _, sky in binding.values]
    primvars = []
    shared = None  # slots: one interpolation for every slot and the sky
    interpolation = "none"
    if k and binding.layout in ("slots", "both"):
        shared = _all_constant(sky_samples) and _all_constant([(t, w) for t, w, _ in binding.values])
        for slot in range(k):
            primvars.append(_primvar_values(
                weight_slot(slot), [(t, np.asarray(w)[:, slot]) for t, w, _ in binding.values], 1,
                constant=shared))
            interpolation = primvars[-1].interpolation
    if k and binding.layout in ("packed", "both"):
        primvars.append(_primvar_values(WEIGHTS, [(t, w) for t, w, _ in binding.values], k))
        interpolation = primvars[-1].interpolation
    primvars.append(_primvar_values(SKY_WEIGHT, sky_samples, 1, constant=shared))
    written = {PROBES_REL, RULE, *(p.name for p in primvars),
               *(weights_texture(i) for i in range(len(binding.textures)))}
    blocked = tuple(sorted((before | {WEIGHTS, WEIGHTS_TEXTURE}) - written))
    return BindingPlan(binding, tuple(primvars), blocked, interpolation)


def _stale_names(stack: Iterable[Sdf.PrimSpec], prim_spec: Sdf.PrimSpec | None, fresh: bool) -> set[str]:
    """Binding primvars the prim has now: in the edit target's spec or any composed one."""
    specs: list[Sdf.PrimSpec] = list(stack) if fresh else [prim_spec, *stack]  # (not fresh: a spec)
    # The "properties" field is the names list (5× faster than the properties view's keys);
    # every binding name holds "reflectionProbe:", so a substring test skips a mesh's own.
    return {name for spec in specs for name in spec.GetInfo("properties")
            if "reflectionProbe:" in name and is_binding_property(name)}


class BindingWriter:
    """Writes bindings into a stage's edit target: each from its `BindingPlan`, copying a
    template spec when the plan's shape has been written before.

    A prim spec of a binding is a dozen Sdf calls from Python; `Sdf.CopySpec` of a template
    with the same shape is one C++ copy, after which only the values are set. A shape's first
    prim is authored directly (a template pays for itself only from its second copy, and most
    shapes of a bake over many probes come once: Forward+ under 4,096 probes, 886 of 1,000
    prims); the second makes the template. Sdf layers are not written concurrently, so each
    bake (each thread) uses a writer of its own. ``into``: write into that layer instead of
    the edit target, at the stage's own paths (a helper's shard layer).
    """

    LIMIT = 4096  # shapes kept; past that, new shapes are authored directly

    def __init__(self, into: Sdf.Layer | None = None) -> None:
        self.into = into  # the layer to write into, at the stage's paths (default: edit target)
        self._layer: Sdf.Layer | None = None  # the templates, in an anonymous layer
        self._templates: dict[Shape, Sdf.Path] = {}
        self._seen: set[Shape] = set()  # shapes written once, directly

    def write(self, stage: Usd.Stage, binding: BindingValues) -> BindingPlan:
        """Author the binding (SPEC §2): targets, rule, the layout's primvars and a block for
        every binding property it does not use — ``weights`` and ``weightsTexture`` always, and
        any other binding primvar the prim composes now (another layout's, more slots or
        texture files than this bake writes): the opinions also reach every prim that
        references this one in the same layer stack, and a weaker layer's or a referenced
        prim's values must not show through. A prim no probe affects gets an empty
        relationship, blocked weights and a constant sky weight of 1. Uses only the Sdf API,
        so it is safe inside a ChangeBlock. Returns what was written (its ``interpolation``
        of the weights, ``none`` when there are no probes, and its ``digest``)."""
        if self.into is not None:
            layer, spec_path = self.into, Sdf.Path(binding.path)
        else:
            target = stage.GetEditTarget()
            layer = target.GetLayer()
            spec_path = target.MapToSpecPath(Sdf.Path(binding.path))
        prim_spec = layer.GetPrimAtPath(spec_path)
        fresh = prim_spec is None  # a new spec has no properties to replace (the usual case)
        # The composed opinions as Sdf specs: inside a caller's ChangeBlock the stage's own
        # view (UsdPrim properties) is stale and may not be read once other prims were written.
        prim = stage.GetPrimAtPath(binding.path)
        stack = prim.GetPrimStack() if prim else []
        plan = plan_binding(binding, _stale_names(stack, prim_spec, fresh))
        if fresh and len(binding.values) == 1 and binding.values[0][0] is None and not binding.textures:
            self._copy_or_author(layer, spec_path, plan)
        else:
            author_binding(prim_spec or Sdf.CreatePrimInLayer(layer, spec_path), plan, fresh)
        return plan

    def _copy_or_author(self, layer: Sdf.Layer, spec_path: Sdf.Path, plan: BindingPlan) -> None:
        shape = plan.shape
        template = self._templates.get(shape)
        if template is None:
            if shape not in self._seen or len(self._templates) >= self.LIMIT:
                if len(self._seen) >= 4 * self.LIMIT:  # bounded: a shape forgotten is remade
                    self._seen.clear()
                self._seen.add(shape)
                author_binding(Sdf.CreatePrimInLayer(layer, spec_path), plan, True)
                return
            if self._layer is None:
                self._layer = Sdf.Layer.CreateAnonymous("usdprobe_binding_templates")
            template = Sdf.Path(f"/t{len(self._templates)}")
            author_binding(Sdf.CreatePrimInLayer(self._layer, template), plan, True)
            self._templates[shape] = template
        parent = spec_path.GetParentPath()
        if parent != Sdf.Path.absoluteRootPath:  # CopySpec needs the parent
            Sdf.CreatePrimInLayer(layer, parent)
        Sdf.CopySpec(self._layer, template, layer, spec_path)
        for primvar in plan.primvars:  # defaults only: the shape says so
            spec = layer.GetAttributeAtPath(spec_path.AppendProperty(primvar.name))
            spec.default = Vt.FloatArray.FromNumpy(primvar.samples[0][1])


def author_binding(prim_spec: Sdf.PrimSpec, plan: BindingPlan, fresh: bool) -> None:
    """Write ``plan`` on ``prim_spec``, spec by spec (``fresh``: the spec was just created,
    so there is nothing to replace)."""
    binding = plan.binding
    layer, spec_path = prim_spec.layer, prim_spec.path
    if fresh:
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
    for primvar in plan.primvars:
        spec = _attribute_spec(prim_spec, primvar.name, Sdf.ValueTypeNames.FloatArray, fresh=fresh)
        for time, values in primvar.samples:
            array = Vt.FloatArray.FromNumpy(values)
            if time is None:
                spec.default = array
            else:
                layer.SetTimeSample(spec.path, time, array)
        spec.SetInfo("interpolation", primvar.interpolation)
        # Even 1: a prim that references a baked prim (same layer stack) would inherit its size.
        spec.SetInfo("elementSize", primvar.element_size)
    for index, asset in enumerate(binding.textures):
        spec = _attribute_spec(prim_spec, weights_texture(index), Sdf.ValueTypeNames.Asset, fresh=fresh)
        spec.default = Sdf.AssetPath(asset)
        spec.SetInfo("interpolation", "constant")
    for name in plan.blocked:
        type_name = Sdf.ValueTypeNames.IntArray if name.endswith(INDICES_SUFFIX) else \
            Sdf.ValueTypeNames.Asset if name.startswith(WEIGHTS_TEXTURE) else \
            Sdf.ValueTypeNames.FloatArray
        spec = _attribute_spec(prim_spec, name, type_name, fresh=fresh)
        spec.default = Sdf.ValueBlock()


def block_bindings(stage: Usd.Stage, paths: Sequence[str]) -> None:
    """Block every binding opinion on the prims at ``paths`` in the edit target (SPEC §2): for
    prims that are not bound themselves but compose a bound prim's opinions (an internal
    reference, inherit or specialize in the root layer stack), whatever their type.
    ReflectionProbeBindingAPI is deleted from their apiSchemas, the relationship is made
    explicitly empty and every other binding property they compose (any layout's, indexed
    names included) gets a value block. The composed names are read first, then everything
    is written in one ChangeBlock (the stage's view is stale inside it)."""
    target = stage.GetEditTarget()
    layer = target.GetLayer()
    planned = []
    for path in paths:
        prim = stage.GetPrimAtPath(path)
        names = _stale_names(prim.GetPrimStack(), None, True) if prim else set()
        planned.append((target.MapToSpecPath(Sdf.Path(path)), names | set(BINDING_PROPERTIES)))
    with Sdf.ChangeBlock():
        for spec_path, names in planned:
            prim_spec = layer.GetPrimAtPath(spec_path)
            fresh = prim_spec is None
            if fresh:
                prim_spec = Sdf.CreatePrimInLayer(layer, spec_path)
            _remove_binding_api(prim_spec)
            rel = None if fresh else layer.GetRelationshipAtPath(spec_path.AppendProperty(PROBES_REL))
            if rel is None:
                rel = Sdf.RelationshipSpec(prim_spec, PROBES_REL, custom=False)
            rel.targetPathList.ClearEditsAndMakeExplicit()
            for name in sorted(names - {PROBES_REL}):
                if name == RULE:
                    spec = _attribute_spec(prim_spec, name, Sdf.ValueTypeNames.Token,
                                           Sdf.VariabilityUniform, fresh=fresh)
                else:
                    type_name = Sdf.ValueTypeNames.Asset if name.startswith(WEIGHTS_TEXTURE) \
                        else Sdf.ValueTypeNames.FloatArray
                    spec = _attribute_spec(prim_spec, name, type_name, fresh=fresh)
                spec.default = Sdf.ValueBlock()


def _remove_binding_api(prim_spec: Sdf.PrimSpec) -> None:
    """ReflectionProbeBindingAPI deleted from the spec's apiSchemas (over weaker opinions)."""
    ops = prim_spec.GetInfo("apiSchemas")
    if ops.isExplicit:
        ops.explicitItems = [i for i in ops.explicitItems if i != BINDING_API]
    else:
        ops.prependedItems = [i for i in ops.prependedItems if i != BINDING_API]
        ops.appendedItems = [i for i in ops.appendedItems if i != BINDING_API]
        if BINDING_API not in ops.deletedItems:
            ops.deletedItems = [*ops.deletedItems, BINDING_API]
    prim_spec.SetInfo("apiSchemas", ops)
