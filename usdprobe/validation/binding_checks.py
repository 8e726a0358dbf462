"""The baked-data checks: RP012 (malformed binding) and RP013 (stale against a fresh bake).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from pxr import Usd

from ..sink.binding import PROBES_REL, RULE, SKY_WEIGHT, WEIGHTS, WEIGHTS_TEXTURE
from ..source.binding_reader import binding_targets, examine_binding, layouts_present
from ..source.probes import has_probe_api
from ..tokens import BINDING_API
from .facts import Issue, StageFacts, _binding_arrays, has_binding_api
from .findings import ERROR
from .registry import check
from .values import element_count, property_types

STALE_TOLERANCE = 1e-4  # SPEC §7 RP013


def _shadowed_instance_root(prim: Usd.Prim) -> str | None:
    """Why a binding on a prim inside a native instance shadows the instance root's, if it does
    (the bound root may be an outer one: nested instances are baked through the outermost)."""
    root = prim.GetParent()
    while root and not root.IsPseudoRoot() and not (root.IsInstance() and has_binding_api(root)):
        root = root.GetParent()
    if not root or root.IsPseudoRoot():
        return None
    source = "another prim"
    for name in (SKY_WEIGHT, WEIGHTS, PROBES_REL):
        prop = prim.GetProperty(name)
        stack = prop.GetPropertyStack(Usd.TimeCode.Default()) if prop else []
        if stack:
            source = str(stack[0].path.GetPrimPath())
            break
    return (f"this prim inside the native instance {root.GetPath()} carries a binding of its own, "
            f"composed from {source} (an internal reference to a baked prim, or an asset baked on "
            "its own), which "
            f"overrides the instance root's constant weights: a renderer shows {source}'s weights "
            "here, wherever the instance is; re-bake (usdprobe uninstances such instances) or bake "
            "with --instancing uninstance")


@check("RP012", "MalformedBinding", ERROR, "binding")
def binding_well_formed(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Malformed binding: weights length ≠ points × targets, elementSize ≠ targets, weights
    outside [0, 1], Σ weights + sky > 1 + 1e-4, no sky weight, indexed binding primvars, or a
    target that is not a probe.

    A ``ReflectionProbeBindingAPI`` prim must hold one weight per target per point (``vertex``)
    or one tuple for the whole prim (``constant``), each in [0, 1], never more than 1 with the
    sky, and target only probes. A bake never writes ``:indices``: an indexed binding primvar
    (a DCC exporter's stale opinion) makes renderers read ``values[indices]``, not the weights.
    What composes is checked, prims inside native instances included: a prototype mesh with a
    binding of its own (composed through an internal reference to a baked prim) overrides its
    instance root's constant weights. The bake's own reader refuses exactly what this check
    reports.
    Fix: re-bake with ``usdprobe bake``; do not edit baked weights by hand.
    """
    path = str(prim.GetPath())
    if any(True for _ in property_types(prim, BINDING_API)):
        return  # RP009 reports the wrongly typed property; its values mean nothing
    if prim.IsInstanceProxy():
        shadowed = _shadowed_instance_root(prim)
        if shadowed is not None:
            yield path, shadowed
    rel_path = f"{path}.{PROBES_REL}"
    for target in binding_targets(prim):
        probe = facts.stage.GetPrimAtPath(target)
        if not probe:
            yield rel_path, f"target <{target}> does not exist; every target must be a probe prim"
        elif not has_probe_api(probe):
            yield rel_path, (f"target <{target}> is a {probe.GetTypeName() or 'typeless'} prim "
                             "without ReflectionProbeAPI; every target must be a probe")
    yield from examine_binding(prim, facts.time, element_count(prim, facts.time),
                               exact=True).problems


@check("RP013", "StaleBinding", ERROR, "binding", stage_wide=True, needs_bake=True)
def binding_up_to_date(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Stale binding (``--check-bake``): the stored weights differ from a fresh bake by > 1e-4.

    The stage is re-baked in memory with the rule recorded in ``reflectionProbe:rule`` and the
    validation's rotation mode; probes or meshes moved since the bake show up here.
    Fix: re-bake, e.g. ``usdprobe bake scene.usda -o scene.probes.usda --rule urp``.
    """
    from ..core.rules import DEFAULT_RULE, RULES

    path = str(prim.GetPath())
    rule_attr = prim.GetAttribute(RULE)
    rule = (rule_attr.Get() if rule_attr else None) or DEFAULT_RULE
    if rule not in RULES:
        yield path, (f"reflectionProbe:rule is {rule!r}, which usdprobe cannot re-bake; "
                     f"available: {', '.join(RULES)}")
        return
    texture = prim.GetAttribute(WEIGHTS_TEXTURE)
    if texture and texture.HasAuthoredValue() and \
            not layouts_present(prim, len(binding_targets(prim)), facts.time):
        return  # texture mode: the weights live in an image
    for time, fresh in facts.fresh_binding(path, rule):
        issue = _stale(prim, path, rule, time, fresh)
        if issue:
            yield path, issue
            return


def _stale(prim: Usd.Prim, path: str, rule: str, time: Usd.TimeCode, fresh) -> str | None:
    """How the binding stored at ``time`` differs from a fresh bake's, or None."""
    stored = _binding_arrays(prim, time)
    if stored is None:
        return None  # malformed: RP012 reports it
    at = "" if time.IsEarliestTime() or time.IsDefault() else f" at time {time.GetValue():g}"
    f_targets, f_weights, f_sky = fresh
    s_targets, s_weights, s_sky = stored
    if s_targets != f_targets:
        return (f"bound to [{', '.join(s_targets)}] but a fresh bake with rule {rule} binds "
                f"[{', '.join(f_targets)}]: re-bake (usdprobe bake --rule {rule})")
    if s_weights.shape != f_weights.shape or s_sky.shape != f_sky.shape:
        return (f"stored weights cover {len(s_sky)} point(s){at}, a fresh bake {len(f_sky)}: "
                f"re-bake (usdprobe bake --rule {rule})")
    diff_w = np.abs(s_weights - f_weights)
    diff_s = np.abs(s_sky - f_sky)
    worst = max(float(diff_w.max(initial=0.0)), float(diff_s.max(initial=0.0)))
    if worst <= STALE_TOLERANCE:
        return None
    if diff_w.size and diff_w.max() >= diff_s.max(initial=0.0):
        i, j = (int(x) for x in np.unravel_index(int(np.argmax(diff_w)), diff_w.shape))
        where = (f"point {i}, slot {j} ({s_targets[j]}): stored {s_weights[i, j]:.6g}, "
                 f"fresh {f_weights[i, j]:.6g}")
    else:
        i = int(np.argmax(diff_s))
        where = f"point {i}, sky: stored {s_sky[i]:.6g}, fresh {f_sky[i]:.6g}"
    return (f"stored weights{at} differ from a fresh bake with rule {rule} by up to {worst:.4g} "
            f"(> {STALE_TOLERANCE:g}; {where}): re-bake (usdprobe bake --rule {rule})")
