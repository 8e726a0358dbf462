"""The SPEC §7 checks RP001–RP015 (and, from `engine_checks`, §9's RP016–RP019): small
functions in one registry, each docstring its user-facing description (shown by UsdValidation
as the validator's doc and in the README).

A check looks at one prim (a probe, a binding or a renderable mesh) and yields
``(path, message)`` pairs; `run_check` turns them into `Finding` records and turns an exception
into one ``internal-error`` finding for that prim, so one odd prim never stops the others.
Checks read the stage only through `StageFacts`, which reads each thing once per stage (probe
volumes, meshes, cubemaps, a fresh bake for RP013) and knows the options.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..core.volumes import ROTATION_MODES, SCALE_MODES
from ..sink.binding import PROBES_REL, RULE, SKY_WEIGHT, WEIGHTS, WEIGHTS_TEXTURE
from ..source.binding_reader import binding_targets, layouts_present, primvar_values, read_binding
from ..source.scene import BINDING_API, PROBE_API, PROBE_FALLBACKS, has_probe_api
from ..tokens import slot_index, weight_slot
from .findings import ERROR, INFO, INTERNAL_ERROR, WARNING, Finding

ENGINE_RULE_NAMES = ("hdrp", "godot", "eevee", "bevy")  # SPEC §9 rules (core.rules.ENGINE_RULES)

SUM_TOLERANCE = 1e-4  # SPEC §7 RP012: Σ weights + sky may exceed 1 by this much
STALE_TOLERANCE = 1e-4  # SPEC §7 RP013
_AXIS_TOLERANCE = 1e-6  # |cos| between axes (or off-diagonal terms) above this: rotated/sheared

Issue = tuple[str, str]  # (prim or property path, message)


@dataclass(frozen=True, slots=True)
class CheckOptions:
    """How to validate: the rotation and scale modes the bake would use and whether to
    re-bake (RP013)."""

    rotation: str = "ignore"
    check_bake: bool = False
    rule: str | None = None  # None: the rule a bake recorded on the stage, else urp (SPEC §9)
    scale: str = "honor"

    def __post_init__(self) -> None:
        from ..errors import UsageError

        if self.rotation not in ROTATION_MODES:
            raise UsageError(f"unknown rotation mode {self.rotation!r}; "
                             f"available: {', '.join(ROTATION_MODES)}")
        if self.scale not in SCALE_MODES:
            raise UsageError(f"unknown scale mode {self.scale!r}; "
                             f"available: {', '.join(SCALE_MODES)}")


def _recorded_rule(bindings: list[Usd.Prim]) -> str | None:
    for prim in bindings:
        attr = prim.GetAttribute(RULE)
        value = attr.Get() if attr else None
        if value:
            return str(value)
    return None


def has_binding_api(prim: Usd.Prim) -> bool:
    return BINDING_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas()


@dataclass(slots=True)
class StageFacts:
    """What the checks need from one stage, read lazily and once."""

    stage: Usd.Stage
    options: CheckOptions = CheckOptions()
    time: Usd.TimeCode = field(default_factory=Usd.TimeCode.EarliestTime)
    cubemaps: dict = field(default_factory=dict)  # prim path -> CubemapInfo | CubemapError | None
    _xforms: UsdGeom.XformCache | None = None
    _probes: object = None
    _meshes: dict | None = None
    _fresh: dict | None = None
    _scoped: dict | None = None
    _rule: str | None = None

    @property
    def rule(self) -> str:
        """The rule validated for: the options', else the first one a bake recorded, else urp."""
        if self._rule is None:
            self._rule = self.options.rule or _recorded_rule(self.scoped()["binding"]) or "urp"
        return self._rule

    def scoped(self) -> dict[str, list[Usd.Prim]]:
        """Probe, binding and schema (either API) prims, found in one traversal."""
        if self._scoped is None:
            found: dict[str, list[Usd.Prim]] = {"probe": [], "binding": [], "schema": []}
            predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
            for prim in Usd.PrimRange.Stage(self.stage, predicate):
                applied = prim.GetPrimTypeInfo().GetAppliedAPISchemas()
                probe, binding = PROBE_API in applied, BINDING_API in applied
                if probe:
                    found["probe"].append(prim)
                if binding:
                    found["binding"].append(prim)
                if probe or binding:
                    found["schema"].append(prim)
            self._scoped = found
        return self._scoped

    @property
    def xforms(self) -> UsdGeom.XformCache:
        if self._xforms is None:
            self._xforms = UsdGeom.XformCache(self.time)
        return self._xforms

    @property
    def probes(self):
        """The probes that take part (a `ProbeSet`), with the options' rotation mode."""
        if self._probes is None:
            from ..source.scene import read_probes

            self._probes = read_probes(self.stage, self.time, self.options.rotation, self.xforms,
                                       self.options.scale)[0]
        return self._probes

    @property
    def meshes(self) -> dict:
        """Renderable meshes (SPEC §5; skinned ones too): prim path -> the bake's BakeItem."""
        if self._meshes is None:
            from ..source.scene import renderable_prims

            items = renderable_prims(self.stage, self.time)[0]
            self._meshes = {i.path: i for i in items if i.kind.per_point}
        return self._meshes

    def matrix(self, prim: Usd.Prim) -> np.ndarray:
        return np.array(self.xforms.GetLocalToWorldTransform(prim))

    def cubemap(self, prim: Usd.Prim):
        """(CubemapAsset | None, CubemapInfo | CubemapError | None) of a probe, read once."""
        from ..source.cubemap import CubemapError, cubemap_asset, read_cubemap

        key = str(prim.GetPath())
        if key not in self.cubemaps:
            asset = cubemap_asset(prim)
            info: object = None  # CubemapInfo | CubemapError | None
            if asset is not None and asset.resolved:
                try:
                    info = read_cubemap(asset)
                except CubemapError as exc:
                    info = exc
            self.cubemaps[key] = (asset, info)
        return self.cubemaps[key]

    def fresh_binding(self, path: str, rule: str) -> list:
        """[(time, (targets, weights (n, k), sky (n,)))] a fresh in-memory bake with ``rule``
        writes at ``path`` — with the options the output recorded (time or frames,
        instancing, max probes, …), else the defaults and the validation's rotation mode —
        at each baked time; empty when the bake leaves that prim alone."""
        if self._fresh is None:
            self._fresh = {}
        if rule not in self._fresh:
            self._fresh[rule] = _fresh_bake(self.stage, self.bake_options(rule))
        return self._fresh[rule].get(path, [])

    def bake_options(self, rule: str):
        """The options a check-bake re-bakes with: recorded ones, for ``rule``, per point."""
        import dataclasses

        from ..bake.recorded import stage_recorded_options
        from ..bake.run import BakeOptions

        recorded = stage_recorded_options(self.stage)
        base = recorded or BakeOptions(rotation=self.options.rotation, scale=self.options.scale)
        # Texture mode's per-point binding is vertex mode's; the textures are not re-made.
        return dataclasses.replace(base, rule=rule, mode="vertex", jobs=1, executor="process",
                                   scheduler=None, texture_layer=None)


