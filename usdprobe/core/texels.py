"""Texture mode's numbers (SPEC §5), no USD: each fan triangle's corners mapped to UVs,
the texels they cover (`usdprobe.core.rasterise`), the world position of every covered texel
centre interpolated from its triangle and weighed with the rule's weigher, then padded
(`usdprobe.core.padding`). `texture_weights` chains them for one prim; the UVs come from
`usdprobe.source.uv` and `usdprobe.sink.texture_file` writes the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from ..errors import UnreadablePrimError
from .arrays import Array, ComplexArray, Float32Array, FloatArray, FloatingArray, IndexArray, IntArray
from .padding import fill_counted
from .rasterise import IndexedUVs, Raster, RowBands, barycentrics, rasterise
from .topology import UniformFans

# Texels (whole rows of them) positioned and weighed per rule call: bounds the per-texel
# temporaries (positions, barycentrics, the rule's expressions) to a few MB.
_WEIGH_CHUNK = 1 << 14
DEFAULT_PADDING = 4
FACE_VARYING = "faceVarying"
# Share of a prim's covered texels that more than one UV triangle covers above which a
# texture bake warns and validation reports RP020. A clean unwrap scores exactly 0 (the
# rasteriser's fill rule gives every centre of a closed island to one triangle), so any
# overlap is real; 1 % lets through a few stacked texels (a tiny fold, a mirrored trim
# sliver) whose error no one sees, and flags any layout that stacks whole faces (two of a
# box's six faces on one square: 20 %; mirrored halves or box-mapped props: 100 %).
OVERLAP_WARNING_SHARE = 0.01

# World points of texel centres (t, 3) -> (weights (t, k), sky (t,)) of the prim's probes.
TexelWeigher = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


class UVSet(Protocol):
    """A mesh's UV set as numbers (`usdprobe.source.uv.UVPrimvar`)."""

    @property
    def name(self) -> str: ...

    @property
    def values(self) -> FloatingArray: ...  # (n, 2), indices applied

    @property
    def interpolation(self) -> str: ...

    @property
    def corner_count(self) -> int: ...


def channel_names(probes: int) -> tuple[str, ...]:
    """The EXR channel names for ``probes`` slots: ``w0 … w{k-1}`` then ``sky`` (SPEC §5)."""
    return (*(f"w{i}" for i in range(probes)), "sky")


def triangle_uvs(uv: UVSet, corners: IndexArray | None, triangles: IndexArray,
                 point_count: int) -> FloatArray:
    """UVs (m, 3, 2) of each fan triangle's corners (`indexed_triangle_uvs`, gathered)."""
    return indexed_triangle_uvs(uv, corners, triangles, point_count)[:]


def indexed_triangle_uvs(uv: UVSet, corners: IndexArray | UniformFans | None,
                         triangles: IndexArray | UniformFans,
                         point_count: int) -> IndexedUVs:
    """The UVs of each fan triangle's corners, as values and indices (the rasteriser gathers
    them a chunk at a time).

    vertex and varying UVs are looked up by point index (``triangles``), faceVarying ones by
    corner index (``corners``, positions in faceVertexIndices). UnreadablePrimError when the primvar
    does not have one value per point (or per face-vertex).
    """
    face_varying = uv.interpolation == FACE_VARYING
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
    # (cast: numpy's stubs type a view as either complex dtype as a bare ``generic``)
    pairs = cast(ComplexArray, np.ascontiguousarray(uv.values, dtype=dtype).view(pair).reshape(-1))
    return IndexedUVs(pairs, lookup)


