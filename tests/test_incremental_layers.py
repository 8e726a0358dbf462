"""``bake --incremental`` reads again only what an edit of the input's layers reaches, and
reuses only bindings it can prove it wrote (issue 23 item 1, issue 25 item 3).

The scene is files on disk: a root layer over a sublayer, an asset referenced three times and
instanced three times, and a parent Xform with two children; every incremental output is
compared with a full bake of the same input."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from scenes import add_grid, add_probe, new_stage
from test_incremental import _cli_json, _file_bindings, assert_equal_bindings, translate

from usdprobe.bake.fingerprints import read_fingerprints
from usdprobe.core.rules import RULES
from usdprobe.source.binding_specs import stored_digest

GRIDS = [f"/World/Lit/G{i}" for i in range(8)]
REFS = [f"/World/Refs/R{i}/Body" for i in range(3)]
INSTANCES = [f"/World/Inst/I{i}" for i in range(3)]
CHILDREN = ["/World/Parent/C0", "/World/Parent/C1"]
ALL = GRIDS + REFS + INSTANCES + CHILDREN


def _grid(stage, path, x0, x1, n):
    """An n × n grid over x0..x1 (z 0..x1 − x0) with st over its square (texture mode)."""
    mesh = add_grid(stage, path, x0=x0, x1=x1, nx=n, z0=0, z1=x1 - x0, nz=n)
    points = np.asarray(mesh.GetPointsAttr().Get())
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                   UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray.FromNumpy(((points[:, [0, 2]] - [x0, 0]) / (x1 - x0)).astype(np.float32)))


def _scene(tmp_path):
    """root.usda (sublayers base.usda) and asset.usda; returns the root's path."""
    asset = new_stage(tmp_path / "asset.usda")
    _grid(asset, "/World/Body", 0, 2, 3)
    asset.GetRootLayer().Save()
    base = new_stage(tmp_path / "base.usda")
    for i, path in enumerate(GRIDS):
        _grid(base, path, 6 * i, 6 * i + 4, 4)
    base.GetRootLayer().Save()
    root = new_stage(tmp_path / "root.usda")
    root.GetRootLayer().subLayerPaths.append("./base.usda")
    for i, path in enumerate([p.removesuffix("/Body") for p in REFS] + INSTANCES):
        prim = root.DefinePrim(path, "Xform")
        prim.GetReferences().AddReference("./asset.usda")
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(6 * i, 0, 10))
        prim.SetInstanceable(path in INSTANCES)
    UsdGeom.Xform.Define(root, "/World/Parent").AddTranslateOp().Set(Gf.Vec3d(0, 0, 20))
    for i, path in enumerate(CHILDREN):
        _grid(root, path, 8 * i, 8 * i + 3, 3)
    add_probe(root, "/World/Probes/A", (-1, -1, -1), (25, 3, 25), blend=2.0)
    add_probe(root, "/World/Probes/B", (20, -1, -1), (50, 3, 25), importance=2, blend=1.0)
    root.GetRootLayer().Save()
    return tmp_path / "root.usda"


def _bake(capsys, root, out, *extra):
    return _cli_json(capsys, root, "-o", out, *extra)


def _edit(path, change):
    """Open the layer file ``path`` as a stage, let ``change`` edit it, save it."""
    stage = Usd.Stage.Open(str(path))
    change(stage)
    stage.GetRootLayer().Save()


def _incremental_equals_full(capsys, tmp_path, root, *extra) -> dict:
    report = _bake(capsys, root, tmp_path / "b.usda", *extra, "--incremental", tmp_path / "a.usda")
    _bake(capsys, root, tmp_path / "full.usda", *extra)
    assert_equal_bindings(_file_bindings(tmp_path / "b.usda"), _file_bindings(tmp_path / "full.usda"))
    return report["incremental"]


@pytest.fixture
def baked(tmp_path, capsys):
    """A chain: a full bake (file digests only), then an incremental one with nothing
    changed (it takes the spec digests): a.usda is PREVIOUS of the tests' bakes."""
    root = _scene(tmp_path)
    _bake(capsys, root, tmp_path / "a0.usda")
    _bake(capsys, root, tmp_path / "a.usda", "--incremental", tmp_path / "a0.usda")
    return root


