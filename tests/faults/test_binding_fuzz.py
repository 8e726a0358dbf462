"""Hypothesis fuzzing of the binding reader and RP012 (issue 25): random bindings in every
layout — element sizes, interpolations, lengths, values in and out of [0, 1], stale opinions
in a weaker layer under (or blocked by) the bake's layer, and stale or hostile ``:indices`` —
checked against an oracle that reads what a renderer reads (USD's flattened primvars).

Properties: `read_binding` and RP012 never raise; a binding the oracle finds malformed is
reported by RP012 and refused by the reader (never read as valid); a well-formed one is read
exactly as a renderer sees it, and RP012 says nothing. Bounded and derandomised.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pxr import Sdf, Usd, UsdGeom, Vt

from usdprobe.source.binding_reader import read_binding
from usdprobe.tokens import SKY_WEIGHT, WEIGHTS, weight_slot
from usdprobe.validation.binding_checks import binding_well_formed
from usdprobe.validation.facts import StageFacts

SUM_TOLERANCE = 1e-4  # SPEC §7 RP012
VALUES = [0.0, 0.25, 0.5, 1.0, 0.0, 0.5]  # mostly valid
HOSTILE = [-0.5, 1.5, math.nan, math.inf, 1e30]
value = st.one_of(*[st.sampled_from(VALUES)] * 6, st.sampled_from(HOSTILE))
INTERPOLATIONS = ["vertex", "constant", "vertex", "constant", "uniform", "faceVarying"]

# One primvar's opinions: where its values are (the bake's layer, the weaker input, both,
# or blocked by the bake over the input's), its shape and its indices (none, or a stale
# array in either layer, in range or not).
primvar = st.fixed_dictionaries({
    "where": st.sampled_from(["strong", "strong", "weak", "both", "blocked"]),
    "interpolation": st.sampled_from(INTERPOLATIONS),
    "length": st.sampled_from(["right", "right", "right", "other"]),
    "other_length": st.integers(0, 9),
    "element_size": st.sampled_from([None, None, None, 1, 2, 3]),  # None: the right one
    "values": st.lists(value, min_size=12, max_size=12),
    "indices": st.sampled_from([None, None, None, "weak", "strong", "blocked"]),
    "index_values": st.lists(st.integers(-1, 4), min_size=1, max_size=12),
})

binding = st.fixed_dictionaries({
    "points": st.integers(1, 4),
    "targets": st.integers(0, 3),
    "layout": st.sampled_from(["packed", "slots", "both", "none"]),
    "weights": primvar,
    "slots": st.lists(primvar, min_size=4, max_size=4),
    "slot_count": st.sampled_from([None, None, None, -1, 1]),  # None: k; or one fewer / more
    "sky": primvar,
    "sky_missing": st.sampled_from([False] * 5 + [True]),
    # About half the cases are made well formed but for their stale opinions (values under
    # the bake's in the input, indices blocked by it), so both outcomes are well exercised.
    "clean": st.booleans(),
    "clean_interpolation": st.sampled_from(["vertex", "constant"]),
})


def _cleaned(spec: dict, interpolation: str) -> dict:
    """``spec`` well formed: the bake's values in [0, 0.25] (Σ ≤ 1 for three slots and the
    sky), in ``interpolation``, the right length and size, any stale indices blocked."""
    return {**spec, "interpolation": interpolation, "length": "right", "element_size": None,
            "where": "both" if spec["where"] == "both" else "strong",
            "values": [min(abs(v), 0.25) if v == v else 0.0 for v in spec["values"]],
            "indices": None if spec["indices"] is None else "blocked"}


def _author(strong: Sdf.Layer, weak: Sdf.Layer, path: str, name: str, spec: dict,
            width: int, n: int) -> None:
    """One primvar's opinions, as ``spec`` says, ``width`` floats a point on ``n`` points."""
    interpolation = spec["interpolation"]
    element_size = spec["element_size"] or width or 1
    right = width if interpolation == "constant" else n * width
    length = right if spec["length"] == "right" else spec["other_length"]
    values = Vt.FloatArray([float(v) for v in spec["values"][:length]] +
                           [0.0] * max(0, length - len(spec["values"])))
    layers = {"strong": [strong], "weak": [weak], "both": [weak, strong], "blocked": [weak]}
    for layer in layers[spec["where"]]:
        attr = Sdf.AttributeSpec(layer.GetPrimAtPath(path), name, Sdf.ValueTypeNames.FloatArray)
        attr.default = values if layer is strong or spec["where"] != "both" else \
            Vt.FloatArray([0.5] * len(values))  # the input's stale values, under the bake's
        attr.SetInfo("interpolation", interpolation)
        attr.SetInfo("elementSize", element_size)
    if spec["where"] == "blocked":
        Sdf.AttributeSpec(strong.GetPrimAtPath(path), name,
                          Sdf.ValueTypeNames.FloatArray).default = Sdf.ValueBlock()
    if spec["indices"] is not None:
        where = weak if spec["indices"] in ("weak", "blocked") else strong
        Sdf.AttributeSpec(where.GetPrimAtPath(path), f"{name}:indices",
                          Sdf.ValueTypeNames.IntArray).default = Vt.IntArray(spec["index_values"])
        if spec["indices"] == "blocked":
            Sdf.AttributeSpec(strong.GetPrimAtPath(path), f"{name}:indices",
                              Sdf.ValueTypeNames.IntArray).default = Sdf.ValueBlock()


