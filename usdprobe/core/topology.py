"""Polygon topology to triangles: fan triangulation from each face's first corner (SPEC §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import UnreadablePrimError
from .arrays import IndexArray, IntArray


class TopologyError(UnreadablePrimError):
    """The face arrays do not describe a mesh over the given points."""


def fan_triangulate(face_vertex_counts: ArrayLike, face_vertex_indices: ArrayLike, point_count: int,
                    hole_indices: ArrayLike = (), checked: bool = False) -> IntArray:
    """Corners (m, 3) of the fan triangles of every face, as indices into faceVertexIndices.

    Face f with c corners starting at corner s gives (s, s+i, s+i+1) for i in 1..c-2, so
    the first corner is shared, as URP's mesh import and the SPEC's area rule triangulate.
    Corner indices (not point indices) are returned so that faceVarying data can be looked
    up with the same triangles; point indices are ``face_vertex_indices[corners]``.
    Faces with fewer than 3 corners and faces listed in ``hole_indices`` give no triangles.
    Raises TopologyError when the arrays are inconsistent (``checked``: the caller has
    checked them with `check_topology` already).
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64).reshape(-1)
    if not checked:  # the corners follow from the counts alone: the indices are only checked
        check_topology(counts, np.asarray(face_vertex_indices).reshape(-1), point_count)
    tris_per_face = np.maximum(counts - 2, 0)
    holes = np.asarray(hole_indices, dtype=np.int64).reshape(-1)
    holes = holes[(holes >= 0) & (holes < len(counts))]
    if len(counts) and not len(holes) and counts[0] >= 3 and (counts == counts[0]).all():
        return _uniform_fans(len(counts), int(counts[0]))
    tris_per_face[holes] = 0
    starts = np.cumsum(counts) - counts
    total = int(tris_per_face.sum())
    face_of_tri = np.repeat(np.arange(len(counts)), tris_per_face)
    first_of_face = np.cumsum(tris_per_face) - tris_per_face
    i = np.arange(total) - first_of_face[face_of_tri] + 1
    s = starts[face_of_tri]
    return np.stack([s, s + i, s + i + 1], axis=1)


# Faces per block of `_uniform_fans`: its temporaries stay small (1 M quads made whole held
# two 48 MB int64 temporaries beside the result).
_FAN_BLOCK = 1 << 15


def _uniform_fans(faces: int, c: int) -> IntArray:
    """`fan_triangulate` of ``faces`` faces of ``c`` corners each, no holes: face f's fans are
    (f·c, f·c + i, f·c + i + 1), made block by block into the result."""
    i = np.arange(1, c - 1)
    fan = np.stack([np.zeros_like(i), i, i + 1], axis=1).reshape(-1)  # (c − 2) · 3
    out = np.empty(faces * len(fan), dtype=np.int64)
    # Flat repeat + tile: long inner loops (a (F, 1, 1) + (c − 2, 3) broadcast is 3× slower).
    tiled = np.tile(fan, min(faces, _FAN_BLOCK))
    for first in range(0, faces, _FAN_BLOCK):
        count = min(_FAN_BLOCK, faces - first)
        starts = np.arange(first * c, (first + count) * c, c, dtype=np.int64)
        np.add(np.repeat(starts, len(fan)), tiled[:count * len(fan)],
               out=out[first * len(fan):(first + count) * len(fan)])
    return out.reshape(-1, 3)


@dataclass(frozen=True, slots=True)
class UniformFans:
    """The fan triangles (m, 3) of ``face_count`` faces of ``corners`` corners each (no holes),
    made on demand a chunk at a time: ``fans[key]`` (a slice or an index array) gives the
    rows [key] of `fan_triangulate` (corner indices), or of those gathered through
    ``faces`` (faceVertexIndices: point indices) when given. Texture mode indexes triangles
    a chunk at a time, so the whole (m, 3) array (24 MB for 2 M triangles) need not exist."""

    face_count: int
    corners: int
    faces: IndexArray | None = None

    def __len__(self) -> int:
        return self.face_count * (self.corners - 2)

    def __getitem__(self, key: slice | IndexArray) -> IndexArray:
        if isinstance(key, slice):
            span = range(len(self))[key]
            triangle = np.arange(span.start, span.stop, span.step, dtype=np.int64)
        else:
            triangle = np.asarray(key, dtype=np.int64).reshape(-1)
        face, i = np.divmod(triangle, self.corners - 2)
        rows = np.empty((len(triangle), 3), dtype=np.int64)
        np.multiply(face, self.corners, out=rows[:, 0])  # face f's first corner, f · c
        np.add(rows[:, 0], i + 1, out=rows[:, 1])  # its fan i: (f·c, f·c + i + 1, f·c + i + 2)
        np.add(rows[:, 1], 1, out=rows[:, 2])
        return rows if self.faces is None else self.faces[rows]


def check_topology(face_vertex_counts: ArrayLike, face_vertex_indices: ArrayLike, point_count: int) -> None:
    """Raise TopologyError unless the face arrays describe faces over ``point_count`` points."""
    counts = np.asarray(face_vertex_counts).reshape(-1)
    indices = np.asarray(face_vertex_indices).reshape(-1)
    if len(counts) and counts.min() < 0:
        raise TopologyError("faceVertexCounts has negative entries")
    total = int(counts.sum(dtype=np.int64))
    if total != len(indices):
        raise TopologyError(
            f"faceVertexCounts sums to {total} but faceVertexIndices has {len(indices)} entries"
        )
    if len(indices):
        low, high = int(indices.min()), int(indices.max())
        if low < 0 or high >= point_count:
            bad = low if low < 0 else high
            raise TopologyError(f"faceVertexIndices holds {bad}, outside the {point_count} points "
                                f"(0..{point_count - 1})")
