"""An independent reference of SPEC §3–§4 ``urp`` for the tests, written from the SPEC's text
without any usdprobe code: probe boxes from USD's own matrices, the probe weight, the
ranking (with exact triangle clipping for the area key) and the shader's two-probe blend.

Slow and plain on purpose (a loop over probes and candidates; numpy only over points and
triangles), so that a bug in the package's kernels cannot hide in the expected values.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

EARLIEST = Usd.TimeCode.EarliestTime()


@dataclass(frozen=True)
class Box:
    path: str
    lo: np.ndarray
    hi: np.ndarray
    importance: int
    blend: float

    @property
    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))

    @property
    def diagonal_squared(self) -> float:
        return float(np.sum((self.hi - self.lo) ** 2))


def probe_boxes(stage: Usd.Stage, time=EARLIEST) -> list[Box]:
    """SPEC §3, ``--rotation ignore``: centre t + s ⊙ boxOffset, size s ⊙ boxSize."""
    boxes = []
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        if "ReflectionProbeAPI" not in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue

        def get(name, fallback, prim=prim):
            attr = prim.GetAttribute(name)
            value = attr.Get(time) if attr else None
            return fallback if value is None else value

        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
        s = np.linalg.norm(m[:3, :3], axis=1)
        size = s * np.array(get("reflectionProbe:boxSize", (10, 10, 10)), float)
        centre = m[3, :3] + s * np.array(get("reflectionProbe:boxOffset", (0, 0, 0)), float)
        if np.any(size <= 0):
            continue
        boxes.append(Box(str(prim.GetPath()), centre - size / 2, centre + size / 2,
                         int(get("reflectionProbe:importance", 1)),
                         float(get("reflectionProbe:blendDistance", 1.0))))
    return boxes


def alpha(points: np.ndarray, box: Box) -> np.ndarray:
    """SPEC §4 probe weight a, per point (blend 0: 1 inside and on faces/edges, 0 at corners)."""
    d_lo = points - box.lo
    d_hi = box.hi - points
    d = np.minimum(d_lo, d_hi)  # per axis, negative outside
    inside = np.all(d >= 0, axis=1)
    if box.blend > 0:
        return np.where(inside, np.clip(d.min(axis=1) / box.blend, 0, 1), 0.0)
    on_face = d == 0
    corner = on_face.sum(axis=1) == 3
    return np.where(inside & ~corner, 1.0, 0.0)


def _clip(polygon: list[np.ndarray], axis: int, value: float, keep_below: bool) -> list[np.ndarray]:
    """Sutherland–Hodgman against one plane, one polygon."""
    out = []
    for i, cur in enumerate(polygon):
        prev = polygon[i - 1]
        cur_in = cur[axis] <= value if keep_below else cur[axis] >= value
        prev_in = prev[axis] <= value if keep_below else prev[axis] >= value
        if cur_in != prev_in:
            t = (value - prev[axis]) / (cur[axis] - prev[axis])
            out.append(prev + t * (cur - prev))
        if cur_in:
            out.append(cur)
    return out


def _polygon_area(polygon: list[np.ndarray]) -> float:
    if len(polygon) < 3:
        return 0.0
    total = np.zeros(3)
    for i in range(1, len(polygon) - 1):
        total += np.cross(polygon[i] - polygon[0], polygon[i + 1] - polygon[0])
    return float(np.linalg.norm(total)) / 2


def area_inside(corners: np.ndarray, box: Box) -> float:
    """Area of the triangles (m, 3, 3) inside the box: each clipped by the six planes."""
    # Triangles wholly inside or wholly outside need no clipping (a plain shortcut).
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    whole = np.all((lo >= box.lo) & (hi <= box.hi), axis=1)
    apart = np.any((hi < box.lo) | (lo > box.hi), axis=1)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    total = float(np.linalg.norm(np.cross(e1, e2), axis=1)[whole].sum()) / 2
    for tri in corners[~whole & ~apart]:
        polygon = list(tri)
        for axis in range(3):
            polygon = _clip(polygon, axis, box.hi[axis], True)
            polygon = _clip(polygon, axis, box.lo[axis], False)
        total += _polygon_area(polygon)
    return total


def _tie(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(abs(a), abs(b))


def urp(points: np.ndarray, corners: np.ndarray,
        boxes: list[Box]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(bound probe paths, weights (n, k), sky (n,)) of one prim under SPEC §4 ``urp``."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    candidates = [b for b in boxes if np.all(b.lo <= hi) and np.all(b.hi >= lo)]
    areas = {b.path: area_inside(corners, b) for b in candidates}

    def compare(a: Box, b: Box) -> int:
        if a.importance != b.importance:
            return -1 if a.importance > b.importance else 1
        if not _tie(a.volume, b.volume):
            return -1 if a.volume < b.volume else 1
        if not _tie(areas[a.path], areas[b.path]):
            return -1 if areas[a.path] > areas[b.path] else 1
        return -1 if a.path < b.path else 1

    chosen = sorted(candidates, key=functools.cmp_to_key(compare))[:2]
    n = len(points)
    if not chosen:
        return [], np.zeros((n, 0)), np.ones(n)
    if len(chosen) == 1:
        a0 = alpha(points, chosen[0])
        return [chosen[0].path], np.where(a0 > 0.01, a0, 0.0)[:, None], np.where(a0 < 0.99, 1 - a0, 0.0)
    p0, p1 = chosen
    a0, a1 = alpha(points, p0), alpha(points, p1)
    dv = p0.diagonal_squared - p1.diagonal_squared
    dom0 = p0.importance > p1.importance or (p0.importance == p1.importance and dv < -1e-4)
    dom1 = p1.importance > p0.importance or (p0.importance == p1.importance and dv > 1e-4)
    w0 = np.minimum(a0, 1 - a1) if dom1 else a0
    w1 = np.minimum(a1, 1 - a0) if dom0 else a1
    total = w0 + w1
    scale = np.maximum(total, 1.0)
    w = np.column_stack([w0 / scale, w1 / scale])
    w[w <= 0.01] = 0.0
    return [p0.path, p1.path], w, np.where(total < 0.99, 1 - total, 0.0)


def mesh_world(prim: Usd.Prim, time=EARLIEST) -> tuple[np.ndarray, np.ndarray]:
    """World points (n, 3) and fan triangles' corners (m, 3, 3) of a static mesh, holes out."""
    mesh = UsdGeom.Mesh(prim)
    m = np.array(mesh.ComputeLocalToWorldTransform(time))
    local = np.array(mesh.GetPointsAttr().Get(time), float)
    world = local @ m[:3, :3] + m[3, :3]
    counts = list(mesh.GetFaceVertexCountsAttr().Get(time) or [])
    indices = list(mesh.GetFaceVertexIndicesAttr().Get(time) or [])
    holes = set(mesh.GetHoleIndicesAttr().Get(time) or [])
    tris, start = [], 0
    for face, count in enumerate(counts):
        if face not in holes:
            for i in range(1, count - 1):
                tris.append((indices[start], indices[start + i], indices[start + i + 1]))
        start += count
    tri = np.array(tris, dtype=np.int64).reshape(-1, 3)
    return world, world[tri]
