"""The probes read all at once equal the probes read one by one: `probe_volumes` against
`probe_volume` (volumes, issues and their order), the stacked fingerprint digests against
the hash of each volume's arrays, and the reach fingerprints record under each rule."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES
from pxr import Gf, Sdf, Usd, UsdGeom
from scenes import add_probe, new_stage

from usdprobe.bake.fingerprints import _Hasher, probe_prints
from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet
from usdprobe.core.volumes import ProbeVolume, probe_volume, probe_volumes
from usdprobe.source.items import read_frames
from usdprobe.source.probes import read_probes

VOLUME_FIELDS = ("path", "importance", "blend_distance", "origin", "axes", "lo", "hi", "aligned",
                 "world_lo", "world_hi", "volume", "diagonal_squared")


def _matrix(rows=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[3, :3] = np.eye(3) if rows is None else rows, translation
    return m


def _probes():
    """(path, matrix, size, offset, importance, blend): good probes and one of every issue."""
    c, s = np.cos(0.3), np.sin(0.3)
    rotated = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]) * [[2.0], [1.0], [0.5]]
    return [
        ("/a", _matrix(translation=(1, 2, 3)), (10, 4, 2), (0, 0, 0), 3, 0.5),
        ("/rotated", _matrix(rotated, (-4, 0, 7.5)), (1.1, 2.3, 3.7), (0.25, -1, 2), 1, 1.0),
        ("/sheared", _matrix([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), (2, 2, 2), (0, 0, 0), 1, 1.0),
        ("/nan_matrix", _matrix(translation=(np.nan, 0, 0)), (1, 1, 1), (0, 0, 0), 1, 1.0),
        ("/inf_offset", _matrix(), (1, 1, 1), (np.inf, 0, 0), 1, 1.0),
        ("/zero_size", _matrix(), (1, 0, 1), (0, 0, 0), 1, 1.0),
        ("/zero_scale", _matrix(np.diag([1.0, 0.0, 1.0])), (1, 1, 1), (0, 0, 0), 1, 1.0),
        ("/negative_blend", _matrix(), (1, 1, 1), (0, 0, 0), 1, -0.5),
        ("/nan_blend", _matrix(), (1, 1, 1), (0, 0, 0), 1, np.nan),
        ("/scaled", _matrix(np.diag([3.0, 1.0, 0.25]), (5, 5, 5)), (2, 2, 2), (1, 1, 1), 2, 0.0),
    ]


def _random_probes(count: int = 300):
    """Rotated, scaled, translated probes with offsets: every bit of their volumes counts."""
    rng = np.random.default_rng(15)
    out = []
    for i in range(count):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rows = q * rng.uniform(0.1, 7.0, size=(3, 1))
        out.append((f"/r{i}", _matrix(rows, rng.uniform(-100, 100, 3)), rng.uniform(0.1, 20, 3),
                    rng.uniform(-3, 3, 3), int(rng.integers(0, 5)), float(rng.uniform(0, 2))))
    return out


def _same_volume(a: ProbeVolume | None, b: ProbeVolume | None) -> None:
    assert (a is None) == (b is None)
    if a is not None and b is not None:
        for name in VOLUME_FIELDS:
            x, y = getattr(a, name), getattr(b, name)
            assert np.array_equal(x, y), (a.path, name, x, y)  # bit for bit, not approximately


@pytest.mark.parametrize("rotation", ["ignore", "honor"])
@pytest.mark.parametrize("scale", ["honor", "ignore"])
def test_probe_volumes_equal_probe_volume_one_by_one(rotation, scale):
    probes = _probes() + _random_probes()
    columns = list(zip(*probes, strict=True))
    batch = probe_volumes(list(columns[0]), np.array(columns[1]), np.array(columns[2], float),
                          np.array(columns[3], float), list(columns[4]), list(columns[5]),
                          rotation, None, scale)
    assert len(batch) == len(probes)
    for probe, (volume, issue) in zip(probes, batch, strict=True):
        single, single_issue = probe_volume(*probe, rotation=rotation, scale_mode=scale)
        _same_volume(volume, single)
        assert issue == single_issue


def _engines_stage() -> Usd.Stage:
    """samples/engines.usda with the Lamp hidden at time 2 and the Room moved there."""
    stage = Usd.Stage.Open(str(SAMPLES / "engines.usda"))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    visibility = UsdGeom.Imageable(stage.GetPrimAtPath("/World/Probes/Lamp")).GetVisibilityAttr()
    visibility.Set("inherited", 1)
    visibility.Set("invisible", 2)
    translate = stage.GetPrimAtPath("/World/Probes/Room").GetAttribute("xformOp:translate")
    translate.Set(Gf.Vec3d(0, 2, 0), 1)
    translate.Set(Gf.Vec3d(1, 2, 3), 2)
    return stage


@pytest.mark.parametrize("rule_name", ["urp", "hdrp"])
def test_probe_digests_hash_each_volumes_arrays_time_by_time(rule_name):
    stage = _engines_stage()
    frames = read_frames(stage, [Usd.TimeCode(1), Usd.TimeCode(2)], "honor")
    rule = get_rule(rule_name)
    prints = probe_prints(frames, rule)
    assert set(prints) == {"/World/Probes/Room", "/World/Probes/Lamp", "/World/Probes/Corner"}
    for path, found in prints.items():
        h = _Hasher("probe")  # the fingerprint format: every array a volume holds, per time
        for frame in frames:
            (v,) = [v for v in frame.probes.volumes if v.path == path] or [None]
            if v is None:
                h.text("absent")
                continue
            h.add(np.array([v.importance, v.blend_distance, float(v.aligned)]), v.origin,
                  v.axes, v.lo, v.hi)
            values = v.fields.digest_values()
            # What the rule does not read does not count: urp reads neither the per-face
            # blends (22–27) nor weight (31), falloff (32) and intensity (33); hdrp the last two.
            for cells in {"urp": (slice(22, 28), 31, 32, 33), "hdrp": (32, 33)}[rule_name]:
                values[cells] = 0.0
            h.add(values)
        assert found.digest == h.hexdigest(), path
    assert prints["/World/Probes/Lamp"].keys[1] is None and prints["/World/Probes/Room"].keys[1] is not None
    assert prints["/World/Probes/Room"].digest != probe_prints(frames[:1], rule)["/World/Probes/Room"].digest


def test_the_reach_is_the_box_under_urp_and_takes_in_the_engines_volume_under_it(tmp_path):
    # boxSize 2 and boxOffset (5, 0, 0) on a probe at the origin: the box rules weigh x ∈ [4, 6];
    # eevee ignores boxOffset (SPEC §9 RP017) and weighs x ∈ [-1, 1] around the origin.
    stage = new_stage(tmp_path / "offset.usda")
    add_probe(stage, "/World/P", (4, -1, -1), (6, 1, 1), translate=(0, 0, 0))
    (volume,) = read_probes(stage, Usd.TimeCode.EarliestTime(), "honor")[0].volumes
    probes = ProbeSet((volume,))
    view = get_rule("urp").probes(probes)
    assert view.reach_lo[0].tolist() == [4, -1, -1] and view.reach_hi[0].tolist() == [6, 1, 1]
    view = get_rule("eevee").probes(probes)  # eevee's own volume and the box
    assert view.reach_lo[0] == pytest.approx([-1, -1, -1], abs=1e-6)
    assert view.reach_hi[0] == pytest.approx([6, 1, 1], abs=1e-6)


PROBE_SCENE = """#usda 1.0
def Xform "W"
{
    def Scope "NotXformable" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
    }
    def "Typeless" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
    }
    def Xform "Hidden" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        token visibility = "invisible"
    }
    def Xform "Flat" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float3 reflectionProbe:boxSize = (4, 0, 4)
        float reflectionProbe:falloff = 3
    }
    def Xform "Good" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float3 reflectionProbe:boxSize = (2, 4, 6)
        int reflectionProbe:importance = 3
        double3 xformOp:translate = (1, 2, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "Point" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        uniform token reflectionProbe:shape = "sphere"
        float reflectionProbe:radius = 0
    }
    def Xform "Cone" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        uniform token reflectionProbe:shape = "cone"
        float reflectionProbe:weight = 2
        float reflectionProbe:blendDistance = 0.5
    }
    def Xform "Sideways" (prepend apiSchemas = ["ReflectionProbeAPI"])
    {
        float reflectionProbe:blendDistance = -1
    }
}
"""


def test_read_probes_reports_every_probe_left_out_or_altered_in_stage_order():
    stage = Usd.Stage.Open(Sdf.Layer.CreateAnonymous(".usda"))
    stage.GetRootLayer().ImportFromString(PROBE_SCENE)
    probes, issues = read_probes(stage, Usd.TimeCode.EarliestTime(), "ignore")
    assert [(i.path, i.reason, i.excluded) for i in issues] == [
        ("/W/NotXformable", "ReflectionProbeAPI on a Scope prim, which is not Xformable", True),
        ("/W/Typeless", "ReflectionProbeAPI on a typeless prim, which is not Xformable", True),
        ("/W/Flat", "reflectionProbe:falloff 3 is outside (0, 1]: baked clamped", False),
        ("/W/Flat", "box size in world space is (4, 0, 4): every axis must be > 0", True),
        ("/W/Point", "reflectionProbe:radius is 0: a sphere probe's radius must be > 0", True),
        ("/W/Cone", "reflectionProbe:shape is 'cone', neither box nor sphere: baked as box", False),
        ("/W/Cone", "reflectionProbe:weight 2 is outside [0, 1]: baked clamped", False),
        ("/W/Sideways", "blendDistance -1 is negative; it must be a distance ≥ 0", True),
    ]
    good, cone = probes.volumes
    assert (good.path, good.importance, good.blend_distance) == ("/W/Good", 3, 1.0)
    # box (2, 4, 6) centred on the translate (1, 2, 3); the others keep the schema's fallbacks
    assert good.lo.tolist() == [0, 0, 0] and good.hi.tolist() == [2, 4, 6]
    assert (cone.path, cone.blend_distance, cone.fields.shape, cone.fields.weight) == \
        ("/W/Cone", 0.5, "box", 1.0)
    assert cone.lo.tolist() == [-5, -5, -5] and cone.hi.tolist() == [5, 5, 5]  # boxSize fallback 10
