"""Real public assets (../shared/assets): instancing, point instancers, skinning, animation.

Each entry layer of the assets' INDEX.md is wrapped with probes placed from its bounds
(`scenes.wrap_with_probes`) and baked with the CLI.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import reference
from conftest import SHARED
from pxr import Usd, UsdGeom
from scenes import weights_of, wrap_with_probes

from usdprobe.cli.app import main

ASSETS = SHARED / "assets"
pytestmark = pytest.mark.skipif(not ASSETS.is_dir(), reason="../shared/assets is not beside the checkout")

ENTRIES = [
    "usd-wg-assets/OpenChessSet/chess_set.usda",
    "usd-wg-assets/intent-vfx/scenes/teapotScene_layout.usd",
    "usd-wg-assets/intent-vfx/scenes/teapotScene_layoutOverrides.usd",
    "usd-wg-assets/SubdivisionSurfaces/Creases_SpinningPyramids.usda",
    "usd-wg-assets/SubdivisionSurfaces/Pyramid/Pyramid.usd",
    "usd-wg-assets/Vehicles/USD_Mini_Car_Kit/assets/vehicles/vehicleVariants.usda",
    "usd-wg-assets/Vehicles/USD_Mini_Car_Kit/assets/wheels/wheelVariants.usda",
    "usd-wg-assets/Teapot/Teapot.usd",
    "usd-wg-assets/Teapot/DrawModes.usd",
    "usd-wg-assets/ElephantWithMonochord/SoC-ElephantWithMonochord.usdc",
    "usd-wg-assets/CesiumMan/CesiumMan.usdz",
    "usd-wg-assets/RelationshipEncapsulationTests/ReferencedAssembliesWithInternalReferencesTest.usda",
    "usd-wg-assets/PrimvarInterpolation/primvar_interpolation.usda",
    "openusd/testUsdSkelBakeSkinning/lbs.usda",
    "openusd/testUsdSkelBakeSkinning/baseline/lbs.baked.usda",
    "openusd/testUsdImagingGLUsdSkel/twoBends.usda",
    "openusd/testUsdImagingGLVelocityMotion/scene.usda",
    "openusd/testUsdImagingGLVaryingTopology/varying.usda",
]
# INDEX.md: the chess set's MaterialX looks give composition errors under PyPI usd-core.
NOISY = {"usd-wg-assets/OpenChessSet/chess_set.usda"}


def bake(tmp_path: Path, entry: Path, *args: str, capsys=None) -> tuple[Path, dict]:
    wrapper = wrap_with_probes(entry, tmp_path / f"{entry.stem}.wrap.usda")
    out = tmp_path / f"{entry.stem}.probes.usda"
    assert main(["bake", str(wrapper), "-o", str(out), "--json", *args]) == 0
    return out, json.loads(capsys.readouterr().out)


def expected_items(stage: Usd.Stage) -> set[str]:
    """Renderable meshes, instance roots and PointInstancers, found independently of usdprobe."""
    found = set()
    it = iter(Usd.PrimRange.Stage(stage, Usd.PrimDefaultPredicate))
    for prim in it:
        if prim.IsA(UsdGeom.PointInstancer) or prim.IsInstance():
            it.PruneChildren()
        elif not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputePurpose() in ("guide", "proxy"):
            continue
        if imageable.ComputeVisibility(Usd.TimeCode.EarliestTime()) == "invisible":
            continue
        if prim.IsInstance() and not any(p.IsA(UsdGeom.Mesh) for p in Usd.PrimRange(
                prim.GetPrototype(), Usd.PrimDefaultPredicate)):
            continue
        found.add(str(prim.GetPath()))
    return found


@pytest.mark.parametrize("entry", ENTRIES)
def test_every_asset_bakes_and_binds_everything(tmp_path, capsys, request, entry):
    if entry in NOISY:
        request.applymarker(pytest.mark.usd_diagnostics_expected)
    out, report = bake(tmp_path, ASSETS / entry, capsys=capsys)
    stage = Usd.Stage.Open(str(out), Usd.Stage.LoadAll)
    baked = {p["path"]: p for p in report["prims"]}
    if entry in NOISY:  # the MaterialX looks do not compose; the geometry does
        assert all(s["reason"].startswith("not composed") and "Materials" in s["path"]
                   for s in report["skipped"]), report["skipped"]
    else:
        assert not report["skipped"], report["skipped"]
    assert set(baked) == expected_items(stage)
    boxes = reference.probe_boxes(stage)
    for path, entry_report in baked.items():
        prim = stage.GetPrimAtPath(path)
        targets, w, sky = weights_of(prim)
        assert targets == entry_report["probes"]
        assert w.min(initial=0) >= 0 and w.max(initial=0) <= 1 and sky.min() >= 0
        assert np.all(w.sum(axis=1) + sky <= 1 + 1e-5)
        if entry_report["kind"] == "mesh":  # static mesh: the independent reference (tests/reference.py)
            points, corners = reference.mesh_world(prim)
            want_targets, want, want_sky = reference.urp(points, corners, boxes)
            assert targets == want_targets
            if w.shape[0] == 1 and len(points) > 1:  # written constant: every point agrees
                w, sky = np.repeat(w, len(points), axis=0), np.repeat(sky, len(points))
            np.testing.assert_allclose(w, want, atol=1e-6)
            np.testing.assert_allclose(sky, want_sky, atol=1e-6)


def test_teapot_scene_counts(tmp_path, capsys):
    _, report = bake(tmp_path, ASSETS / ENTRIES[1], capsys=capsys)
    counts = report["counts"]
    # INDEX.md: 471 native instances and 23 PointInstancers (529 instances of teapots).
    assert counts["instanceRoots"] == 471 and counts["pointInstancers"] == 23
    assert sum(p["points"] for p in report["prims"] if p["kind"] == "pointInstancer") == 529


def test_skinned_lbs_matches_pixars_baked_points(tmp_path, capsys):
    entry = ASSETS / "openusd/testUsdSkelBakeSkinning/lbs.usda"
    baseline = Usd.Stage.Open(str(ASSETS / "openusd/testUsdSkelBakeSkinning/baseline/lbs.baked.usda"))
    frames = [1.0, 8.0, 15.0, 22.0, 29.0]
    out, report = bake(tmp_path, entry, "--frames", "1:29:7", capsys=capsys)
    assert report["counts"]["skinnedMeshes"] == 3 and report["frames"] == frames
    stage = Usd.Stage.Open(str(out))
    for path in ("/Root/Mesh", "/Root/MeshWithNormals", "/Root/MeshWithFaceVaryingNormals"):
        prim = stage.GetPrimAtPath(path)
        targets = [str(t) for t in prim.GetRelationship("reflectionProbe:probes").GetTargets()]
        for frame in frames:
            code = Usd.TimeCode(frame)
            # Pixar's UsdSkelBakeSkinning output: posed points in mesh space, posed xforms,
            # weighed by the independent reference (tests/reference.py).
            points, corners = reference.mesh_world(baseline.GetPrimAtPath(path), code)
            chosen, want, want_sky = reference.urp(points, corners, reference.probe_boxes(stage, code))
            _, w, sky = weights_of(prim, code)
            expanded = np.zeros_like(w)
            for slot, probe in enumerate(chosen):
                expanded[:, targets.index(probe)] = want[:, slot]
            np.testing.assert_allclose(w, expanded, atol=1e-5)
            np.testing.assert_allclose(sky, want_sky, atol=1e-5)


def test_frames_on_spinning_pyramids_match_single_time_bakes(tmp_path, capsys):
    entry = ASSETS / "usd-wg-assets/SubdivisionSurfaces/Creases_SpinningPyramids.usda"
    out, report = bake(tmp_path, entry, "--frames", "1:192:24", capsys=capsys)
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Pyramid_NoCreases")
    attr = prim.GetAttribute("primvars:reflectionProbe:weights")
    assert attr.GetTimeSamples() == [1.0 + 24 * i for i in range(8)]  # it spins: values change
    targets = [str(t) for t in prim.GetRelationship("reflectionProbe:probes").GetTargets()]
    for frame in (1.0, 49.0, 145.0):
        single = tmp_path / f"t{int(frame)}.usda"
        assert main(["bake", str(tmp_path / f"{entry.stem}.wrap.usda"), "-o", str(single),
                     "--time", str(frame), "--quiet"]) == 0
        one_stage = Usd.Stage.Open(str(single))
        one = one_stage.GetPrimAtPath("/World/Pyramid_NoCreases")
        one_targets, one_w, one_sky = weights_of(one)
        _, w, sky = weights_of(prim, Usd.TimeCode(frame))
        for slot, target in enumerate(one_targets):
            np.testing.assert_allclose(w[:, targets.index(target)], one_w[:, slot], atol=1e-6)
        others = [i for i, t in enumerate(targets) if t not in one_targets]
        np.testing.assert_array_equal(w[:, others], 0)
        np.testing.assert_allclose(sky, one_sky, atol=1e-6)


def test_varying_topology_writes_samples_of_each_frames_size(tmp_path, capsys):
    entry = ASSETS / "openusd/testUsdImagingGLVaryingTopology/varying.usda"
    out, report = bake(tmp_path, entry, "--frames", "1:3", capsys=capsys)
    stage = Usd.Stage.Open(str(out))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    sky = mesh.GetAttribute("primvars:reflectionProbe:skyWeight")
    sizes = [len(UsdGeom.Mesh(mesh).GetPointsAttr().Get(t)) for t in (1, 2, 3)]
    if sky.GetTimeSamples():
        assert [len(sky.Get(t)) for t in (1, 2, 3)] == sizes
    else:  # constant over all frames
        assert len(sky.Get()) == 1


def test_usdz_input_is_sublayered_into_the_output(tmp_path):
    entry = ASSETS / "usd-wg-assets/CesiumMan/CesiumMan.usdz"
    out = tmp_path / "cesium.probes.usda"
    assert main(["bake", str(entry), "-o", str(out), "--quiet"]) == 0
    layer_text = out.read_text()
    assert "CesiumMan.usdz@" in layer_text
    stage = Usd.Stage.Open(str(out))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert meshes and all(p.GetAttribute("primvars:reflectionProbe:skyWeight").Get() == [1.0]
                          for p in meshes)  # no probes in the package: sky only


@pytest.mark.usd_diagnostics_expected
def test_unloadable_payload_is_skipped_with_a_reason(tmp_path, capsys):
    scene = tmp_path / "shot.usda"
    scene.write_text('#usda 1.0\ndef Xform "World" {\n'
                     '  def "Asset" (prepend payload = @./missing_asset.usda@) {}\n'
                     '  def Mesh "Floor" {\n    point3f[] points = [(0,0,0), (1,0,0), (0,0,1)]\n'
                     '    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n  }\n}\n')
    assert main(["bake", str(scene), "-o", str(tmp_path / "o.usda"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [p["path"] for p in report["prims"]] == ["/World/Floor"]
    (skip,) = report["skipped"]
    assert skip["path"] == "/World/Asset" and "missing_asset.usda" in skip["reason"]