# --- the registry ------------------------------------------------------------------------

Scope = str  # "probe", "binding", "schema" (either API) or "mesh": which prims a check sees


@dataclass(frozen=True, slots=True)
class Check:
    """One SPEC §7 code. ``stage_wide`` checks compare a prim with the rest of the stage."""

    code: str
    name: str  # the UsdValidation error name, e.g. "NonPositiveBoxSize"
    severity: str
    scope: Scope
    run: Callable[[Usd.Prim, StageFacts], Iterable[Issue]]
    stage_wide: bool = False
    needs_bake: bool = False  # only with --check-bake (keyword usdprobe-check-bake)

    @property
    def description(self) -> str:
        return inspect.cleandoc(self.run.__doc__ or "")

    @property
    def summary(self) -> str:
        return " ".join(self.description.split("\n\n")[0].split())


CHECKS: dict[str, Check] = {}


def check(code: str, name: str, severity: str, scope: Scope, *, stage_wide: bool = False,
          needs_bake: bool = False):
    """Register the decorated function as check ``code``."""
    def register(fn):
        CHECKS[code] = Check(code, name, severity, scope, fn, stage_wide, needs_bake)
        return fn
    return register


def scope_prims(scope: Scope, facts: StageFacts) -> list[Usd.Prim]:
    """The prims a check of ``scope`` looks at, as a ValidationContext visits them (active,
    loaded, defined, instance proxies included)."""
    if scope == "mesh":
        return [item.prim for item in facts.meshes.values()]
    return facts.scoped()[scope]


def run_check(chk: Check, prim: Usd.Prim, facts: StageFacts, file: str) -> list[Finding]:
    """The findings of one check on one prim; an exception becomes one internal-error finding."""
    try:
        return [Finding(file, chk.code, chk.severity, path, message)
                for path, message in chk.run(prim, facts)]
    except Exception as exc:  # a bug or an odd prim: report it and let the other checks run
        return [internal_error(file, chk, str(prim.GetPath()), exc)]


def internal_error(file: str, chk: Check, path: str, exc: BaseException) -> Finding:
    return Finding(file, INTERNAL_ERROR, ERROR, path,
                   f"check {chk.code} ({chk.name}) failed on this prim with "
                   f"{type(exc).__name__}: {exc}; this prim was not fully checked (the other "
                   "checks ran). This is a usdprobe bug: please report it with the file.")


def active_checks(options: CheckOptions) -> list[Check]:
    return [c for c in CHECKS.values() if options.check_bake or not c.needs_bake]


# --- reading values ----------------------------------------------------------------------


def _schema_property_specs(api: str) -> dict:
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(api)
    if definition is None:
        return {}
    return {n: definition.GetSchemaPropertySpec(n) for n in definition.GetPropertyNames()}


def _authored_type_problem(prop: Usd.Property, expected) -> str | None:
    """Why the authored opinions of ``prop`` disagree with its schema spec, or None."""
    expect_rel = isinstance(expected, Sdf.RelationshipSpec)
    for spec in prop.GetPropertyStack(Usd.TimeCode.Default()):
        where = spec.layer.identifier
        if isinstance(spec, Sdf.RelationshipSpec) != expect_rel:
            kind = "a relationship" if isinstance(spec, Sdf.RelationshipSpec) else \
                f"a {spec.typeName} attribute"
            want = "a relationship" if expect_rel else f"a {expected.typeName} attribute"
            return f"is authored as {kind} in {where}; the schema declares {want}"
        if not expect_rel and spec.typeName.type != expected.typeName.type:
            return (f"is authored as {spec.typeName} in {where}; the schema declares "
                    f"{expected.typeName}: author `{expected.typeName} {prop.GetName()}`")
    return None


