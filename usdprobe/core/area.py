"""Surface area of a triangle soup inside a probe box: exact, by clipping (SPEC §4 key 3).

Triangles are taken into the box frame and clipped against its six planes with a batched
Sutherland–Hodgman pass: every polygon is a row of a fixed (k, 9, 3) array (a triangle
clipped by six planes has at most 9 corners), so the work is numpy over all straddling
triangles at once. Triangles wholly inside or outside are settled without clipping.
"""

from __future__ import annotations

import numpy as np

from .volumes import ProbeVolume

_MAX_CORNERS = 9


def triangle_areas(triangles: np.ndarray) -> np.ndarray:
    """Areas (m,) of triangles (m, 3, 3), in float64 (float32 squares overflow past ~1e19)."""
    triangles = np.asarray(triangles, dtype=np.float64)
    e1 = triangles[:, 1] - triangles[:, 0]
    e2 = triangles[:, 2] - triangles[:, 0]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def _polygon_areas(corners: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Areas of planar convex polygons stored as padded rows (k, V, 3) with counts (k,)."""
    v0 = corners[:, :1]
    fan = np.cross(corners[:, 1:-1] - v0, corners[:, 2:] - v0)  # (k, V-2, 3)
    used = np.arange(1, corners.shape[1] - 1)[None, :] < (counts[:, None] - 1)
    return 0.5 * np.linalg.norm((fan * used[..., None]).sum(axis=1), axis=1)


def _clip_plane(corners: np.ndarray, counts: np.ndarray, axis: int, bound: float,
                keep_below: bool) -> tuple[np.ndarray, np.ndarray]:
    """Clip padded polygons to the half space x[axis] ≤ bound (or ≥ bound)."""
    k, width, _ = corners.shape
    idx = np.arange(width)[None, :]
    valid = idx < counts[:, None]
    nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
    cur = corners
    nex = np.take_along_axis(corners, nxt[..., None], axis=1)
    s_cur = cur[..., axis] - bound
    s_nex = nex[..., axis] - bound
    if not keep_below:
        s_cur, s_nex = -s_cur, -s_nex
    in_cur = s_cur <= 0
    in_nex = s_nex <= 0
    crossing = valid & (in_cur != in_nex)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crossing, s_cur / (s_cur - s_nex), 0.0)
    hit = cur + t[..., None] * (nex - cur)
    emit = np.stack([cur, hit], axis=2).reshape(k, 2 * width, 3)
    mask = np.stack([valid & in_cur, crossing], axis=2).reshape(k, 2 * width)
    order = np.argsort(~mask, axis=1, kind="stable")[:, :_MAX_CORNERS]
    out = np.take_along_axis(emit, order[..., None], axis=1)
    return out, np.minimum(mask.sum(axis=1), _MAX_CORNERS)


def area_inside_box(triangles: np.ndarray, volume: ProbeVolume) -> float:
    """Total area of the world triangles (m, 3, 3) that lies inside the probe's box.

    Degenerate policy: zero-area and NaN triangles contribute 0; an empty soup gives 0.
    """
    tris = np.asarray(triangles, dtype=np.float64)
    if tris.size == 0:
        return 0.0
    local = volume.to_frame(tris.reshape(-1, 3)).reshape(-1, 3, 3)
    lo, hi = volume.lo, volume.hi
    if not volume.aligned:
        # A rotated frame puts points that lie on a face at ±1e-16 of it: snap them onto the
        # face, so that the closed box holds them as it does for aligned boxes.
        eps = 1e-9 * float(np.max(hi - lo))
        local = np.where(np.abs(local - hi) <= eps, hi, local)
        local = np.where(np.abs(local - lo) <= eps, lo, local)
    tmin, tmax = local.min(axis=1), local.max(axis=1)
    finite = np.isfinite(local).all(axis=(1, 2))
    outside = ~finite | np.any(tmax < lo, axis=1) | np.any(tmin > hi, axis=1)
    inside = finite & np.all(tmin >= lo, axis=1) & np.all(tmax <= hi, axis=1)
    total = float(triangle_areas(local[inside]).sum())
    straddle = local[~outside & ~inside]
    if len(straddle) == 0:
        return total
    corners = np.zeros((len(straddle), _MAX_CORNERS, 3))
    corners[:, :3] = straddle
    counts = np.full(len(straddle), 3)
    for axis in range(3):
        corners, counts = _clip_plane(corners, counts, axis, hi[axis], keep_below=True)
        corners, counts = _clip_plane(corners, counts, axis, lo[axis], keep_below=False)
    return total + float(_polygon_areas(corners, counts)[counts >= 3].sum())


def area_weighted_mean(values: np.ndarray, points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Σ over triangles of area × (mean of its three corners' values) ÷ total area (SPEC §5).

    ``values`` (n, k) per point, ``triangles`` (m, 3) into ``points`` (n, 3). Policy: with
    no area at all (no faces, or all degenerate) the plain mean of the points is used; with
    no points the result is zeros.
    """
    values = np.asarray(values, dtype=np.float64).reshape(len(points), -1)
    if len(points) == 0:
        return np.zeros(values.shape[1])
    areas = triangle_areas(points[triangles]) if len(triangles) else np.zeros(0)
    total = areas.sum()
    if not total > 0:
        return values.mean(axis=0)
    corner_mean = values[triangles].mean(axis=1)  # (m, k)
    return areas @ corner_mean / total
