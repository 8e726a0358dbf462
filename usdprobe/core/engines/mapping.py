"""What the SPEC §9 rules share: a probe's frame, local coordinates, order and binding.

Each engine module maps a `ProbeVolume` (its ``fields``, the probe as authored) onto an
`EngineProbe`: a centre, unit axes (the rows of M normalised), world half-extents for the
broadphase, an order key and the engine's own parameters. `EngineSet` maps a whole
`ProbeSet` once (cached on it), orders it and finds a prim's candidates; `engine_rule`
turns an engine module's mapper and kernel into the registry's ``select`` and ``weigh``.
Local coordinates of points about every candidate are one matrix product, (n, 3) @ (3, 3k).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arrays import FloatArray, FloatingArray
from ..broadphase import ProbeGrid
from ..choice import Choice, Placement, Selection
from ..order import KeyOrder, Keys
from ..probe_fields import ProbeFields
from ..selection import ProbeSet
from ..surface import Surface, weigh_by_blocks
from ..volumes import ProbeVolume, VolumeIssue

# Rows of M whose pairwise |cos| exceeds this are sheared (as core.volumes decides it).
SHEAR_TOLERANCE = 1e-6
# The broadphase boxes are padded by this (relative) so that a point on a face stays a candidate.
_PAD = 1e-9


@dataclass(frozen=True, slots=True)
class Frame:
    """A probe's transform split as SPEC §9 names it: translation t, axes Rᵢ, scales sᵢ."""

    translation: FloatArray  # (3,)
    rows: FloatArray  # (3, 3) rows of M's 3×3 part (scaled axes)
    axes: FloatArray  # (3, 3) Rᵢ, unit rows
    scale: FloatArray  # (3,) sᵢ
    sheared: bool


def probe_frame(matrix: FloatArray) -> Frame:
    """t, R, s of a 4×4 row-vector matrix; a zero scale or a shear makes it ``sheared``."""
    return _split(np.array(matrix, dtype=np.float64))


def _split(matrix: FloatArray) -> Frame:
    rows = matrix[:3, :3]
    scale = np.linalg.norm(rows, axis=1)
    if not np.all(scale > 0) or not np.all(np.isfinite(rows)):
        return Frame(matrix[3, :3], rows, np.eye(3), scale, True)
    axes = rows / scale[:, None]
    sheared = float(np.abs(axes @ axes.T - np.eye(3)).max()) > SHEAR_TOLERANCE
    return Frame(matrix[3, :3].copy(), rows, axes, scale, sheared)


# An engine's own per-probe values, by name: numbers and (3,) vectors (`stacked` stacks them).
Params = dict[str, float | FloatArray]


@dataclass(frozen=True, slots=True)
class EngineProbe:
    """One probe as an engine sees it. ``params`` holds the kernel's own values."""

    path: str
    centre: FloatArray  # (3,) world
    axes: FloatArray  # (3, 3) unit rows
    reach: FloatArray  # (3,) world half-size of its axis-aligned bounds (broadphase)
    keys: Keys  # float32 order keys, compared exactly (SPEC §9 v3); path last
    params: Params = field(default_factory=dict)
    half: FloatArray | None = None  # (3,) world half-extents (box) or semi-axes, for guides
    round: bool = False  # a sphere or ellipsoid (``half`` its semi-axes)
    # Where the engine's own blend is full: (centre (3,) world, half-extents or semi-axes (3,)
    # along ``axes``), the same shape as the volume; None: full nowhere (see `full_region`).
    full: tuple[FloatArray, FloatArray] | None = None

    @property
    def world_lo(self) -> FloatArray:
        return self.centre - self.reach

    @property
    def world_hi(self) -> FloatArray:
        return self.centre + self.reach


F32 = np.float32


def f32_product(*factors: float) -> float:
    """``f₀·f₁·…`` in float32, left to right, as the engines' C++ or shader code multiplies
    its float keys (the value, exactly, as a Python float)."""
    product = float(F32(factors[0]))
    for factor in factors[1:]:
        product = float(F32(F32(product) * F32(factor)))
    return product


def f32_length(x: float | np.floating[Any], y: float | np.floating[Any],
               z: float | np.floating[Any]) -> float:
    """``sqrt(x² + y² + z²)`` in float32, summed left to right (Godot's ``Vector3::length``)."""
    x, y, z = F32(x), F32(y), F32(z)
    return float(np.sqrt(F32(F32(x * x + y * y) + z * z)))