@dataclass(frozen=True, slots=True)
class TextureResult:
    """One prim's weights texture: ``channels`` (N, N, k+1) float32, row 0 the top, named
    ``names`` (``w0 … w{k-1}, sky``), and what the rasterisation found."""

    uv: str
    size: int
    channels: Float32Array
    names: tuple[str, ...]
    texels: int  # covered by a UV triangle: weighed
    padded: int  # filled from a neighbour by padding
    overlapping: int  # covered by more than one UV triangle (the later won)
    outside: int  # triangles ignored: a UV outside [0, 1]
    degenerate: int  # triangles ignored: zero UV area

    @property
    def overlap_share(self) -> float:
        """The share of the covered texels that more than one UV triangle covers (0 … 1)."""
        return self.overlapping / self.texels if self.texels else 0.0

    @property
    def overlaps(self) -> bool:
        """Whether the overlap is above `OVERLAP_WARNING_SHARE` (the bake warns, RP020)."""
        return self.overlap_share > OVERLAP_WARNING_SHARE

    @property
    def report(self) -> dict[str, str | int | float]:
        """The prim's texture entry for the ``--json`` report."""
        return {"uv": self.uv, "size": self.size, "texels": self.texels,
                "paddedTexels": self.padded, "overlappingTexels": self.overlapping,
                "overlappingShare": round(self.overlap_share, 6),
                "uvOutsideTriangles": self.outside, "degenerateUvTriangles": self.degenerate}


@dataclass(frozen=True, slots=True)
class UVOverlap:
    """How a UV set covers an N × N texture: texels covered, and how many of them more than
    one UV triangle covers (what `texture_weights` would count, without weighing)."""

    uv: str
    size: int
    texels: int
    overlapping: int

    @property
    def share(self) -> float:
        return self.overlapping / self.texels if self.texels else 0.0

    @property
    def overlaps(self) -> bool:
        return self.share > OVERLAP_WARNING_SHARE


def uv_overlap(uv: UVSet, corners: IndexArray | UniformFans | Callable[[], IndexArray | UniformFans],
               triangles: IndexArray | UniformFans, point_count: int, size: int) -> UVOverlap:
    """The overlap of a mesh's UV set at texture size ``size`` (the rasterisation of
    `texture_weights`, nothing weighed); arguments as there. UnreadablePrimError when the UV
    set does not fit the mesh."""
    lookup = (corners() if callable(corners) else corners) if uv.interpolation == FACE_VARYING \
        else None
    raster = rasterise(indexed_triangle_uvs(uv, lookup, triangles, point_count), size,
                       barycentric=False)
    return UVOverlap(uv.name, size, raster.texels, raster.overlapping)


def texel_points(uv_triangles: Array | IndexedUVs, world_points: FloatingArray, triangles: IndexArray,
                 size: int) -> tuple[Raster, FloatArray]:
    """(raster, world positions (t, 3) of the covered texel centres in row-major order)."""
    raster = rasterise(uv_triangles, size, barycentric=False)
    covered = np.flatnonzero(raster.triangle.reshape(-1) >= 0)
    positions = _TexelPositions(uv_triangles, size, world_points, triangles)
    return raster, positions(covered, raster.triangle.reshape(-1)[covered])


class _TexelPositions:
    """World positions of texel centres, interpolated from their triangle's corners; called a
    chunk of texels at a time, with the barycentrics remade for the chunk
    (`rasterise.barycentrics`), so that no per-texel array beside the texels' triangle
    indices (positions, barycentrics: 48 bytes a texel) exists whole."""

    def __init__(self, uv_triangles: Array | IndexedUVs, size: int,
                 world_points: FloatingArray, triangles: IndexArray | UniformFans) -> None:
        self.uv, self.size = uv_triangles, size
        self.triangles = triangles if isinstance(triangles, UniformFans) else \
            np.asarray(triangles).reshape(-1, 3)
        world = np.asarray(world_points)
        # 1-D gathers from contiguous columns: views when the points are (3, n) columns, the
        # layout the rules compute in, kept as stored (float32 points convert per chunk).
        self.columns = [np.ascontiguousarray(world[:, j]) for j in range(3)]

    def __call__(self, texels: IntArray, tri: IntArray) -> FloatArray:
        """(len(texels), 3) positions of the flat texel indices ``texels``, covered by the
        triangles ``tri``."""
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


def weigh_texels(uv_triangles: Array | IndexedUVs, raster: Raster, world_points: FloatingArray,
                 triangles: IndexArray | UniformFans, probes: int,
                 weigh: TexelWeigher) -> Float32Array:
    """(N, N, k + 1) float32 weights and sky of the covered texels of ``raster`` (numpy only),
    zero elsewhere.

    ``raster`` covers the texture with ``uv_triangles`` (m, 3, 2), the UVs of the fan
    triangles ``triangles`` (m, 3) over ``world_points`` (n, 3); ``weigh`` weighs positions
    with the ``probes`` (k) selected for the prim, in slot order.
    """
    positions = _TexelPositions(uv_triangles, raster.size, world_points, triangles)
    values = np.zeros((raster.size, raster.size, probes + 1), dtype=np.float32)
    _weigh_rows(values, raster.triangle, 0, positions, weigh)
    return values


