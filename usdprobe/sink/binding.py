"""The sink: the only module that writes bake results into USD (SPEC §2 binding, §5).

Writes go through the Sdf API on the stage's edit target, so callers can batch them in one
`Sdf.ChangeBlock` (one change notice however many prims are written).
"""

from __future__ import annotations

from _thread import get_ident
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, Vt

from ..tokens import (
    BINDING_API,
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
    values: tuple[tuple[float | None, np.ndarray, np.ndarray], ...]
    textures: tuple[str, ...] = ()  # texture mode: asset paths of the weights EXRs, layer-relative
    layout: str = "packed"  # PRIMVAR_LAYOUTS: packed `weights`, one primvar per slot, or both


def collapse(values: np.ndarray) -> tuple[np.ndarray, str]:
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
                   fresh: bool = False, constant: bool | None = None) -> str:
    """Write (time, values) samples of one primvar; ``constant`` only if every sample is
    (or as ``constant`` says, for primvars that must share one interpolation).

    Samples that all hold the same values are written once, as the default.
    """
    samples = [(t, np.asarray(v, dtype=np.float32)) for t, v in samples]
    if len(samples) > 1 and all(np.array_equal(v, samples[0][1]) for _, v in samples[1:]):
        samples = [(None, samples[0][1])]
    collapsed = [collapse(values) for _, values in samples]
    if constant is None:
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


def _all_constant(samples) -> bool:
    """Whether every sample's rows agree (what `collapse` would write as ``constant``)."""
    return all(collapse(np.asarray(v, dtype=np.float32))[1] == "constant" for _, v in samples)


def _stale_names(stack, prim_spec: Sdf.PrimSpec, fresh: bool) -> set[str]:
    """Binding primvars the prim has now: in the edit target's spec or any composed one."""
    specs = list(stack) if fresh else [prim_spec, *stack]
    # The "properties" field is the names list (5× faster than the properties view's keys);
    # every binding name holds "reflectionProbe:", so a substring test skips a mesh's own.
    return {name for spec in specs for name in spec.GetInfo("properties")
            if "reflectionProbe:" in name and is_binding_property(name)}


def write_binding(stage: Usd.Stage, binding: BindingValues) -> str:
    """Author ReflectionProbeBindingAPI on the prim at ``binding.path`` in the edit target.

    Writes the layout ``binding.layout`` (SPEC §2): ``packed`` (``weights`` with
    ``elementSize`` = targets), ``slots`` (``weight0 … weight{k-1}``, each with the
    interpolation of ``skyWeight``) or ``both``. A prim no probe affects gets an empty
    relationship, blocked weights and a constant sky weight of 1. Every property the binding
    does not use is blocked, not left unauthored (SPEC §2): ``weights`` and ``weightsTexture``
    always, and any other binding primvar the prim composes now (another layout's, more slots
    or texture files than this bake writes): the opinions also reach every prim that
    references this one in the same layer stack, and a weaker layer's or a referenced prim's
    values must not show through. Returns the interpolation written for weights (``none``
    when there are no probes). Uses only the Sdf API, so it is safe inside a ChangeBlock.
    """
    if binding.layout not in PRIMVAR_LAYOUTS:
        raise ValueError(f"unknown primvar layout {binding.layout!r}; available: "
                         f"{', '.join(PRIMVAR_LAYOUTS)}")
    target = stage.GetEditTarget()
    layer = target.GetLayer()
    spec_path = target.MapToSpecPath(Sdf.Path(binding.path))
    prim_spec = layer.GetPrimAtPath(spec_path)
    fresh = prim_spec is None  # a new spec has no properties to replace (the usual case)
    # The composed opinions as Sdf specs: inside a caller's ChangeBlock the stage's own view
    # (UsdPrim properties) is stale and may not be read once other prims were written.
    prim = stage.GetPrimAtPath(binding.path)
    stack = prim.GetPrimStack() if prim else []
    before = _stale_names(stack, prim_spec, fresh)
    if fresh and _Templates.fits(binding):
        return _templates().write(layer, spec_path, binding, before)
    if fresh:
        prim_spec = Sdf.CreatePrimInLayer(layer, spec_path)
    return _author(prim_spec, binding, before, fresh)


def _author(prim_spec: Sdf.PrimSpec, binding: BindingValues, before: set[str], fresh: bool) -> str:
    """Write the binding's opinions on ``prim_spec`` (see `write_binding`); ``before``: the
    binding properties the prim composes now."""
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

    k = len(binding.probes)
    written = {PROBES_REL, RULE, SKY_WEIGHT}
    sky_samples = [(t, sky) for t, _, sky in binding.values]
    shared = None  # slots: one interpolation for every slot and the sky
    interpolation = "none"
    if k and binding.layout in ("slots", "both"):
        shared = _all_constant(sky_samples) and _all_constant([(t, w) for t, w, _ in binding.values])
        for slot in range(k):
            name = weight_slot(slot)
            interpolation = _write_primvar(prim_spec, name,
                                           [(t, np.asarray(w)[:, slot]) for t, w, _ in binding.values],
                                           1, fresh, constant=shared)
            written.add(name)
    if k and binding.layout in ("packed", "both"):
        interpolation = _write_primvar(prim_spec, WEIGHTS, [(t, w) for t, w, _ in binding.values],
                                       k, fresh)
        written.add(WEIGHTS)
    _write_primvar(prim_spec, SKY_WEIGHT, sky_samples, 1, fresh, constant=shared)
    for index, asset in enumerate(binding.textures):
        name = weights_texture(index)
        spec = _attribute_spec(prim_spec, name, Sdf.ValueTypeNames.Asset, fresh=fresh)
        spec.default = Sdf.AssetPath(asset)
        spec.SetInfo("interpolation", "constant")
        written.add(name)
    for name in sorted((before | {WEIGHTS, WEIGHTS_TEXTURE}) - written):
        type_name = Sdf.ValueTypeNames.Asset if name.startswith(WEIGHTS_TEXTURE) \
            else Sdf.ValueTypeNames.FloatArray
        spec = _attribute_spec(prim_spec, name, type_name, fresh=fresh)
        spec.default = Sdf.ValueBlock()
    return interpolation