def box_reach(axes: FloatArray, half: FloatArray) -> FloatArray:
    """World half-size of the AABB of a box with half-extents ``half`` along ``axes``."""
    reach: FloatArray = (np.abs(axes).T @ half) * (1 + _PAD) + _PAD
    return reach


def ellipsoid_reach(axes: FloatArray, half: FloatArray) -> FloatArray:
    """World half-size of the AABB of an ellipsoid with semi-axes ``half`` along ``axes``."""
    reach: FloatArray = np.sqrt(((axes * half[:, None]) ** 2).sum(axis=0)) * (1 + _PAD) + _PAD
    return reach


def local_coordinates(points: FloatingArray, probes: Sequence[EngineProbe]) -> FloatArray:
    """qᵢ = (p − c)·Rᵢ for every probe, axis and point: (k, 3, n), one matrix product.

    Points run along the last axis so that the kernels combine the three axes as whole
    contiguous rows (a reduction over a trailing axis of 3 is several times slower).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    k = len(probes)
    axes = np.stack([p.axes for p in probes]).reshape(3 * k, 3)  # row 3j+i is R_i of probe j
    centres = np.stack([p.centre for p in probes])  # (k, 3)
    offset = (axes.reshape(k, 3, 3) @ centres[:, :, None]).reshape(3 * k, 1)
    q = axes @ points.T
    q -= offset
    return q.reshape(k, 3, len(points))


def min3(x: FloatArray) -> FloatArray:
    """Minimum over axis 1 of a (k, 3, n) array, as two elementwise minima."""
    return np.minimum(np.minimum(x[:, 0], x[:, 1]), x[:, 2])


def max3(x: FloatArray) -> FloatArray:
    """Maximum over axis 1 of a (k, 3, n) array."""
    return np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2])


def norm3(x: FloatArray) -> FloatArray:
    """Length over axis 1 of a (k, 3, n) array."""
    return np.sqrt(x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1] + x[:, 2] * x[:, 2])


def per_axis(probes: Sequence[EngineProbe], name: str) -> FloatArray:
    """A (3,) parameter of every probe, shaped (k, 3, 1) to meet (k, 3, n) coordinates."""
    return stacked(probes, name)[:, :, None]


def per_probe(probes: Sequence[EngineProbe], name: str) -> FloatArray:
    """A scalar parameter of every probe, shaped (k, 1) to meet (k, n) values."""
    return stacked(probes, name)[:, None]


def stacked(probes: Sequence[EngineProbe], name: str) -> FloatArray:
    """One parameter of every probe stacked: (k, …)."""
    return np.array([p.params[name] for p in probes], dtype=np.float64)


def sat(x: FloatArray) -> FloatArray:
    """clamp(x, 0, 1), NaN to 0 (the GPU's saturate)."""
    return np.fmin(np.fmax(x, 0.0), 1.0)


Mapper = Callable[[ProbeVolume, ProbeFields], "tuple[EngineProbe | None, list[VolumeIssue]]"]
Kernel = Callable[[FloatingArray, Sequence[EngineProbe]], "tuple[FloatArray, FloatArray]"]


class EngineSet:
    """A stage's probes under one engine (`usdprobe.core.choice.RuleProbes`): mapped, ordered,
    with a broadphase grid over what each can weigh."""

    def __init__(self, probes: ProbeSet, name: str, mapper: Mapper, order: KeyOrder) -> None:
        self.probes = probes
        mapped = []
        for v in probes.volumes:
            if v.fields is None:
                raise ValueError(f"{v.path}: engine rule {name} needs the probe's fields")
            mapped.append(mapper(v, v.fields))
        self.records: list[EngineProbe | None] = [m[0] for m in mapped]
        self.issues = tuple(issue for m in mapped for issue in m[1])
        self.keys = tuple(None if r is None else r.keys for r in self.records)
        usable = [i for i, r in enumerate(self.records) if r is not None]
        self.usable = np.array(usable, dtype=np.int64)
        self.order = tuple(order.sort(usable, lambda i: self.get(i).keys, lambda i: self.get(i).path))
        self.rank = np.full(len(self.records), len(self.records), dtype=np.int64)
        self.rank[list(self.order)] = np.arange(len(self.order))
        lo = np.array([self.get(i).world_lo for i in usable]).reshape(-1, 3)
        hi = np.array([self.get(i).world_hi for i in usable]).reshape(-1, 3)
        self._lo, self._hi = lo, hi
        self._grid = ProbeGrid(lo, hi)
        # What a probe can weigh, for dirty sets: its mapped volume's bounds with its box's.
        pairs = list(zip(probes.volumes, self.records, strict=True))
        self.reach_lo = np.array([v.world_lo if r is None else np.minimum(v.world_lo, r.world_lo)
                                  for v, r in pairs]).reshape(-1, 3)
        self.reach_hi = np.array([v.world_hi if r is None else np.maximum(v.world_hi, r.world_hi)
                                  for v, r in pairs]).reshape(-1, 3)

    def get(self, i: int) -> EngineProbe:
        """The mapped probe ``i`` (one the engine takes part: see ``usable``)."""
        record = self.records[i]
        if record is None:
            raise ValueError(f"{self.probes.volumes[i].path} takes no part in this rule")
        return record

    def guide(self, index: int) -> FloatArray | None:
        record = self.records[index]
        return None if record is None else guide_segments(record)

    def inner(self, index: int) -> FloatArray | None:
        record = self.records[index]
        if record is None or record.full is None:
            return None
        centre, half = record.full
        return region_segments(centre, record.axes, half, record.round)

    def meet(self, a: int, b: int) -> bool:
        ra, rb = self.records[a], self.records[b]
        return ra is not None and rb is not None and bool(
            np.all(ra.world_lo <= rb.world_hi) and np.all(rb.world_lo <= ra.world_hi))

    def overlapping(self, lo: FloatingArray, hi: FloatingArray) -> list[int]:
        """Probe indices (into the ProbeSet) whose bounds meet [lo, hi], in the engine's order."""
        near = self._grid.candidates(lo, hi)
        plo, phi = (self._lo, self._hi) if near is None else (self._lo[near], self._hi[near])
        meets = np.all(plo <= hi, axis=1) & np.all(phi >= lo, axis=1)
        hits = np.flatnonzero(meets) if near is None else near[meets]
        found = self.usable[hits]
        return sorted(found.tolist(), key=self.rank.__getitem__)


@dataclass(frozen=True, slots=True)
class EngineRule:
    """An engine module's mapper, kernel, order and accumulation text: the registry's
    ``select``, ``weigh``, ``explain`` and ``probes`` for it."""

    name: str
    mapper: Mapper
    kernel: Kernel
    order: KeyOrder
    fill: str  # how the engine accumulates, in words (inspect's note)

    def probes(self, probes: ProbeSet) -> EngineSet:
        """The engine's view of ``probes``, made once per ProbeSet."""
        return probes.derived(self.name, lambda p: EngineSet(p, self.name, self.mapper, self.order))

    def _kernel(self, points: FloatingArray, probes: Sequence[EngineProbe]) -> tuple[FloatArray, FloatArray]:
        """The kernel, block by block over a big mesh: its (k, 3, n) temporaries stay small
        (a million points under eight candidates made ~200 MB of them, page-faulted anew on
        every mesh). Every step is per point, so blocks give the whole array's numbers."""
        return weigh_by_blocks(self.kernel, np.asarray(points), probes)

    def weigh(self, points: FloatingArray, volumes: Sequence[ProbeVolume]) -> tuple[FloatArray, FloatArray]:
        """Effective weights (n, k) and sky (n,) of ``volumes`` in slot order; a probe the
        engine leaves out (sheared, ...) weighs 0."""
        records = [self.mapper(v, v.fields)[0] if v.fields is not None else None for v in volumes]
        kept = [r for r in records if r is not None]
        n = len(points)
        if not kept:
            return np.zeros((n, len(records))), np.ones(n)
        if len(kept) == len(records):
            return self._kernel(points, kept)
        w, sky = self._kernel(points, kept)
        full = np.zeros((n, len(records)))
        full[:, [i for i, r in enumerate(records) if r is not None]] = w
        return full, sky

    def select(self, surface: Surface, probes: ProbeSet, max_probes: int | None) -> Selection:
        """SPEC §9 binding: in the rule's order, every probe with a non-zero weight at one of
        the prim's points, with their weights; ``max_probes`` keeps the first N and weighs
        again with only them (as an engine's per-object limit does)."""
        es = self.probes(probes)
        candidates = es.overlapping(surface.lo, surface.hi)
        n = len(surface.points)
        if not candidates:
            return Selection((), np.zeros((n, 0)), np.ones(n))
        w, sky = self._kernel(surface.points, [es.get(i) for i in candidates])
        used = w.max(axis=0) > 0 if len(w) else np.zeros(len(candidates), bool)
        chosen = [i for i, keep in zip(candidates, used, strict=True) if keep]
        if max_probes is None or len(chosen) <= max_probes:
            # A probe weighing 0 everywhere changes no other weight: these are the chosen's.
            return Selection(tuple(chosen), np.ascontiguousarray(w[:, used]), sky)
        chosen = chosen[:max_probes]
        return Selection(tuple(chosen), *self._kernel(surface.points, [es.get(i) for i in chosen]))

    def explain(self, surface: Surface, probes: ProbeSet, max_probes: int | None,
                areas: dict[int, float]) -> Choice:
        """Every candidate in the rule's order, the key that put it ahead of the next, and
        why one is not bound (``areas`` is not used: no §9 rule ranks by area)."""
        es = self.probes(probes)
        order = es.overlapping(surface.lo, surface.hi)
        n = len(surface.points)
        raw = self._kernel(surface.points, [es.get(i) for i in order])[0] \
            if order else np.zeros((n, 0))
        selection = self.select(surface, probes, max_probes)
        chosen, w, sky = selection.chosen, selection.weights, selection.sky
        max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(chosen)}
        placements = []
        for pos, i in enumerate(order):
            if pos + 1 < len(order):
                j = order[pos + 1]
                key, words = order_reason(self.order, es.get(i).keys, es.get(j).keys)
                words = f"{words} (ahead of {probes.volumes[j].path})"
            else:
                key, words = "-", "last candidate"
            if i not in chosen:
                words += ("; no weight at any point" if not raw[:, pos].max(initial=0.0) > 0
                          else "; beyond --max-probes")
            placements.append(Placement(i, key, words, max_w.get(i, 0.0)))
        return Choice(tuple(placements), tuple(chosen), sky, (self.fill,))


