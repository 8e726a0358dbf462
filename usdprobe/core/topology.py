"""Polygon topology to triangles: fan triangulation from each face's first corner (SPEC §4)."""

from __future__ import annotations

import numpy as np

from ..errors import UnreadablePrimError


class TopologyError(UnreadablePrimError):
    """The face arrays do not describe a mesh over the given points."""


def fan_triangulate(face_vertex_counts, face_vertex_indices, point_count: int,
                    hole_indices=(), checked: bool = False) -> np.ndarray:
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
    indices = np.asarray(face_vertex_indices, dtype=np.int64).reshape(-1)
    if not checked:
        check_topology(counts, indices, point_count)
    tris_per_face = np.maximum(counts - 2, 0)
    holes = np.asarray(hole_indices, dtype=np.int64).reshape(-1)
    holes = holes[(holes >= 0) & (holes < len(counts))]
    if len(counts) and not len(holes) and counts[0] >= 3 and (counts == counts[0]).all():
        # Every face has c corners (all quads, all triangles): the same fans by broadcasting.
        c = int(counts[0])
        i = np.arange(1, c - 1)
        fan = np.stack([np.zeros_like(i), i, i + 1], axis=1).reshape(-1)  # (c − 2) · 3
        # Flat repeat + tile: long inner loops (a (F, 1, 1) + (c − 2, 3) broadcast is 3× slower).
        flat = np.repeat(np.arange(0, len(counts) * c, c, dtype=np.int64), len(fan))
        flat += np.tile(fan, len(counts))
        return flat.reshape(-1, 3)
    tris_per_face[holes] = 0
    starts = np.cumsum(counts) - counts
    total = int(tris_per_face.sum())
    face_of_tri = np.repeat(np.arange(len(counts)), tris_per_face)
    first_of_face = np.cumsum(tris_per_face) - tris_per_face
    i = np.arange(total) - first_of_face[face_of_tri] + 1
    s = starts[face_of_tri]
    return np.stack([s, s + i, s + i + 1], axis=1)


def check_topology(face_vertex_counts, face_vertex_indices, point_count: int) -> None:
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
