"""The texture output: a mesh's probe weights per texel of its UV layout (SPEC §5 texture mode).

Two halves. `read_uv_primvar` (and `read_corners`) are the USD edge: they read the UV set
of a mesh into numpy. Everything else is numpy only: `indexed_triangle_uvs` maps each fan
triangle's corners to UVs, :mod:`usdprobe.core.rasterise` covers the texels with them,
`weigh_texels` interpolates the world position of every covered texel centre from the
triangle's world points and weighs those positions with the rule's ``weigh`` and the probes
the caller selected for the prim (exactly as in vertex mode), and :mod:`usdprobe.core.padding`
pads. `bake_texture` chains them for one prim; :mod:`usdprobe.sink.texture_file` writes the
result.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..core.padding import fill_in_place
from ..core.rasterise import IndexedUVs, Raster, barycentrics, rasterise
from ..core.rules import Rule, Weigher
from ..core.topology import UniformFans, fan_triangulate
from ..core.volumes import ProbeVolume
from ..errors import UnreadablePrimError
from .options import DEFAULT_PADDING, DEFAULT_UV, check_uv_name

# Texels (whole rows of them) positioned and weighed per rule call: bounds the per-texel
# temporaries (positions, barycentrics, the rule's expressions) to a few MB.
_WEIGH_CHUNK = 1 << 14

_UV_TYPES = {Sdf.ValueTypeNames.TexCoord2fArray, Sdf.ValueTypeNames.TexCoord2dArray,
             Sdf.ValueTypeNames.TexCoord2hArray, Sdf.ValueTypeNames.Float2Array,
             Sdf.ValueTypeNames.Double2Array, Sdf.ValueTypeNames.Half2Array}
_UV_INTERPOLATIONS = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying, UsdGeom.Tokens.faceVarying)


def channel_names(probes: int) -> tuple[str, ...]:
    """The EXR channel names for ``probes`` slots: ``w0 … w{k-1}`` then ``sky`` (SPEC §5)."""
    return (*(f"w{i}" for i in range(probes)), "sky")


@dataclass(frozen=True, slots=True)
class UVPrimvar:
    """A mesh's UV set as numbers: ``values`` (n, 2) with the primvar's indices applied
    (float64 for double UVs, else float32: exact for half and float ones),
    its ``interpolation`` (vertex, varying or faceVarying) and the mesh's face-vertex count."""

    name: str
    values: np.ndarray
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
    values = stored.astype(np.float64 if stored.dtype == np.float64 else np.float32,
                           copy=False).reshape(-1, 2)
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


