"""Reads a baked binding back as numbers, whichever primvar layout wrote it (SPEC §2), and
says what is malformed about it.

Every part of usdprobe that reads a binding (validation, preview, inspect, the incremental
report) calls `read_binding`, so a layout added to the sink is read everywhere at once; RP012
reports `examine_binding`'s problems, so what the reader refuses is exactly what validation
reports: a malformed binding is never read as a valid one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..core.arrays import FloatArray
from ..tokens import (
    INDICES_SUFFIX,
    PROBES_REL,
    SKY_WEIGHT,
    WEIGHTS,
    WEIGHTS_TEXTURE,
    is_binding_property,
    slot_index,
    weight_slot,
)

SUM_TOLERANCE = 1e-4  # SPEC §7 RP012: Σ weights + sky may exceed 1 by this much

Issue = tuple[str, str]  # (prim or property path, message)


@dataclass(frozen=True, slots=True)
class StoredBinding:
    """A binding as authored: ``weights`` (rows, k) and ``sky`` (rows,) as float64, one row
    when every primvar is ``constant``; ``layout`` is ``packed`` or ``slots`` (the one read:
    packed when both are there) or ``none`` (no targets); ``interpolation`` the weights'
    (``constant`` or ``vertex``; the sky's when there are no targets)."""

    targets: tuple[str, ...]
    weights: FloatArray
    sky: FloatArray
    layout: str
    interpolation: str


@dataclass(frozen=True, slots=True)
class BindingRead:
    """What `examine_binding` found: the binding when it is well formed (else None), and
    what is malformed about it, each problem with the property it concerns."""

    binding: StoredBinding | None
    problems: tuple[Issue, ...]


def primvar_values(prim: Usd.Prim, name: str, time: Usd.TimeCode) -> tuple[FloatArray, str, int] | None:
    """(values float64 flat, interpolation, elementSize) of a primvar as stored (its indices
    are not applied: `indexed_primvars` finds those), or None when it is absent, blocked or
    has no value at ``time``."""
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    value = attr.Get(time)
    if value is None:
        return None
    primvar = UsdGeom.Primvar(attr)
    return (np.asarray(value, dtype=np.float64).reshape(-1), str(primvar.GetInterpolation()),
            primvar.GetElementSize())


def binding_targets(prim: Usd.Prim) -> tuple[str, ...]:
    """The probes of the binding in slot order (empty when there is no relationship)."""
    rel = prim.GetRelationship(PROBES_REL)
    return tuple(str(t) for t in rel.GetTargets()) if rel else ()


def binding_times(prim: Usd.Prim) -> tuple[float, ...]:
    """The time samples of the binding's primvars (a ``--frames`` bake), sorted; empty when
    every value is a default."""
    times: set[float] = set()
    k = len(binding_targets(prim))
    for name in (SKY_WEIGHT, WEIGHTS, *(weight_slot(i) for i in range(k))):
        attr = prim.GetAttribute(name)
        if attr:
            times.update(attr.GetTimeSamples())
    return tuple(sorted(times))


def layouts_present(prim: Usd.Prim, k: int, time: Usd.TimeCode) -> tuple[str, ...]:
    """The layouts holding values on ``prim`` for ``k`` targets: ``packed`` (``weights``),
    ``slots`` (``weight0`` … ``weight{k-1}``, all of them), in that order."""
    found = []
    if k and primvar_values(prim, WEIGHTS, time) is not None:
        found.append("packed")
    if k and all(primvar_values(prim, weight_slot(i), time) is not None for i in range(k)):
        found.append("slots")
    return tuple(found)


def indexed_primvars(prim: Usd.Prim, time: Usd.TimeCode) -> list[tuple[str, int, str]]:
    """(primvar name, number of indices, layer) of each binding primvar with indices
    authored (not blocked) on ``prim`` — a bake never writes indices, so these are stale
    opinions (a DCC exporter's) that renderers would apply to the bake's values."""
    found = []
    for name in prim.GetPropertyNames():
        if not name.endswith(INDICES_SUFFIX) or not is_binding_property(name):
            continue
        attr = prim.GetAttribute(name)
        if not attr or not attr.HasAuthoredValue():
            continue
        value = attr.Get(time)
        stack = attr.GetPropertyStack(Usd.TimeCode.Default())
        layer = stack[0].layer.identifier if stack else "?"
        found.append((name.removesuffix(INDICES_SUFFIX), 0 if value is None else len(value), layer))
    return found


def _rows(values: FloatArray, interpolation: str, width: int, count: int | None,
          exact: bool) -> FloatArray | None:
    """(rows, width) for constant (one tuple) or vertex values (``count`` tuples; with
    ``count`` None, as many as the values hold, or none at all when ``exact``); None when
    malformed."""
    if interpolation == UsdGeom.Tokens.constant and len(values) == width:
        return values.reshape(1, width)
    if interpolation == UsdGeom.Tokens.vertex and width and len(values) % width == 0:
        if count is not None and len(values) == count * width:
            return values.reshape(count, width)
        if count is None and not exact:
            return values.reshape(-1, width)
    return None


def _out_of_range(values: FloatArray) -> int | None:
    """The first index of a value outside [0, 1] (NaN included), or None."""
    bad = np.flatnonzero(~((values >= 0) & (values <= 1)))
    return int(bad[0]) if len(bad) else None


def read_binding(prim: Usd.Prim, time: Usd.TimeCode | None = None, count: int | None = None,
                 exact: bool = False) -> StoredBinding | None:
    """The binding on ``prim`` at ``time`` in any layout, or None when it is malformed
    (`examine_binding` says why). ``time`` None reads the defaults."""
    return examine_binding(prim, time, count, exact).binding


def examine_binding(prim: Usd.Prim, time: Usd.TimeCode | None = None, count: int | None = None,
                    exact: bool = False) -> BindingRead:
    """The binding on ``prim`` at ``time`` and what is malformed about it (SPEC §2, §7 RP012):
    no sky; indexed binding primvars; ``weights`` whose elementSize is not the number of
    targets, whose interpolation is neither vertex nor constant or whose length does not fit;
    slot primvars missing, beyond the targets, not plain floats, not sharing the sky's
    interpolation, or disagreeing with ``weights``; values outside [0, 1]; Σ weights + sky
    > 1 + `SUM_TOLERANCE`; targets without weights. (Whether the targets are probes is the
    stage's business: RP012 checks it.)

    ``count`` (points or instances, when known) checks vertex primvars' lengths and
    broadcasts constant ones to it; ``exact``: ``count`` is the prim's element count, None
    meaning it has none, so only constant values fit. Without either a vertex primvar may
    hold any number of tuples and a constant binding has one row. A constant primvar beside
    a vertex one is broadcast (packed layout). ``time`` None reads the defaults.
    """
    time = Usd.TimeCode.Default() if time is None else time
    path = str(prim.GetPath())
    targets = binding_targets(prim)
    k, n = len(targets), count
    problems: list[Issue] = []
    for name, length, layer in indexed_primvars(prim, time):
        short = name.rsplit(":", 1)[1]
        problems.append((f"{path}.{name}{INDICES_SUFFIX}", (
            f"{short} is indexed ({length} indices, authored in {layer}): renderers read "
            f"{short}[indices], not the values as baked; a bake never writes indices, so "
            "these are a stale opinion (an exporter's): re-bake, which blocks them, or remove "
            "them")))
    weights_path, sky_path = f"{path}.{WEIGHTS}", f"{path}.{SKY_WEIGHT}"
    weights = primvar_values(prim, WEIGHTS, time)
    texture = prim.GetAttribute(WEIGHTS_TEXTURE)
    slots_found, slot_rows = _slots(prim, path, k, n, exact, time, problems)
    rows = None
    layout = "none"
    if weights is None:
        rows = slot_rows
        layout = "slots" if slot_rows is not None else "none"
        if k and slot_rows is None and not slots_found and \
                not (texture and texture.HasAuthoredValue()):
            problems.append((weights_path, (
                f"the binding has {k} target(s) but no weights; a bake writes {k} weight(s) per "
                f"point (elementSize {k}), or one primvar per slot ({weight_slot(0)} … "
                f"{weight_slot(k - 1)})")))
    else:
        values, interpolation, element_size = weights
        if k == 0:
            problems.append((weights_path, (
                f"the binding has no targets but weights holds {len(values)} value(s); a "
                "sky-only prim has no weights (a bake blocks them)")))
        elif element_size != k:
            problems.append((weights_path, (
                f"elementSize is {element_size} but the binding has {k} target(s); "
                f"elementSize must equal the number of targets ({k})")))
        elif interpolation not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.constant):
            problems.append((weights_path, (
                f"interpolation is {interpolation}; weights are vertex (one tuple per point) "
                "or constant (one tuple)")))
        else:
            rows = _rows(values, interpolation, k, n, exact)
            if rows is None:
                problems.append((weights_path, (
                    f"{interpolation} weights have {len(values)} values; "
                    f"{_expected(prim, interpolation, k, n, targets=True)}")))
        bad = _out_of_range(values)
        if bad is not None:
            problems.append((weights_path, (
                f"weights[{bad}] is {values[bad]:g}, outside [0, 1]; every weight must be in "
                "[0, 1]")))
            rows = None
        layout = "packed" if rows is not None else layout
    if rows is not None and slot_rows is not None and weights is not None:
        if rows.shape[1] == slot_rows.shape[1] and \
                (len(rows) == len(slot_rows) or 1 in (len(rows), len(slot_rows))):
            common = np.broadcast_shapes(rows.shape, slot_rows.shape)
            a, b = np.broadcast_to(rows, common), np.broadcast_to(slot_rows, common)
            if np.abs(a - b).max(initial=0.0) > 1e-6:
                i, j = (int(x) for x in np.unravel_index(int(np.argmax(np.abs(a - b))), common))
                problems.append((f"{path}.{weight_slot(j)}", (
                    f"at point {i} {weight_slot(j)} is {b[i, j]:g} but weights holds "
                    f"{a[i, j]:g}; both layouts must hold the same values")))
    sky = primvar_values(prim, SKY_WEIGHT, time)
    sky_rows = None
    if sky is None:
        problems.append((sky_path, (
            "the binding has no skyWeight; a bake writes one (constant 1 on a prim no probe "
            "reaches)")))
    else:
        values, interpolation, element_size = sky
        if element_size != 1:
            problems.append((sky_path, f"elementSize is {element_size}; skyWeight holds one "
                                       "float per point (1)"))
        else:
            sky_rows = _rows(values, interpolation, 1, n, exact)
            if sky_rows is None:
                problems.append((sky_path, (
                    f"{interpolation} skyWeight has {len(values)} values; "
                    f"{_expected(prim, interpolation, 1, n)}")))
            elif (bad := _out_of_range(values)) is not None:
                problems.append((sky_path, f"skyWeight[{bad}] is {values[bad]:g}, outside [0, 1]"))
                sky_rows = None
    if rows is not None and sky_rows is not None and len(rows) != len(sky_rows) and \
            1 not in (len(rows), len(sky_rows)):
        problems.append((sky_path, (
            f"skyWeight has {len(sky_rows)} tuples but the weights {len(rows)}; both are per "
            "point (or one is constant)")))
        sky_rows = None
    if rows is not None and k:
        length = max(len(rows), len(sky_rows) if sky_rows is not None else 1)
        total = np.broadcast_to(rows, (length, k)).sum(axis=1)
        if sky_rows is not None:
            total = total + np.broadcast_to(sky_rows[:, 0], (length,))
        if np.any(total > 1 + SUM_TOLERANCE):
            i = int(np.argmax(total))
            where = weights_path if weights is not None else f"{path}.{weight_slot(0)}"
            row = np.broadcast_to(rows, (length, k))[i]
            problems.append((where, (
                f"at point {i} the weights {_values_text(row)} plus the sky sum to "
                f"{total[i]:.6g} > 1 (+{SUM_TOLERANCE:g}); weights and sky together must not "
                "exceed 1")))
    if problems or sky is None or sky_rows is None or (k and rows is None):
        return BindingRead(None, tuple(problems))
    if k == 0 or rows is None:
        rows, interpolation = np.zeros((len(sky_rows), 0)), sky[1]
    elif layout == "packed" and weights is not None:
        interpolation = weights[1]
    else:
        interpolation = "constant" if len(rows) == 1 and sky[1] == "constant" else "vertex"
    length = max(len(rows), len(sky_rows))
    if count is not None and length == 1 and count != 1:
        length = count
    weights_out = np.broadcast_to(rows, (length, k))
    sky_out = np.broadcast_to(sky_rows[:, 0], (length,))
    return BindingRead(StoredBinding(targets, np.array(weights_out, dtype=np.float64),
                                     np.array(sky_out, dtype=np.float64), layout,
                                     str(interpolation)), ())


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


