"""Which probes a prim is a candidate for, and their order (SPEC §4 selection keys).

The broadphase (`ProbeSet.overlapping`) asks a sweep over x (`broadphase.ProbeGrid`) for the
probes near a prim, tests their AABBs against its bounds in one numpy expression and refines
oriented boxes with the exact separating-axis test. The
URP ranking is importance, then volume, then area inside (computed only for the pairs the
first two keys leave tied), then path. `ProbeSet.derived` keeps what each rule derives from
the probes (Forward+'s and the engines' stage orders, the engines' mapped volumes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from .area import NONE, WHOLE, AreaBeyond, BoxAreas, containments
from .arrays import BoolArray, FloatArray, FloatingArray
from .broadphase import ProbeGrid
from .order import RELATIVE_TIE, runs
from .surface import Surface
from .volumes import ProbeVolume, overlaps_aabb

T = TypeVar("T")

@dataclass(frozen=True, slots=True)
class ProbeSet:
    """The stage's usable probes, with stacked bounds for the broadphase."""

    volumes: tuple[ProbeVolume, ...]
    _lo: FloatArray = field(init=False, repr=False)
    _hi: FloatArray = field(init=False, repr=False)
    _grid: ProbeGrid = field(init=False, repr=False)
    _aligned: BoolArray = field(init=False, repr=False)
    # What each rule derives from these probes (`derived`): the one cache of the selection.
    _derived: dict[str, Any] = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        lo = np.array([v.world_lo for v in self.volumes]).reshape(-1, 3)
        hi = np.array([v.world_hi for v in self.volumes]).reshape(-1, 3)
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)
        object.__setattr__(self, "_grid", ProbeGrid(lo, hi))
        object.__setattr__(self, "_aligned", np.array([v.aligned for v in self.volumes], bool))

    def __len__(self) -> int:
        return len(self.volumes)

    def derived(self, key: str, build: Callable[[ProbeSet], T]) -> T:
        """``build(self)``, made once per key: what a rule derives from a stage's probes
        (`usdprobe.core.rules.Rule.probes`: its mapped volumes, order keys, stage order and
        broadphase). The probes are immutable, so it never goes stale; it lives as long as
        the ProbeSet (one bake time's probes)."""
        if key not in self._derived:
            self._derived[key] = build(self)
        result: T = self._derived[key]
        return result

    def overlapping(self, lo: FloatingArray, hi: FloatingArray) -> list[int]:
        """Indices of the probes whose volume meets the world box [lo, hi] (closed)."""
        near = self._grid.candidates(lo, hi)
        probe_lo, probe_hi = (self._lo, self._hi) if near is None else (self._lo[near], self._hi[near])
        meets = (probe_lo <= hi).all(axis=1) & (probe_hi >= lo).all(axis=1)
        hits = np.flatnonzero(meets) if near is None else np.sort(near[meets])
        if not len(hits) or self._aligned[hits].all():
            found: list[int] = hits.tolist()
            return found
        return [int(i) for i in hits
                if self.volumes[i].aligned or overlaps_aabb(self.volumes[i], lo, hi)]


@dataclass(frozen=True, slots=True)
class Ranking:
    """Candidates in rank order, with the areas that had to be computed to order them."""

    order: tuple[int, ...]
    areas: dict[int, float]