def test_nothing_changed_reads_nothing(baked, tmp_path, capsys):
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert (inc["read"], inc["rebaked"], inc["reused"]) == (0, 0, len(ALL))


def _move_points(stage, path):
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(
        np.asarray(mesh.GetPointsAttr().Get(), np.float32) + np.float32(0.5)))


@pytest.mark.parametrize("edit, layer, expected", [
    ("points", "base.usda", {"/World/Lit/G3"}),
    ("translate", "base.usda", {"/World/Lit/G4"}),
    ("parent", "root.usda", set(CHILDREN)),
    ("visibility", "base.usda", set()),
])
def test_one_mesh_edit_reads_only_what_it_reaches(baked, tmp_path, capsys, edit, layer, expected):
    def change(stage):
        if edit == "points":
            _move_points(stage, "/World/Lit/G3")
        elif edit == "translate":
            translate(stage, "/World/Lit/G4", (0, 0, 1.5))
        elif edit == "parent":
            translate(stage, "/World/Parent", (0, 0, 21))
        else:
            UsdGeom.Imageable(stage.GetPrimAtPath("/World/Lit/G5")).MakeInvisible()

    _edit(tmp_path / layer, change)
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == len(expected)
    if edit == "visibility":  # the item is gone: its binding with it
        assert inc["removed"] == 1 and inc["rebaked"] == 0
    else:
        assert inc["reasons"] == {"inputs": len(expected)} and inc["rebaked"] == len(expected)
    assert inc["reused"] == len(ALL) - len(expected) - inc["removed"]


def test_without_usds_private_composition_cache_an_edit_reads_every_user(baked, tmp_path, capsys,
                                                                          monkeypatch):
    """`Usd.Stage._GetPcpCache` is private to USD's bindings: were it gone, an edited
    layer's every user is read again (here the root layer stack: every item), and the
    result is still a full bake's."""
    from usdprobe.source import changes

    monkeypatch.setattr(changes, "_pcp_cache", lambda stage: None)
    _edit(tmp_path / "asset.usda", lambda stage: _move_points(stage, "/World/Body"))
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == len(ALL) and inc["rebaked"] == len(REFS) + len(INSTANCES)


def test_a_referenced_asset_edit_reads_its_references_and_instances_only(baked, tmp_path, capsys):
    _edit(tmp_path / "asset.usda", lambda stage: _move_points(stage, "/World/Body"))
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == len(REFS) + len(INSTANCES)
    assert inc["rebaked"] == len(REFS) + len(INSTANCES) and inc["reused"] == len(GRIDS + CHILDREN)


def test_after_a_full_bake_a_changed_layer_counts_whole(tmp_path, capsys):
    """A full bake records file digests only: the first incremental bake after it reads what
    uses a changed layer — every item for the root layer stack, the asset's users for the
    asset — and records every layer's spec digests, so that the next one reads only what
    changed."""
    root = _scene(tmp_path)
    _bake(capsys, root, tmp_path / "a.usda")
    _bake(capsys, root, tmp_path / "a2.usda")
    _edit(tmp_path / "asset.usda", lambda stage: _move_points(stage, "/World/Body"))
    inc = _incremental_equals_full(capsys, tmp_path, root)
    assert inc["read"] == len(REFS + INSTANCES)
    _edit(tmp_path / "base.usda", lambda stage: _move_points(stage, "/World/Lit/G3"))
    after_full = _bake(capsys, root, tmp_path / "c.usda", "--incremental", tmp_path / "a2.usda")
    assert after_full["incremental"]["read"] == len(ALL)
    after_incremental = _bake(capsys, root, tmp_path / "d.usda", "--incremental", tmp_path / "b.usda")
    assert after_incremental["incremental"]["read"] == 1
    assert_equal_bindings(_file_bindings(tmp_path / "c.usda"), _file_bindings(tmp_path / "d.usda"))