def _weigh_rows(values: Float32Array, owner: IntArray, r0: int, positions: _TexelPositions,
                weigh: TexelWeigher) -> None:
    """Weigh the covered texels of rows ``r0`` … of ``values`` (N, N, k + 1), whose covering
    triangles ``owner`` (rows, N) holds (−1: uncovered), a few rows at a time: per-texel
    temporaries (the covered texels' indices too) stay small."""
    n, k = values.shape[1], values.shape[2] - 1
    flat = values.reshape(-1, k + 1)
    owners = owner.reshape(-1)
    rows = max(1, _WEIGH_CHUNK // n)
    for row in range(0, len(owner), rows):
        local = np.flatnonzero(owners[row * n:(row + rows) * n] >= 0) + row * n
        if len(local):
            texels = local + r0 * n
            w, sky = weigh(positions(texels, owners[local]))
            flat[texels, :k] = w
            flat[texels, k] = sky


def texture_weights(uv: UVSet, corners: IndexArray | UniformFans | Callable[[], IndexArray | UniformFans],
                    world_points: FloatingArray, triangles: IndexArray | UniformFans,
                    weigh: TexelWeigher, probes: int, size: int,
                    padding: int = DEFAULT_PADDING) -> TextureResult:
    """The weights texture of one mesh from its UV set: rasterised, weighed and padded.

    ``world_points`` (n, 3) and ``triangles`` (m, 3) are the mesh's world points and fan
    triangles (or rows made on demand, `usdprobe.core.topology.UniformFans`); ``corners`` the
    same triangles as face-vertex indices, or a function that makes them, used only when the
    UVs are faceVarying, the only case that needs them; ``weigh`` weighs texel positions with
    the ``probes`` the rule selected for the prim. Texels beyond the padding read weights 0
    and sky 1. UnreadablePrimError says why when no texel centre falls in the UVs.
    """
    if uv.interpolation != FACE_VARYING:
        lookup = None  # vertex and varying UVs are looked up by point: no corners made
    else:
        lookup = corners() if callable(corners) else corners
    name = uv.name
    uv_triangles = indexed_triangle_uvs(uv, lookup, triangles, len(world_points))
    del uv, lookup  # the UVs live on in ``uv_triangles`` alone (as stored: float32 mostly)
    # A band of rows at a time (`RowBands`): rasterised, then its texels positioned and
    # weighed; only the result and a flag a texel (covered) exist whole, so a texture bake
    # holds N² · ((k + 1) · 4 + 1) bytes and a band's temporaries (about 40 MB), whatever N.
    bands = RowBands.of(uv_triangles, size)
    values = np.zeros((size, size, probes + 1), dtype=np.float32)
    covered = np.zeros((size, size), dtype=bool)
    positions = _TexelPositions(uv_triangles, size, world_points, triangles)
    overlapping = outside = degenerate = 0
    for band in range(len(bands)):
        cover = bands.cover(uv_triangles, band)
        overlapping += cover.overlapping
        outside += cover.outside
        degenerate += cover.degenerate
        np.greater_equal(cover.owner, 0, out=covered[cover.first_row:cover.first_row + len(cover.owner)])
        _weigh_rows(values, cover.owner, cover.first_row, positions, weigh)
        del cover
    del positions, uv_triangles
    texels = int(np.count_nonzero(covered))
    if texels == 0:
        raise UnreadablePrimError(
            f"no texel centre of the {size}×{size} texture falls inside a UV triangle of "
            f"'{name}' ({len(triangles)} triangles: {outside} with UVs outside "
            f"[0, 1], {degenerate} of zero UV area); a larger --texture-size may help")
    reached = fill_counted(values, covered, padding, [0.0] * probes + [1.0])
    return TextureResult(name, size, values, channel_names(probes), texels, reached - texels,
                         overlapping, outside, degenerate)
