"""A renderable prim as plain arrays: world points, triangles and bounds, no USD."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from .area import fan_columns
from .arrays import FloatArray, FloatingArray, IndexArray

_IDENTITY = np.eye(4)
# Points per numpy pass over a big mesh (the transform here, every rule's weights through
# `weigh_by_blocks`, the preview's radiance): a
# block's temporaries (32k float64s: 256 KiB each) stay in cache, and a (3 × 3) · (3 × 32k)
# product is too small for BLAS to spin up its threads on. Every step is per point, so
# blocks give exactly the whole-array numbers.
BLOCK_POINTS = 1 << 15

P = TypeVar("P")  # what ``weigh`` weighs with: probe volumes, or an engine's mapped probes


def weigh_by_blocks(weigh: Callable[[FloatingArray, Sequence[P]], tuple[FloatArray, FloatArray]],
                    points: FloatingArray, probes: Sequence[P]) -> tuple[FloatArray, FloatArray]:
    """``weigh(points, probes)`` → (weights (n, k), sky (n,)), over a big array `BLOCK_POINTS`
    points at a time into whole results, for a ``weigh`` that takes each point on its own
    (every rule's): the blocks' temporaries stay in cache instead of being the size of the
    mesh, and the numbers are the whole array's."""
    n = len(points)
    if n <= BLOCK_POINTS:
        return weigh(points, probes)
    w, sky = np.empty((n, len(probes))), np.empty(n)
    for start in range(0, n, BLOCK_POINTS):
        block = slice(start, start + BLOCK_POINTS)
        w[block], sky[block] = weigh(points[block], probes)
    return w, sky


def transform_points(points: FloatingArray, matrix: FloatArray | None) -> FloatingArray:
    """Points (n, 3) by a 4×4 row-vector matrix (None: the identity), as (n, 3) with
    contiguous columns (float64, or the stored float32 values when the matrix is the identity).

    The kernels reduce over the three coordinates of millions of points; numpy does that
    several times faster when each coordinate is contiguous (a transposed (3, n) array)
    than on interleaved xyz rows.
    """
    points = np.asarray(points)
    m = None if matrix is None else np.asarray(matrix, dtype=np.float64)
    if m is None or not (m != _IDENTITY).any():  # most meshes sit in their parent's frame
        # Kept as stored, in contiguous columns: float32 converts to float64 exactly, and the
        # kernels compute against float64 probe bounds in float64 (`weights._minus` where a
        # float64 scalar meets them, which numpy 1 would compute in float32).
        return points.T.copy(order="C").T
    # Block by block: no float64 copy of all the stored points, no BLAS threads.
    world = np.empty((3, len(points)))
    rotation, translation = m[:3, :3].T, m[3, :3, None]
    for start in range(0, len(points), BLOCK_POINTS):
        block = world[:, start:start + BLOCK_POINTS]
        np.matmul(rotation, points[start:start + BLOCK_POINTS].T.astype(np.float64), out=block)
        block += translation  # while the block is in cache
    return world.T


@dataclass(frozen=True, slots=True)
class Surface:
    """The geometry the rules see for one prim at one time.

    ``points`` are world-space (n, 3) float64 (or float32 as stored, when the mesh has no
    transform: exact either way); ``triangles`` index them (m, 3), fan
    triangulated with holes removed, given directly or made on first use by
    ``make_triangles`` (only area ranking and area means need them); ``lo``/``hi`` are the
    world AABB of the points.
    """

    path: str
    points: FloatingArray
    _triangles: IndexArray | None = None
    make_triangles: Callable[[], IndexArray] | None = field(default=None, repr=False)
    # The faces' world corner columns (3, c, F) from the points, when every face has the same
    # c corners and none is a hole (None: they do not); `polygons` and the fans come from them.
    make_faces: Callable[[FloatingArray], FloatArray | None] | None = field(default=None, repr=False)
    lo: FloatingArray = field(init=False)
    hi: FloatingArray = field(init=False)
    _columns: FloatArray | None = field(default=None, init=False, repr=False)
    _faces: FloatArray | None = field(default=None, init=False, repr=False)
    _faces_made: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.points):
            lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        else:  # empty bounds: no box can meet them
            lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def triangles(self) -> IndexArray:
        if self._triangles is None:
            made = self.make_triangles() if self.make_triangles else np.zeros((0, 3), np.int64)
            object.__setattr__(self, "_triangles", made)
            return made
        return self._triangles

    def _uniform_faces(self) -> FloatArray | None:
        """``make_faces``' columns, made once (None when the faces give none)."""
        if not self._faces_made:
            faces = self.make_faces(self.points) if self.make_faces is not None else None
            object.__setattr__(self, "_faces", faces)
            object.__setattr__(self, "_faces_made", True)
        return self._faces

    @property
    def polygons(self) -> FloatArray:
        """World polygons as (3, c, F) float64 corner columns: the faces when they are uniform
        (``make_faces``), else the fan triangles (`corner_columns`, c = 3). Their fan
        triangles (0, i, i + 1) are the triangles, in order."""
        faces = self._uniform_faces()
        return faces if faces is not None else self.corner_columns

    @property
    def corner_columns(self) -> FloatArray:
        """World triangles as (3, 3, m) float64 [coordinate, corner] rows (what the area
        ranking computes in), gathered once by 1-D takes from the point columns, or laid out
        from the uniform faces' `polygons` (each face corner gathered once)."""
        columns = self._columns
        if columns is None:
            faces = self._uniform_faces()
            if faces is not None:
                columns = fan_columns(faces)
                object.__setattr__(self, "_columns", columns)
                return columns
        if columns is None:
            # (3 corners, m) as intp: numpy converts int32 (USD's) indices on every take, 5×
            # slower than the gather itself.
            order = np.ascontiguousarray(np.asarray(self.triangles).T, dtype=np.intp)
            columns = np.empty((3, *order.shape))
            for axis in range(3):
                columns[axis] = np.ascontiguousarray(self.points[:, axis]).take(order)
            object.__setattr__(self, "_columns", columns)
        return columns
