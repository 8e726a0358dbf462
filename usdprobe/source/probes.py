"""The probe reader: every ReflectionProbeAPI prim of a stage as a world-space volume (SPEC §3).

Probes left out or altered are reported with the reason; nothing here authors."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from pxr import Usd, UsdGeom

from ..core.selection import ProbeSet
from ..core.volumes import VolumeIssue, probe_volume
from ..errors import UnreadablePrimError
from ..tokens import PROBE_API
from .probe_fields import read_probe_fields, sphere_problem, value_problems

# The schema's fallbacks (schema/schema.usda), used when an attribute has no value: the
# registry supplies them too, but only when usdprobe was registered in time. A test keeps
# these equal to the registry's.
PROBE_FALLBACKS = {
    "reflectionProbe:importance": 1,
    "reflectionProbe:blendDistance": 1.0,
    "reflectionProbe:boxSize": (10.0, 10.0, 10.0),
    "reflectionProbe:boxOffset": (0.0, 0.0, 0.0),
    "reflectionProbe:boxProjection": False,
    "reflectionProbe:intensity": 1.0,
}


def has_probe_api(prim: Usd.Prim) -> bool:
    """Whether ReflectionProbeAPI is applied, registered or not (the type info always knows)."""
    return PROBE_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas()


def _value(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return PROBE_FALLBACKS[name] if value is None else value


def _number(prim: Usd.Prim, name: str, time: Usd.TimeCode, shape: tuple[int, ...]):
    value = _value(prim, name, time)
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape:
        kind = "a number" if shape == () else f"{shape[0]} numbers"
        raise UnreadablePrimError(f"{name} is {value!r}; expected {kind}")
    return array


def probe_prims(stage: Usd.Stage) -> Iterator[Usd.Prim]:
    """Active, loaded, defined prims with ReflectionProbeAPI, inside instances too."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        if has_probe_api(prim):
            yield prim


def read_probes(stage: Usd.Stage, time: Usd.TimeCode, rotation: str,
                xform_cache: UsdGeom.XformCache | None = None,
                scale: str = "honor") -> tuple[ProbeSet, list[VolumeIssue]]:
    """The probes that take part at ``time``, and every probe left out or altered, with why.

    Invisible probes take no part (not reported: hiding is a deliberate choice); probes
    that are not Xformable, have unreadable values or degenerate boxes are reported.
    """
    cache = xform_cache or UsdGeom.XformCache(time)
    volumes, issues = [], []
    for prim in probe_prims(stage):
        path = str(prim.GetPath())
        xformable = UsdGeom.Xformable(prim)
        if not xformable:
            issues.append(VolumeIssue(path, f"ReflectionProbeAPI on a {prim.GetTypeName() or 'typeless'} "
                                            "prim, which is not Xformable", True))
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        try:
            size = _number(prim, "reflectionProbe:boxSize", time, (3,))
            offset = _number(prim, "reflectionProbe:boxOffset", time, (3,))
            importance = _number(prim, "reflectionProbe:importance", time, ())
            blend = _number(prim, "reflectionProbe:blendDistance", time, ())
        except UnreadablePrimError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if importance != np.round(importance):
            issues.append(VolumeIssue(path, f"reflectionProbe:importance is {importance:g}; "
                                            "expected an integer", True))
            continue
        matrix = np.array(cache.GetLocalToWorldTransform(prim))
        try:  # SPEC §9: a sphere is its bounding box for the box volume
            fields = read_probe_fields(prim, time, matrix, size, offset, float(blend))
        except ValueError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if problem := sphere_problem(fields):
            issues.append(VolumeIssue(path, problem, True))
            continue
        issues.extend(VolumeIssue(path, why, False) for why in value_problems(prim, time))
        volume, issue = probe_volume(path, matrix, fields.urp_box_size(), offset,
                                     int(importance), float(blend), rotation, fields, scale)
        if issue:
            issues.append(issue)
        if volume:
            volumes.append(volume)
    return ProbeSet(tuple(volumes)), issues