def rank_probes(surface: Surface, probes: ProbeSet, candidates: Sequence[int],
                slots: int | None = None) -> Ranking:
    """Order candidates by URP's CPU keys: importance ↓, volume ↑, area inside ↓, path ↑.

    Volumes and areas tie within a relative 1e-6 of the smallest volume (largest area) of
    their group (`usdprobe.core.order.tie_groups`). The area of the prim inside a box is computed only for
    candidates whose importance and volume tie with another's; a box that holds the
    prim's bounds wholly has the prim's total area and one they miss has 0, without
    clipping; when every tied box holds it wholly, no area is needed at all. ``slots``:
    only the first ``slots`` places are wanted (``order`` holds just those), so boxes whose
    area bounds keep them out of those places are never clipped, and when boxes that hold the
    prim wholly fill those places, the others only need to be shown short of the whole area
    (`usdprobe.core.area.AreaBeyond`): nothing is clipped and no area is recorded.
    """
    volumes = probes.volumes
    areas: dict[int, float] = {}
    order: list[int] = []
    by_size = sorted(candidates, key=lambda i: (-volumes[i].importance, volumes[i].volume))
    for same_importance in runs(by_size, lambda i: volumes[i].importance, tolerant=False):
        for tied in runs(same_importance, lambda i: volumes[i].volume, tolerant=True):
            if slots is not None and len(order) >= slots:
                return Ranking(tuple(order[:slots]), areas)
            if len(tied) > 1:
                need = None if slots is None else slots - len(order)
                tied = _by_area(surface, probes, tied, areas, need)
            order.extend(tied)
    return Ranking(tuple(order if slots is None else order[:slots]), areas)


def _by_path(items: Sequence[int], probes: ProbeSet) -> list[int]:
    return sorted(items, key=lambda i: probes.volumes[i].path)


# Area bounds are widened by this (relative) before they rule a box out: far more than the
# rounding between a bound and the exact clipped sum (≈ 1e-15).
_BOUND_SLACK = 1e-9


def _by_area(surface: Surface, probes: ProbeSet, tied: list[int], areas: dict[int, float],
             need: int | None = None) -> list[int]:
    """Candidates tied on importance and volume, ordered by area inside ↓ then path ↑;
    the areas computed are recorded in ``areas``. With ``need``, only the first ``need``
    places are wanted: a box whose upper area bound lies below (1 − 1e-6) × the need-th
    largest lower bound cannot reach them (every member of the groups that fill them is
    within 1e-6 of an area at least that large), so it is left out unclipped."""
    kinds = dict(zip(tied, containments([probes.volumes[i] for i in tied], surface.lo, surface.hi),
                     strict=True))
    if all(kind == WHOLE for kind in kinds.values()):  # all hold the same total area
        return _by_path(tied, probes)
    whole = [i for i in tied if kinds[i] == WHOLE]
    if need is not None and len(whole) >= need:
        # Enough boxes hold the prim wholly to fill the places: they tie on the total area,
        # and every other box is ranked below them once it surely leaves more than the tie
        # out (faces wholly beyond one of its planes), with no clipping, no fan columns and
        # no area of every triangle.
        beyond = AreaBeyond(surface.polygons, (surface.lo, surface.hi))
        if all(beyond.short_of_whole([probes.volumes[i] for i in tied if kinds[i] != WHOLE])):
            return _by_path(whole, probes)
    some = [i for i in tied if kinds[i] != NONE]
    # Boxes holding the prim wholly cost nothing more there (no face cuts its bounds: the
    # total area, summed once); boxes missing it hold 0.
    box_areas = BoxAreas(surface.corner_columns, [probes.volumes[i] for i in some],
                         (surface.lo, surface.hi))
    lower = dict.fromkeys(tied, 0.0)
    upper = dict.fromkeys(tied, 0.0)
    for k, i in enumerate(some):
        lower[i], upper[i] = box_areas.lower[k], box_areas.upper[k]
    contenders = tied
    if need is not None and need < len(tied):
        floor = sorted(lower.values(), reverse=True)[need - 1]
        cutoff = floor * (1 - RELATIVE_TIE) * (1 - _BOUND_SLACK)
        contenders = [i for i in tied if upper[i] * (1 + _BOUND_SLACK) >= cutoff]
    wanted = [k for k, i in enumerate(some) if i in set(contenders)]
    for k, area in zip(wanted, box_areas.exact(wanted), strict=True):
        areas[some[k]] = area
    areas.update((i, 0.0) for i in contenders if kinds[i] == NONE)
    by_area = sorted(contenders, key=lambda i: -areas[i])
    return [i for group in runs(by_area, areas.__getitem__, tolerant=True)
            for i in _by_path(group, probes)]

