"""The baked-data checks: RP012 (malformed binding) and RP013 (stale against a fresh bake).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from pxr import Usd, UsdGeom

from ..sink.binding import PROBES_REL, RULE, SKY_WEIGHT, WEIGHTS, WEIGHTS_TEXTURE
from ..source.binding_reader import binding_targets, layouts_present, primvar_values
from ..source.probes import has_probe_api
from ..tokens import BINDING_API, slot_index, weight_slot
from .facts import Issue, StageFacts, _binding_arrays, has_binding_api
from .findings import ERROR
from .registry import check
from .values import element_count, format_values, property_types

SUM_TOLERANCE = 1e-4  # SPEC §7 RP012: Σ weights + sky may exceed 1 by this much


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


_primvar = primvar_values


def _rows(values: np.ndarray, interpolation: str, k: int, n: int | None) -> np.ndarray | None:
    """Values as (n, k) when they are well formed for n elements, else None."""
    if k == 0:
        return None
    if interpolation == UsdGeom.Tokens.constant and len(values) == k:
        return np.broadcast_to(values.reshape(1, k), (n if n is not None else 1, k))
    if interpolation == UsdGeom.Tokens.vertex and n is not None and len(values) == n * k:
        return values.reshape(n, k)
    return None


@check("RP012", "MalformedBinding", ERROR, "binding")
def binding_well_formed(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Malformed binding: weights length ≠ points × targets, elementSize ≠ targets, weights
    outside [0, 1], Σ weights + sky > 1 + 1e-4, or a target that is not a probe.

    A ``ReflectionProbeBindingAPI`` prim must hold one weight per target per point (``vertex``)
    or one tuple for the whole prim (``constant``), each in [0, 1], never more than 1 with the
    sky, and target only probes. What composes is checked, prims inside native instances
    included: a prototype mesh with a binding of its own (composed through an internal
    reference to a baked prim) overrides its instance root's constant weights.
    Fix: re-bake with ``usdprobe bake``; do not edit baked weights by hand.
    """
    path = str(prim.GetPath())
    if any(True for _ in property_types(prim, BINDING_API)):
        return  # RP009 reports the wrongly typed property; its values mean nothing
    if prim.IsInstanceProxy():
        shadowed = _shadowed_instance_root(prim)
        if shadowed is not None:
            yield path, shadowed
    rel = prim.GetRelationship(PROBES_REL)
    targets = list(rel.GetTargets()) if rel else []
    rel_path = f"{path}.{PROBES_REL}"
    for target in targets:
        probe = facts.stage.GetPrimAtPath(target)
        if not probe:
            yield rel_path, f"target <{target}> does not exist; every target must be a probe prim"
        elif not has_probe_api(probe):
            yield rel_path, (f"target <{target}> is a {probe.GetTypeName() or 'typeless'} prim "
                             "without ReflectionProbeAPI; every target must be a probe")
    k = len(targets)
    n = element_count(prim, facts.time)
    weights_path, sky_path = f"{path}.{WEIGHTS}", f"{path}.{SKY_WEIGHT}"
    weights = _primvar(prim, WEIGHTS, facts.time)
    texture = prim.GetAttribute(WEIGHTS_TEXTURE)
    rows = None
    slot_rows = yield from _slot_issues(prim, path, k, n, facts.time)
    if weights is None:
        rows = slot_rows
        if k and slot_rows is None and not _has_slots(prim, facts.time) and \
                not (texture and texture.HasAuthoredValue()):
            yield weights_path, (f"the binding has {k} target(s) but no weights; a bake writes "
                                 f"{k} weight(s) per point (elementSize {k}), or one primvar per "
                                 f"slot ({weight_slot(0)} … {weight_slot(k - 1)})")
    else:
        values, interpolation, element_size = weights
        if element_size != max(k, 1) or (k == 0 and len(values)):
            yield weights_path, (f"elementSize is {element_size} but the binding has {k} target(s); "
                                 f"elementSize must equal the number of targets ({k})")
        elif interpolation not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.constant):
            yield weights_path, (f"interpolation is {interpolation}; weights are vertex (one tuple "
                                 "per point) or constant (one tuple)")
        else:
            rows = _rows(values, interpolation, k, n)
            if rows is None:
                yield weights_path, (f"{interpolation} weights have {len(values)} values; "
                                     f"{_expected(prim, interpolation, k, n, targets=True)}")
        if len(values) and not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield weights_path, (f"weights[{bad}] is {values[bad]:g}, outside [0, 1]; every weight "
                                 "must be in [0, 1]")
            rows = None
    if rows is not None and slot_rows is not None and rows.shape == slot_rows.shape and \
            np.abs(rows - slot_rows).max(initial=0.0) > 1e-6:
        i, j = (int(x) for x in np.unravel_index(int(np.argmax(np.abs(rows - slot_rows))), rows.shape))
        yield f"{path}.{weight_slot(j)}", (f"at point {i} {weight_slot(j)} is {slot_rows[i, j]:g} but "
                                          f"weights holds {rows[i, j]:g}; both layouts must hold "
                                          "the same values")
    sky = _primvar(prim, SKY_WEIGHT, facts.time)
    sky_rows = None
    if sky is not None:
        values, interpolation, _ = sky
        sky_rows = _rows(values, interpolation, 1, n)
        if sky_rows is None:
            yield sky_path, (f"{interpolation} skyWeight has {len(values)} values; "
                             f"{_expected(prim, interpolation, 1, n)}")
        elif not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield sky_path, f"skyWeight[{bad}] is {values[bad]:g}, outside [0, 1]"
            sky_rows = None
    if rows is not None:
        total = rows.sum(axis=1) + (sky_rows[:, 0] if sky_rows is not None and
                                    len(sky_rows) == len(rows) else 0.0)
        if np.any(total > 1 + SUM_TOLERANCE):
            i = int(np.argmax(total))
            where = weights_path if weights is not None else f"{path}.{weight_slot(0)}"
            yield where, (f"at point {i} the weights {format_values(rows[i])} plus the sky sum to "
                          f"{total[i]:.6g} > 1 (+{SUM_TOLERANCE:g}); weights and sky together "
                          "must not exceed 1")