def _typed_value(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    """The value of a probe attribute (authored or fallback); None if authored with a wrong type
    (RP009 reports that)."""
    attr = prim.GetAttribute(name)
    expected = _schema_property_specs(PROBE_API).get(name)
    if attr and expected is not None and _authored_type_problem(attr, expected):
        return None
    value = attr.Get(time) if attr else None
    return PROBE_FALLBACKS.get(name) if value is None else value


def _vector(value) -> np.ndarray | None:
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return array if array.shape == (3,) else None


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in values) + ")"


def _world_scale(facts: StageFacts, prim: Usd.Prim) -> np.ndarray:
    if not prim.IsA(UsdGeom.Xformable):
        return np.ones(3)
    return np.linalg.norm(facts.matrix(prim)[:3, :3], axis=1)


# --- probe definition checks ---------------------------------------------------------------


@check("RP001", "NonPositiveBoxSize", ERROR, "probe")
def box_size_positive(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Box size ≤ 0 on an axis.

    Every side of ``reflectionProbe:boxSize`` (and its world size, after the prim's scale)
    must be > 0; a probe with a flat or inverted box takes no part in a bake.
    Fix: ``float3 reflectionProbe:boxSize = (4, 3, 4)``.
    """
    size = _vector(_typed_value(prim, "reflectionProbe:boxSize", facts.time))
    if size is None:
        return
    where = f"{prim.GetPath()}.reflectionProbe:boxSize"
    axes = [a for a, v in zip("xyz", size, strict=True) if not v > 0]
    if axes:
        yield where, (f"boxSize {_fmt(size)} is not > 0 on {', '.join(axes)}: the probe takes no "
                      "part in a bake; every side must be > 0, e.g. "
                      f"{_fmt(np.where(size > 0, size, np.abs(size) + (size == 0)))}")
        return
    world = _world_scale(facts, prim) * size
    flat = [a for a, v in zip("xyz", world, strict=True) if not v > 0]
    if flat:
        yield str(prim.GetPath()), (f"the prim's transform scales boxSize {_fmt(size)} to a world "
                                    f"size of {_fmt(world)}, which is 0 on {', '.join(flat)}: the "
                                    "probe takes no part; use a non-zero scale")


@check("RP002", "NegativeBlendDistance", ERROR, "probe")
def blend_distance_not_negative(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Blend distance < 0.

    ``reflectionProbe:blendDistance`` is measured inward from each box face in world units;
    0 is a hard edge and anything negative excludes the probe from a bake.
    Fix: ``float reflectionProbe:blendDistance = 0.5`` (or 0 for a hard edge).
    """
    blend = _typed_value(prim, "reflectionProbe:blendDistance", facts.time)
    if blend is None:
        return
    blend = float(blend)
    if not np.isfinite(blend):
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is not a finite number: the probe takes no part in a "
               "bake; use 0 for a hard edge or a positive distance of at most half the smallest "
               "box side")
    elif blend < 0:
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is negative: the probe takes no part in a bake; use 0 "
               "for a hard edge or a positive distance of at most half the smallest box side")


@check("RP003", "BlendDistanceTooLarge", WARNING, "probe")
def blend_distance_reaches_full_weight(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Blend distance more than half the smallest box side: the probe never reaches 100 %.

    The weight ramps from 0 at a face to 1 at ``blendDistance`` inside; the centre of the box
    is only half the smallest (world) side away from a face, so a larger blend distance caps
    the weight below 1 everywhere.
    Fix: ``float reflectionProbe:blendDistance`` ≤ half the smallest world box side.
    """
    size = _vector(_typed_value(prim, "reflectionProbe:boxSize", facts.time))
    blend = _typed_value(prim, "reflectionProbe:blendDistance", facts.time)
    if size is None or blend is None or not 0 <= float(blend) < np.inf or not np.all(size > 0):
        return  # RP001 / RP002 / RP009 report these
    # --scale ignore: boxSize is in world units already (as Unity takes it).
    world = size if facts.options.scale == "ignore" else _world_scale(facts, prim) * size
    if not np.all(world > 0):
        return
    half = float(world.min()) / 2
    blend = float(blend)
    if blend > half * (1 + 1e-6):
        peak = half / blend
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is more than half the smallest box side "
               f"({2 * half:g}): the probe never reaches full weight (at most {peak:.2f} at the "
               f"centre); use ≤ {half:g}")


@check("RP004", "NoCubemap", WARNING, "probe")
def cubemap_authored(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """No cubemap authored.

    ``reflectionProbe:cubemap`` has no fallback. usdprobe's bake keeps such a probe (it takes
    its share of the weights), but Unity 6's Forward+ skips a probe that has no cubemap, and
    any renderer has nothing to show for it.
    Fix: ``asset reflectionProbe:cubemap = @./cubemaps/room.exr@``.
    """
    attr = prim.GetAttribute("reflectionProbe:cubemap")
    expected = _schema_property_specs(PROBE_API).get("reflectionProbe:cubemap")
    if attr and expected is not None and _authored_type_problem(attr, expected):
        return
    asset, _ = facts.cubemap(prim)
    if asset is None:
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               "no cubemap is authored: the probe has no environment image; usdprobe still "
               "bakes it (it takes its share of the weights), but Unity 6's Forward+ skips a "
               "probe without a cubemap, so the weights would differ there; author "
               "reflectionProbe:cubemap as a lat-long, cross, strip or cube file (SPEC §6)")


@check("RP005", "UnresolvedCubemap", ERROR, "probe")
def cubemap_resolves(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap authored but does not resolve.

    The path is resolved through Ar relative to the layer that authors it (inside a usdz
    package: relative to the package).
    Fix: correct the path, e.g. ``@./cubemaps/room.exr@`` next to the layer, or add the file.
    """
    asset, _ = facts.cubemap(prim)
    if asset is not None and not asset.resolved:
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               f"cubemap @{asset.authored}@ does not resolve: Ar looked for {asset.identifier} "
               "(relative paths are anchored to the layer that authors them); fix the path or "
               "add the file")


