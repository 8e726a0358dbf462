"""Unity URP's two rules (SPEC §4): Forward/Deferred (``urp``) and Forward+ — selection,
per-point weights with the shader's thresholds, and why each candidate got its place.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .arrays import FloatArray, FloatingArray
from .box_rules import BoxOrder
from .choice import Choice, Placement, Selection
from .order import KeyOrder, same_size
from .selection import ProbeSet, rank_probes
from .surface import Surface, weigh_by_blocks
from .volumes import ProbeVolume
from .weights import probe_weight

# URP GlobalIllumination.hlsl: a probe is sampled only above 0.01, the sky only below 0.99.
SAMPLE_THRESHOLD = 0.01
SKY_THRESHOLD = 0.99
# URP GlobalIllumination.hlsl: dominance on equal importance needs |Δ diag²| > 1e-4.
DOMINANCE_EPSILON = 1e-4


def _dominance(p0: ProbeVolume, p1: ProbeVolume) -> tuple[bool, bool]:
    """(probe 0 dominates, probe 1 dominates) as the URP shader decides it."""
    dv = p0.diagonal_squared - p1.diagonal_squared
    if p0.importance != p1.importance:
        return p0.importance > p1.importance, p1.importance > p0.importance
    return dv < -DOMINANCE_EPSILON, dv > DOMINANCE_EPSILON


def urp_weights(points: FloatingArray, volumes: Sequence[ProbeVolume]) -> tuple[FloatArray, FloatArray]:
    """Effective URP Forward/Deferred weights for at most two probes (SPEC §4 ``urp``)."""
    n = len(points)
    if not volumes:
        return np.zeros((n, 0)), np.ones(n)
    if len(volumes) > 2:
        raise ValueError(f"urp blends at most two probes, got {len(volumes)}")
    # Blocks: ~1.6× faster on a million points, no mesh-sized temporary.
    return weigh_by_blocks(_urp_block, points, volumes)


def _urp_block(points: FloatingArray, volumes: Sequence[ProbeVolume]) -> tuple[FloatArray, FloatArray]:
    if len(volumes) == 1:
        a0 = probe_weight(points, volumes[0])
        sky = np.subtract(1.0, a0)
        sky[a0 >= SKY_THRESHOLD] = 0.0
        a0[a0 <= SAMPLE_THRESHOLD] = 0.0  # a0 becomes the weight (a fresh array)
        return a0[:, None], sky
    a0 = probe_weight(points, volumes[0])
    a1 = probe_weight(points, volumes[1])
    dom0, dom1 = _dominance(volumes[0], volumes[1])
    w0 = np.minimum(a0, 1.0 - a1) if dom1 else a0
    w1 = np.minimum(a1, 1.0 - a0) if dom0 else a1
    total = w0 + w1
    # The sky uses T before normalisation, and a skipped (≤ 0.01) probe still counts in T.
    w = np.empty((len(total), 2))
    w[:, 0], w[:, 1] = w0, w1
    if total.max(initial=0.0) > 1.0:  # only a tie can exceed 1 (a dominant probe caps T at 1)
        w /= np.maximum(total, 1.0)[:, None]  # x / 1.0 is x: per block is exact
    w[w <= SAMPLE_THRESHOLD] = 0.0
    sky = 1.0 - total
    sky[total >= SKY_THRESHOLD] = 0.0
    return w, sky


def urp_candidates(surface: Surface, probes: ProbeSet, max_probes: int | None) -> tuple[int, ...]:
    """The two best probes overlapping the prim's bounds, by URP's CPU ranking."""
    slots = 2 if max_probes is None else min(2, max_probes)
    candidates = probes.overlapping(surface.lo, surface.hi)
    if len(candidates) <= 1:
        return tuple(candidates[:slots])
    return rank_probes(surface, probes, candidates, slots).order


def urp_select(surface: Surface, probes: ProbeSet, max_probes: int | None) -> Selection:
    """`urp_candidates` and their weights at the surface's points."""
    chosen = urp_candidates(surface, probes, max_probes)
    return Selection(chosen, *urp_weights(surface.points, [probes.volumes[i] for i in chosen]))


def forward_plus_weights(points: FloatingArray,
                         volumes: Sequence[ProbeVolume]) -> tuple[FloatArray, FloatArray]:
    """URP Forward+ front-to-back fill: w = min(a, 1 − T) while T < 0.99 (SPEC §4)."""
    return weigh_by_blocks(_forward_plus_block, points, volumes)


def _forward_plus_block(points: FloatingArray,
                        volumes: Sequence[ProbeVolume]) -> tuple[FloatArray, FloatArray]:
    n = len(points)
    total = np.zeros(n)
    w = np.zeros((n, len(volumes)))
    for slot, volume in enumerate(volumes):
        open_ = total < SKY_THRESHOLD  # URP stops the cluster loop once T ≥ 0.99
        if not open_.any():
            break
        a = probe_weight(points, volume)
        w[:, slot] = np.where(open_, np.minimum(a, 1.0 - total), 0.0)
        total += w[:, slot]
    sky = np.where(total < SKY_THRESHOLD, 1.0 - total, 0.0)
    return w, sky


