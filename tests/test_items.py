"""The item model: one reader per kind for every consumer, and a narrow failure boundary."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from tests.conftest import SAMPLES, SHARED
from tests.scenes import add_grid, add_probe, new_stage, wrap_with_probes
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.core import weights as weights_module
from usdprobe.errors import UnreadablePrimError, UsdProbeError
from usdprobe.preview.explain import explain_prim
from usdprobe.preview.layer import preview_stage
from usdprobe.source.items import read_frame, read_item
from usdprobe.source.kinds import ItemKind
from usdprobe.source.walk import renderable_prims

LBS = SHARED / "assets/openusd/testUsdSkelBakeSkinning/lbs.usda"


def test_item_kinds_are_the_reports_names_and_say_how_they_bind(tmp_path):
    """The kinds' values are the report's ``kind`` strings (SPEC §5 report); a kind added
    without a branch in every ``match`` fails mypy's exhaustiveness check (tests/test_types)."""
    assert {k.value for k in ItemKind} == {"mesh", "skinnedMesh", "instance", "pointInstancer"}
    assert [k.per_point for k in ItemKind] == [True, True, False, False]


def _skinned(tmp_path):
    if not LBS.exists():
        pytest.skip(f"{LBS} is not in ../shared/assets")
    return wrap_with_probes(LBS, tmp_path / "lbs.wrap.usda")


def test_skinned_meshes_are_previewed_with_their_posed_points(tmp_path):
    stage = Usd.Stage.Open(str(_skinned(tmp_path)))
    code = Usd.TimeCode.EarliestTime()
    items, _ = renderable_prims(stage, code)
    skinned = [i for i in items if i.kind is ItemKind.SKINNED_MESH]
    assert skinned, "lbs.usda holds skinned meshes"
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    report = preview_stage(stage)
    for item in skinned:
        colour = UsdGeom.PrimvarsAPI(item.prim).GetPrimvar("displayColor")
        values = np.asarray(colour.Get(code))
        points = UsdGeom.Mesh(item.prim).GetPointsAttr().Get(code)
        assert item.path in report.coloured
        # one colour per point, or one constant colour; never an empty array
        assert len(values) in (1, len(points)), (item.path, len(values))


def test_inspect_explains_a_skinned_mesh_at_its_posed_points(tmp_path):
    stage = Usd.Stage.Open(str(_skinned(tmp_path)))
    items, _ = renderable_prims(stage, Usd.TimeCode.EarliestTime())
    item = next(i for i in items if i.kind is ItemKind.SKINNED_MESH)
    explanation = explain_prim(stage, item.path)
    assert explanation.kind == "skinned mesh"
    frame = read_frame(stage, Usd.TimeCode.EarliestTime(), "ignore")
    posed = read_item(item, frame).surfaces[0]
    # the candidates are the probes meeting the posed bounds, as the bake sees them
    assert {c.probe for c in explanation.candidates} == {
        frame.probes.volumes[i].path for i in frame.probes.overlapping(posed.lo, posed.hi)}


def test_a_kernel_bug_is_an_internal_error_not_a_skip(tmp_path, monkeypatch, capsys):
    """Only UnreadablePrimError skips a prim: a broadcasting bug in a kernel ends the bake
    with exit 1 and names the prim (it once became '0 baked, 10 skipped', exit 0)."""
    def broken(points, volume):
        return np.zeros((len(points), 2)) + np.zeros(3)  # ValueError: shapes do not broadcast

    monkeypatch.setattr(weights_module, "probe_weight", broken)
    import usdprobe.core.urp as urp
    monkeypatch.setattr(urp, "probe_weight", broken)
    out = tmp_path / "room.probes.usda"
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "internal error (while baking /World/" in err and "ValueError" in err
    assert not out.exists()


def test_unreadable_prims_are_skipped_with_their_reason(tmp_path):
    stage = new_stage(tmp_path / "bad.usda")
    add_probe(stage, "/P", (-5, -5, -5), (5, 5, 5))
    add_grid(stage, "/Good", 0, 1, 2, 0, 1, 2)
    bad = add_grid(stage, "/Bad", 0, 1, 2, 0, 1, 2)
    bad.GetFaceVertexIndicesAttr().Set([0, 1, 99, 2])
    report = bake_stage(stage)
    assert [b.path for b in report.baked] == ["/Good"]
    assert [(n.path, "99" in n.reason) for n in report.skipped] == [("/Bad", True)]


def test_every_usdprobe_error_derives_from_the_root():
    from usdprobe.core.topology import TopologyError
    from usdprobe.errors import InputError, RegistrationError, UsageError
    from usdprobe.schema_gen import SchemaGenError
    from usdprobe.source.cubemap import CubemapError

    for cls in (InputError, RegistrationError, UsageError, UnreadablePrimError, SchemaGenError,
                CubemapError, TopologyError):
        assert issubclass(cls, UsdProbeError), cls


def test_fingerprints_come_from_the_bakes_own_pass(tmp_path):
    """The default bake stores fingerprints equal to a separate fingerprinting pass."""
    from usdprobe.bake.fingerprints import fingerprint_items, read_fingerprints
    from usdprobe.bake.options import BakeOptions
    from usdprobe.sink.layers import open_layer

    out = tmp_path / "room.probes.usda"
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", str(out), "--quiet"]) == 0
    stored = read_fingerprints(open_layer(str(out)))
    separate = fingerprint_items(Usd.Stage.Open(str(SAMPLES / "room.usda")), BakeOptions())
    assert stored is not None
    assert {p: i.digest for p, i in stored.items.items()} == {p: i.digest for p, i in separate.items.items()}
    assert stored.to_dict()["probes"] == separate.to_dict()["probes"]
    assert {p: i.kind for p, i in stored.items.items()} == {p: i.kind for p, i in separate.items.items()}