def order_reason(order: KeyOrder, a: Keys, b: Keys) -> tuple[str, str]:
    """(key, words) for why a probe with keys ``a`` comes before one with ``b``."""
    names = order.names
    i = order.first_difference(a, b)
    if i is None:
        return "path", ("tie on every key; path" if names else "by path (order-free sum)")
    name, x, y = names[i], a[i], b[i]
    if name == "importance":
        words = f"importance {-x:g} > {-y:g}"
    elif name == "shape":
        words = "sphere before box"
    elif f"{x:.4g}" != f"{y:.4g}":
        words = f"{name} {x:.4g} < {y:.4g}"
    else:  # keys apart in their last float32 bits: show them as float32 shows them
        words = (f"{name} {np.format_float_positional(F32(x))} < "
                 f"{np.format_float_positional(F32(y))} (float32)")
    return name, ("tie on " + ", ".join(names[:i]) + "; " if i else "") + words


GUIDE_RING_SEGMENTS = 48


# A box's corners indexed by (x, y, z) bits; its 12 edges join corners one bit apart.
CORNER_BITS = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], dtype=np.float64)
_EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit]).T


def box_edges(corners: FloatArray) -> FloatArray:
    """The 12 edges (12, 2, 3) of a box given its corners (8, 3) in `CORNER_BITS` order."""
    return np.stack([corners[_EDGES[0]], corners[_EDGES[1]]], axis=1)


