"""Reading schema values as validation sees them: typed (a wrong type is a finding, not a
coercion), with the schema's fallbacks, and small formatting helpers for messages.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..source.meshes import point_count
from ..tokens import FALLBACKS, PROBE_API

if TYPE_CHECKING:  # facts reads values through these helpers too
    from .facts import Issue, StageFacts

_AXIS_TOLERANCE = 1e-6  # |cos| between axes (or off-diagonal terms) above this: rotated/sheared


def schema_property_specs(api: str) -> dict:
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(api)
    if definition is None:
        return {}
    return {n: definition.GetSchemaPropertySpec(n) for n in definition.GetPropertyNames()}


def authored_type_problem(prop: Usd.Property, expected) -> str | None:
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


def typed_value(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    """The value of a probe attribute (authored or fallback); None if authored with a wrong type
    (RP009 reports that)."""
    attr = prim.GetAttribute(name)
    expected = schema_property_specs(PROBE_API).get(name)
    if attr and expected is not None and authored_type_problem(attr, expected):
        return None
    value = attr.Get(time) if attr else None
    return FALLBACKS.get(name) if value is None else value


def vector_value(value) -> np.ndarray | None:
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return array if array.shape == (3,) else None


def format_values(values) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in values) + ")"


def world_scale(facts: StageFacts, prim: Usd.Prim) -> np.ndarray | None:
    """The world scale of each local axis; None when the transform is unusable (RP008)."""
    if not prim.IsA(UsdGeom.Xformable):
        return np.ones(3)
    matrix = facts.matrix(prim)
    return None if matrix is None else np.linalg.norm(matrix[:3, :3], axis=1)


def self_and_ancestors(prim: Usd.Prim) -> list[Usd.Prim]:
    chain = []
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdGeom.Xformable):
            chain.append(prim)
        prim = prim.GetParent()
    return chain


def element_count(prim: Usd.Prim, time: Usd.TimeCode) -> int | None:
    """Points of a point-based prim, instances of a PointInstancer, else None."""
    if prim.IsA(UsdGeom.PointInstancer):
        ids = UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get(time)
        return len(ids) if ids is not None else 0
    if prim.IsA(UsdGeom.PointBased):  # None when points is not an array of 3-vectors
        return point_count(prim, time)
    return None


def property_types(prim: Usd.Prim, api: str) -> Iterator[Issue]:
    for name, expected in schema_property_specs(api).items():
        prop = prim.GetProperty(name)
        if not prop:
            continue
        problem = authored_type_problem(prop, expected)
        if problem:
            yield f"{prim.GetPath()}.{name}", f"{name} {problem}"