def test_an_instance_root_edit_reads_that_instance_only(baked, tmp_path, capsys):
    _edit(tmp_path / "root.usda", lambda stage: translate(stage, "/World/Inst/I1", (6, 0, 11)))
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == 1 and inc["reasons"] == {"inputs": 1}


def test_new_and_removed_prims(baked, tmp_path, capsys):
    def change(stage):
        stage.RemovePrim("/World/Parent/C1")
        add_grid(stage, "/World/Parent/C2", x0=16, x1=18, nx=2, z0=0, z1=2, nz=2)

    _edit(tmp_path / "root.usda", change)
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["reasons"] == {"new": 1} and inc["removed"] == 1 and inc["read"] == 1


def test_stage_metadata_edit_reads_everything(baked, tmp_path, capsys):
    _edit(tmp_path / "root.usda", lambda stage: UsdGeom.SetStageMetersPerUnit(stage, 0.01))
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == len(ALL)


@pytest.mark.usd_diagnostics_expected  # "Could not load sublayer"
def test_a_deleted_sublayer_reads_everything(baked, tmp_path, capsys):
    (tmp_path / "base.usda").unlink()
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["read"] == len(ALL) - len(GRIDS) and inc["removed"] == len(GRIDS)


@pytest.mark.parametrize("rule, rebakes", [("urp", False), ("godot", True)])
def test_an_edit_the_rule_does_not_read_rebakes_nothing(tmp_path, capsys, rule, rebakes):
    root = _scene(tmp_path)
    _bake(capsys, root, tmp_path / "a0.usda", "--rule", rule)
    _bake(capsys, root, tmp_path / "a.usda", "--rule", rule, "--incremental", tmp_path / "a0.usda")

    def change(stage):
        stage.GetPrimAtPath("/World/Probes/A").GetAttribute("reflectionProbe:intensity").Set(0.5)

    _edit(root, change)
    inc = _incremental_equals_full(capsys, tmp_path, root, "--rule", rule)
    assert inc["read"] == 0  # a probe is no bake item: its edit reaches none
    assert (inc["rebaked"] > 0) == rebakes
    assert inc["probesChanged"] == (["/World/Probes/A"] if rebakes else [])


# --------------------------------------------------------------------------- tampered PREVIOUS


def _tamper(layer: Sdf.Layer, path: str, how: str) -> None:
    spec = Sdf.Path(path)
    sky = layer.GetAttributeAtPath(spec.AppendProperty("primvars:reflectionProbe:skyWeight"))
    weights = layer.GetAttributeAtPath(spec.AppendProperty("primvars:reflectionProbe:weights"))
    if how == "weight":
        values = np.asarray(weights.default, np.float32).copy()
        values[0] = -97.16
        weights.default = Vt.FloatArray.FromNumpy(values)
    elif how == "bitflip":
        values = np.asarray(sky.default, np.float32).copy()
        values.view(np.uint32)[-1] ^= 1
        sky.default = Vt.FloatArray.FromNumpy(values)
    elif how == "elementSize":
        weights.SetInfo("elementSize", 1)
    elif how == "target":
        rel = layer.GetRelationshipAtPath(spec.AppendProperty("reflectionProbe:probes"))
        rel.targetPathList.explicitItems = [Sdf.Path("/World/Nowhere")] + \
            list(rel.targetPathList.explicitItems)[1:]
    elif how == "removed":
        layer.GetPrimAtPath(spec).RemoveProperty(sky)


@pytest.mark.parametrize("how", ["weight", "bitflip", "elementSize", "target", "removed"])
def test_a_tampered_binding_in_previous_is_rebaked_not_copied(baked, tmp_path, capsys, how):
    previous = Sdf.Layer.FindOrOpen(str(tmp_path / "a.usda"))
    victim = "/World/Lit/G4"  # under both probes: packed weights of two
    _tamper(previous, victim, how)
    previous.Save()
    inc = _incremental_equals_full(capsys, tmp_path, baked)
    assert inc["reasons"] == {"binding": 1} and inc["rebaked"] == 1
    # the output's own record proves its bindings in turn
    again = _bake(capsys, baked, tmp_path / "c.usda", "--incremental", tmp_path / "b.usda")
    assert again["incremental"]["rebaked"] == 0


