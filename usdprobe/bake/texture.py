"""The texture output: a mesh's probe weights per texel of its UV layout (SPEC §5 texture mode).

Two halves. `read_uv_primvar` (and `read_corners`) are the USD edge: they read the UV set
of a mesh into numpy. Everything else is numpy only: `triangle_uvs` maps each fan
triangle's corners to UVs, `weigh_texels` rasterises them (:mod:`usdprobe.core.rasterise`),
interpolates the world position of every covered texel centre from the triangle's world
points, weighs those positions with the rule's ``weigh`` and the probes the caller selected
for the prim (exactly as in vertex mode), and pads (:mod:`usdprobe.core.padding`).
`bake_texture` chains them for one prim; :mod:`usdprobe.sink.texture_file` writes the result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..core.padding import pad
from ..core.rasterise import IndexedUVs, rasterise
from ..core.rules import Rule, Weigher
from ..core.topology import fan_triangulate
from ..core.volumes import ProbeVolume
from ..errors import UnreadablePrimError, UsageError

DEFAULT_UV = "st"
DEFAULT_PADDING = 4  # SPEC §5: --padding default

# Texels weighed per rule call: bounds the temporaries of the rule's numpy expressions.
_WEIGH_CHUNK = 1 << 20

_UV_TYPES = {Sdf.ValueTypeNames.TexCoord2fArray, Sdf.ValueTypeNames.TexCoord2dArray,
             Sdf.ValueTypeNames.TexCoord2hArray, Sdf.ValueTypeNames.Float2Array,
             Sdf.ValueTypeNames.Double2Array, Sdf.ValueTypeNames.Half2Array}
_UV_INTERPOLATIONS = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying, UsdGeom.Tokens.faceVarying)


def channel_names(probes: int) -> tuple[str, ...]:
    """The EXR channel names for ``probes`` slots: ``w0 … w{k-1}`` then ``sky`` (SPEC §5)."""
    return (*(f"w{i}" for i in range(probes)), "sky")


def check_uv_name(name: str) -> str:
    """The primvar name of the UV set (``st`` or ``primvars:st`` → ``st``); UsageError if invalid."""
    base = name.removeprefix("primvars:")
    if not base or not Sdf.Path.IsValidNamespacedIdentifier(base):
        raise UsageError(f"--uv {name!r} is not a primvar name (expected e.g. 'st' or 'uv:map1')")
    return base


@dataclass(frozen=True, slots=True)
class UVPrimvar:
    """A mesh's UV set as numbers: ``values`` (n, 2) float64 with the primvar's indices applied,
    its ``interpolation`` (vertex, varying or faceVarying) and the mesh's face-vertex count."""

    name: str
    values: np.ndarray
    interpolation: str
    corner_count: int


def read_uv_primvar(prim: Usd.Prim, time: Usd.TimeCode, name: str = DEFAULT_UV) -> UVPrimvar:
    """The UV primvar ``name`` of a mesh at ``time``; ValueError (the skip reason) if unusable.

    Accepts texCoord2f/2d/2h and float2/double2/half2 arrays with vertex, varying (per
    point on a mesh) or faceVarying interpolation, indexed or not.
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
    values = np.asarray(raw, dtype=np.float64).reshape(-1, 2)
    indices = primvar.GetIndices(time) if primvar.IsIndexed() else None
    if indices is not None and len(indices):
        idx = np.asarray(indices, dtype=np.int64)
        bad = (idx < 0) | (idx >= len(values))
        if bad.any():
            raise UnreadablePrimError(f"primvar '{name}' indices hold {int(idx[bad][0])}, outside its "
                             f"{len(values)} values (0..{len(values) - 1})")
        values = values[idx]
    face_vertices = UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get(time)
    return UVPrimvar(name, values, str(interpolation),
                     0 if face_vertices is None else len(face_vertices))


def read_corners(prim: Usd.Prim, time: Usd.TimeCode, point_count: int) -> np.ndarray:
    """Fan-triangle corners (m, 3) of a mesh as indices into faceVertexIndices.

    The same triangulation as :func:`usdprobe.source.meshes.read_local_mesh` (both call
    :func:`usdprobe.core.topology.fan_triangulate` on the same arrays), for callers that have
    only the point triangles.
    """
    mesh = UsdGeom.Mesh(prim)
    counts = mesh.GetFaceVertexCountsAttr().Get(time)
    indices = mesh.GetFaceVertexIndicesAttr().Get(time)
    holes = mesh.GetHoleIndicesAttr().Get(time)
    return fan_triangulate(counts if counts is not None else [],  # TopologyError: unreadable
                           indices if indices is not None else [], point_count,
                           holes if holes is not None else [])


def triangle_uvs(uv: UVPrimvar, corners: np.ndarray | None, triangles: np.ndarray,
                 point_count: int) -> np.ndarray:
    """UVs (m, 3, 2) of each fan triangle's corners (`indexed_triangle_uvs`, gathered)."""
    return indexed_triangle_uvs(uv, corners, triangles, point_count)[:]


