"""Mesh reading: a mesh's checked arrays (points, faces, holes) and its world surface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..core.area import fan_columns
from ..core.arrays import FloatArray, FloatingArray, IndexArray, Int32Array, IntArray
from ..core.surface import Surface, transform_points
from ..core.topology import UniformFans, check_topology, fan_triangulate
from ..errors import UnreadablePrimError
from .skinning import SkinTarget

_GF_IDENTITY = Gf.Matrix4d(1)


class EmptyPoints(UnreadablePrimError):
    """A mesh with no points at a time (caches often start empty): nothing to read then."""


@dataclass(frozen=True, slots=True)
class MeshArrays:
    """A mesh's arrays at one time, checked: local points (n, 3) float32 and its faces."""

    points: FloatingArray
    counts: Int32Array
    indices: Int32Array
    holes: Int32Array

    def corners(self) -> IntArray:
        """Fan triangles (m, 3) as face-vertex (corner) indices, holes removed."""
        # The reader checked the topology (`read_mesh_arrays`): not again per triangulation.
        return fan_triangulate(self.counts, self.indices, len(self.points), self.holes, checked=True)

    def triangles(self) -> IndexArray:
        """Fan triangles (m, 3) as point indices, holes removed."""
        c = self._uniform_corners()
        if c:  # face f's fans (0, i, i + 1) copied from its row: no corner array, no gather
            faces = self.indices.reshape(-1, c)
            out = np.empty((len(faces), c - 2, 3), dtype=self.indices.dtype)
            for i in range(c - 2):
                out[:, i, 0] = faces[:, 0]
                out[:, i, 1] = faces[:, i + 1]
                out[:, i, 2] = faces[:, i + 2]
            return out.reshape(-1, 3)
        corners = self.corners()
        return self.indices[corners] if len(corners) else np.zeros((0, 3), np.int64)

    def fans(self) -> IndexArray | UniformFans:
        """`triangles`, as rows made on demand when the faces are uniform (texture mode)."""
        c = self._uniform_corners()
        return UniformFans(len(self.counts), c, self.indices) if c else self.triangles()

    def corner_fans(self) -> IntArray | UniformFans:
        """`corners`, as rows made on demand when the faces are uniform (texture mode)."""
        c = self._uniform_corners()
        return UniformFans(len(self.counts), c) if c else self.corners()

    def _uniform_corners(self) -> int:
        """c when every face has the same c corners, 3 ≤ c ≤ `_UNIFORM_CORNERS_MAX` (all quads,
        all triangles), and none is a hole; else 0 (the general path)."""
        counts = self.counts
        c = int(counts[0]) if len(counts) else 0
        if not 3 <= c <= _UNIFORM_CORNERS_MAX or len(self.holes) or not (counts == c).all():
            return 0
        return c

    def face_columns(self, points: FloatingArray) -> FloatArray | None:
        """The faces' corner columns (3, c, F) of ``points`` when every face has the same few
        corners (all quads, all triangles) and none is a hole, else None: each face corner
        gathered once (`Surface.polygons`; their fans are `Surface.corner_columns`)."""
        c = self._uniform_corners()
        if not c:
            return None
        # (c, F) intp: numpy converts int32 (USD's) indices on every take, 5× slower.
        corners = np.ascontiguousarray(self.indices.reshape(-1, c).T, dtype=np.intp)
        columns = np.empty((3, *corners.shape))
        for axis in range(3):
            values = np.ascontiguousarray(points[:, axis], dtype=np.float64)
            # "clip" writes straight into ``out`` ("raise" buffers it); the reader checked
            # every index against the point count.
            values.take(corners, out=columns[axis], mode="clip")
        return columns

    def fan_columns(self, points: FloatingArray) -> FloatArray | None:
        """`Surface.corner_columns` of ``points`` straight from uniform faces (None: they are
        not): face f's fan triangles (0, i, i + 1) in `triangles`' order."""
        faces = self.face_columns(points)
        return None if faces is None else fan_columns(faces)


# Faces of more corners take the general path (a Python step per fan triangle of a face).
_UNIFORM_CORNERS_MAX = 8


def read_mesh_arrays(prim: Usd.Prim, time: Usd.TimeCode, finite: bool = True) -> MeshArrays:
    """A mesh's points and faces at ``time``; UnreadablePrimError says what is wrong with them.

    ``finite=False`` leaves the finiteness of the points to the caller (`read_mesh_surface`
    takes it from the world bounds it computes anyway); a topology error is still reported
    after a non-finite point, as with the check."""
    # The attributes by name: a schema object per call costs as much as the read.
    local = point_array(prim.GetAttribute("points").Get(time))
    if len(local) == 0:
        raise EmptyPoints("points is empty")
    if finite:
        check_finite(local)

    def ints(name: str) -> Int32Array:  # a view of USD's int32 arrays, no copy
        value = prim.GetAttribute(name).Get(time)
        return np.asarray(value if value is not None else np.zeros(0, np.int32)).reshape(-1)

    arrays = MeshArrays(local, ints("faceVertexCounts"), ints("faceVertexIndices"),
                        ints("holeIndices"))
    try:
        check_topology(arrays.counts, arrays.indices, len(local))  # TopologyError: unreadable
    except UnreadablePrimError:
        check_finite(local)  # the points' problem first, as without ``finite``
        raise
    return arrays


