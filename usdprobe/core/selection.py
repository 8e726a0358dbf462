"""Which probes a prim is a candidate for, and their order (SPEC §4 selection keys).

The broadphase (`ProbeSet.overlapping`) asks a uniform grid (`broadphase.ProbeGrid`) for the
probes near a prim, tests their AABBs against its bounds in one numpy expression and refines
oriented boxes with the exact separating-axis test. The
URP ranking is importance, then volume, then area inside (computed only for the pairs the
first two keys leave tied), then path; Forward+ orders probes once for the whole stage.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .area import area_inside_box
from .broadphase import ProbeGrid
from .surface import Surface
from .volumes import ProbeVolume, overlaps_aabb

RELATIVE_TIE = 1e-6  # SPEC §4: volumes, areas and |diagonal|² this close count as equal


def same_size(a: float, b: float) -> bool:
    """Whether two volumes, areas or squared diagonals tie (relative 1e-6)."""
    return abs(a - b) <= RELATIVE_TIE * max(abs(a), abs(b))


@dataclass(frozen=True, slots=True)
class ProbeSet:
    """The stage's usable probes, with stacked bounds for the broadphase."""

    volumes: tuple[ProbeVolume, ...]
    _lo: np.ndarray = field(init=False, repr=False)
    _hi: np.ndarray = field(init=False, repr=False)
    forward_plus_order: tuple[int, ...] = field(init=False, repr=False)
    forward_plus_rank: np.ndarray = field(init=False, repr=False)  # probe → its place in that order
    _grid: ProbeGrid = field(init=False, repr=False)
    _aligned: np.ndarray = field(init=False, repr=False)
    # What the SPEC §9 engine rules derive from these probes, per rule (core.engines.mapping).
    engine_cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        lo = np.array([v.world_lo for v in self.volumes]).reshape(-1, 3)
        hi = np.array([v.world_hi for v in self.volumes]).reshape(-1, 3)
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)
        object.__setattr__(self, "_grid", ProbeGrid(lo, hi))
        object.__setattr__(self, "_aligned", np.array([v.aligned for v in self.volumes], bool))
        order = forward_plus_order(self.volumes)
        rank = np.empty(len(order), dtype=np.int64)
        rank[list(order)] = np.arange(len(order))
        object.__setattr__(self, "forward_plus_order", order)
        object.__setattr__(self, "forward_plus_rank", rank)

    def __len__(self) -> int:
        return len(self.volumes)

    def overlapping(self, lo: np.ndarray, hi: np.ndarray) -> list[int]:
        """Indices of the probes whose volume meets the world box [lo, hi] (closed)."""
        near = self._grid.candidates(lo, hi)
        probe_lo, probe_hi = (self._lo, self._hi) if near is None else (self._lo[near], self._hi[near])
        meets = ((probe_lo[:, 0] <= hi[0]) & (probe_lo[:, 1] <= hi[1]) & (probe_lo[:, 2] <= hi[2])
                 & (probe_hi[:, 0] >= lo[0]) & (probe_hi[:, 1] >= lo[1]) & (probe_hi[:, 2] >= lo[2]))
        hits = np.flatnonzero(meets) if near is None else near[meets]
        if self._aligned[hits].all():
            return hits.tolist()
        return [int(i) for i in hits
                if self.volumes[i].aligned or overlaps_aabb(self.volumes[i], lo, hi)]


@dataclass(frozen=True, slots=True)
class Ranking:
    """Candidates in rank order, with the areas that had to be computed to order them."""

    order: tuple[int, ...]
    areas: dict[int, float]


def rank_probes(surface: Surface, probes: ProbeSet, candidates: Sequence[int]) -> Ranking:
    """Order candidates by URP's CPU keys: importance ↓, volume ↑, area inside ↓, path ↑.

    The area of the prim inside a box is computed lazily, only for candidates whose
    importance and volume tie with another's.
    """
    areas: dict[int, float] = {}

    def area(i: int) -> float:
        if i not in areas:
            areas[i] = area_inside_box(surface.triangle_corners, probes.volumes[i])
        return areas[i]

    def compare(i: int, j: int) -> int:
        a, b = probes.volumes[i], probes.volumes[j]
        if a.importance != b.importance:
            return -1 if a.importance > b.importance else 1
        if not same_size(a.volume, b.volume):
            return -1 if a.volume < b.volume else 1
        area_a, area_b = area(i), area(j)
        if not same_size(area_a, area_b):
            return -1 if area_a > area_b else 1
        return -1 if a.path < b.path else (1 if a.path > b.path else 0)

    order = sorted(candidates, key=functools.cmp_to_key(compare))
    return Ranking(tuple(order), areas)


def forward_plus_order(volumes: Sequence[ProbeVolume]) -> tuple[int, ...]:
    """Stage-wide Forward+ order: importance ↓, |diagonal|² ↑ (relative tie), path ↑.

    URP ForwardLights.cs sorts visible probes by importance, then bounds extents
    sqrMagnitude; the path is the SPEC's deterministic stand-in for engine order.
    """
    def compare(i: int, j: int) -> int:
        a, b = volumes[i], volumes[j]
        if a.importance != b.importance:
            return -1 if a.importance > b.importance else 1
        if not same_size(a.diagonal_squared, b.diagonal_squared):
            return -1 if a.diagonal_squared < b.diagonal_squared else 1
        return -1 if a.path < b.path else (1 if a.path > b.path else 0)

    return tuple(sorted(range(len(volumes)), key=functools.cmp_to_key(compare)))