def guide_segments(probe: EngineProbe) -> FloatArray:
    """World line segments (m, 2, 3) that draw the volume: a box's 12 edges, or an
    ellipsoid's three principal rings."""
    half = probe.half if probe.half is not None else probe.reach
    return region_segments(probe.centre, probe.axes, half, probe.round)


def region_segments(centre: FloatArray, axes: FloatArray, half: FloatArray,
                    round: bool) -> FloatArray:
    """World line segments (m, 2, 3) of a box (12 edges) or an ellipsoid (three principal
    rings) with ``half``-extents or semi-axes along the unit rows of ``axes``."""
    half = np.asarray(half, dtype=np.float64)
    if not round:
        return box_edges(centre + ((2 * CORNER_BITS - 1) * half) @ axes)
    theta = np.linspace(0, 2 * np.pi, GUIDE_RING_SEGMENTS + 1)
    rings = []
    for u, v in ((0, 1), (1, 2), (0, 2)):
        ring = (centre + np.outer(np.cos(theta) * half[u], axes[u])
                + np.outer(np.sin(theta) * half[v], axes[v]))
        rings.append(np.stack([ring[:-1], ring[1:]], axis=1))
    return np.concatenate(rings)


def full_region(centre: FloatArray, axes: FloatArray, lo: FloatArray,
                hi: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """The region [lo, hi] (local coordinates along ``axes`` about ``centre``) as (world
    centre, half-extents); None when it is empty or flat on an axis (full nowhere, or on a
    plane only: nothing to draw)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if not np.all(hi > lo):
        return None
    return centre + ((lo + hi) / 2) @ axes, (hi - lo) / 2