@check("RP006", "UnreadableCubemap", ERROR, "probe")
def cubemap_readable(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap cannot be read by OpenImageIO.

    The file resolves but is not an image OpenImageIO can read (wrong format, truncated,
    or a different file type with an image extension).
    Fix: re-export the cubemap as OpenEXR (float) or PNG (8-bit).
    """
    from ..source.cubemap import CubemapError

    asset, info = facts.cubemap(prim)
    if isinstance(info, CubemapError) and info.kind == "unreadable":
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               f"cubemap @{asset.authored}@ cannot be read by OpenImageIO: {info}; "
               "write it as an image OpenImageIO reads (OpenEXR, PNG, TIFF, HDR, ...)")


@check("RP007", "BadCubemapLayout", ERROR, "probe")
def cubemap_layout(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap layout not recognised (SPEC §6) or faces not square.

    Recognised: lat-long (2:1), horizontal or vertical cross (4:3 / 3:4), strip (6:1 / 1:6),
    or a six-face cube environment file (six square subimages, or OpenImageIO's cube-face
    environment).
    Fix: a 4:3 cross of square faces, e.g. 512×384 for 128-pixel faces.
    """
    from ..source.cubemap import CubemapError

    asset, info = facts.cubemap(prim)
    if isinstance(info, CubemapError) and info.kind == "layout":
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap", f"cubemap @{asset.authored}@ {info}")


@check("RP008", "ProbeNotXformable", ERROR, "probe")
def probe_is_xformable(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """``ReflectionProbeAPI`` on a prim that is not Xformable.

    A probe is placed by its transform; ``ApplyAPI`` does not enforce the schema's
    ``apiSchemaCanOnlyApplyTo = ["Xformable"]``, so this check does.
    Fix: apply the API to an ``Xform`` (``def Xform "Probe" (prepend apiSchemas = ["ReflectionProbeAPI"])``).
    """
    if not prim.IsA(UsdGeom.Xformable):
        kind = prim.GetTypeName() or "typeless"
        yield str(prim.GetPath()), (f"ReflectionProbeAPI is applied to a {kind} prim, which is not "
                                    "Xformable: the probe has no transform and takes no part in a "
                                    "bake; apply it to an Xform (or another Xformable prim)")


@check("RP009", "WrongPropertyType", ERROR, "schema")
def probe_property_types(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """A schema property authored with the wrong type.

    USD keeps the schema's type for the attribute but returns the authored value, so a
    ``double`` blend distance or a ``float`` box size reads as garbage or not at all.
    Checked on probes and on bindings (``float[] primvars:reflectionProbe:weights``, ...).
    Fix: author the exact type, e.g. ``float reflectionProbe:blendDistance = 0.5`` and
    ``float3 reflectionProbe:boxSize = (4, 3, 4)``.
    """
    if has_probe_api(prim):
        yield from _property_types(prim, PROBE_API)
    if has_binding_api(prim):
        yield from _property_types(prim, BINDING_API)


def _property_types(prim: Usd.Prim, api: str) -> Iterator[Issue]:
    for name, expected in _schema_property_specs(api).items():
        prop = prim.GetProperty(name)
        if not prop:
            continue
        problem = _authored_type_problem(prop, expected)
        if problem:
            yield f"{prim.GetPath()}.{name}", f"{name} {problem}"


@check("RP010", "AmbiguousProbeOrder", WARNING, "probe", stage_wide=True)
def probe_order_decided(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Two overlapping probes with equal importance and equal volume (order decided only by
    area/path).

    Where both boxes cover a prim, which probe a prim binds first depends on how much of
    its surface lies in each box, and on the prim path when those tie too.
    Fix: give one probe a higher ``reflectionProbe:importance`` (or make the boxes differ in size).
    """
    from ..core.selection import same_size
    from ..core.volumes import overlaps_aabb

    if facts.rule in ENGINE_RULE_NAMES:  # SPEC §9: the rule's own order key (engine_checks)
        yield from engine_order_ties(prim, facts)
        return
    path = str(prim.GetPath())
    volumes = {v.path: v for v in facts.probes.volumes}
    mine = volumes.get(path)
    if mine is None:
        return
    for other in facts.probes.volumes:
        if other.path == path or other.importance != mine.importance:
            continue
        if not same_size(other.volume, mine.volume):
            continue
        meets = overlaps_aabb(mine, other.world_lo, other.world_hi) if other.aligned else \
            overlaps_aabb(other, mine.world_lo, mine.world_hi)
        if meets:
            yield path, (f"overlaps {other.path} with equal importance ({mine.importance}) and equal "
                         f"volume ({mine.volume:g}): which one a prim in both binds first is decided "
                         "only by the area inside and the prim path; give one a higher importance "
                         "or a different box size")


@check("RP011", "RotationIgnored", WARNING, "probe")
def probe_rotation_honoured(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Probe rotated or sheared while the rule ignores rotation, or scaled (Unity ignores that).

    With ``--rotation ignore`` (the default, Unity ≤ 6.2) the volume is the world axis-aligned
    box of the scaled size, so a rotation of the probe or a parent is silently dropped; with
    ``--rotation honor`` a sheared transform still falls back to that. With ``--scale honor``
    (the default, USD's convention) a scale on the probe or a parent scales its box, which
    Unity never does (its box size and offset are world units): such a scene bakes differently
    in Unity.
    Fix: remove the rotation (keep translate and scale), or bake and validate with
    ``--rotation honor``; remove the scale (put it into boxSize), or bake with ``--scale ignore``
    to reproduce Unity.
    """
    if not prim.IsA(UsdGeom.Xformable):
        return
    if facts.rule in ENGINE_RULE_NAMES:  # SPEC §9: engine rules honour rotation; hdrp drops scale
        yield from hdrp_scale_ignored(prim, facts)
        return
    rows = facts.matrix(prim)[:3, :3]
    scale = np.linalg.norm(rows, axis=1)
    if not np.all(scale > 0):
        return
    axes = rows / scale[:, None]
    sheared = np.abs(axes @ axes.T - np.eye(3)).max() > _AXIS_TOLERANCE
    # A shear lengthens rows too; its own message below says to remove it.
    if not sheared and facts.options.scale == "honor" and np.abs(scale - 1).max() > _AXIS_TOLERANCE:
        yield str(prim.GetPath()), _scale_message(prim, facts, scale)
    off_diagonal = np.abs(axes - np.diag(np.diag(axes))).max() > _AXIS_TOLERANCE
    path = str(prim.GetPath())
    if sheared:
        yield path, ("the probe's world transform is sheared (its axes are not perpendicular): "
                     "the bake ignores its rotation and uses the world axis-aligned box; remove the "
                     "shear from the probe and its parents")
    elif off_diagonal and facts.options.rotation == "ignore":
        cos = float(np.clip((np.trace(axes * np.sign(np.diag(axes))[:, None]) - 1) / 2, -1, 1))
        angle = math.degrees(math.acos(cos))
        yield path, (f"the probe's world transform is rotated (by {angle:.3g}°) but rotation mode is "
                     "ignore: the bake uses the world axis-aligned box, not the rotated one; remove "
                     "the rotation or validate and bake with --rotation honor")


def _scale_message(prim: Usd.Prim, facts: StageFacts, scale: np.ndarray) -> str:
    """What a scaled probe bakes to here (--scale honor) and in Unity (scale ignored)."""
    scaled_by = [str(p.GetPath()) for p in _self_and_ancestors(prim)
                 if np.abs(np.linalg.norm(np.array(UsdGeom.Xformable(p).GetLocalTransformation(
                     facts.time))[:3, :3], axis=1) - 1).max() > _AXIS_TOLERANCE]
    size = np.array(prim.GetAttribute("reflectionProbe:boxSize").Get(facts.time) or (10, 10, 10),
                    dtype=np.float64)

    def vec(v: np.ndarray) -> str:
        return " × ".join(f"{x:.4g}" for x in v)

    return (f"the probe's world transform is scaled by ({', '.join(f'{s:.4g}' for s in scale)}), "
            f"from {', '.join(reversed(scaled_by)) or 'its parents'}: this bake (--scale honor) "
            f"scales its box to {vec(scale * size)} world units, but Unity ignores a probe's scale "
            f"and would use boxSize {vec(size)} as world units (and boxOffset unscaled); move the "
            "scale into boxSize, or bake with --scale ignore to reproduce Unity")


def _self_and_ancestors(prim: Usd.Prim) -> list[Usd.Prim]:
    chain = []
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdGeom.Xformable):
            chain.append(prim)
        prim = prim.GetParent()
    return chain


# --- baked data checks ---------------------------------------------------------------------


def _element_count(prim: Usd.Prim, time: Usd.TimeCode) -> int | None:
    """Points of a point-based prim, instances of a PointInstancer, else None."""
    if prim.IsA(UsdGeom.PointInstancer):
        ids = UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get(time)
        return len(ids) if ids is not None else 0
    if prim.IsA(UsdGeom.PointBased):
        points = UsdGeom.PointBased(prim).GetPointsAttr().Get(time)
        return len(points) if points is not None else 0
    return None


def _shadowed_instance_root(prim: Usd.Prim) -> str | None:
    """Why a binding on a prim inside a native instance shadows the instance root's, if it does
    (the bound root may be an outer one: nested instances are baked through the outermost)."""
    root = prim.GetParent()
    while root and not root.IsPseudoRoot() and not (root.IsInstance() and has_binding_api(root)):
        root = root.GetParent()
    if not root or root.IsPseudoRoot():
        return None
    source = "another prim"
    for name in (SKY_WEIGHT, WEIGHTS, PROBES_REL):
        prop = prim.GetProperty(name)
        stack = prop.GetPropertyStack(Usd.TimeCode.Default()) if prop else []
        if stack:
            source = str(stack[0].path.GetPrimPath())
            break
    return (f"this prim inside the native instance {root.GetPath()} carries a binding of its own, "
            f"composed from {source} (an internal reference to a baked prim, or an asset baked on "
            "its own), which "
            f"overrides the instance root's constant weights: a renderer shows {source}'s weights "
            "here, wherever the instance is; re-bake (usdprobe uninstances such instances) or bake "
            "with --instancing uninstance")


_primvar = primvar_values


def _rows(values: np.ndarray, interpolation: str, k: int, n: int | None) -> np.ndarray | None:
    """Values as (n, k) when they are well formed for n elements, else None."""
    if k == 0:
        return None
    if interpolation == UsdGeom.Tokens.constant and len(values) == k:
        return np.broadcast_to(values.reshape(1, k), (n if n is not None else 1, k))
    if interpolation == UsdGeom.Tokens.vertex and n is not None and len(values) == n * k:
        return values.reshape(n, k)
    return None


@check("RP012", "MalformedBinding", ERROR, "binding")
def binding_well_formed(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Malformed binding: weights length ≠ points × targets, elementSize ≠ targets, weights
    outside [0, 1], Σ weights + sky > 1 + 1e-4, or a target that is not a probe.

    A ``ReflectionProbeBindingAPI`` prim must hold one weight per target per point (``vertex``)
    or one tuple for the whole prim (``constant``), each in [0, 1], never more than 1 with the
    sky, and target only probes. What composes is checked, prims inside native instances
    included: a prototype mesh with a binding of its own (composed through an internal
    reference to a baked prim) overrides its instance root's constant weights.
    Fix: re-bake with ``usdprobe bake``; do not edit baked weights by hand.
    """
    path = str(prim.GetPath())
    if any(True for _ in _property_types(prim, BINDING_API)):
        return  # RP009 reports the wrongly typed property; its values mean nothing
    if prim.IsInstanceProxy():
        shadowed = _shadowed_instance_root(prim)
        if shadowed is not None:
            yield path, shadowed
    rel = prim.GetRelationship(PROBES_REL)
    targets = list(rel.GetTargets()) if rel else []
    rel_path = f"{path}.{PROBES_REL}"
    for target in targets:
        probe = facts.stage.GetPrimAtPath(target)
        if not probe:
            yield rel_path, f"target <{target}> does not exist; every target must be a probe prim"
        elif not has_probe_api(probe):
            yield rel_path, (f"target <{target}> is a {probe.GetTypeName() or 'typeless'} prim "
                             "without ReflectionProbeAPI; every target must be a probe")
    k = len(targets)
    n = _element_count(prim, facts.time)
    weights_path, sky_path = f"{path}.{WEIGHTS}", f"{path}.{SKY_WEIGHT}"
    weights = _primvar(prim, WEIGHTS, facts.time)
    texture = prim.GetAttribute(WEIGHTS_TEXTURE)
    rows = None
    slot_rows = yield from _slot_issues(prim, path, k, n, facts.time)
    if weights is None:
        rows = slot_rows
        if k and slot_rows is None and not _has_slots(prim, facts.time) and \
                not (texture and texture.HasAuthoredValue()):
            yield weights_path, (f"the binding has {k} target(s) but no weights; a bake writes "
                                 f"{k} weight(s) per point (elementSize {k}), or one primvar per "
                                 f"slot ({weight_slot(0)} … {weight_slot(k - 1)})")
    else:
        values, interpolation, element_size = weights
        if element_size != max(k, 1) or (k == 0 and len(values)):
            yield weights_path, (f"elementSize is {element_size} but the binding has {k} target(s); "
                                 f"elementSize must equal the number of targets ({k})")
        elif interpolation not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.constant):
            yield weights_path, (f"interpolation is {interpolation}; weights are vertex (one tuple "
                                 "per point) or constant (one tuple)")
        else:
            rows = _rows(values, interpolation, k, n)
            if rows is None:
                want: object = k if interpolation == UsdGeom.Tokens.constant else \
                    (f"{n} points × {k} targets = {n * k}" if n is not None else "(constant only)")
                yield weights_path, (f"{interpolation} weights have {len(values)} values; expected "
                                     f"{want}")
        if len(values) and not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield weights_path, (f"weights[{bad}] is {values[bad]:g}, outside [0, 1]; every weight "
                                 "must be in [0, 1]")
            rows = None
    if rows is not None and slot_rows is not None and rows.shape == slot_rows.shape and \
            np.abs(rows - slot_rows).max(initial=0.0) > 1e-6:
        i, j = (int(x) for x in np.unravel_index(int(np.argmax(np.abs(rows - slot_rows))), rows.shape))
        yield f"{path}.{weight_slot(j)}", (f"at point {i} {weight_slot(j)} is {slot_rows[i, j]:g} but "
                                          f"weights holds {rows[i, j]:g}; both layouts must hold "
                                          "the same values")
    sky = _primvar(prim, SKY_WEIGHT, facts.time)
    sky_rows = None
    if sky is not None:
        values, interpolation, _ = sky
        sky_rows = _rows(values, interpolation, 1, n)
        if sky_rows is None:
            want = 1 if interpolation == UsdGeom.Tokens.constant else n
            yield sky_path, (f"{interpolation} skyWeight has {len(values)} values; expected {want}")
        elif not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield sky_path, f"skyWeight[{bad}] is {values[bad]:g}, outside [0, 1]"
            sky_rows = None
    if rows is not None:
        total = rows.sum(axis=1) + (sky_rows[:, 0] if sky_rows is not None and
                                    len(sky_rows) == len(rows) else 0.0)
        if np.any(total > 1 + SUM_TOLERANCE):
            i = int(np.argmax(total))
            where = weights_path if weights is not None else f"{path}.{weight_slot(0)}"
            yield where, (f"at point {i} the weights {_fmt(rows[i])} plus the sky sum to "
                          f"{total[i]:.6g} > 1 (+{SUM_TOLERANCE:g}); weights and sky together "
                          "must not exceed 1")


def _has_slots(prim: Usd.Prim, time: Usd.TimeCode) -> bool:
    return any(primvar_values(prim, name, time) is not None
               for name in prim.GetPropertyNames() if slot_index(name) is not None)


def _slot_issues(prim: Usd.Prim, path: str, k: int, n: int | None, time: Usd.TimeCode):
    """Issues of the slots layout (SPEC §2): ``weight0 … weight{k-1}`` all there, plain
    floats (elementSize 1), one interpolation shared with ``skyWeight``, one value per
    element (or one), in [0, 1]; no slot beyond the targets. Returns the rows (n, k) or None."""
    slots: dict[int, str] = {}
    for name in prim.GetPropertyNames():
        index = slot_index(name)
        if index is not None and primvar_values(prim, name, time) is not None:
            slots[index] = name
    if not slots:
        return None
    for slot in sorted(i for i in slots if i >= k):
        yield f"{path}.{slots[slot]}", (f"slot primvar {slots[slot]} but the binding has {k} target(s); "
                                        f"slots run from {weight_slot(0)} to weight{k - 1}" if k else
                                        f"slot primvar {slots[slot]} but the binding has no targets; "
                                        "a sky-only prim has no weights")
    missing = [weight_slot(i) for i in range(k) if i not in slots]
    if missing:
        yield f"{path}.{missing[0]}", (f"the binding has {k} target(s) but no {missing[0]}; the slots "
                                       f"layout has one primvar per target ({weight_slot(0)} … "
                                       f"{weight_slot(k - 1)})")
        return None
    sky = primvar_values(prim, SKY_WEIGHT, time)
    columns = []
    for slot in range(k):
        name = weight_slot(slot)
        values, interpolation, element_size = primvar_values(prim, name, time)
        if element_size != 1:
            yield f"{path}.{name}", f"elementSize is {element_size}; a slot primvar holds one float (1)"
            return None
        if sky is not None and interpolation != sky[1]:
            yield f"{path}.{name}", (f"interpolation is {interpolation} but skyWeight's is {sky[1]}; "
                                     "slot primvars share skyWeight's interpolation")
            return None
        column = _rows(values, interpolation, 1, n)
        if column is None:
            want = 1 if interpolation == UsdGeom.Tokens.constant else n
            yield f"{path}.{name}", (f"{interpolation} {name.rsplit(':', 1)[1]} has {len(values)} "
                                     f"values; expected {want}")
            return None
        if not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield f"{path}.{name}", (f"{name.rsplit(':', 1)[1]}[{bad}] is {values[bad]:g}, outside "
                                     "[0, 1]; every weight must be in [0, 1]")
            return None
        columns.append(column[:, 0])
    return np.column_stack(columns)


@check("RP013", "StaleBinding", ERROR, "binding", stage_wide=True, needs_bake=True)
def binding_up_to_date(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Stale binding (``--check-bake``): the stored weights differ from a fresh bake by > 1e-4.

    The stage is re-baked in memory with the rule recorded in ``reflectionProbe:rule`` and the
    validation's rotation mode; probes or meshes moved since the bake show up here.
    Fix: re-bake, e.g. ``usdprobe bake scene.usda -o scene.probes.usda --rule urp``.
    """
    from ..core.rules import RULES

    path = str(prim.GetPath())
    rule_attr = prim.GetAttribute(RULE)
    rule = (rule_attr.Get() if rule_attr else None) or "urp"
    if rule not in RULES:
        yield path, (f"reflectionProbe:rule is {rule!r}, which usdprobe cannot re-bake; "
                     f"available: {', '.join(RULES)}")
        return
    texture = prim.GetAttribute(WEIGHTS_TEXTURE)
    if texture and texture.HasAuthoredValue() and \
            not layouts_present(prim, len(binding_targets(prim)), facts.time):
        return  # texture mode: the weights live in an image
    for time, fresh in facts.fresh_binding(path, rule):
        issue = _stale(prim, path, rule, time, fresh)
        if issue:
            yield path, issue
            return


def _stale(prim: Usd.Prim, path: str, rule: str, time: Usd.TimeCode, fresh) -> str | None:
    """How the binding stored at ``time`` differs from a fresh bake's, or None."""
    stored = _binding_arrays(prim, time)
    if stored is None:
        return None  # malformed: RP012 reports it
    at = "" if time.IsEarliestTime() or time.IsDefault() else f" at time {time.GetValue():g}"
    f_targets, f_weights, f_sky = fresh
    s_targets, s_weights, s_sky = stored
    if s_targets != f_targets:
        return (f"bound to [{', '.join(s_targets)}] but a fresh bake with rule {rule} binds "
                f"[{', '.join(f_targets)}]: re-bake (usdprobe bake --rule {rule})")
    if s_weights.shape != f_weights.shape or s_sky.shape != f_sky.shape:
        return (f"stored weights cover {len(s_sky)} point(s){at}, a fresh bake {len(f_sky)}: "
                f"re-bake (usdprobe bake --rule {rule})")
    diff_w = np.abs(s_weights - f_weights)
    diff_s = np.abs(s_sky - f_sky)
    worst = max(float(diff_w.max(initial=0.0)), float(diff_s.max(initial=0.0)))
    if worst <= STALE_TOLERANCE:
        return None
    if diff_w.size and diff_w.max() >= diff_s.max(initial=0.0):
        i, j = (int(x) for x in np.unravel_index(int(np.argmax(diff_w)), diff_w.shape))
        where = (f"point {i}, slot {j} ({s_targets[j]}): stored {s_weights[i, j]:.6g}, "
                 f"fresh {f_weights[i, j]:.6g}")
    else:
        i = int(np.argmax(diff_s))
        where = f"point {i}, sky: stored {s_sky[i]:.6g}, fresh {f_sky[i]:.6g}"
    return (f"stored weights{at} differ from a fresh bake with rule {rule} by up to {worst:.4g} "
            f"(> {STALE_TOLERANCE:g}; {where}): re-bake (usdprobe bake --rule {rule})")


def _binding_arrays(prim: Usd.Prim, time: Usd.TimeCode):
    """(targets, weights (n, k), sky (n,)) as stored on ``prim`` in any layout, or None when
    malformed."""
    stored = read_binding(prim, time, _element_count(prim, time))
    if stored is None:
        return None
    return list(stored.targets), stored.weights, stored.sky


def _fresh_bake(stage: Usd.Stage, options) -> dict:
    """Bake ``stage`` in memory with ``options`` (a sibling stage on the same layers,
    opinions in its session layer) and read back every binding the bake wrote, at each of
    its times: {path: [(time, arrays)]}."""
    from ..bake.run import bake_stage

    session = Sdf.Layer.CreateAnonymous("usdprobe-check-bake")
    sibling = Usd.Stage.Open(stage.GetRootLayer(), session, stage.GetPathResolverContext(),
                             Usd.Stage.LoadAll)
    sibling.SetEditTarget(Usd.EditTarget(session))
    report = bake_stage(sibling, options)
    times = options.time_codes() if options.frames is not None else [Usd.TimeCode.EarliestTime()]
    fresh: dict = {}
    for baked in report.baked:
        prim = sibling.GetPrimAtPath(baked.path)
        for time in times:
            arrays = _binding_arrays(prim, time)
            if arrays is not None:
                fresh.setdefault(baked.path, []).append((time, arrays))
    return fresh


# --- coverage ------------------------------------------------------------------------------


@check("RP014", "MeshOutsideProbes", INFO, "mesh", stage_wide=True)
def mesh_covered_by_a_probe(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Renderable mesh outside every probe (sky only).

    No probe box reaches the mesh (or every point of it gets probe weight 0), so it reflects
    only the environment. Reported only on stages that have probes.
    Fix: enlarge or add a probe box around the mesh, e.g. raise ``reflectionProbe:boxSize``.
    """
    from ..core.weights import probe_weight
    from ..errors import UnreadablePrimError
    from ..source.instances import PrototypeCache
    from ..source.items import Frame, read_item

    probes = facts.probes
    item = facts.meshes.get(str(prim.GetPath()))
    if not len(probes) or item is None:
        return
    try:  # the surface the bake weighs, from the same reader
        frame = Frame(facts.time, facts.xforms, probes, PrototypeCache(facts.time))
        surface = read_item(item, frame).surfaces[0]
    except UnreadablePrimError:
        return  # the bake skips it with the reason
    assert surface is not None
    for i in probes.overlapping(surface.lo, surface.hi):
        if probe_weight(surface.points, probes.volumes[i]).max(initial=0.0) > 0:
            return
    gaps = [float(np.linalg.norm(np.maximum(0.0, np.maximum(v.world_lo - surface.hi,
                                                            surface.lo - v.world_hi))))
            for v in probes.volumes]
    nearest = int(np.argmin(gaps))
    yield str(prim.GetPath()), (f"the mesh is outside every probe (nearest: "
                                f"{probes.volumes[nearest].path}, {gaps[nearest]:.3g} away): it "
                                "reflects only the sky; enlarge or add a probe box to cover it if "
                                "it should reflect the room")


@check("RP015", "UnreadableMesh", ERROR, "mesh", stage_wide=True)
def mesh_readable_by_the_bake(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Renderable mesh the bake cannot read and would skip.

    The bake reads each mesh's points and faces at the bake time and skips the mesh when
    points are missing, empty or not finite, a face index is out of range, or the face counts
    do not add up to the indices; it would never get a binding. The message is the bake
    report's reason.
    Fix: author finite ``points`` and a ``faceVertexCounts`` / ``faceVertexIndices`` pair that
    match them.
    """
    from ..errors import UnreadablePrimError
    from ..source.instances import PrototypeCache
    from ..source.items import Frame, read_item

    item = facts.meshes.get(str(prim.GetPath()))
    if item is None:
        return
    try:  # the bake's own reader, so the reason is the bake report's
        read_item(item, Frame(facts.time, facts.xforms, facts.probes, PrototypeCache(facts.time)))
    except UnreadablePrimError as exc:
        yield str(prim.GetPath()), str(exc)


# SPEC §9 engine-rule checks (RP016–RP019) register after RP001–RP015, from their own module.
from .engine_checks import ENGINE_CHECKS as _ENGINE_CHECKS  # noqa: E402
from .engine_checks import engine_order_ties, hdrp_scale_ignored  # noqa: E402

for _code, _name, _severity, _scope, _run in _ENGINE_CHECKS:
    check(_code, _name, _severity, _scope)(_run)
