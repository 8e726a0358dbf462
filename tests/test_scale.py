"""--scale honor|ignore (SPEC §3): USD's convention (scale applies to boxSize and boxOffset)
against Unity's (both are world units), with both rotation modes; kernel, bake, inspect and
preview. Every expected box is derived by hand from the §3 formulas.

The scaled parent used throughout: rows of M = S·R with S = diag(2, 1, 1) and R a 90° turn
about +Z (rows (0, 1, 0), (−1, 0, 0), (0, 0, 1)), so M's rows are (0, 2, 0), (−1, 0, 0),
(0, 0, 1); t = (2, 0, 0); s = (2, 1, 1); the unit axes are R's rows. boxSize (4, 2, 2),
boxOffset (1, 0, 0).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Gf, UsdGeom
from scenes import add_mesh, add_probe, new_stage, weights_of

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.core.volumes import probe_volume
from usdprobe.core.weights import probe_weight
from usdprobe.errors import UsageError

M = np.array([[0, 2, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [2, 0, 0, 1]], float)
SIZE, OFFSET = (4, 2, 2), (1, 0, 0)
EXACT = {"rtol": 0, "atol": 1e-12}


def volume(rotation, scale, bd=0.5):
    v, issue = probe_volume("/P", M, SIZE, OFFSET, 1, bd, rotation, scale_mode=scale)
    assert issue is None
    return v


def test_rotation_ignore_scale_honor():
    # centre t + s⊙offset = (2,0,0) + (2,0,0) = (4,0,0); size s⊙boxSize = (8,2,2).
    v = volume("ignore", "honor")
    np.testing.assert_allclose(v.world_lo, [0, -1, -1], **EXACT)
    np.testing.assert_allclose(v.world_hi, [8, 1, 1], **EXACT)


def test_rotation_ignore_scale_ignore():
    # Unity: centre t + boxOffset = (3,0,0); size boxSize = (4,2,2).
    v = volume("ignore", "ignore")
    assert v.aligned
    np.testing.assert_allclose(v.world_lo, [1, -1, -1], **EXACT)
    np.testing.assert_allclose(v.world_hi, [5, 1, 1], **EXACT)
    assert v.volume == pytest.approx(16) and v.diagonal_squared == pytest.approx(24)


def test_rotation_honor_scale_honor():
    # centre boxOffset·M = (0,2,0) + t = (2,2,0); half sizes (4,1,1) along local x = world +y,
    # local y = world −x: world AABB x ∈ [1,3], y ∈ [−2,6].
    v = volume("honor", "honor")
    np.testing.assert_allclose(v.centre, [2, 2, 0], **EXACT)
    np.testing.assert_allclose(v.world_lo, [1, -2, -1], **EXACT)
    np.testing.assert_allclose(v.world_hi, [3, 6, 1], **EXACT)


def test_rotation_honor_scale_ignore():
    # axes still R's rows; centre t + offset along them = (2,0,0) + 1·(0,1,0) = (2,1,0);
    # half sizes (2,1,1): world AABB x ∈ [1,3], y ∈ [−1,3].
    v = volume("honor", "ignore")
    assert not v.aligned
    np.testing.assert_allclose(v.axes, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], **EXACT)
    np.testing.assert_allclose(v.centre, [2, 1, 0], **EXACT)
    np.testing.assert_allclose(v.world_lo, [1, -1, -1], **EXACT)
    np.testing.assert_allclose(v.world_hi, [3, 3, 1], **EXACT)
    assert v.volume == pytest.approx(16)


def test_weights_follow_the_scale_mode():
    # (2, 5, 0): honor/honor local q = R·(p − (2,2,0)) = (3, 0, 0); d = (1, 1, 1) → 1/0.5 → 1.
    # honor/ignore: q = R·(p − (2,1,0)) = (4, 0, 0), beyond half 2 → 0.
    # (2, 2.75, 0): honor/ignore q = (1.75, 0, 0) → d_x = 0.25 → 0.5.
    p = np.array([[2, 5, 0], [2, 2.75, 0]], float)
    np.testing.assert_allclose(probe_weight(p, volume("honor", "honor")), [1, 1], **EXACT)
    np.testing.assert_allclose(probe_weight(p, volume("honor", "ignore")), [0, 0.5], **EXACT)
    # Rotation ignored: (4.75, 0, 0) is 0.25 inside Unity's [1,5] → 0.5, deep inside [0,8] → 1.
    q = np.array([[4.75, 0, 0]])
    np.testing.assert_allclose(probe_weight(q, volume("ignore", "ignore")), [0.5], **EXACT)
    np.testing.assert_allclose(probe_weight(q, volume("ignore", "honor")), [1], **EXACT)


def test_unknown_scale_mode():
    with pytest.raises(ValueError, match="unknown scale mode 'sideways'; available: honor, ignore"):
        probe_volume("/P", M, SIZE, OFFSET, 1, 0.5, "ignore", scale_mode="sideways")
    with pytest.raises(UsageError, match="unknown scale mode"):
        BakeOptions(scale="sideways")


def _scene(tmp_path):
    """The scaled, rotated parent on a real stage: /World/Rig translate (2,0,0), rotateZ 90,
    scale (2,1,1) (xformOpOrder T R S: M = S·R·T); the probe at the rig's origin. Points
    (4.75, 0, 0), (2, 5, 0), (2, 2.75, 0)."""
    stage = new_stage(tmp_path / "scaled.usda")
    add_mesh(stage, "/World/Pts", [(4.75, 0, 0), (2, 5, 0), (2, 2.75, 0)], [3], [0, 1, 2])
    rig = UsdGeom.Xform.Define(stage, "/World/Rig")
    rig.AddTranslateOp().Set(Gf.Vec3d(2, 0, 0))
    rig.AddRotateZOp().Set(90.0)
    rig.AddScaleOp().Set(Gf.Vec3f(2, 1, 1))
    probe = add_probe(stage, "/World/Rig/P", (-1, -1, -1), (1, 1, 1), blend=0.5)
    probe.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*SIZE))
    probe.GetAttribute("reflectionProbe:boxOffset").Set(Gf.Vec3f(*OFFSET))
    UsdGeom.Xformable(probe).GetOrderedXformOps()[0].Set(Gf.Vec3d(0, 0, 0))
    stage.Save()
    return stage


@pytest.mark.parametrize("rotation, scale, expected", [
    # ignore/honor: box [0,8]×[−1,1]²: (4.75,0,0) → d = min(4.75, 3.25, 1, 1) = 1 → 1; the
    # other two are outside (y > 1).
    ("ignore", "honor", [1, 0, 0]),
    # ignore/ignore: [1,5]×[−1,1]²: (4.75,0,0) → d = 0.25 → 0.5 (0.5 sky); the others outside.
    ("ignore", "ignore", [0.5, 0, 0]),
    # honor/honor: centre (2,2,0), q = (p_y − 2, −(p_x − 2), p_z), half (4,1,1):
    # (4.75,0,0) → q = (−2, −2.75, 0) outside; (2,5,0) → (3,0,0), d = 1 → 1; (2,2.75,0) →
    # (0.75,0,0) → 1.
    ("honor", "honor", [0, 1, 1]),
    # honor/ignore: centre (2,1,0), q = (p_y − 1, −(p_x − 2), p_z), half (2,1,1):
    # (4.75,0,0) → (−1, −2.75, 0) outside; (2,5,0) → (4,0,0) outside; (2,2.75,0) → (1.75,0,0),
    # d = 0.25 → 0.5.
    ("honor", "ignore", [0, 0, 0.5]),
])
def test_bake_a_scaled_rotated_parent(tmp_path, rotation, scale, expected):
    stage = _scene(tmp_path)
    bake_stage(stage, BakeOptions(rotation=rotation, scale=scale))
    targets, w, sky = weights_of(stage.GetPrimAtPath("/World/Pts"))
    assert targets == ["/World/Rig/P"]
    np.testing.assert_allclose(w[:, 0], expected, **EXACT)
    np.testing.assert_allclose(sky, 1 - np.array(expected, float), **EXACT)


def test_inspect_and_preview_follow_the_option(tmp_path, capsys):
    _scene(tmp_path)
    path = str(tmp_path / "scaled.usda")
    assert main(["inspect", path, "--prim", "/World/Pts", "--scale", "ignore", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["scale"] == "ignore"
    (candidate,) = data["candidates"]
    assert candidate["volume"] == pytest.approx(16)  # boxSize 4×2×2 as world units, not 8×2×2
    assert main(["inspect", path, "--prim", "/World/Pts", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["candidates"][0]["volume"] == pytest.approx(32)
    out = tmp_path / "preview.usda"
    assert main(["preview", path, "-o", str(out), "--scale", "ignore"]) == 0
    capsys.readouterr()
    guide = guide_points(out)
    # The guide draws Unity's world box [1,5]×[−1,1]² (in the probe's local space).
    np.testing.assert_allclose(guide.min(axis=0), [1, -1, -1], atol=1e-5)
    np.testing.assert_allclose(guide.max(axis=0), [5, 1, 1], atol=1e-5)
    assert main(["bake", path, "-o", str(tmp_path / "o.usda"), "--scale", "sideways"]) == 2
    assert "unknown scale mode 'sideways'" in capsys.readouterr().err


def guide_points(path):
    """World-space points of the probe's guide curves in a preview layer."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    (guide,) = [p for p in stage.Traverse() if p.IsA(UsdGeom.BasisCurves)]
    m = np.array(UsdGeom.Xformable(guide).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    pts = np.array(UsdGeom.BasisCurves(guide).GetPointsAttr().Get(), float)
    return (np.c_[pts, np.ones(len(pts))] @ m)[:, :3]


def test_scale_is_a_usage_error_with_an_engine_rule(tmp_path, capsys):
    _scene(tmp_path)
    path = str(tmp_path / "scaled.usda")
    assert main(["bake", path, "-o", str(tmp_path / "o.usda"), "--rule", "hdrp",
                 "--scale", "ignore"]) == 2
    assert "--scale does not apply to rule hdrp" in capsys.readouterr().err
