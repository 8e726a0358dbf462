"""Fewer points for the page: vertex clustering of a triangle mesh, in numpy.

Space is cut into cubic cells; the points of a cell become one, its representative (the
first of them), and triangles whose corners fall into fewer than three cells are dropped.
The representative is a real point, kept with its own index, so that whatever the page shows
at it (its stored weights) is what the layer holds there. ``groups`` keeps points of
different groups apart even in one cell (instances of a PointInstancer, or UV islands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_ATTEMPTS = 8  # cell sizes tried before the best one under the target is taken
_CLOSE_ENOUGH = 0.7  # a count within [0.7, 1] × target stops the search
_AREA_SAMPLE = 2048  # triangles that estimate the area the first cell size comes from


@dataclass(frozen=True, slots=True)
class Decimated:
    """``keep``: the original index of each kept point, ascending; ``triangles`` (m, 3)
    index ``keep``."""

    keep: np.ndarray
    triangles: np.ndarray

    @property
    def count(self) -> int:
        return len(self.keep)


def all_points(count: int, triangles: np.ndarray) -> Decimated:
    """Nothing dropped."""
    return Decimated(np.arange(count, dtype=np.int64), triangles)


def cluster(points: np.ndarray, triangles: np.ndarray, target: int,
            groups: np.ndarray | None = None) -> Decimated:
    """At most ``target`` (≥ 1) of ``points`` (n, 3), by vertex clustering (`Decimated`);
    with ``groups``, at least one point per group whatever the target.

    The cell size starts from the surface area (a surface cut into cells of side h holds
    about area / h² of them) and is searched, up to `_ATTEMPTS` sizes, for a count within
    [`_CLOSE_ENOUGH`, 1] × ``target``; the largest count not above ``target`` is kept.
    Points that are not finite stay out of the cells and are dropped with their triangles.
    """
    n = len(points)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if n <= target:
        return all_points(n, triangles)
    points = np.asarray(points, dtype=np.float64)
    finite = np.isfinite(points).all(axis=1)
    finite_points = points if finite.all() else points[finite]
    lo = finite_points.min(axis=0) if len(finite_points) else np.zeros(3)
    span = float((finite_points.max(axis=0) - lo).max()) if len(finite_points) else 0.0
    area = surface_area(points, triangles)
    size = math.sqrt(area / target) if area > 0 else max(span, 1e-12) / max(target, 1) ** (1 / 3)
    size = max(size, span * 1e-9, 1e-30)
    # Search the cell size on log-log secants, bracketed: counts fall roughly as a power of
    # the size (−2 for a smooth surface, steeper for a rough one), in steps.
    best_size, best_count = None, 0
    over: tuple[float, int] | None = None  # the largest size found with too many cells
    under: tuple[float, int] | None = None  # the smallest size found with few enough
    for _ in range(_ATTEMPTS):
        count = _count(_keys(points, finite, lo, size, groups))
        if count <= target:
            if count > best_count:
                best_size, best_count = size, count
            under = (size, count) if under is None or size < under[0] else under
            if count >= _CLOSE_ENOUGH * target:
                break
        else:
            over = (size, count) if over is None or size > over[0] else over
        size = _next_size(size, count, target, over, under)
    while best_size is None:  # (every attempt too many cells: coarser until it fits, or
        # until each group is one cell, the fewest there can be)
        size *= 2
        count = _count(_keys(points, finite, lo, size, groups))
        if count <= target or size > 2 * span:
            best_size = size
    first, inverse = _cells(_keys(points, finite, lo, best_size, groups))
    mapped = inverse[triangles]
    distinct = ((mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2])
                & (mapped[:, 0] != mapped[:, 2]) & (mapped >= 0).all(axis=1))
    mapped = mapped[distinct]
    if len(mapped):  # one of each set of corners (merged cells stack triangles)
        mapped = mapped[_first_of_each(mapped, len(first))]
    order = np.argsort(first, kind="stable")  # kept points in their original order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Decimated(first[order], rank[mapped] if len(mapped) else mapped.reshape(0, 3))


def _next_size(size: float, count: int, target: int, over, under) -> float:
    """The next cell size to try: the power law through the last two counts that bracket
    the target (else exponent −2), aimed at 0.85 × target, kept inside the bracket."""
    goal = 0.85 * target
    if over is not None and under is not None:
        (s0, c0), (s1, c1) = over, under
        slope = math.log(c1 / c0) / math.log(s1 / s0) if c1 != c0 and s1 != s0 else -2.0
        guess = s0 * math.exp(math.log(goal / c0) / slope) if slope < 0 else math.sqrt(s0 * s1)
        low, high = sorted((s0, s1))
        if not low < guess < high:
            guess = math.sqrt(s0 * s1)
        return guess
    return size * math.sqrt(max(count, 1) / goal)


def _keys(points: np.ndarray, finite: np.ndarray, lo: np.ndarray, size: float,
          groups: np.ndarray | None) -> np.ndarray:
    """A cell key per point (−1: not finite)."""
    if finite.all():
        cells = np.floor((points - lo) / size).astype(np.int64)
    else:
        cells = np.zeros((len(points), 3), dtype=np.int64)
        cells[finite] = np.floor((points[finite] - lo) / size).astype(np.int64)
    dims = [int(d) for d in cells.max(axis=0) + 1]
    group_count = 1 + (int(groups.max()) if groups is not None and len(groups) else 0)
    if dims[0] * dims[1] * dims[2] * group_count < 1 << 62:  # one int64 key per point: the fast path
        key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
        if groups is not None:
            key = key + np.asarray(groups, dtype=np.int64) * (dims[0] * dims[1] * dims[2])
    else:  # (cells far smaller than the scene: rows, ranked)
        rows = np.column_stack([np.zeros(len(points), np.int64) if groups is None else groups, cells])
        key = np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1)
    return key if finite.all() else np.where(finite, key, -1)


def _count(key: np.ndarray) -> int:
    """Occupied cells (the non-finite points' −1 is none)."""
    ordered = np.sort(key)
    distinct = int(np.count_nonzero(ordered[1:] != ordered[:-1])) + (1 if len(ordered) else 0)
    return distinct - (1 if len(ordered) and ordered[0] == -1 else 0)


def _cells(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the first point of each occupied cell, cell of each point; −1 not finite)."""
    first, inverse, values = _distinct(key)
    if len(values) and values[0] == -1:  # the non-finite points: no cell
        first, inverse = first[1:], inverse - 1
    return first, inverse


def _distinct(key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lowest index of each distinct key, the distinct key of each element, the distinct
    keys ascending): `np.unique`'s answer from one quicksort (its ``return_index`` sorts
    stably, several times slower)."""
    order = np.argsort(key)
    ordered = key[order]
    change = np.empty(len(key), dtype=bool)
    change[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=change[1:])
    starts = np.flatnonzero(change)
    first = np.minimum.reduceat(order, starts) if len(starts) else order[:0]
    inverse = np.empty(len(key), dtype=np.int64)
    inverse[order] = np.cumsum(change) - 1
    return first, inverse, ordered[starts]


def _first_of_each(rows: np.ndarray, count: int) -> np.ndarray:
    """Index of the first of each distinct set of corners of ``rows`` (m, 3) of values below
    ``count``, ascending: one triangle of each that collapsed onto the same three cells."""
    a, b, c = rows[:, 0], rows[:, 1], rows[:, 2]
    low, high = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    if count ** 3 < 1 << 62:  # one int64 key per row: far faster than unique(axis=0)
        key = (low * count + (a + b + c - low - high)) * count + high
        return np.sort(_distinct(key)[0])
    return np.sort(np.unique(np.sort(rows, axis=1), axis=0, return_index=True)[1])


def surface_area(points: np.ndarray, triangles: np.ndarray, sample: int = _AREA_SAMPLE) -> float:
    """Σ of the triangles' areas (non-finite ones left out), estimated from an even sample
    of at most ``sample`` triangles (the cell size only needs its order of magnitude)."""
    if not len(triangles):
        return 0.0
    step = max(1, len(triangles) // sample)
    corners = np.asarray(points, dtype=np.float64)[triangles[::step]]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    cross = np.stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                      e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]])
    doubled = np.sqrt((cross * cross).sum(axis=0))
    return float(doubled[np.isfinite(doubled)].sum() / 2 * len(triangles) / len(corners))