def _expected(prim: Usd.Prim, interpolation: str, k: int, n: int | None,
              targets: bool = False) -> str:
    """What a primvar of ``k`` values a tuple (``targets``: one per target) should hold on
    ``prim`` (``n`` elements, None when it has no points or instances to count), in words."""
    tuples = "one value" if k == 1 else f"one tuple of {k}"
    if interpolation == UsdGeom.Tokens.constant:
        return f"expected {k} ({tuples} for the whole prim)"
    if n is None:
        what = ("its points are not an array of 3-vectors" if prim.IsA(UsdGeom.PointBased) else
                f"a {prim.GetTypeName() or 'typeless'} prim has no points or instances")
        return f"{what}, so a vertex binding has nothing to follow: expected constant, {k} value(s)"
    per = "point" if not prim.IsA(UsdGeom.PointInstancer) else "instance"
    count = f"{n} {per}s × {k} targets = {n * k}" if targets else f"{n} ({tuples} per {per})"
    return f"expected {count}"


def _has_slots(prim: Usd.Prim, time: Usd.TimeCode) -> bool:
    return any(primvar_values(prim, name, time) is not None
               for name in prim.GetPropertyNames() if slot_index(name) is not None)


def _slot_issues(prim: Usd.Prim, path: str, k: int, n: int | None, time: Usd.TimeCode):
    """Issues of the slots layout (SPEC §2): ``weight0 … weight{k-1}`` all there, plain
    floats (elementSize 1), one interpolation shared with ``skyWeight``, one value per
    element (or one), in [0, 1]; no slot beyond the targets. Returns the rows (n, k) or None."""
    slots: dict[int, str] = {}
    for name in prim.GetPropertyNames():
        index = slot_index(name)
        if index is not None and primvar_values(prim, name, time) is not None:
            slots[index] = name
    if not slots:
        return None
    for slot in sorted(i for i in slots if i >= k):
        yield f"{path}.{slots[slot]}", (f"slot primvar {slots[slot]} but the binding has {k} target(s); "
                                        f"slots run from {weight_slot(0)} to weight{k - 1}" if k else
                                        f"slot primvar {slots[slot]} but the binding has no targets; "
                                        "a sky-only prim has no weights")
    missing = [weight_slot(i) for i in range(k) if i not in slots]
    if missing:
        yield f"{path}.{missing[0]}", (f"the binding has {k} target(s) but no {missing[0]}; the slots "
                                       f"layout has one primvar per target ({weight_slot(0)} … "
                                       f"{weight_slot(k - 1)})")
        return None
    sky = primvar_values(prim, SKY_WEIGHT, time)
    columns = []
    for slot in range(k):
        name = weight_slot(slot)
        values, interpolation, element_size = primvar_values(prim, name, time)
        if element_size != 1:
            yield f"{path}.{name}", f"elementSize is {element_size}; a slot primvar holds one float (1)"
            return None
        if sky is not None and interpolation != sky[1]:
            yield f"{path}.{name}", (f"interpolation is {interpolation} but skyWeight's is {sky[1]}; "
                                     "slot primvars share skyWeight's interpolation")
            return None
        column = _rows(values, interpolation, 1, n)
        if column is None:
            yield f"{path}.{name}", (f"{interpolation} {name.rsplit(':', 1)[1]} has {len(values)} "
                                     f"values; {_expected(prim, interpolation, 1, n)}")
            return None
        if not np.all((values >= 0) & (values <= 1)):
            bad = int(np.flatnonzero(~((values >= 0) & (values <= 1)))[0])
            yield f"{path}.{name}", (f"{name.rsplit(':', 1)[1]}[{bad}] is {values[bad]:g}, outside "
                                     "[0, 1]; every weight must be in [0, 1]")
            return None
        columns.append(column[:, 0])
    return np.column_stack(columns)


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
