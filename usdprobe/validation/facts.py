"""What the checks know about a stage, read once: options, probes, meshes, cubemaps, and a fresh
in-memory bake for RP013 (with the options the output recorded).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..core.rules import DEFAULT_RULE, RULES, Rule
from ..core.volumes import ROTATION_MODES, SCALE_MODES
from ..sink.binding import RULE
from ..source.binding_reader import read_binding
from ..tokens import BINDING_API, PROBE_API
from .values import element_count

Issue = tuple[str, str]  # (prim or property path, message)


@dataclass(frozen=True, slots=True)
class CheckOptions:
    """How to validate: the rotation and scale modes the bake would use and whether to
    re-bake (RP013)."""

    rotation: str = "ignore"
    check_bake: bool = False
    rule: str | None = None  # None: the rule a bake recorded on the stage, else urp (SPEC §9)
    scale: str = "honor"
    uv: str | None = None  # RP020 on this UV set (validate --uv); None: only if a bake asks

    def __post_init__(self) -> None:
        from ..errors import check_choice
        from ..source.uv import check_uv_name

        check_choice("rotation mode", self.rotation, ROTATION_MODES)
        check_choice("scale mode", self.scale, SCALE_MODES)
        if self.uv is not None:
            check_uv_name(self.uv)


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
    _items: dict | None = None
    _meshes: dict | None = None
    _fresh: dict | None = None
    _scoped: dict | None = None
    _rule: Rule | None = None
    _frame: object = None
    _unreadable: dict = field(default_factory=dict)  # item path -> the bake's skip reason | None

    @property
    def rule(self) -> Rule:
        """The rule validated for: the options', else the first one a bake recorded (one this
        usdprobe knows), else the default rule."""
        if self._rule is None:
            name = self.options.rule or _recorded_rule(self.scoped()["binding"])
            self._rule = RULES.get(name or DEFAULT_RULE) or RULES[DEFAULT_RULE]
        return self._rule

    def scoped(self) -> dict[str, list[Usd.Prim]]:
        """Probe, binding and schema (either API) prims, found in one traversal."""
        if self._scoped is None:
            found: dict[str, list[Usd.Prim]] = {"probe": [], "binding": [], "schema": []}
            from ..source.walk import proxy_prims

            for prim in proxy_prims(self.stage):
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
            from ..source.transforms import CheckedXformCache

            self._xforms = CheckedXformCache(self.time)
        return self._xforms

    @property
    def probes(self):
        """The probes that take part (a `ProbeSet`), with the options' rotation mode."""
        if self._probes is None:
            from ..source.probes import read_probes

            self._probes = read_probes(self.stage, self.time, self.options.rotation, self.xforms,
                                       self.options.scale)[0]
        return self._probes

    @property
    def items(self) -> dict:
        """Every bake item (SPEC §5: meshes, skinned meshes, native instance roots,
        PointInstancers): prim path -> the bake's BakeItem."""
        if self._items is None:
            from ..source.walk import renderable_prims

            self._items = {i.path: i for i in renderable_prims(self.stage, self.time)[0]}
        return self._items

    @property
    def meshes(self) -> dict:
        """Renderable meshes (SPEC §5; skinned ones too): prim path -> the bake's BakeItem."""
        if self._meshes is None:
            self._meshes = {path: i for path, i in self.items.items() if i.kind.per_point}
        return self._meshes

    def geometry(self, item):
        """What the bake's reader (`source.items.read_item`) gives for ``item``: its
        `ItemGeometry`, or the reason text when the bake would skip it. Only the outcome is
        kept (not the points), so `unreadable_reason` needs no second read."""
        from ..errors import UnreadablePrimError
        from ..source.instances import PrototypeCache
        from ..source.items import Frame, read_item

        if self._frame is None:
            self._frame = Frame(self.time, self.xforms, self.probes, PrototypeCache(self.time))
        try:
            geometry = read_item(item, self._frame)
        except UnreadablePrimError as exc:
            self._unreadable[item.path] = str(exc)
            return str(exc)
        self._unreadable[item.path] = None
        return geometry

    def unreadable_reason(self, item) -> str | None:
        """Why the bake would skip ``item`` (its report's reason), or None."""
        if item.path not in self._unreadable:
            self.geometry(item)
        return self._unreadable[item.path]

    def texture_uv(self) -> tuple[str, int] | None:
        """(UV set, texture size) RP020 measures: ``validate --uv``'s, else the UV set of the
        texture bake the stage records; the recorded ``--texture-size``, else the bake's
        default. None when neither asks for texture output."""
        from ..bake.options import BakeOptions
        from ..bake.recorded import stage_recorded_options
        from ..source.uv import check_uv_name

        recorded = stage_recorded_options(self.stage)
        texture = recorded if recorded is not None and recorded.mode == "texture" else None
        size = texture.texture_size if texture is not None else BakeOptions().texture_size
        if self.options.uv is not None:
            return check_uv_name(self.options.uv), size
        return (check_uv_name(texture.uv), size) if texture is not None else None

    def matrix(self, prim: Usd.Prim) -> np.ndarray | None:
        """The prim's local-to-world matrix, or None when the bake could not use it (its or
        a parent's xformOps do not evaluate, or it is not finite: `transform_problem`)."""
        from ..errors import UnreadablePrimError

        try:
            return np.array(self.xforms.GetLocalToWorldTransform(prim))
        except UnreadablePrimError:
            return None

    def transform_problem(self, prim: Usd.Prim) -> str | None:
        """Why the bake cannot place ``prim`` (the reader's reason), or None."""
        from ..errors import UnreadablePrimError

        try:
            self.xforms.GetLocalToWorldTransform(prim)
        except UnreadablePrimError as exc:
            return str(exc)
        return None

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

        from ..bake.options import BakeOptions
        from ..bake.recorded import stage_recorded_options

        recorded = stage_recorded_options(self.stage)
        base = recorded or BakeOptions(rotation=self.options.rotation, scale=self.options.scale)
        # Texture mode's per-point binding is vertex mode's; the textures are not re-made.
        return dataclasses.replace(base, rule=rule, mode="vertex")


def _binding_arrays(prim: Usd.Prim, time: Usd.TimeCode):
    """(targets, weights (n, k), sky (n,)) as stored on ``prim`` in any layout, or None when
    malformed."""
    stored = read_binding(prim, time, element_count(prim, time), exact=True)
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