class _Templates:
    """Prim specs of bindings, one per shape (targets, rule, layout, interpolations, blocked
    names), copied with `Sdf.CopySpec` and given their values: one C++ copy instead of a
    dozen Sdf calls from Python per prim, with the same specs in the same order (a test keeps
    the output equal to `_author`'s). A shape's first prim is authored directly: a template
    pays for itself only from its second copy, and most shapes of a bake over many probes
    (Forward+ under 4,096 probes: 886 of 1,000 prims) come once."""

    LIMIT = 4096  # shapes kept; past that, new shapes are authored directly

    def __init__(self) -> None:
        self.layer: Sdf.Layer | None = None
        self.paths: dict[tuple, Sdf.Path] = {}
        self.seen: set[tuple] = set()  # shapes written once, directly

    @staticmethod
    def fits(binding: BindingValues) -> bool:
        """The usual case: defaults only (one untimed sample), no texture files."""
        return len(binding.values) == 1 and binding.values[0][0] is None and not binding.textures

    def write(self, layer: Sdf.Layer, spec_path: Sdf.Path, binding: BindingValues,
              before: set[str]) -> str:
        _, weights, sky = binding.values[0]
        k = len(binding.probes)
        slots = k > 0 and binding.layout in ("slots", "both")
        packed = k > 0 and binding.layout in ("packed", "both")
        values: list[tuple[str, np.ndarray]] = []  # (primvar, the array written)
        interps: list[str] = []
        if slots:
            weights = np.asarray(weights, dtype=np.float32)
            sky = np.asarray(sky, dtype=np.float32)
            shared = collapse(sky)[1] == "constant" and collapse(weights)[1] == "constant"
            for slot in range(k):
                rows = np.asarray(weights[:, slot], dtype=np.float32)
                values.append((weight_slot(slot), collapse(rows)[0] if shared else rows))
                interps.append("constant" if shared else "vertex")
        if packed:
            rows, interpolation = collapse(weights)  # float32 rows either way
            values.append((WEIGHTS, rows))
            interps.append(interpolation)
        if slots:
            rows = collapse(sky)[0] if shared else np.asarray(sky, dtype=np.float32)
            sky_interp = "constant" if shared else "vertex"
        else:
            rows, sky_interp = collapse(sky)
        values.append((SKY_WEIGHT, rows))
        written = {PROBES_REL, RULE, SKY_WEIGHT, *(name for name, _ in values)}
        blocked = tuple(sorted((before | {WEIGHTS, WEIGHTS_TEXTURE}) - written))
        key = (binding.probes, binding.rule, binding.layout, tuple(interps), sky_interp, blocked)
        template = self.paths.get(key)
        if template is None:
            if key not in self.seen or len(self.paths) >= self.LIMIT:
                if len(self.seen) >= 4 * self.LIMIT:  # bounded: a shape forgotten is remade
                    self.seen.clear()
                self.seen.add(key)
                return _author(Sdf.CreatePrimInLayer(layer, spec_path), binding, before, True)
            if self.layer is None:
                self.layer = Sdf.Layer.CreateAnonymous("usdprobe_binding_templates")
            template = Sdf.Path(f"/t{len(self.paths)}")
            _author(Sdf.CreatePrimInLayer(self.layer, template), binding, before, True)
            self.paths[key] = template
        parent = spec_path.GetParentPath()
        if parent != Sdf.Path.absoluteRootPath:  # CopySpec needs the parent
            Sdf.CreatePrimInLayer(layer, parent)
        Sdf.CopySpec(self.layer, template, layer, spec_path)
        for name, array in values:
            spec = layer.GetAttributeAtPath(spec_path.AppendProperty(name))
            spec.default = Vt.FloatArray.FromNumpy(array.reshape(-1))
        return interps[-1] if interps else "none"


# Templates per thread (Sdf layers are not written concurrently); keyed by the thread's id
# rather than held in a threading.local, whose import from a USD worker thread (validators
# import this module there) makes that thread Python's main one.
_BY_THREAD: dict[int, _Templates] = {}


def _templates() -> _Templates:
    key = get_ident()
    templates = _BY_THREAD.get(key)
    if templates is None:
        if len(_BY_THREAD) >= 64:  # ids of finished threads are reused or gone
            _BY_THREAD.clear()
        templates = _BY_THREAD[key] = _Templates()
    return templates
