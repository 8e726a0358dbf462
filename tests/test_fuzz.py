"""Property-based fuzzing of the bake and validate with hostile scenes (Hypothesis).

Scenes hold random probes (sizes, blends and importances including 0, negatives, NaN, ±inf,
3e38 and huge integers, attributes left unauthored) and meshes that are good or broken in
one known way (NaN, ±inf or 3e38 points, empty or missing points, indices out of range,
counts that do not add up). Properties: the bake never exits 1; every broken mesh is skipped
with a reason and every good one baked; every weight is in [0, 1] and Σ + sky ≤ 1 + 1e-4;
validate reports RP015 on exactly the meshes the bake skipped. Bounded and derandomised, so
CI runs the same examples in a few seconds.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pxr import Gf, Sdf, UsdGeom
from scenes import new_stage, weights_of

from usdprobe.cli.app import main
from usdprobe.validation.files import validate_files

HOSTILE = [0.0, -1.0, math.nan, math.inf, -math.inf, 3e38, -3e38, 1e-30]
# Mostly ordinary values (so that probes do reach the meshes), sometimes hostile ones.
ordinary = st.floats(-6, 6, allow_nan=False)
number = st.one_of(*[ordinary] * 6, st.sampled_from(HOSTILE))
side = st.floats(1.0, 40.0)
size = st.one_of(*[side] * 6, st.sampled_from(HOSTILE))
importance = st.one_of(st.integers(-3, 3), st.sampled_from([2**31 - 1, -(2**31)]))

probe = st.fixed_dictionaries({  # "unset": the attribute is left unauthored
    "centre": st.tuples(number, number, number),
    "size": st.one_of(st.just("unset"), st.tuples(size, size, size)),
    "offset": st.one_of(*[st.just("unset")] * 4, st.tuples(number, number, number)),
    "blend": st.one_of(st.just("unset"), *[st.floats(0, 3)] * 4, number),
    "importance": st.one_of(st.just("unset"), importance),
})
BROKEN = ["nan", "inf", "empty", "no points", "index out of range", "counts"]
mesh = st.fixed_dictionaries({
    "corner": st.tuples(ordinary, ordinary, ordinary),
    "side": st.floats(0.0, 8.0),
    "kind": st.sampled_from(["good", "good", "huge", *BROKEN]),
})


def _write(path: Path, probes: list[dict], meshes: list[dict]) -> None:
    stage = new_stage(path)
    for i, p in enumerate(probes):
        xform = UsdGeom.Xform.Define(stage, f"/World/Probe{i}")
        xform.AddTranslateOp().Set(Gf.Vec3d(*p["centre"]))
        prim = xform.GetPrim()
        prim.ApplyAPI("ReflectionProbeAPI")
        if p["size"] != "unset":
            prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*p["size"]))
        if p["offset"] != "unset":
            prim.GetAttribute("reflectionProbe:boxOffset").Set(Gf.Vec3f(*p["offset"]))
        if p["blend"] != "unset":
            prim.GetAttribute("reflectionProbe:blendDistance").Set(p["blend"])
        if p["importance"] != "unset":
            prim.GetAttribute("reflectionProbe:importance").Set(p["importance"])
    for i, m in enumerate(meshes):
        x, y, z = m["corner"]
        s = m["side"]
        points = np.array([(x, y, z), (x + s, y, z), (x + s, y, z + s), (x, y, z + s)], "f4")
        counts, indices = [4], [0, 1, 2, 3]
        kind = m["kind"]
        if kind == "nan":
            points[1, 0] = np.nan
        elif kind == "inf":
            points[2, 2] = -np.inf
        elif kind == "huge":
            points[3, 1] = 3e38
        elif kind == "empty":
            points = np.zeros((0, 3), "f4")
        elif kind == "index out of range":
            indices = [0, 1, 2, 9]
        elif kind == "counts":
            counts = [3]
        mesh_prim = UsdGeom.Mesh.Define(stage, f"/World/Mesh{i}")
        if kind != "no points":
            mesh_prim.GetPointsAttr().Set([Gf.Vec3f(*map(float, p)) for p in points])
        mesh_prim.GetFaceVertexCountsAttr().Set(counts)
        mesh_prim.GetFaceVertexIndicesAttr().Set(indices)
        mesh_prim.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    stage.Save()


@pytest.mark.usd_diagnostics_expected
@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(probes=st.lists(probe, max_size=4), meshes=st.lists(mesh, min_size=1, max_size=4))
def test_hostile_scenes_bake_and_validate_consistently(probes, meshes):
    with tempfile.TemporaryDirectory() as folder:
        scene, out = Path(folder) / "scene.usda", Path(folder) / "out.usda"
        _write(scene, probes, meshes)
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main(["bake", str(scene), "-o", str(out), "--json"])
        assert code == 0, stderr.getvalue()
        report = json.loads(stdout.getvalue())
        skipped = {s["path"]: s["reason"] for s in report["skipped"]}
        baked = {p["path"] for p in report["prims"]}
        for i, m in enumerate(meshes):
            path = f"/World/Mesh{i}"
            if m["kind"] in BROKEN:
                assert skipped.get(path), (path, m["kind"], report)
            elif m["kind"] == "good":
                assert path in baked, (path, skipped.get(path))
        layer = Sdf.Layer.FindOrOpen(str(out))
        layer.Reload()
        from pxr import Usd

        stage = Usd.Stage.Open(str(out))
        for path in baked:
            targets, weights, sky = weights_of(stage.GetPrimAtPath(path))
            event(f"a baked mesh with {min(len(targets), 2)}+ probe(s)")
            assert np.isfinite(weights).all() and np.isfinite(sky).all(), path
            assert (weights >= 0).all() and (weights <= 1).all(), (path, weights)
            assert (sky >= 0).all() and (sky <= 1).all(), (path, sky)
            assert (weights.sum(axis=1) + sky <= 1 + 1e-4).all(), (path, weights, sky)
        result = validate_files([str(scene)])
        rp015 = {f.path for f in result.findings if f.code == "RP015"}
        event(f"{min(len(rp015), 2)}+ mesh(es) skipped")
        event(f"{min(report['counts']['probesExcluded'], 2)}+ probe(s) excluded")
        assert rp015 == {p for p in skipped if p.startswith("/World/Mesh")}, (rp015, skipped)
        reasons = {f.path: f.message for f in result.findings if f.code == "RP015"}
        assert all(reasons[p] == skipped[p] for p in rp015)  # the bake report's own words