def indexed_triangle_uvs(uv: UVPrimvar, corners: np.ndarray | None, triangles: np.ndarray,
                         point_count: int) -> IndexedUVs:
    """The UVs of each fan triangle's corners, as values and indices (the rasteriser gathers
    them a chunk at a time).

    vertex and varying UVs are looked up by point index (``triangles``), faceVarying ones by
    corner index (``corners``, positions in faceVertexIndices). ValueError when the primvar
    does not have one value per point (or per face-vertex).
    """
    face_varying = uv.interpolation == UsdGeom.Tokens.faceVarying
    expected = uv.corner_count if face_varying else point_count
    if len(uv.values) != expected:
        what = "face-vertices" if face_varying else "points"
        raise UnreadablePrimError(f"primvar '{uv.name}' has {len(uv.values)} values ({uv.interpolation}) "
                         f"but the mesh has {expected} {what}")
    lookup = np.asarray(corners if face_varying else triangles).reshape(-1, 3)
    # One 16-byte (u, v) pair per element: a single take, far faster than row indexing.
    pairs = np.ascontiguousarray(uv.values, dtype=np.float64).view(np.complex128).reshape(-1)
    return IndexedUVs(pairs, lookup)


@dataclass(frozen=True, slots=True)
class TextureResult:
    """One prim's weights texture: ``channels`` (N, N, k+1) float32, row 0 the top, named
    ``names`` (``w0 … w{k-1}, sky``), and what the rasterisation found."""

    uv: str
    size: int
    channels: np.ndarray
    names: tuple[str, ...]
    texels: int  # covered by a UV triangle: weighed
    padded: int  # filled from a neighbour by padding
    overlapping: int  # covered by more than one UV triangle (the later won)
    outside: int  # triangles ignored: a UV outside [0, 1]
    degenerate: int  # triangles ignored: zero UV area

    @property
    def report(self) -> dict:
        """The prim's texture entry for the ``--json`` report."""
        return {"uv": self.uv, "size": self.size, "texels": self.texels,
                "paddedTexels": self.padded, "overlappingTexels": self.overlapping,
                "uvOutsideTriangles": self.outside, "degenerateUvTriangles": self.degenerate}


def texel_points(uv_triangles: np.ndarray | IndexedUVs, world_points: np.ndarray, triangles: np.ndarray,
                 size: int):
    """(raster, world positions (t, 3) of the covered texel centres in row-major order)."""
    raster = rasterise(uv_triangles, size)
    owner = raster.triangle.reshape(-1)
    flat = np.flatnonzero(owner >= 0)
    tri = owner[flat]
    weights = raster.barycentric.reshape(-1, 3)[flat]
    triangles = np.asarray(triangles).reshape(-1, 3)
    world = np.asarray(world_points, dtype=np.float64)
    # Per coordinate and corner, 1-D gathers from contiguous columns; the points come out
    # as a (t, 3) view of (3, t) columns, the layout the rules compute in.
    columns = [np.ascontiguousarray(world[:, j]) for j in range(3)]
    out = np.empty((3, len(flat)))
    for k in range(3):
        # intp: numpy converts int32 (USD's) indices on every take, slower than the gather.
        corner = triangles[:, k].take(tri).astype(np.intp, copy=False)
        wk = np.ascontiguousarray(weights[:, k])
        for j in range(3):
            term = columns[j].take(corner)
            if k == 0:
                np.multiply(wk, term, out=out[j])
            else:
                term *= wk
                out[j] += term
    return raster, out.T