def _stage(case: dict) -> tuple[Usd.Stage, Usd.Prim, int, int]:
    n, k = case["points"], case["targets"]
    if case["clean"]:
        shared = case["clean_interpolation"]
        weights = _cleaned(case["weights"], shared)
        width = max(k, 1)
        # Both layouts hold the same values: slot i is the packed array's column i.
        slots = [{**_cleaned(slot, shared), "values": weights["values"][i::width]}
                 for i, slot in enumerate(case["slots"])]
        case = {**case, "weights": weights, "slots": slots, "slot_count": None,
                "sky": _cleaned(case["sky"], shared), "sky_missing": False}
    weak, strong = Sdf.Layer.CreateAnonymous("input"), Sdf.Layer.CreateAnonymous("bake")
    strong.subLayerPaths.append(weak.identifier)
    for i in range(3):  # the probes, in the input
        spec = Sdf.CreatePrimInLayer(weak, f"/P{i}")
        spec.specifier, spec.typeName = Sdf.SpecifierDef, "Xform"
        spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["ReflectionProbeAPI"]))
    mesh = Sdf.CreatePrimInLayer(weak, "/M")
    mesh.specifier, mesh.typeName = Sdf.SpecifierDef, "Mesh"
    Sdf.AttributeSpec(mesh, "points", Sdf.ValueTypeNames.Point3fArray).default = \
        Vt.Vec3fArray([(float(i), 0, 0) for i in range(n)])
    over = Sdf.CreatePrimInLayer(strong, "/M")
    over.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["ReflectionProbeBindingAPI"]))
    rel = Sdf.RelationshipSpec(over, "reflectionProbe:probes", custom=False)
    rel.targetPathList.explicitItems = [Sdf.Path(f"/P{i}") for i in range(k)]
    if case["layout"] in ("packed", "both"):
        _author(strong, weak, "/M", WEIGHTS, case["weights"], k, n)
    if case["layout"] in ("slots", "both"):
        count = k if case["slot_count"] is None else max(0, k + case["slot_count"])
        for slot in range(count):
            _author(strong, weak, "/M", weight_slot(slot), case["slots"][slot], 1, n)
    if not case["sky_missing"]:
        _author(strong, weak, "/M", SKY_WEIGHT, case["sky"], 1, n)
    stage = Usd.Stage.Open(strong)
    return stage, stage.GetPrimAtPath("/M"), n, k