def forward_plus_select(surface: Surface, probes: ProbeSet, max_probes: int | None) -> Selection:
    """Candidates in the stage's Forward+ order that weigh > 0 at some point of the prim,
    with their weights (the walk over every candidate already gives them: a probe weighing 0
    everywhere changes no other weight).

    ``max_probes`` keeps only the first N candidates (SPEC §4) before the walk.
    """
    rank = FORWARD_PLUS.probes(probes).rank
    candidates = sorted(probes.overlapping(surface.lo, surface.hi), key=rank.__getitem__)
    candidates = candidates[:max_probes]
    w, sky = forward_plus_weights(surface.points, [probes.volumes[i] for i in candidates])
    used = w.max(axis=0, initial=0.0) > 0 if len(w) else np.zeros(len(candidates), bool)
    return Selection(tuple(i for i, keep in zip(candidates, used, strict=True) if keep),
                     np.ascontiguousarray(w[:, used]), sky)


def _fmt(value: float) -> str:
    return f"{value:.4g}"


def urp_reason(a: ProbeVolume, b: ProbeVolume, area_a: float, area_b: float) -> tuple[str, str]:
    """(key, words) for why probe volume ``a`` ranks ahead of ``b`` under URP's CPU keys."""
    if a.importance != b.importance:
        return "importance", f"importance {a.importance} > {b.importance}"
    if not same_size(a.volume, b.volume):
        return "volume", f"tie on importance; volume {_fmt(a.volume)} < {_fmt(b.volume)}"
    if not same_size(area_a, area_b):
        return "area", f"tie on importance and volume; area {_fmt(area_a)} > {_fmt(area_b)}"
    return "path", "tie on importance, volume and area; path"


def forward_plus_reason(a: ProbeVolume, b: ProbeVolume) -> tuple[str, str]:
    """(key, words) for why ``a`` comes before ``b`` in the stage's Forward+ order."""
    if a.importance != b.importance:
        return "importance", f"importance {a.importance} > {b.importance}"
    if not same_size(a.diagonal_squared, b.diagonal_squared):
        return "diagonal", (f"tie on importance; |diag|² {_fmt(a.diagonal_squared)} < "
                            f"{_fmt(b.diagonal_squared)}")
    return "path", "tie on importance and |diag|²; path"


def urp_explain(surface: Surface, probes: ProbeSet, max_probes: int | None,
                areas: dict[int, float]) -> Choice:
    """Every candidate in URP's CPU order, the key that put it ahead of the next, and the
    two kept (``areas``: the area of the prim inside each candidate's box)."""
    overlapping = probes.overlapping(surface.lo, surface.hi)
    order = list(rank_probes(surface, probes, overlapping).order) if overlapping else []
    chosen, w, sky = _fields(urp_select(surface, probes, max_probes))
    max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(chosen)}
    slots = 2 if max_probes is None else min(2, max_probes)
    placements = []
    for pos, i in enumerate(order):
        if pos + 1 < len(order):
            j = order[pos + 1]
            key, words = urp_reason(probes.volumes[i], probes.volumes[j], areas[i], areas[j])
            words = f"{words} (ahead of {probes.volumes[j].path})"
        else:
            key, words = "-", "last candidate"
        if pos >= slots:
            words += f"; not selected: urp keeps {slots}"
        placements.append(Placement(i, key, words, max_w.get(i)))
    return Choice(tuple(placements), tuple(chosen), sky, ())


def forward_plus_explain(surface: Surface, probes: ProbeSet, max_probes: int | None,
                         areas: dict[int, float]) -> Choice:
    """Every candidate in the stage's Forward+ order, and why one gets no weight."""
    overlapping = set(probes.overlapping(surface.lo, surface.hi))
    order = [i for i in FORWARD_PLUS.probes(probes).order if i in overlapping]
    walked = order[:max_probes]
    w, sky = forward_plus_weights(surface.points, [probes.volumes[i] for i in walked])
    max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(walked)}
    notes = ["Forward+ walks the probes in the stage's order (importance ↓, |diag|² ↑, "
             "path) while the running total T < 0.99; each takes min(a, 1 − T)"]
    if max_probes is not None and len(order) > max_probes:
        notes.append(f"--max-probes {max_probes}: only the first {max_probes} candidates are walked")
    placements = []
    for pos, i in enumerate(order):
        if pos + 1 < len(order):
            nxt = probes.volumes[order[pos + 1]]
            key, words = forward_plus_reason(probes.volumes[i], nxt)
            words = f"{words} (ahead of {nxt.path})"
        else:
            key, words = "-", "last in the stage order"
        if i not in max_w:
            words = f"{words}; beyond --max-probes"
        elif max_w[i] == 0:
            a = probe_weight(surface.points, probes.volumes[i])
            why = ("a = 0 at every point" if not a.max(initial=0.0) > 0 else
                   f"the probes before it already reach T ≥ {SKY_THRESHOLD} where a > 0")
            words = f"{words}; no weight: {why}"
        placements.append(Placement(i, key, words, max_w.get(i)))
    chosen = forward_plus_select(surface, probes, max_probes).chosen
    return Choice(tuple(placements), chosen, sky, tuple(notes))


def _fields(selection: Selection) -> tuple[tuple[int, ...], FloatArray, FloatArray]:
    return selection.chosen, selection.weights, selection.sky


# URP's CPU ranking (SPEC §4) orders a prim's candidates by importance, then volume (relative
# tie), then the area inside, which is the prim's own; RP010 compares the first two.
URP = BoxOrder("urp", KeyOrder(("importance", "volume"), (True, False), (False, True),
                               "importance and volume"), ("importance", "volume"), "a urp rule")
# URP ForwardLights.cs sorts visible probes by importance, then bounds extents sqrMagnitude;
# the path is the SPEC's deterministic stand-in for engine order.
FORWARD_PLUS = BoxOrder("urp-forward-plus",
                        KeyOrder(("importance", "|diag|²"), (True, False), (False, True),
                                 "importance and |diag|²"), ("importance", "diagonal_squared"),
                        "a urp rule")