def test_a_texture_previous_without_its_folder_rebakes_the_textures(baked, tmp_path, capsys):
    texture = ("--mode", "texture", "--texture-size", "8")
    _bake(capsys, baked, tmp_path / "a.usda", *texture)
    shutil.rmtree(tmp_path / "a.textures")
    inc = _incremental_equals_full(capsys, tmp_path, baked, *texture)
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    files = [stage.GetPrimAtPath(p).GetAttribute("primvars:reflectionProbe:weightsTexture").Get()
             for p in GRIDS + CHILDREN + REFS]
    assert all(f is not None and f.resolvedPath for f in files)
    assert inc["reasons"] == {"binding": len(GRIDS + CHILDREN + REFS)}
    assert inc["reused"] == len(INSTANCES)  # per-instance constants: no texture files


# --------------------------------------------------------------------------- digests round trip


@pytest.mark.parametrize("extra", [(), ("--primvars", "slots"), ("--primvars", "both"),
                                   ("--frames", "1:3"), ("--mode", "texture", "--texture-size", "8"),
                                   ("--rule", "hdrp")])
def test_the_stored_binding_digest_is_the_one_written(baked, tmp_path, capsys, extra):
    _bake(capsys, baked, tmp_path / "d.usda", *extra)
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "d.usda"))
    prints = read_fingerprints(layer)
    assert set(prints.items) == set(ALL)
    for path, item in prints.items.items():
        assert item.binding and stored_digest(layer, Sdf.Path(path)) == item.binding, path


def test_a_flipped_bit_in_a_previous_texture_file_rebakes_its_folder(baked, tmp_path, capsys):
    texture = ("--mode", "texture", "--texture-size", "8")
    _bake(capsys, baked, tmp_path / "a.usda", *texture)
    (folder,) = (tmp_path / "a.textures").iterdir()
    exr = folder / "World_Lit_G2.exr"
    data = bytearray(exr.read_bytes())
    data[-5] ^= 0x10
    exr.write_bytes(bytes(data))
    inc = _incremental_equals_full(capsys, tmp_path, baked, *texture)
    assert inc["reasons"] == {"binding": len(GRIDS + CHILDREN + REFS)}


def test_digests_agree_between_processes(baked, tmp_path, capsys):
    """The layer and binding digests are no process's own (no salted hashes, no addresses, no
    field order of one run): bakes in processes with other hash seeds record the same."""
    import os
    import subprocess
    import sys

    for name, seed in (("p", "1"), ("q", "2")):
        subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(baked), "-o",
                        str(tmp_path / f"{name}.usda")], check=True, capture_output=True,
                       env={**os.environ, "PYTHONHASHSEED": seed})
    p, q = (read_fingerprints(Sdf.Layer.FindOrOpen(str(tmp_path / f"{n}.usda"))) for n in "pq")
    assert {k: v.specs for k, v in p.layers.items()} == {k: v.specs for k, v in q.layers.items()}
    assert {k: v.binding for k, v in p.items.items()} == {k: v.binding for k, v in q.items.items()}
    report = _bake(capsys, baked, tmp_path / "r.usda", "--incremental", tmp_path / "p.usda")
    assert (report["incremental"]["read"], report["incremental"]["rebaked"]) == (0, 0)


@pytest.mark.parametrize("rule", sorted(RULES))
def test_every_rules_fingerprints_read_back(tmp_path, capsys, rule):
    """Each rule's order keys (none for bevy's sum) survive the layer: nothing is re-baked."""
    root = _scene(tmp_path)
    _bake(capsys, root, tmp_path / "a.usda", "--rule", rule, "--frames", "1:2")
    prints = read_fingerprints(Sdf.Layer.FindOrOpen(str(tmp_path / "a.usda")))
    assert prints is not None and prints.probes
    inc = _incremental_equals_full(capsys, tmp_path, root, "--rule", rule, "--frames", "1:2")
    assert (inc["read"], inc["rebaked"]) == (0, 0)
