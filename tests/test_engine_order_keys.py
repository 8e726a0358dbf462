"""SPEC §9 v3: the engines compare their order keys exactly, in float32, as their code does —
HDRP the bits of 8·e₀e₁e₂ (`LightLoop.cs` CalculateProbePriority), Godot ``-length(extents)``
(`light_storage.cpp`), EEVEE ``volume != volume`` then the location (`set_view`); only
bitwise-equal keys fall through to the next key, and the path comes last."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from engine_probes import probe
from pxr import Usd
from scenes import add_mesh, add_probe, new_stage

from usdprobe.cli.app import main
from usdprobe.core.rules import get_rule
from usdprobe.core.selection import ProbeSet
from usdprobe.source.binding_reader import read_binding

F32 = np.float32


@pytest.mark.parametrize("rule", ["hdrp", "godot", "eevee"])
def test_a_box_larger_in_its_last_float32_bits_comes_second(tmp_path, rule, capsys):
    """Two boxes about the origin, z sizes 10 (/World/B) and 10.000005 (/World/A): every point
    near the centre is inside both at full weight. The smaller box comes first in all three
    engines, so it takes the whole weight there (HDRP's fill, Godot's running maximum, EEVEE's
    single pick all give the first one 1), and the larger one is not bound. v2's relative-1e-6
    tie let the path put /World/A first instead."""
    stage = new_stage(tmp_path / "twins.usda")
    add_probe(stage, "/World/A", (-5, -5, -5.0000025), (5, 5, 5.0000025))
    add_probe(stage, "/World/B", (-5, -5, -5), (5, 5, 5))
    add_mesh(stage, "/World/Dot", [(0, 0, 0), (0.1, 0, 0), (0, 0, 0.1)], [3], [0, 1, 2])
    stage.GetRootLayer().Save()
    size_a = stage.GetPrimAtPath("/World/A").GetAttribute("reflectionProbe:boxSize").Get()[2]
    assert F32(size_a) != F32(10)  # the authored float3 is another float32 than 10
    out = tmp_path / "out.usda"
    assert main(["bake", str(tmp_path / "twins.usda"), "-o", str(out), "--rule", rule, "--quiet"]) == 0
    baked = Usd.Stage.Open(str(out))
    stored = read_binding(baked.GetPrimAtPath("/World/Dot"), Usd.TimeCode.EarliestTime())
    assert stored.targets == ("/World/B",)
    np.testing.assert_array_equal(stored.weights, [[1.0]])
    np.testing.assert_array_equal(stored.sky, [0.0])
    assert main(["inspect", str(tmp_path / "twins.usda"), "--prim", "/World/Dot", "--rule", rule,
                 "--json"]) == 0
    candidates = json.loads(capsys.readouterr().out)["candidates"]
    assert [c["probe"] for c in candidates] == ["/World/B", "/World/A"]
    assert "(float32)" in candidates[0]["reason"] or rule == "eevee"


# Independent transcriptions of each engine's comparison, from their source (research/engines.md).


def _bits(value: float) -> int:
    return struct.unpack("<I", struct.pack("<f", value))[0] & 0x7FFFFFFF


def _hdrp_key(volume) -> tuple:
    f = volume.fields
    if f.sphere:
        e = [max(F32(1e-4), F32(f.radius))] * 3
    else:
        e = [max(F32(1e-4), F32(s) / F32(2)) for s in f.box_size]
    v = F32(8)
    for x in e:
        v = F32(v * x)
    importance = min(max(volume.importance, 0), 32767)
    priority = _bits(float(v)) | ((32767 - importance) << 31)  # PackProbeKey
    return (priority, 1 if f.sphere else 2, volume.path)  # LightVolumeType Sphere=1 < Box=2


def _godot_key(volume) -> tuple:
    x, y, z = (F32(s) / F32(2) for s in volume.fields.urp_box_size())
    return (float(np.sqrt(F32(F32(x * x + y * y) + z * z))), volume.path)


def _eevee_key(volume) -> tuple:
    f = volume.fields
    scale = np.linalg.norm(f.matrix[:3, :3], axis=1)
    half = scale * (np.full(3, f.radius) if f.sphere else f.box_size / 2)
    det = F32(F32(F32(half[0]) * F32(half[1])) * F32(half[2]))
    centre = f.matrix[3, :3]
    return (float(det), *(float(F32(c)) for c in centre), volume.path)


REFERENCE = {"hdrp": _hdrp_key, "godot": _godot_key, "eevee": _eevee_key}


@pytest.mark.parametrize("rule", sorted(REFERENCE))
def test_random_near_ties_order_as_the_engines_compare(rule):
    """Boxes whose sizes differ in their last float32 bits (0–3 ulps on one axis), some equal
    bit for bit, importance 0 or 1 and a few spheres: the rule's stage order equals a sort by
    the engine's own comparison, key by key."""
    rng = np.random.default_rng(26)
    for trial in range(40):
        base = F32(rng.uniform(1, 20))
        volumes = []
        for i in range(8):
            size = [base, base, base]
            axis = int(rng.integers(3))
            for _ in range(int(rng.integers(4))):
                size[axis] = np.nextafter(F32(size[axis]), F32(np.inf), dtype=F32)
            extra = {"shape": "sphere", "radius": float(base / 2)} if rng.random() < 0.15 else {}
            centre = rng.choice([0.0, 0.5], 3)
            volumes.append(probe(f"/P{trial}_{i}", centre=tuple(centre),
                                 size=tuple(float(s) for s in size),
                                 importance=int(rng.integers(2)), **extra))
        probes = ProbeSet(tuple(volumes))
        got = [probes.volumes[i].path for i in get_rule(rule).probes(probes).order]
        want = [v.path for v in sorted(volumes, key=REFERENCE[rule])]
        assert got == want, trial


def test_eevee_reports_the_probes_past_its_127(tmp_path, capsys):
    """EEVEE holds 127 local probes (SPEC §9): of 130 equal boxes in a row, its order (volume,
    then centre x) puts x = 127, 128, 129 last; those three get RP021. Other rules hold any
    number."""
    stage = new_stage(tmp_path / "many.usda")
    for i in range(130):
        add_probe(stage, f"/World/P{i:03d}", (i, 0, 0), (i + 0.5, 0.5, 0.5), blend=0.1)
    stage.GetRootLayer().Save()
    findings = {}
    for rule in ("eevee", "urp", "hdrp"):
        main(["validate", str(tmp_path / "many.usda"), "--rule", rule, "--json"])
        findings[rule] = sorted(f["path"] for f in json.loads(capsys.readouterr().out)["findings"]
                                if f["code"] == "RP021")
    assert findings["eevee"] == ["/World/P127", "/World/P128", "/World/P129"]
    assert findings["urp"] == findings["hdrp"] == []