def indexed_triangle_uvs(uv: UVPrimvar, corners: np.ndarray | UniformFans | None,
                         triangles: np.ndarray | UniformFans,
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
    lookup = corners if face_varying else triangles
    if not isinstance(lookup, UniformFans):
        lookup = np.asarray(lookup).reshape(-1, 3)
    # One (u, v) pair per element: a single take, far faster than row indexing. float32 UVs
    # stay float32 (half the memory; they convert exactly when a chunk is gathered).
    dtype, pair = (np.float32, np.complex64) if uv.values.dtype == np.float32 else \
        (np.float64, np.complex128)
    pairs = np.ascontiguousarray(uv.values, dtype=dtype).view(pair).reshape(-1)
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
    raster = rasterise(uv_triangles, size, barycentric=False)
    covered = np.flatnonzero(raster.triangle.reshape(-1) >= 0)
    return raster, _TexelPositions(uv_triangles, raster, world_points, triangles)(covered)


class _TexelPositions:
    """World positions of texel centres, interpolated from their triangle's corners; called a
    chunk of texels at a time, with the barycentrics remade for the chunk
    (`rasterise.barycentrics`), so that no per-texel array beside the raster's triangle
    index (positions, barycentrics: 48 bytes a texel) exists whole."""

    def __init__(self, uv_triangles: np.ndarray | IndexedUVs, raster: Raster,
                 world_points: np.ndarray, triangles: np.ndarray | UniformFans):
        self.uv, self.size = uv_triangles, raster.size
        self.owner = raster.triangle.reshape(-1)
        self.triangles = triangles if isinstance(triangles, UniformFans) else \
            np.asarray(triangles).reshape(-1, 3)
        world = np.asarray(world_points)
        # 1-D gathers from contiguous columns: views when the points are (3, n) columns, the
        # layout the rules compute in, kept as stored (float32 points convert per chunk).
        self.columns = [np.ascontiguousarray(world[:, j]) for j in range(3)]

    def __call__(self, texels: np.ndarray) -> np.ndarray:
        """(len(texels), 3) positions of the flat texel indices ``texels`` (all covered)."""
        tri = self.owner[texels]
        weights = barycentrics(self.uv, self.size, tri, texels)
        rows = self.triangles[tri]
        out = np.empty((3, len(texels)))
        for k in range(3):
            # intp: numpy converts int32 (USD's) indices on every take, slower than the gather.
            corner = np.ascontiguousarray(rows[:, k], dtype=np.intp)
            wk = np.ascontiguousarray(weights[:, k])
            for j in range(3):
                term = self.columns[j].take(corner).astype(np.float64, copy=False)
                if k == 0:
                    np.multiply(wk, term, out=out[j])
                else:
                    term *= wk
                    out[j] += term
        return out.T


def weigh_texels(uv_triangles: np.ndarray | IndexedUVs, raster: Raster, world_points: np.ndarray,
                 triangles: np.ndarray | UniformFans, volumes: Sequence[ProbeVolume],
                 weigh: Weigher) -> np.ndarray:
    """(N, N, k + 1) float32 weights and sky of the covered texels of ``raster`` (numpy only),
    zero elsewhere.

    ``raster`` covers the texture with ``uv_triangles`` (m, 3, 2), the UVs of the fan
    triangles ``triangles`` (m, 3) over ``world_points`` (n, 3); ``volumes`` are the k probes
    selected for the prim, in slot order; ``weigh`` the rule's weigher.
    """
    positions = _TexelPositions(uv_triangles, raster, world_points, triangles)
    k, n = len(volumes), raster.size
    values = np.zeros((n, n, k + 1), dtype=np.float32)
    flat = values.reshape(-1, k + 1)
    # Rows at a time from positions to weights to the texture: per-texel temporaries (the
    # covered texels' indices too) stay small.
    rows = max(1, _WEIGH_CHUNK // n)
    for row in range(0, n, rows):
        chunk = np.flatnonzero(raster.triangle[row:row + rows].reshape(-1) >= 0) + row * n
        if len(chunk):
            w, sky = weigh(positions(chunk), volumes)
            flat[chunk, :k] = w
            flat[chunk, k] = sky
    return values


def bake_texture(prim: Usd.Prim, time: Usd.TimeCode, world_points: np.ndarray,
                 corners: np.ndarray | UniformFans | Callable[[], np.ndarray | UniformFans] | None,
                 triangles: np.ndarray | UniformFans,
                 volumes: Sequence[ProbeVolume], rule: Rule, size: int,
                 padding: int = DEFAULT_PADDING, uv_name: str = DEFAULT_UV,
                 corner_count: int | None = None) -> TextureResult:
    """The weights texture of one mesh: its UV set ``uv_name`` read, rasterised and weighed.

    ``world_points`` (n, 3) and ``triangles`` (m, 3) are the mesh's world points and fan
    triangles (as :func:`usdprobe.source.meshes.read_surface` gives them, or as rows made on
    demand, `MeshArrays.fans`); ``corners`` the same
    triangles as face-vertex indices, or a function that makes them (``None``: read with
    `read_corners`), used only when the UVs are faceVarying, the only case that needs them; ``volumes``
    the probes ``rule.select`` chose for the prim, in slot order; ``corner_count`` its
    face-vertex count, when known (`read_uv_primvar`). Texels beyond the padding
    read weights 0 and sky 1. Raises UnreadablePrimError with the skip reason when the prim
    has no usable UV set or no texel centre falls in its UVs.
    """
    uv = read_uv_primvar(prim, time, uv_name, corner_count)
    if uv.interpolation != UsdGeom.Tokens.faceVarying:
        corners = None  # vertex and varying UVs are looked up by point: no corners made
    elif callable(corners):  # made only now that faceVarying UVs need them
        corners = corners()
    elif corners is None:
        corners = read_corners(prim, time, len(world_points))
    name = uv.name
    uv_triangles = indexed_triangle_uvs(uv, corners, triangles, len(world_points))
    del uv, corners  # the UVs live on in ``uv_triangles`` alone (as stored: float32 mostly)
    # The raster keeps only each texel's triangle; the weighing remakes the barycentrics a
    # chunk at a time, and the raster goes before the padding: a million-texel mesh holds
    # 8 bytes a texel of it, not 32.
    raster = rasterise(uv_triangles, size, barycentric=False)
    values = weigh_texels(uv_triangles, raster, world_points, triangles, volumes, rule.weigh)
    k = len(volumes)
    covered = raster.covered
    result = TextureResult(name, size, values, channel_names(k), raster.texels, 0,
                           raster.overlapping, raster.outside, raster.degenerate)
    del raster, uv_triangles
    if result.texels == 0:
        raise UnreadablePrimError(
            f"no texel centre of the {size}×{size} texture falls inside a UV triangle of "
            f"'{name}' ({len(triangles)} triangles: {result.outside} with UVs outside "
            f"[0, 1], {result.degenerate} of zero UV area); a larger --texture-size may help")
    reached = fill_in_place(values, covered, padding, [0.0] * k + [1.0])  # ``values`` is the result's
    return dataclasses.replace(result, padded=int(np.count_nonzero(reached)) - result.texels)
