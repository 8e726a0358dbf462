"""The UV reader: a mesh's UV set and fan-triangle corners as numpy, for texture mode
(SPEC §5). Nothing here weighs; `usdprobe.core.texels` rasterises and weighs texels."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..core.arrays import FloatingArray
from ..errors import UnreadablePrimError, UsageError

DEFAULT_UV = "st"


def check_uv_name(name: str) -> str:
    """The primvar name of the UV set (``st`` or ``primvars:st`` → ``st``); UsageError if invalid."""
    base = name.removeprefix("primvars:")
    if not base or not Sdf.Path.IsValidNamespacedIdentifier(base):
        raise UsageError(f"--uv {name!r} is not a primvar name (expected e.g. 'st' or 'uv:map1')")
    return base


_UV_TYPES = {Sdf.ValueTypeNames.TexCoord2fArray, Sdf.ValueTypeNames.TexCoord2dArray,
             Sdf.ValueTypeNames.TexCoord2hArray, Sdf.ValueTypeNames.Float2Array,
             Sdf.ValueTypeNames.Double2Array, Sdf.ValueTypeNames.Half2Array}
_UV_INTERPOLATIONS = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying, UsdGeom.Tokens.faceVarying)


@dataclass(frozen=True, slots=True)
class UVPrimvar:
    """A mesh's UV set as numbers: ``values`` (n, 2) with the primvar's indices applied
    (float64 for double UVs, else float32: exact for half and float ones),
    its ``interpolation`` (vertex, varying or faceVarying) and the mesh's face-vertex count."""

    name: str
    values: FloatingArray
    interpolation: str
    corner_count: int


def read_uv_primvar(prim: Usd.Prim, time: Usd.TimeCode, name: str = DEFAULT_UV,
                    corner_count: int | None = None) -> UVPrimvar:
    """The UV primvar ``name`` of a mesh at ``time``; ValueError (the skip reason) if unusable.

    Accepts texCoord2f/2d/2h and float2/double2/half2 arrays with vertex, varying (per
    point on a mesh) or faceVarying interpolation, indexed or not. ``corner_count``: the
    mesh's face-vertex count when the caller has read its faces (None: read here).
    """
    name = check_uv_name(name)
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not primvar or not primvar.HasValue():
        raise UnreadablePrimError(f"no primvar '{name}' (texCoord2f) for the texture bake")
    type_name = primvar.GetTypeName()
    if type_name not in _UV_TYPES:
        raise UnreadablePrimError(f"primvar '{name}' is {type_name}; the texture bake needs texCoord2f[] "
                         "(or texCoord2d[], float2[], double2[])")
    interpolation = primvar.GetInterpolation()
    if interpolation not in _UV_INTERPOLATIONS:
        raise UnreadablePrimError(f"primvar '{name}' has interpolation {interpolation}; the texture bake "
                         "needs vertex, varying or faceVarying")
    if primvar.GetElementSize() != 1:
        raise UnreadablePrimError(f"primvar '{name}' has elementSize {primvar.GetElementSize()}; "
                         "the texture bake needs 1 (one UV per point or corner)")
    raw = primvar.Get(time)
    if raw is None:
        raise UnreadablePrimError(f"no primvar '{name}' (texCoord2f) for the texture bake: "
                         "it has no value at the bake time")
    stored = np.asarray(raw)  # float32 UVs stay float32: every use converts them exactly
    kept: type[np.floating[Any]] = np.float64 if stored.dtype == np.float64 else np.float32
    values = stored.astype(kept, copy=False).reshape(-1, 2)
    indices = primvar.GetIndices(time) if primvar.IsIndexed() else None
    if indices is not None and len(indices):
        idx = np.asarray(indices, dtype=np.int64)
        bad = (idx < 0) | (idx >= len(values))
        if bad.any():
            raise UnreadablePrimError(f"primvar '{name}' indices hold {int(idx[bad][0])}, outside its "
                             f"{len(values)} values (0..{len(values) - 1})")
        values = values[idx]
    if corner_count is None:
        face_vertices = UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get(time)
        corner_count = 0 if face_vertices is None else len(face_vertices)
    return UVPrimvar(name, values, str(interpolation), corner_count)
