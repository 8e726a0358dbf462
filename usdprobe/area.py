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
    """Areas (m,) of triangles (m, 3, 3)."""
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
