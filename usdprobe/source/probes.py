"""The probe reader: every ReflectionProbeAPI prim of a stage as a world-space volume (SPEC §3).

Probes left out or altered are reported with the reason; nothing here authors."""

from __future__ import annotations

from collections.abc import Container, Iterator
from typing import Any

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..core.arrays import FloatArray
from ..core.selection import ProbeSet
from ..core.volumes import VolumeIssue, probe_volumes
from ..errors import UnreadablePrimError
from ..tokens import BLEND_DISTANCE, BOX_OFFSET, BOX_SIZE, FALLBACKS, IMPORTANCE, PROBE_API
from .probe_values import ProbeValues, probe_fields, read_probe_values, sphere_problem, value_problems
from .transforms import CheckedXformCache
from .walk import proxy_prims


def has_probe_api(prim: Usd.Prim) -> bool:
    """Whether ReflectionProbeAPI is applied, registered or not (the type info always knows)."""
    return PROBE_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas()


def _value(prim: Usd.Prim, name: str, time: Usd.TimeCode,
           authored: Container[str] | None = None) -> Any:  # a USD value as authored, or the fallback
    if authored is not None and name not in authored:  # no opinion: the schema's fallback
        return FALLBACKS[name]
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return FALLBACKS[name] if value is None else value


def authored_names(prim: Usd.Prim, path: str, clips: dict[str, bool]) -> set[str] | None:
    """The prim's properties with an opinion in the stage (one call), so that the others read
    as their fallbacks without a read each; None when value clips apply to the prim at
    ``path`` (they give values to properties no layer of the stage holds). ``clips``: a
    memo per prim path of whether clips apply."""
    if prim.HasAuthoredMetadata("clips") or _under_clips(prim.GetStage(), path[:path.rfind("/")], clips):
        return None
    return set(prim.GetAuthoredPropertyNames())


def _under_clips(stage: Usd.Stage, path: str, memo: dict[str, bool]) -> bool:
    """Whether the prim at ``path`` or one of its ancestors has value clips (a loop, not a
    recursion: prims nest deeper than Python's stack)."""
    unknown = []  # the ancestors not in the memo yet, nearest first
    while path and path not in memo:
        unknown.append(path)
        path = path[:path.rfind("/")]
    found = memo[path] if path else False  # "" is above the root prims
    for ancestor in reversed(unknown):  # from the top down, as the recursion filled it
        found = found or stage.GetPrimAtPath(ancestor).HasAuthoredMetadata("clips")
        memo[ancestor] = found
    return found


def _number(prim: Usd.Prim, name: str, time: Usd.TimeCode, shape: tuple[int, ...],
            authored: Container[str] | None = None) -> float | Gf.Vec3f | Gf.Vec3d | FloatArray:
    value = _value(prim, name, time, authored)
    if type(value) in _FAST[len(shape)]:  # what the schema's types read as: no check needed
        return value
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape:
        kind = "a number" if shape == () else f"{shape[0]} numbers"
        raise UnreadablePrimError(f"{name} is {value!r}; expected {kind}")
    return array


# Value types that np.asarray reads as float64 of the wanted shape (scalars, 3-vectors).
_FAST = ((int, float), (Gf.Vec3f, Gf.Vec3d))


def probe_prims(stage: Usd.Stage) -> Iterator[Usd.Prim]:
    """Active, loaded, defined prims with ReflectionProbeAPI, inside instances too."""
    for prim in proxy_prims(stage):  # (not below `MAX_NESTING` nested instances)
        if has_probe_api(prim):
            yield prim


def read_probes(stage: Usd.Stage, time: Usd.TimeCode, rotation: str,
                xform_cache: UsdGeom.XformCache | None = None,
                scale: str = "honor") -> tuple[ProbeSet, list[VolumeIssue]]:
    """The probes that take part at ``time``, and every probe left out or altered, with why.

    Invisible probes take no part (not reported: hiding is a deliberate choice); probes
    that are not Xformable, have unreadable values or degenerate boxes are reported.
    Values are read probe by probe; the volumes are computed for all at once.
    """
    cache = xform_cache or CheckedXformCache(time)
    chunks: list[list[VolumeIssue]] = []  # per probe prim, its issues in order
    taken: list[int] = []  # the chunk of each probe with a volume to compute
    clips: dict[str, bool] = {}
    paths, matrices, sizes, offsets, importances, blends = [], [], [], [], [], []
    engine_values: list[ProbeValues] = []
    for prim in probe_prims(stage):
        path = str(prim.GetPath())
        issues: list[VolumeIssue] = []
        chunks.append(issues)
        xformable = UsdGeom.Xformable(prim)
        if not xformable:
            issues.append(VolumeIssue(path, f"ReflectionProbeAPI on a {prim.GetTypeName() or 'typeless'} "
                                            "prim, which is not Xformable", True))
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        authored = authored_names(prim, path, clips)
        try:
            size = _number(prim, BOX_SIZE, time, (3,), authored)
            offset = _number(prim, BOX_OFFSET, time, (3,), authored)
            importance = _number(prim, IMPORTANCE, time, (), authored)
            blend = float(_number(prim, BLEND_DISTANCE, time, (), authored))
        except UnreadablePrimError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if type(importance) is not int and importance != np.round(importance):
            issues.append(VolumeIssue(path, f"reflectionProbe:importance is {importance:g}; "
                                            "expected an integer", True))
            continue
        try:  # SPEC §9: a sphere is its bounding box for the box volume
            values = read_probe_values(prim, time, authored)
        except UnreadablePrimError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if problem := sphere_problem(values):
            issues.append(VolumeIssue(path, problem, True))
            continue
        try:  # an xformOp USD cannot evaluate, or inf/NaN: no place for the box
            matrix = cache.GetLocalToWorldTransform(prim)
        except UnreadablePrimError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        issues.extend(VolumeIssue(path, why, False) for why in value_problems(values))
        taken.append(len(chunks) - 1)
        paths.append(path)
        matrices.append(matrix)
        sizes.append(size)
        offsets.append(offset)
        importances.append(int(importance))
        blends.append(blend)
        engine_values.append(values)
    m = np.array(matrices).reshape(-1, 4, 4)  # stacked: each probe's arrays are rows
    box_sizes, box_offsets = np.array(sizes).reshape(-1, 3), np.array(offsets).reshape(-1, 3)
    for shared in (m, box_sizes, box_offsets):
        shared.flags.writeable = False
    fields = [probe_fields(m[i], box_sizes[i], box_offsets[i], blends[i], values)
              for i, values in enumerate(engine_values)]
    results = probe_volumes(paths, m, np.array([f.urp_box_size() for f in fields]).reshape(-1, 3),
                            box_offsets, importances, blends, rotation, fields, scale)
    volumes = []
    for chunk, (volume, issue) in zip(taken, results, strict=True):
        if issue:
            chunks[chunk].append(issue)
        if volume:
            volumes.append(volume)
    return ProbeSet(tuple(volumes)), [issue for chunk in chunks for issue in chunk]
