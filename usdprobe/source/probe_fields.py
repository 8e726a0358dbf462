"""Reads a probe's SPEC §9 properties (shape, radius, per-face blends, weight, falloff) into
`ProbeFields`, with the §9 fallbacks; `scene.read_probes` calls it once per probe and time."""

from __future__ import annotations

import math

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


def _get(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return ENGINE_FALLBACKS.get(name) if value is None else value


def _float(prim: Usd.Prim, name: str, time: Usd.TimeCode) -> float | None:
    value = _get(prim, name, time)
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected a number") from None


def _float3(prim: Usd.Prim, name: str, time: Usd.TimeCode) -> np.ndarray | None:
    value = _get(prim, name, time)
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected 3 numbers") from None
    return array


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def read_probe_fields(prim: Usd.Prim, time: Usd.TimeCode, matrix: np.ndarray,
                      box_size: np.ndarray, box_offset: np.ndarray,
                      blend_distance: float) -> ProbeFields:
    """The probe as the §9 rules read it; ValueError names an unreadable value. An unknown
    shape reads as ``box``, weight and falloff are clamped into range (RP019 reports them)."""
    shape = _get(prim, SHAPE, time)
    intensity = _float(prim, INTENSITY, time)
    return ProbeFields(
        matrix, box_size, box_offset, float(blend_distance),
        shape=str(shape),
        radius=_or(_float(prim, RADIUS, time), RADIUS_FALLBACK),
        blend_positive=_float3(prim, BLEND_POSITIVE, time),
        blend_negative=_float3(prim, BLEND_NEGATIVE, time),
        weight=_or(_float(prim, WEIGHT, time), WEIGHT_FALLBACK),
        falloff=_float(prim, FALLOFF, time),
        intensity=1.0 if intensity is None else intensity,
    )


def sphere_problem(fields: ProbeFields) -> str | None:
    """Why a sphere probe takes no part (radius ≤ 0 or not finite), or None."""
    if fields.sphere and not (math.isfinite(fields.radius) and fields.radius > 0):
        return f"{RADIUS} is {fields.radius:g}: a sphere probe's radius must be > 0"
    return None


def value_problems(prim: Usd.Prim, time: Usd.TimeCode) -> list[str]:
    """What the bake reads otherwise than authored (SPEC §9 RP019, for the bake report): an
    unknown shape (read as box), weight outside [0, 1] and falloff outside (0, 1] (clamped)."""
    problems = []
    shape = _get(prim, SHAPE, time)
    if str(shape) not in SHAPES:
        problems.append(f"{SHAPE} is {str(shape)!r}, neither box nor sphere: baked as box")
    weight = _float(prim, WEIGHT, time)
    if weight is not None and not 0 <= weight <= 1:
        problems.append(f"{WEIGHT} {weight:g} is outside [0, 1]: baked clamped")
    falloff = _float(prim, FALLOFF, time)
    if falloff is not None and not 0 < falloff <= 1:
        problems.append(f"{FALLOFF} {falloff:g} is outside (0, 1]: baked clamped")
    return problems