# What a mesh's points may be authored as (SPEC §5/§7): arrays of 3-vectors. point3f[],
# vector3f[], normal3f[] and color3f[] values are all float3[]; half3[] is read as float32.
_POINT_ARRAYS = (Vt.Vec3fArray, Vt.Vec3dArray, Vt.Vec3hArray)


def point_array(value: object) -> FloatingArray:
    """The (n, 3) points of a ``points`` value (a read-only view of the float32 or float64
    values), or UnreadablePrimError naming what it is instead: USD returns whatever was
    authored, so ``int points = 7`` or a flat ``double[]`` would otherwise be reshaped into
    points that are not there."""
    if value is None:
        raise UnreadablePrimError("points has no value at the bake time")
    kind = type(value)
    if kind not in _POINT_ARRAYS:
        name = str(Sdf.GetValueTypeNameForValue(value)) or kind.__name__
        what = f"{len(value)} elements" if hasattr(value, "__len__") and not isinstance(value, str) \
            else _short(value)
        raise UnreadablePrimError(f"points is {name} ({what}); a mesh's points must be an "
                                  "array of 3-vectors: point3f[] (or float3[], double3[])")
    if kind is Vt.Vec3hArray:
        return np.asarray(value, dtype=np.float32)
    return np.asarray(value)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def point_count(prim: Usd.Prim, time: Usd.TimeCode) -> int | None:
    """How many points a point-based prim has at ``time`` (0 when none are authored), None
    when ``points`` is not an array of 3-vectors (the bake cannot read the prim)."""
    attr = prim.GetAttribute("points")
    value = attr.Get(time) if attr else None
    if value is None:
        return 0
    return len(value) if type(value) in _POINT_ARRAYS else None


def check_finite(local: FloatingArray) -> None:
    """UnreadablePrimError naming the first point with a NaN or infinite coordinate."""
    if not np.isfinite(local.sum(dtype=np.float64)):  # one pass (float64: 3e38 + 3e38 is finite)
        bad = int(np.flatnonzero(~np.isfinite(local).all(axis=1))[0])
        raise UnreadablePrimError(f"points[{bad}] is not finite ({local[bad].tolist()})")


def read_local_mesh(prim: Usd.Prim, time: Usd.TimeCode) -> tuple[FloatArray, IndexArray]:
    """A mesh's local points (n, 3) float64 and fan triangles (m, 3); UnreadablePrimError
    says what is wrong."""
    arrays = read_mesh_arrays(prim, time)
    return np.asarray(arrays.points, dtype=np.float64), arrays.triangles()


def read_mesh_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                      skin: SkinTarget | None = None,
                      path: str | None = None) -> tuple[Surface, MeshArrays, FloatArray | None]:
    """A mesh's surface (see `read_surface`), its own arrays (for UVs and corners) and its
    local-to-world matrix (None when skinned: the skeleton places the points)."""
    arrays = read_mesh_arrays(prim, time, finite=False)
    path = path or str(prim.GetPath())
    if skin is not None:
        check_finite(arrays.points)
        world = skin.world_points(np.asarray(arrays.points, dtype=np.float64), time, xform_cache)
        return Surface(path, world, make_triangles=arrays.triangles,
                       make_faces=arrays.face_columns), arrays, None
    gf = xform_cache.GetLocalToWorldTransform(prim)
    matrix = np.array(gf)
    # Gf compares in C++, ~20× faster than numpy on a 4×4.
    world = transform_points(arrays.points, None if gf == _GF_IDENTITY else matrix)
    surface = Surface(path, world, make_triangles=arrays.triangles, make_faces=arrays.face_columns)
    # The bounds are NaN or infinite when a point is (min/max propagate NaN), or when a
    # finite point overflowed the transform (the matrix itself is finite: the cache checks).
    if not (np.isfinite(surface.lo).all() and np.isfinite(surface.hi).all()):
        check_finite(arrays.points)
        raise UnreadablePrimError("its world points are not finite: its transform takes finite "
                                  "points beyond the float range")
    return surface, arrays, matrix


def read_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                 skin: SkinTarget | None = None) -> Surface:
    """World-space points (skinned when ``skin`` is given) of a mesh, its fan triangles made
    on first use; UnreadablePrimError says what is wrong."""
    return read_mesh_surface(prim, time, xform_cache, skin)[0]


def is_left_handed(prim: Usd.Prim) -> bool:
    """Whether the mesh's faces wind clockwise (``orientation = leftHanded``)."""
    left_handed: bool = UsdGeom.Mesh(prim).GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    return left_handed


def read_point_normals(prim: Usd.Prim, time: Usd.TimeCode, point_count: int) -> FloatArray | None:
    """The mesh's authored normals (n, 3) float64 in its local space when they are one per
    point (vertex or varying), else None."""
    mesh = UsdGeom.Mesh(prim)
    authored = mesh.GetNormalsAttr().Get(time)
    if authored is None or len(authored) != point_count or \
            mesh.GetNormalsInterpolation() not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        return None
    return np.asarray(authored, dtype=np.float64).reshape(-1, 3)