def weigh_texels(uv_triangles: np.ndarray | IndexedUVs, world_points: np.ndarray, triangles: np.ndarray,
                 volumes: Sequence[ProbeVolume], weigh: Weigher, size: int,
                 padding: int = DEFAULT_PADDING, uv_name: str = DEFAULT_UV) -> TextureResult:
    """Weights per texel of one prim (numpy only).

    ``uv_triangles`` (m, 3, 2) are the UVs of the fan triangles ``triangles`` (m, 3) over
    ``world_points`` (n, 3); ``volumes`` the probes selected for the prim, in slot order;
    ``weigh`` the rule's weigher. Texels beyond the padding read weights 0 and sky 1.
    """
    raster, points = texel_points(uv_triangles, world_points, triangles, size)
    k = len(volumes)
    covered_values = np.empty((len(points), k + 1), dtype=np.float32)
    for first in range(0, len(points), _WEIGH_CHUNK):
        chunk = points[first:first + _WEIGH_CHUNK]
        w, sky = weigh(chunk, volumes)
        covered_values[first:first + len(chunk), :k] = w
        covered_values[first:first + len(chunk), k] = sky
    values = np.zeros((size, size, k + 1), dtype=np.float32)
    values[raster.covered] = covered_values
    channels, reached = pad(values, raster.covered, padding, [0.0] * k + [1.0])
    return TextureResult(uv_name, size, channels, channel_names(k), raster.texels,
                         int(np.count_nonzero(reached)) - raster.texels, raster.overlapping,
                         raster.outside, raster.degenerate)


def bake_texture(prim: Usd.Prim, time: Usd.TimeCode, world_points: np.ndarray,
                 corners: np.ndarray | Callable[[], np.ndarray] | None, triangles: np.ndarray,
                 volumes: Sequence[ProbeVolume], rule: Rule, size: int,
                 padding: int = DEFAULT_PADDING, uv_name: str = DEFAULT_UV) -> TextureResult:
    """The weights texture of one mesh: its UV set ``uv_name`` read, rasterised and weighed.

    ``world_points`` (n, 3) and ``triangles`` (m, 3) are the mesh's world points and fan
    triangles (as :func:`usdprobe.source.meshes.read_surface` gives them); ``corners`` the same
    triangles as face-vertex indices, or a function that makes them (``None``: read with
    `read_corners`), used only when the UVs are faceVarying, the only case that needs them; ``volumes``
    the probes ``rule.select`` chose for the prim, in slot order. Raises ValueError with the
    skip reason when the prim has no usable UV set or no texel centre falls in its UVs.
    """
    uv = read_uv_primvar(prim, time, uv_name)
    if uv.interpolation != UsdGeom.Tokens.faceVarying:
        corners = None  # vertex and varying UVs are looked up by point: no corners made
    elif callable(corners):  # made only now that faceVarying UVs need them
        corners = corners()
    elif corners is None:
        corners = read_corners(prim, time, len(world_points))
    uv_triangles = indexed_triangle_uvs(uv, corners, triangles, len(world_points))
    result = weigh_texels(uv_triangles, world_points, triangles, volumes, rule.weigh, size,
                          padding, uv.name)
    if result.texels == 0:
        raise UnreadablePrimError(
            f"no texel centre of the {size}×{size} texture falls inside a UV triangle of "
            f"'{uv.name}' ({len(uv_triangles)} triangles: {result.outside} with UVs outside "
            f"[0, 1], {result.degenerate} of zero UV area); a larger --texture-size may help")
    return result
