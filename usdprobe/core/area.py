"""Surface area of a triangle soup inside a probe box: exact, by clipping (SPEC §4 key 3).

Triangles are taken into the box frame and clipped against its six planes with a batched
Sutherland–Hodgman pass: every polygon is a row of a fixed (k, 9, 3) array (a triangle
clipped by six planes has at most 9 corners), so the work is numpy over all straddling
triangles at once. Triangles wholly inside or outside are settled without clipping.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import partial

import numpy as np

from .arrays import Array, BoolArray, FloatArray, FloatingArray, IndexArray, IntArray
from .volumes import ProbeVolume

_MAX_CORNERS = 9


def triangle_areas(triangles: Array) -> FloatArray:
    """Areas (m,) of triangles (m, 3, 3): ½ |(b − a) × (c − a)|.

    Written out per coordinate (about twice as fast as ``np.cross`` and ``np.linalg.norm``
    on (m, 3) rows) and summed in their order, ``(x² + y²) + z²``, so the values are those
    of ``0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)`` bit for bit (a test holds them
    equal).
    """
    t = np.asarray(triangles, dtype=np.float64)  # float32 squares overflow past ~1e19
    return column_areas(t.transpose(2, 1, 0))  # (axis, corner, m) views, no copy


def _polygon_areas(corners: FloatArray, counts: IntArray) -> FloatArray:
    """Areas of planar convex polygons stored as padded rows (k, V, 3) with counts (k,)."""
    # np.cross and np.linalg.norm written out, in their order of operations (bit for bit).
    v0 = corners[:, :1]
    u, v = corners[:, 1:-1] - v0, corners[:, 2:] - v0  # (k, V-2, 3)
    used = np.arange(1, corners.shape[1] - 1)[None, :] < (counts[:, None] - 1)
    x = (u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1]) * used
    y = (u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2]) * used
    z = (u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]) * used
    x, y, z = x.sum(axis=1), y.sum(axis=1), z.sum(axis=1)
    areas: FloatArray = 0.5 * np.sqrt((x * x + y * y) + z * z)
    return areas


def _clip_plane(corners: FloatArray, counts: IntArray, axis: int, bound: FloatArray,
                keep_below: bool) -> tuple[FloatArray, IntArray]:
    """Clip padded polygons (k, w, 3) to the half space x[axis] ≤ bound (or ≥ bound), one
    bound (k,) per polygon (rows may belong to different boxes); (k, w', 3) out.

    The corners kept are the polygon's own inside corners and the edge crossings, in edge
    order, at most `_MAX_CORNERS`; slots past a row's count hold finite filler.
    """
    k, width, _ = corners.shape
    if (counts == width).all():  # the usual case: every row full, the next corner a roll
        valid = None
        nex = np.roll(corners, -1, axis=1)
    else:
        idx = np.arange(width)[None, :]
        valid = idx < counts[:, None]
        nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
        nex = np.take_along_axis(corners, nxt[..., None], axis=1)
    s_cur = corners[..., axis] - bound[:, None]
    s_nex = nex[..., axis] - bound[:, None]
    if not keep_below:
        s_cur, s_nex = -s_cur, -s_nex
    in_cur = s_cur <= 0
    crossing = in_cur != (s_nex <= 0)
    kept_cur = in_cur
    if valid is not None:
        crossing &= valid
        kept_cur = in_cur & valid
    # Corner i emits itself (if inside) then its edge's crossing (if any): slots 2i, 2i + 1.
    mask = np.empty((k, 2 * width), dtype=bool)
    mask[:, 0::2] = kept_cur
    mask[:, 1::2] = crossing
    place = np.cumsum(mask, axis=1) - 1
    mask &= place < _MAX_CORNERS
    new_counts = np.count_nonzero(mask, axis=1)
    out = np.zeros((k, max(int(new_counts.max(initial=0)), 1), 3))
    rows, slots = np.nonzero(mask[:, 0::2])
    out[rows, place[:, 0::2][rows, slots]] = corners[rows, slots]
    rows, slots = np.nonzero(mask[:, 1::2])
    if len(rows):
        sc, sn = s_cur[rows, slots], s_nex[rows, slots]
        t = sc / (sc - sn)
        cur = corners[rows, slots]
        out[rows, place[:, 1::2][rows, slots]] = cur + t[:, None] * (nex[rows, slots] - cur)
    return out, new_counts


# Straddling (box, triangle) pairs clipped per numpy pass: bounds the (k, 18, 3) temporaries.
_CLIP_CHUNK = 1 << 14


def _clipped_areas(polygons: FloatArray, lo: FloatArray, hi: FloatArray,
                   planes: BoolArray) -> tuple[FloatArray, BoolArray]:
    """(areas (k,), kept (k,)) of triangles (k, 3, 3) clipped to their own boxes [lo, hi]
    (k, 3) each; ``kept``: the clipped polygon has three corners or more.

    ``planes`` (k, 6) says which of a row's box planes (x ≤ hi, x ≥ lo, y ≤ …, in clipping
    order) must be clipped against: a plane the prim's bounds lie well inside of leaves
    every polygon as it is, so its rows skip it.
    """
    areas = np.zeros(len(polygons))
    kept = np.zeros(len(polygons), dtype=bool)
    for first in range(0, len(polygons), _CLIP_CHUNK):
        rows = slice(first, first + _CLIP_CHUNK)
        corners = np.zeros((len(polygons[rows]), _MAX_CORNERS, 3))
        corners[:, :3] = polygons[rows]
        counts = np.full(len(corners), 3)
        bounds = (hi[rows], lo[rows])
        for plane in range(6):
            axis, below = plane // 2, plane % 2 == 0
            sel = np.flatnonzero(planes[rows, plane])
            if not len(sel):
                continue
            width = int(counts[sel].max(initial=1)) or 1
            clipped, clipped_counts = _clip_plane(corners[sel, :width], counts[sel], axis,
                                                  bounds[plane % 2][sel, axis], below)
            corners[sel, :clipped.shape[1]] = clipped
            counts[sel] = clipped_counts
        # Slots past the widest polygon add exact zeros to its fan sum: leave them out.
        width = max(int(counts.max(initial=0)), 3)
        areas[rows] = _polygon_areas(corners[:, :width], counts)
        kept[rows] = counts >= 3
    return areas, kept


WHOLE, PART, NONE = "whole", "part", "none"


def containment(volume: ProbeVolume, lo: FloatingArray, hi: FloatingArray) -> str:
    """Whether an axis-aligned probe box holds every point within the bounds [lo, hi]
    (``WHOLE``: the area inside is the total area), none of them (``NONE``: 0), or must be
    clipped (``PART``). Oriented boxes are always ``PART``: their exact area is computed in
    the box frame, whose rounding a shortcut would not reproduce."""
    return containments([volume], lo, hi)[0]


def containments(volumes: Sequence[ProbeVolume], lo: FloatingArray, hi: FloatingArray) -> list[str]:
    """`containment` of each of ``volumes`` over the same bounds, in one numpy pass (a mesh's
    tied candidates: one small numpy call per box was most of a tie-break that clips nothing)."""
    if not len(volumes) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return [PART] * len(volumes)
    box_lo = np.array([v.lo for v in volumes], dtype=np.float64).reshape(-1, 3)
    box_hi = np.array([v.hi for v in volumes], dtype=np.float64).reshape(-1, 3)
    whole = np.asarray(((lo >= box_lo) & (hi <= box_hi)).all(axis=1)).tolist()
    none = np.asarray(((hi < box_lo) | (lo > box_hi)).any(axis=1)).tolist()
    return [PART if not v.aligned else WHOLE if w else NONE if n else PART
            for v, w, n in zip(volumes, whole, none, strict=True)]


# A box plane is skipped in clipping when the bounds lie inside it by more than this
# (relative to the coordinates' magnitude): far beyond the rounding of a clipped corner
# (≈ 1e-16), so skipping it cannot change a corner the plane would have kept.
_PLANE_MARGIN = 1e-9


def corner_columns(triangles: Array) -> FloatArray:
    """World triangles (m, 3, 3) as (3, 3, m) float64: [coordinate, corner] rows, each
    contiguous (the layout `areas_inside_boxes` computes in)."""
    tris = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    return np.ascontiguousarray(tris.transpose(2, 1, 0))


def fan_columns(polygons: FloatArray) -> FloatArray:
    """`corner_columns` of the fan triangles (0, i, i + 1) of polygons of c corners given as
    their own corner columns (3, c, F): face f's triangle i is column f · (c − 2) + i (the
    order of `usdprobe.core.topology.fan_triangulate`)."""
    c = polygons.shape[1]
    if c == 3:
        return polygons
    fan = c - 2
    columns = np.empty((3, 3, polygons.shape[2] * fan))
    for axis in range(3):
        at, row = polygons[axis], columns[axis]
        for i in range(fan):  # strided 1-D copies: far faster than (faces, fan) blocks
            row[0, i::fan] = at[0]
            row[1, i::fan] = at[i + 1]
            row[2, i::fan] = at[i + 2]
    return columns


def face_fan_areas(polygons: FloatArray) -> FloatArray:
    """The areas (c − 2, F) of polygons' fan triangles, [triangle of the face, face]: the
    values of `column_areas` of `fan_columns` bit for bit, without making the fan columns (a
    face's edges from its first corner are taken once and shared by its fan triangles)."""
    if polygons.shape[1] == 3:
        return column_areas(polygons)[None]
    e = polygons[:, 1:] - polygons[:, :1]  # (3, c − 1, F): the very differences column_areas takes
    u, v = e[:, :-1], e[:, 1:]  # triangle i's two edges, (3, c − 2, F)
    return _half_norms(u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def fan_areas(face_areas: FloatArray) -> FloatArray:
    """`face_fan_areas` (c − 2, F) as the triangles' areas (m,) in triangle order (face f's
    triangle i at f · (c − 2) + i): `column_areas` of `fan_columns`, bit for bit."""
    return face_areas[0] if len(face_areas) == 1 else face_areas.T.ravel()


# A box leaves out at least this share of a prim's area before `AreaBeyond.short_of_whole`
# ranks it below boxes that hold the prim wholly: 4× URP's relative tie (1e-6), far beyond the
# rounding between these sums and the clipped ones (≈ 1e-15 relative; the clipped area of a
# triangle is taken to be at most its area × (1 + 1e-9), as `BoxAreas`' bounds take it).
_LEAVES_OUT = 4e-6
# Polygons beyond a box whose areas are summed to show it short: 32 of 10⁴ similar faces
# carry ~0.3 % of the area, ~10³ × `_LEAVES_OUT` of the ceiling, for the cost of 32 areas.
_SAMPLE = 32


class AreaBeyond:
    """What a box must leave out of a prim's area, shown without clipping and without the
    area of every triangle: the area of polygons wholly beyond one of the box's planes (a
    sample of them) against a ceiling of the prim's total area.

    ``polygons`` (3, c, F): the prim's world polygons as corner columns (its uniform faces, or
    its fan triangles, c = 3); ``bounds``: (lo, hi) holding every corner (only planes that
    cut them are looked at). The ceiling: a triangle within a box of sides dx, dy, dz has
    projections of area at most dx·dy/2, dy·dz/2, dz·dx/2, so its area is at most
    (dx·dy + dy·dz + dz·dx)/2; each of a polygon's c − 2 fan triangles lies in its box.
    """

    def __init__(self, polygons: FloatArray, bounds: tuple[FloatingArray, FloatingArray]):
        self.polygons = polygons
        self.lo, self.hi = (np.asarray(b, dtype=np.float64) for b in bounds)
        self.low, self.high = polygons.min(axis=1), polygons.max(axis=1)  # (3, F) per polygon
        d = self.high - self.low
        fans = polygons.shape[1] - 2
        # Dot products of the sides (a few µs, no temporaries); 1e-9 more covers their rounding.
        self.ceiling = 0.5 * fans * float(d[0] @ d[1] + d[1] @ d[2] + d[2] @ d[0]) * (1 + 1e-9)

    def _beyond(self, volume: ProbeVolume) -> BoolArray | None:
        """Which polygons lie wholly beyond one of an aligned box's planes (None: no plane
        of the box cuts the bounds, or the box is oriented: not looked at)."""
        beyond: BoolArray | None = None
        if volume.aligned:
            for axis in range(3):
                if self.lo[axis] < volume.lo[axis]:
                    side = self.high[axis] < volume.lo[axis]
                    beyond = side if beyond is None else np.logical_or(beyond, side, out=beyond)
                if self.hi[axis] > volume.hi[axis]:
                    side = self.low[axis] > volume.hi[axis]
                    beyond = side if beyond is None else np.logical_or(beyond, side, out=beyond)
        return beyond

    def areas(self, volumes: Sequence[ProbeVolume], most: int = _SAMPLE) -> list[float]:
        """Per box, the area of (the first ``most`` of) the polygons wholly beyond one of its
        planes, in polygon order; 0 for an oriented box. All boxes' polygons in one batch."""
        picked = []
        for volume in volumes:
            beyond = self._beyond(volume)
            picked.append(np.zeros(0, np.intp) if beyond is None else np.flatnonzero(beyond)[:most])
        counts = [len(p) for p in picked]
        if not sum(counts):
            return [0.0] * len(counts)
        per_face = face_fan_areas(self.polygons[:, :, np.concatenate(picked)]).sum(axis=0)
        ends = np.cumsum(counts)
        return [float(per_face[end - n:end].sum()) if n else 0.0
                for n, end in zip(counts, ends.tolist(), strict=True)]

    def short_of_whole(self, volumes: Sequence[ProbeVolume]) -> list[bool]:
        """Per box, whether it surely holds less than (1 − 1e-6) × the prim's whole area, so
        that a box holding the prim wholly outranks it on area (SPEC §4 key 3): the area
        beyond is at least `_LEAVES_OUT` of the ceiling. False when that is not shown (the
        caller clips): an oriented box, a box holding every corner, a sliver cut, a prim of
        no area, a ceiling that is not finite."""
        ceiling = self.ceiling
        if not (np.isfinite(ceiling) and ceiling > 0):
            return [False] * len(volumes)
        return [area >= _LEAVES_OUT * ceiling for area in self.areas(volumes)]


def _half_norms(x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """|(x, y, z)| / 2 per element, computed in ``x`` (the cross products' own temporaries):
    the one order of operations every triangle area here is taken in, so they agree bit for
    bit."""
    x *= x
    y *= y
    z *= z
    x += y
    x += z
    np.sqrt(x, out=x)
    x *= 0.5
    return x


def column_areas(c: FloatArray) -> FloatArray:
    """`triangle_areas` of triangles given as corner columns (3, 3, m), bit for bit."""
    ax, ay, az = c[0, 0], c[1, 0], c[2, 0]
    ux, uy, uz = c[0, 1] - ax, c[1, 1] - ay, c[2, 1] - az
    vx, vy, vz = c[0, 2] - ax, c[1, 2] - ay, c[2, 2] - az
    return _half_norms(uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)


class BoxAreas:
    """The area of one triangle soup inside each of several boxes, in two steps.

    Building it classifies the triangles against every box (aligned boxes only on the faces
    that cut the soup's bounds) and gives each box cheap bounds: ``lower`` is the area of
    the triangles wholly inside, ``upper`` adds the whole area of the straddling ones.
    `exact` then clips the straddling triangles of the boxes asked for, all in one batch,
    and gives `area_inside_box`'s numbers bit for bit. Callers that only need to know the
    largest areas clip only the boxes whose bounds could put them there.
    """

    def __init__(self, columns: FloatArray, volumes: Iterable[ProbeVolume],
                 bounds: tuple[FloatingArray, FloatingArray] | None = None) -> None:
        """``bounds``: (lo, hi) that hold every corner (the mesh's point bounds, which the
        caller has already; None: found from the corners). Bounds looser than the corners'
        only make more triangles take the exact per-triangle test: the areas are the same."""
        c = np.asarray(columns, dtype=np.float64)
        self.volumes = list(volumes)
        n = len(self.volumes)
        self.lower = [0.0] * n
        self.upper = [0.0] * n
        # box → (its straddling triangles (k, 3, 3) in its frame, or a function that gathers
        # them (aligned boxes: only for the boxes `exact` is asked for), the planes to clip)
        self._pieces: dict[int, tuple[FloatArray | Callable[[], FloatArray], BoolArray]] = {}
        if c.size == 0 or not n:
            return
        m = c.shape[2]
        every_plane = np.ones(6, dtype=bool)
        aligned = [b for b, v in enumerate(self.volumes) if v.aligned]
        if aligned:  # the world is their frame: per-coordinate bounds of the triangles
            # NaN propagates through min/max: finite bounds mean finite triangles.
            if bounds is None:
                soup_lo = np.array([c[a].min() for a in range(3)])
                soup_hi = np.array([c[a].max() for a in range(3)])
            else:
                soup_lo, soup_hi = (np.asarray(b, dtype=np.float64) for b in bounds)
            all_finite = bool(np.isfinite(soup_lo).all() and np.isfinite(soup_hi).all())
            # Per triangle, made for a coordinate only when some box cuts the soup there.
            made: dict[int, tuple[FloatArray, FloatArray]] = {}

            def triangle_bounds(a: int) -> tuple[FloatArray, FloatArray]:
                if a not in made:
                    made[a] = (np.minimum(np.minimum(c[a, 0], c[a, 1]), c[a, 2]),
                               np.maximum(np.maximum(c[a, 0], c[a, 1]), c[a, 2]))
                return made[a]

            finite: BoolArray = np.asarray(np.isfinite(c).all(axis=(0, 1))) if not all_finite \
                else np.ones(m, bool)
            areas = column_areas(c)  # per triangle, the same value whatever the batch
            for box in aligned:
                lo, hi = self.volumes[box].lo, self.volumes[box].hi
                cut_lo: list[int]
                cut_hi: list[int]
                if not all_finite:  # the general test, coordinate by coordinate
                    cut_lo = cut_hi = [0, 1, 2]
                    inside = finite.copy()
                    outside = ~finite
                else:  # only the faces that cut the bounds can fail a triangle
                    cut_lo = [a for a in range(3) if soup_lo[a] < lo[a]]
                    cut_hi = [a for a in range(3) if soup_hi[a] > hi[a]]
                    if not (cut_lo or cut_hi):  # every triangle inside, none to clip
                        self.lower[box] = self.upper[box] = float(areas.sum())
                        continue
                    inside = np.ones(m, dtype=bool)
                    outside = np.zeros(m, dtype=bool)
                for a in cut_lo:
                    tmin, tmax = triangle_bounds(a)
                    inside &= tmin >= lo[a]
                    outside |= tmax < lo[a]
                for a in cut_hi:
                    tmin, tmax = triangle_bounds(a)
                    inside &= tmax <= hi[a]
                    outside |= tmin > hi[a]
                # The same sequence summed as this box alone would sum: identical rounding.
                self.lower[box] = self.upper[box] = float(areas[inside].sum())
                straddle = np.flatnonzero(~(outside | inside))
                if not len(straddle):
                    continue
                planes = every_plane
                if all_finite:
                    scale = 1.0 + np.maximum(np.maximum(np.abs(lo), np.abs(hi)),
                                             np.maximum(np.abs(soup_lo), np.abs(soup_hi)))
                    near = _PLANE_MARGIN * scale
                    planes = np.empty(6, dtype=bool)
                    planes[0::2] = soup_hi > hi - near
                    planes[1::2] = soup_lo < lo + near
                self.upper[box] += float(areas[straddle].sum())
                self._pieces[box] = (partial(_gather, c, straddle), planes)
        for box, volume in enumerate(self.volumes):
            if volume.aligned:
                continue
            local = volume.to_frame(c.transpose(2, 1, 0).reshape(-1, 3)).reshape(-1, 3, 3)
            lo, hi = volume.lo, volume.hi
            # A rotated frame puts points that lie on a face at ±1e-16 of it: snap them onto
            # the face, so that the closed box holds them as it does for aligned boxes.
            eps = 1e-9 * float(np.max(hi - lo))
            local = np.where(np.abs(local - hi) <= eps, hi, local)
            local = np.where(np.abs(local - lo) <= eps, lo, local)
            tmin, tmax = local.min(axis=1), local.max(axis=1)
            finite = np.isfinite(local).all(axis=(1, 2))
            outside = ~finite | np.any(tmax < lo, axis=1) | np.any(tmin > hi, axis=1)
            inside = finite & np.all(tmin >= lo, axis=1) & np.all(tmax <= hi, axis=1)
            self.lower[box] = self.upper[box] = float(triangle_areas(local[inside]).sum())
            straddle = ~outside & ~inside
            if straddle.any():
                self.upper[box] += float(triangle_areas(local[straddle]).sum())
                self._pieces[box] = (local[straddle], every_plane)

    def _triangles(self, box: int) -> FloatArray:
        """The box's straddling triangles (k, 3, 3), gathered on first use."""
        triangles, planes = self._pieces[box]
        if callable(triangles):
            triangles = triangles()
            self._pieces[box] = (triangles, planes)
        return triangles

    def exact(self, boxes: Iterable[int]) -> list[float]:
        """The exact areas inside ``boxes`` (indices into the volumes)."""
        boxes = list(boxes)
        pending = [b for b in boxes if b in self._pieces]
        totals = {b: self.lower[b] for b in boxes}
        if pending:  # every box's straddling triangles clipped in one batch
            rows = [self._triangles(b) for b in pending]

            def stacked(per_box: Callable[[int], Array]) -> Array:
                return np.concatenate([np.broadcast_to(per_box(b), (len(r), *np.shape(per_box(b))))
                                       for b, r in zip(pending, rows, strict=True)])

            clipped, kept = _clipped_areas(np.concatenate(rows),
                                           stacked(lambda b: self.volumes[b].lo),
                                           stacked(lambda b: self.volumes[b].hi),
                                           stacked(lambda b: self._pieces[b][1]))
            start = 0
            for box, r in zip(pending, rows, strict=True):
                end = start + len(r)
                # The box's rows alone, in triangle order, as when clipped alone.
                totals[box] += float(clipped[start:end][kept[start:end]].sum())
                start = end
        return [totals[b] for b in boxes]


def _gather(columns: FloatArray, triangles: IntArray) -> FloatArray:
    """Triangles (k, 3, 3) [triangle, corner, coordinate] from corner columns (3, 3, m)."""
    return columns[:, :, triangles].transpose(2, 1, 0)


def areas_inside_boxes(columns: FloatArray, volumes: Sequence[ProbeVolume]) -> list[float]:
    """`area_inside_box` for several boxes at once, bit for bit, from the triangles'
    `corner_columns` (3, 3, m); the straddling triangles of all boxes clipped in one batch."""
    areas = BoxAreas(columns, volumes)
    return areas.exact(range(len(areas.volumes)))


def area_inside_box(triangles: Array, volume: ProbeVolume) -> float:
    """Total area of the world triangles (m, 3, 3) that lies inside the probe's box.

    Degenerate policy: zero-area and NaN triangles contribute 0; an empty soup gives 0.
    """
    return areas_inside_boxes(corner_columns(triangles), [volume])[0]


MEAN_BLOCK = 1 << 15  # triangles per step of `area_weighted_mean`


def area_weighted_mean(values: Array, points: FloatingArray, triangles: IndexArray) -> FloatArray:
    """Σ over triangles of area × (mean of its three corners' values) ÷ total area (SPEC §5).

    ``values`` (n, k) per point, ``triangles`` (m, 3) into ``points`` (n, 3). Policy: with
    no area at all (no faces, or all degenerate) the plain mean of the points is used; with
    no points the result is zeros.
    """
    values = np.asarray(values, dtype=np.float64).reshape(len(points), -1)
    if len(points) == 0:
        return np.zeros(values.shape[1])
    triangles = np.asarray(triangles).reshape(-1, 3)
    # Per triangle, a block at a time into whole arrays: no (m, 3, 3) corners nor (m, 3, k)
    # values (~300 MB for a 2 M-triangle prototype); the sums below see the same arrays.
    m, block = len(triangles), MEAN_BLOCK
    areas = np.empty(m)
    for start in range(0, m, block):
        areas[start:start + block] = triangle_areas(points[triangles[start:start + block]])
    total = areas.sum()
    if not total > 0:
        plain: FloatArray = values.mean(axis=0)
        return plain
    corner_mean = np.empty((m, values.shape[1]))
    for start in range(0, m, block):
        corner_mean[start:start + block] = values[triangles[start:start + block]].mean(axis=1)
    mean: FloatArray = areas @ corner_mean / total
    return mean