def _seen(prim: Usd.Prim, name: str):
    """(flat values a renderer reads, interpolation, elementSize, indexed) or None (absent)."""
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    primvar = UsdGeom.Primvar(attr)
    if primvar.IsIndexed():  # malformed whatever the indices hold (a bake writes none)
        return np.zeros(0), str(primvar.GetInterpolation()), primvar.GetElementSize(), True
    values = np.asarray(primvar.ComputeFlattened(), dtype=np.float64)
    return values, str(primvar.GetInterpolation()), primvar.GetElementSize(), False


def _rows(seen, width: int, n: int):
    values, interpolation, element_size, _ = seen
    if element_size != width:
        return None
    if interpolation == "constant" and len(values) == width:
        return values.reshape(1, width)
    if interpolation == "vertex" and len(values) == n * width:
        return values.reshape(n, width)
    return None


def _oracle(prim: Usd.Prim, n: int, k: int):
    """(weights (n, k), sky (n,)) a renderer reads when the binding is well formed (SPEC §2,
    §7 RP012), else None."""
    names = [WEIGHTS, SKY_WEIGHT, *(weight_slot(i) for i in range(5))]
    seen = {name: _seen(prim, name) for name in names}
    present = {name: s for name, s in seen.items() if s is not None}
    if any(s[3] for s in present.values()):
        return None  # indexed: a bake never writes indices
    if any(np.any(~((s[0] >= 0) & (s[0] <= 1))) for s in present.values()):
        return None
    sky = present.get(SKY_WEIGHT)
    sky_rows = None if sky is None else _rows(sky, 1, n)
    if sky_rows is None:
        return None
    slots = {i for i in range(5) if weight_slot(i) in present}
    if k == 0:
        if WEIGHTS in present or slots:
            return None
        return np.zeros((n, 0)), np.broadcast_to(sky_rows[:, 0], (n,))
    packed = None
    if WEIGHTS in present:
        packed = _rows(present[WEIGHTS], k, n)
        if packed is None:
            return None
    slot_rows = None
    if slots:
        if slots != set(range(k)):
            return None
        columns = []
        for i in range(k):
            s = present[weight_slot(i)]
            column = _rows(s, 1, n)
            if column is None or s[1] != sky[1]:
                return None
            columns.append(column[:, 0])
        slot_rows = np.column_stack(columns)
    if packed is None and slot_rows is None:
        return None
    rows = packed if packed is not None else slot_rows
    weights = np.broadcast_to(rows, (n, k))
    if packed is not None and slot_rows is not None and \
            np.abs(weights - np.broadcast_to(slot_rows, (n, k))).max() > 1e-6:
        return None
    sky_all = np.broadcast_to(sky_rows[:, 0], (n,))
    if np.any(weights.sum(axis=1) + sky_all > 1 + SUM_TOLERANCE):
        return None
    return weights, sky_all


@settings(max_examples=400, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=binding)
def test_the_reader_and_rp012_agree_with_what_a_renderer_reads(case):
    stage, prim, n, k = _stage(case)
    expected = _oracle(prim, n, k)
    stored = read_binding(prim, None, n)  # the points known, as validation reads
    findings = list(binding_well_formed(prim, StageFacts(stage)))
    if expected is None:
        assert stored is None, "a malformed binding was read as valid"
        assert findings, "a malformed binding went unreported"
        return
    assert not findings, findings
    assert stored is not None
    weights, sky = expected
    assert stored.targets == tuple(f"/P{i}" for i in range(k))
    np.testing.assert_array_equal(stored.weights, weights)
    np.testing.assert_array_equal(stored.sky, sky)
    lenient = read_binding(prim)  # without a count, as preview reads: the same values
    assert lenient is not None
    np.testing.assert_array_equal(np.broadcast_to(lenient.weights, (n, k)), weights)
