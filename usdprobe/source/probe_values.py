"""Reads a probe's SPEC §9 values (shape, radius, per-face blends, weight, falloff) and its
intensity into one `ProbeValues` record, with the schema's fallbacks (`usdprobe.tokens.FALLBACKS`);
`probes.read_probes` calls `read_probe_values` once per probe and time."""

from __future__ import annotations

import math
from collections.abc import Container
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Usd

from ..core.arrays import Array, FloatArray
from ..core.probe_fields import SHAPES, ProbeFields
from ..errors import UnreadablePrimError
from ..tokens import BLEND_NEGATIVE, BLEND_POSITIVE, FALLBACKS, FALLOFF, INTENSITY, RADIUS, SHAPE, WEIGHT


@dataclass(frozen=True, slots=True)
class ProbeValues:
    """A probe's §9 values and intensity as read: None where a value has no fallback (the rule
    derives one); weight and falloff not yet clamped (`probe_fields` clamps them)."""

    shape: str
    radius: float
    blend_positive: FloatArray | None
    blend_negative: FloatArray | None
    weight: float
    falloff: float | None
    intensity: float


def _get(prim: Usd.Prim, name: str, time: Usd.TimeCode,
         authored: Container[str] | None) -> Any:  # a USD value as authored, or the fallback
    if authored is not None and name not in authored:  # no opinion: the schema's fallback
        return FALLBACKS[name]
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return FALLBACKS[name] if value is None else value


def _float(prim: Usd.Prim, name: str, time: Usd.TimeCode,
           authored: Container[str] | None) -> float | None:
    value = _get(prim, name, time, authored)
    if value is None or type(value) is float:
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        raise UnreadablePrimError(f"{name} is {value!r}; expected a number") from None


def _float3(prim: Usd.Prim, name: str, time: Usd.TimeCode,
            authored: Container[str] | None) -> FloatArray | None:
    value = _get(prim, name, time, authored)
    if value is None:
        return None
    try:
        return np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise UnreadablePrimError(f"{name} is {value!r}; expected 3 numbers") from None


def read_probe_values(prim: Usd.Prim, time: Usd.TimeCode,
                      authored: Container[str] | None = None) -> ProbeValues:
    """The probe's §9 values and its intensity; UnreadablePrimError names the first value
    that is not a number (the probe is then left out). ``authored``: the names with an
    opinion (`probes.authored_names`; the others are not read), None to read every one."""
    radius = _float(prim, RADIUS, time, authored)
    weight = _float(prim, WEIGHT, time, authored)
    intensity = _float(prim, INTENSITY, time, authored)
    return ProbeValues(str(_get(prim, SHAPE, time, authored)),
                       FALLBACKS[RADIUS] if radius is None else radius,  # type: ignore[arg-type]
                       _float3(prim, BLEND_POSITIVE, time, authored),
                       _float3(prim, BLEND_NEGATIVE, time, authored),
                       FALLBACKS[WEIGHT] if weight is None else weight,  # type: ignore[arg-type]
                       _float(prim, FALLOFF, time, authored),
                       FALLBACKS[INTENSITY] if intensity is None else intensity)  # type: ignore[arg-type]


def probe_fields(matrix: FloatArray, box_size: Array, box_offset: Array,
                 blend_distance: float, values: ProbeValues) -> ProbeFields:
    """The probe as the §9 rules read it: an unknown shape reads as ``box``, weight and
    falloff are clamped into range (RP019 reports them)."""
    return ProbeFields(matrix, box_size, box_offset, float(blend_distance), shape=values.shape,
                       radius=values.radius, blend_positive=values.blend_positive,
                       blend_negative=values.blend_negative, weight=values.weight,
                       falloff=values.falloff, intensity=values.intensity)


def sphere_problem(values: ProbeValues) -> str | None:
    """Why a sphere probe takes no part (radius ≤ 0 or not finite), or None."""
    if values.shape == "sphere" and not (math.isfinite(values.radius) and values.radius > 0):
        return f"{RADIUS} is {values.radius:g}: a sphere probe's radius must be > 0"
    return None


def value_problems(values: ProbeValues) -> list[str]:
    """What the bake reads otherwise than authored (SPEC §9 RP019, for the bake report): an
    unknown shape (read as box), weight outside [0, 1] and falloff outside (0, 1] (clamped)."""
    problems = []
    if values.shape not in SHAPES:
        problems.append(f"{SHAPE} is {values.shape!r}, neither box nor sphere: baked as box")
    if not 0 <= values.weight <= 1:
        problems.append(f"{WEIGHT} {values.weight:g} is outside [0, 1]: baked clamped")
    if values.falloff is not None and not 0 < values.falloff <= 1:
        problems.append(f"{FALLOFF} {values.falloff:g} is outside (0, 1]: baked clamped")
    return problems
