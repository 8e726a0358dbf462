"""Explain a prim's binding under a SPEC §9 engine rule: the rule's own order keys and fill."""

from __future__ import annotations

import numpy as np

from ..core.area import area_inside_box
from ..core.engines.mapping import EngineProbe, engine_set
from ..core.rules import ENGINE_RULE_OBJECTS
from ..core.selection import ProbeSet, same_size
from ..core.surface import Surface

# The names of each rule's order keys, in EngineProbe.keys order (the path comes last).
KEY_NAMES = {"hdrp": ("importance", "volume", "shape"), "godot": ("half-diagonal",),
             "eevee": ("volume", "centre x", "centre y", "centre z"), "bevy": ()}
FILL = {
    "hdrp": "hdrp fills front to back: each probe takes min(w, 1 − H) of what is left "
            "(w = smoothstep(α)·weight); the sky takes 1 − H",
    "godot": "godot adds what exceeds the running maximum: w = max(0, b − A); the sky takes 1 − A",
    "eevee": "eevee picks one probe per sample; the bake writes the expectation, "
             "max(0, s − the best earlier score), and the world probe (sky) takes 1 − max s",
    "bevy": "bevy sums its probes (the order only names slots): the environment takes 1 − T "
            "while T < 0.9999, else every weight is divided by T",
}


def engine_reason(rule: str, a: EngineProbe, b: EngineProbe) -> tuple[str, str]:
    """(key, words) for why ``a`` comes before ``b`` in the rule's order."""
    for i, (name, x, y) in enumerate(zip(KEY_NAMES[rule], a.keys, b.keys, strict=True)):
        if same_size(x, y):
            continue
        if name == "importance":
            words = f"importance {-x:g} > {-y:g}"
        elif name == "shape":
            words = "sphere before box"
        else:
            words = f"{name} {x:.4g} < {y:.4g}"
        return name, ("tie on " + ", ".join(KEY_NAMES[rule][:i]) + "; " if i else "") + words
    return "path", ("tie on every key; path" if KEY_NAMES[rule] else "by path (order-free sum)")


def explain_engine_surface(surface: Surface, probes: ProbeSet, rule_name: str,
                           max_probes: int | None):
    """(candidates, notes) like `explain.explain_surface`, for an engine rule."""
    from .explain import Candidate  # explain imports this module for its engine branch

    engine = ENGINE_RULE_OBJECTS[rule_name]
    es = engine_set(probes, rule_name, engine.mapper)
    order = es.overlapping(surface.lo, surface.hi)
    raw, _ = engine.kernel(np.asarray(surface.points), [es.records[i] for i in order]) \
        if order else (np.zeros((len(surface.points), 0)), None)
    chosen = engine.select(surface, probes, max_probes)
    w, sky = engine.weigh(surface.points, [probes.volumes[i] for i in chosen])
    max_w = {i: float(w[:, s].max(initial=0.0)) for s, i in enumerate(chosen)}
    triangles = surface.triangle_corners
    candidates = []
    for pos, i in enumerate(order):
        v = probes.volumes[i]
        if pos + 1 < len(order):
            j = order[pos + 1]
            key, words = engine_reason(rule_name, es.records[i], es.records[j])
            words = f"{words} (ahead of {probes.volumes[j].path})"
        else:
            key, words = "-", "last candidate"
        if i not in chosen:
            words += ("; no weight at any point" if not raw[:, pos].max(initial=0.0) > 0
                      else "; beyond --max-probes")
        slot = chosen.index(i) if i in chosen else None
        candidates.append(Candidate(v.path, v.importance, v.volume,
                                    area_inside_box(triangles, v), v.diagonal_squared,
                                    v.blend_distance, pos + 1, slot, slot is not None, key, words,
                                    max_w.get(i, 0.0)))
    notes = [FILL[rule_name]]
    if len(sky):
        notes.append(f"sky weight from {float(sky.min()):.3g} to {float(sky.max()):.3g}")
    return tuple(candidates), tuple(notes)
