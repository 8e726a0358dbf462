"""Reads a probe's SPEC §9 properties (shape, radius, per-face blends, weight, falloff) with
the §9 fallbacks; `probes.read_probes` calls `read_engine_values` once per probe and time."""

from __future__ import annotations

import math
from collections.abc import Container

import numpy as np
from pxr import Usd

from ..core.probe_fields import RADIUS_FALLBACK, SHAPES, WEIGHT_FALLBACK, ProbeFields
from ..tokens import BLEND_NEGATIVE, BLEND_POSITIVE, FALLOFF, INTENSITY, RADIUS, SHAPE, WEIGHT

# The schema's fallbacks of the §9 properties (None: no fallback, the rule derives a value).
ENGINE_FALLBACKS = {
    SHAPE: "box",
    RADIUS: RADIUS_FALLBACK,
    BLEND_POSITIVE: None,
    BLEND_NEGATIVE: None,
    WEIGHT: WEIGHT_FALLBACK,
    FALLOFF: None,
}

# (shape, radius, blendDistancePositive, blendDistanceNegative, weight, falloff, intensity) as
# read: None where a value has no fallback; weight and falloff not yet clamped.
EngineValues = tuple[str, float, "np.ndarray | None", "np.ndarray | None", float, "float | None", float]


def _get(prim: Usd.Prim, name: str, time: Usd.TimeCode, authored: Container[str] | None):
    if authored is not None and name not in authored:  # no opinion: the schema's fallback
        return ENGINE_FALLBACKS.get(name)
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return ENGINE_FALLBACKS.get(name) if value is None else value


def _float(prim: Usd.Prim, name: str, time: Usd.TimeCode,
           authored: Container[str] | None) -> float | None:
    value = _get(prim, name, time, authored)
    if value is None or type(value) is float:
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected a number") from None


def _float3(prim: Usd.Prim, name: str, time: Usd.TimeCode,
            authored: Container[str] | None) -> np.ndarray | None:
    value = _get(prim, name, time, authored)
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected 3 numbers") from None
    return array


def read_engine_values(prim: Usd.Prim, time: Usd.TimeCode,
                       authored: Container[str] | None = None) -> EngineValues:
    """The probe's §9 values and its intensity (the fallbacks applied where the schema has
    one); ValueError names the first unreadable value. ``authored``: the names with an
    opinion (`probes.authored_names`; the others are not read), None to read every one."""
    shape = str(_get(prim, SHAPE, time, authored))
    intensity = _float(prim, INTENSITY, time, authored)
    radius = _float(prim, RADIUS, time, authored)
    return (shape, RADIUS_FALLBACK if radius is None else radius,
            _float3(prim, BLEND_POSITIVE, time, authored),
            _float3(prim, BLEND_NEGATIVE, time, authored),
            _or(_float(prim, WEIGHT, time, authored), WEIGHT_FALLBACK),
            _float(prim, FALLOFF, time, authored), 1.0 if intensity is None else intensity)


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def probe_fields(matrix: np.ndarray, box_size: np.ndarray, box_offset: np.ndarray,
                 blend_distance: float, values: EngineValues) -> ProbeFields:
    """The probe as the §9 rules read it: an unknown shape reads as ``box``, weight and
    falloff are clamped into range (RP019 reports them)."""
    shape, radius, positive, negative, weight, falloff, intensity = values
    return ProbeFields(matrix, box_size, box_offset, float(blend_distance), shape=shape,
                       radius=radius, blend_positive=positive, blend_negative=negative,
                       weight=weight, falloff=falloff, intensity=intensity)


def sphere_problem(values: EngineValues) -> str | None:
    """Why a sphere probe takes no part (radius ≤ 0 or not finite), or None."""
    shape, radius = values[0], values[1]
    if shape == "sphere" and not (math.isfinite(radius) and radius > 0):
        return f"{RADIUS} is {radius:g}: a sphere probe's radius must be > 0"
    return None


def value_problems(values: EngineValues) -> list[str]:
    """What the bake reads otherwise than authored (SPEC §9 RP019, for the bake report): an
    unknown shape (read as box), weight outside [0, 1] and falloff outside (0, 1] (clamped)."""
    shape, weight, falloff = values[0], values[4], values[5]
    problems = []
    if shape not in SHAPES:
        problems.append(f"{SHAPE} is {shape!r}, neither box nor sphere: baked as box")
    if not 0 <= weight <= 1:
        problems.append(f"{WEIGHT} {weight:g} is outside [0, 1]: baked clamped")
    if falloff is not None and not 0 < falloff <= 1:
        problems.append(f"{FALLOFF} {falloff:g} is outside (0, 1]: baked clamped")
    return problems
