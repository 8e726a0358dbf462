"""Mesh reading: a mesh's checked arrays (points, faces, holes) and its world surface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..core.surface import Surface, transform_points
from ..core.topology import check_topology, fan_triangulate
from ..errors import UnreadablePrimError
from .skinning import SkinTarget


class EmptyPoints(UnreadablePrimError):
    """A mesh with no points at a time (caches often start empty): nothing to read then."""


@dataclass(frozen=True, slots=True)
class MeshArrays:
    """A mesh's arrays at one time, checked: local points (n, 3) float32 and its faces."""

    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    holes: np.ndarray

    def corners(self) -> np.ndarray:
        """Fan triangles (m, 3) as face-vertex (corner) indices, holes removed."""
        return fan_triangulate(self.counts, self.indices, len(self.points), self.holes)

    def triangles(self) -> np.ndarray:
        """Fan triangles (m, 3) as point indices, holes removed."""
        corners = self.corners()
        return self.indices[corners] if len(corners) else np.zeros((0, 3), np.int64)


def read_mesh_arrays(prim: Usd.Prim, time: Usd.TimeCode) -> MeshArrays:
    """A mesh's points and faces at ``time``; UnreadablePrimError says what is wrong with them."""
    mesh = UsdGeom.Mesh(prim)
    points = mesh.GetPointsAttr().Get(time)
    if points is None:
        raise UnreadablePrimError("points has no value at the bake time")
    local = np.asarray(points).reshape(-1, 3)  # a read-only view of the float32 values
    if len(local) == 0:
        raise EmptyPoints("points is empty")
    if not np.isfinite(local.sum(dtype=np.float64)):  # one pass (float64: 3e38 + 3e38 is finite)
        bad = int(np.flatnonzero(~np.isfinite(local).all(axis=1))[0])
        raise UnreadablePrimError(f"points[{bad}] is not finite ({local[bad].tolist()})")

    def ints(value) -> np.ndarray:  # a view of USD's int32 arrays, no copy
        return np.asarray(value if value is not None else np.zeros(0, np.int32)).reshape(-1)

    arrays = MeshArrays(local, ints(mesh.GetFaceVertexCountsAttr().Get(time)),
                        ints(mesh.GetFaceVertexIndicesAttr().Get(time)),
                        ints(mesh.GetHoleIndicesAttr().Get(time)))
    check_topology(arrays.counts, arrays.indices, len(local))  # TopologyError: unreadable
    return arrays


def read_local_mesh(prim: Usd.Prim, time: Usd.TimeCode) -> tuple[np.ndarray, np.ndarray]:
    """A mesh's local points (n, 3) float64 and fan triangles (m, 3); UnreadablePrimError
    says what is wrong."""
    arrays = read_mesh_arrays(prim, time)
    return np.asarray(arrays.points, dtype=np.float64), arrays.triangles()


def read_mesh_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                      skin: SkinTarget | None = None) -> tuple[Surface, MeshArrays]:
    """A mesh's surface (see `read_surface`) and its own arrays (for UVs and corners)."""
    arrays = read_mesh_arrays(prim, time)
    if skin is not None:
        world = skin.world_points(np.asarray(arrays.points, dtype=np.float64), time)
    else:
        world = transform_points(arrays.points, xform_cache.GetLocalToWorldTransform(prim))
    return Surface(str(prim.GetPath()), world, make_triangles=arrays.triangles), arrays


def read_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                 skin: SkinTarget | None = None) -> Surface:
    """World-space points (skinned when ``skin`` is given) of a mesh, its fan triangles made
    on first use; UnreadablePrimError says what is wrong."""
    return read_mesh_surface(prim, time, xform_cache, skin)[0]
