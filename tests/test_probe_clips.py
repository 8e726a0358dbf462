"""Probe values that only value clips give (no layer of the stage holds the property) are
read, not taken for the schema's fallbacks: read_probes skips reading unauthored properties."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, Vt

from usdprobe.source.probes import read_probes


def _clip_stage(tmp_path, on_parent: bool) -> Usd.Stage:
    """/Set/P: a sphere probe at (1, 2, 3) whose radius (unauthored in the stage, schema
    fallback 5) a clip gives as 2 at time 1 and 3 at time 2; the clips on /Set or on /Set/P."""
    clip = Sdf.Layer.CreateNew(str(tmp_path / "clip.usda"))
    clip.ImportFromString('#usda 1.0\nover "Set"\n{\n    over "P"\n    {\n'
                          '        float reflectionProbe:radius.timeSamples = {\n'
                          '            1: 2,\n            2: 3,\n        }\n    }\n}\n')
    clip.Save()
    manifest = Sdf.Layer.CreateNew(str(tmp_path / "manifest.usda"))
    manifest.ImportFromString('#usda 1.0\nover "Set"\n{\n    over "P"\n    {\n'
                              '        float reflectionProbe:radius\n    }\n}\n')
    manifest.Save()
    stage = Usd.Stage.CreateNew(str(tmp_path / "root.usda"))
    stage.DefinePrim("/Set", "Xform")
    probe = stage.DefinePrim("/Set/P", "Xform")
    probe.ApplyAPI("ReflectionProbeAPI")
    probe.CreateAttribute("reflectionProbe:shape", Sdf.ValueTypeNames.Token,
                          variability=Sdf.VariabilityUniform).Set("sphere")
    probe.CreateAttribute("xformOp:translate", Sdf.ValueTypeNames.Double3).Set((1, 2, 3))
    probe.CreateAttribute("xformOpOrder", Sdf.ValueTypeNames.TokenArray).Set(["xformOp:translate"])
    clips = Usd.ClipsAPI(stage.GetPrimAtPath("/Set" if on_parent else "/Set/P"))
    clips.SetClipAssetPaths(Sdf.AssetPathArray(["./clip.usda"]))
    clips.SetClipPrimPath("/Set" if on_parent else "/Set/P")
    clips.SetClipActive(Vt.Vec2dArray([(0, 0)]))
    clips.SetClipTimes(Vt.Vec2dArray([(1, 1), (2, 2)]))
    clips.SetClipManifestAssetPath("./manifest.usda")
    stage.Save()
    return Usd.Stage.Open(str(tmp_path / "root.usda"))


def test_a_radius_only_value_clips_give_is_read_on_the_prim_and_under_an_ancestor(tmp_path):
    for on_parent, folder in ((False, "own"), (True, "parent")):
        (tmp_path / folder).mkdir()
        stage = _clip_stage(tmp_path / folder, on_parent)
        assert not stage.GetPrimAtPath("/Set/P").GetAuthoredPropertyNames().count(
            "reflectionProbe:radius")  # the premise: only the clip holds it
        for time, radius in ((1, 2.0), (2, 3.0)):
            probes, issues = read_probes(stage, Usd.TimeCode(time), "ignore")
            assert issues == []
            (volume,) = probes.volumes
            assert volume.fields.radius == radius
            # SPEC §9: under a box rule the sphere is its bounding box, 2r on each side
            np.testing.assert_array_equal(volume.lo, np.array([1, 2, 3]) - radius)
            np.testing.assert_array_equal(volume.hi, np.array([1, 2, 3]) + radius)