def _values_text(values: FloatArray) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in values) + ")"


def _slots(prim: Usd.Prim, path: str, k: int, n: int | None, exact: bool, time: Usd.TimeCode,
           problems: list[Issue]) -> tuple[bool, FloatArray | None]:
    """The slots layout (SPEC §2): ``weight0 … weight{k-1}`` all there, plain floats
    (elementSize 1), one interpolation shared with ``skyWeight``, one value per element (or
    one), in [0, 1]; no slot beyond the targets. Appends its problems; returns (whether any
    slot primvar holds a value, the rows (n or 1, k) or None)."""
    slots: dict[int, str] = {}
    for name in prim.GetPropertyNames():
        index = slot_index(name)
        if index is not None and primvar_values(prim, name, time) is not None:
            slots[index] = name
    if not slots:
        return False, None
    for slot in sorted(i for i in slots if i >= k):
        problems.append((f"{path}.{slots[slot]}", (
            f"slot primvar {slots[slot]} but the binding has {k} target(s); slots run from "
            f"{weight_slot(0)} to weight{k - 1}" if k else
            f"slot primvar {slots[slot]} but the binding has no targets; a sky-only prim has "
            "no weights")))
    missing = [weight_slot(i) for i in range(k) if i not in slots]
    if missing:
        problems.append((f"{path}.{missing[0]}", (
            f"the binding has {k} target(s) but no {missing[0]}; the slots layout has one "
            f"primvar per target ({weight_slot(0)} … {weight_slot(k - 1)})")))
        return True, None
    if not k:
        return True, None
    sky = primvar_values(prim, SKY_WEIGHT, time)
    columns = []
    for slot in range(k):
        name = weight_slot(slot)
        found = primvar_values(prim, name, time)
        assert found is not None  # every slot up to k holds a value (`slots`, `missing` above)
        values, interpolation, element_size = found
        short = name.rsplit(":", 1)[1]
        if element_size != 1:
            problems.append((f"{path}.{name}", f"elementSize is {element_size}; a slot primvar "
                                               "holds one float (1)"))
            return True, None
        if sky is not None and interpolation != sky[1]:
            problems.append((f"{path}.{name}", (
                f"interpolation is {interpolation} but skyWeight's is {sky[1]}; slot primvars "
                "share skyWeight's interpolation")))
            return True, None
        column = _rows(values, interpolation, 1, n, exact)
        if column is None:
            problems.append((f"{path}.{name}", (
                f"{interpolation} {short} has {len(values)} values; "
                f"{_expected(prim, interpolation, 1, n)}")))
            return True, None
        bad = _out_of_range(values)
        if bad is not None:
            problems.append((f"{path}.{name}", (
                f"{short}[{bad}] is {values[bad]:g}, outside [0, 1]; every weight must be in "
                "[0, 1]")))
            return True, None
        columns.append(column[:, 0])
    if len({len(c) for c in columns}) > 1:  # no sky to share an interpolation with
        problems.append((f"{path}.{weight_slot(0)}", (
            "slot primvars hold different numbers of values; slot primvars share one "
            "interpolation")))
        return True, None
    return True, np.column_stack(columns)
