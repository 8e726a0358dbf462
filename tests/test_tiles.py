"""A bake by spatial tiles (--tile) equals the one-machine bake, locally and on a dask cluster."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd

from tests.conftest import SAMPLES
from tests.scenes import add_grid, add_probe, new_stage
from usdprobe.bake.tiles import tile_of
from usdprobe.cli.app import main

BINDING = ("reflectionProbe:probes", "primvars:reflectionProbe:weights",
           "primvars:reflectionProbe:skyWeight", "reflectionProbe:rule")


def _bindings(path) -> dict:
    """Every baked prim's binding as the composed output stage shows it."""
    layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.Open(layer)
    found = {}
    for prim in stage.Traverse():
        if "ReflectionProbeBindingAPI" not in prim.GetAppliedSchemas():
            continue
        values = []
        for name in BINDING:
            prop = prim.GetProperty(name)
            if name == "reflectionProbe:probes":
                values.append([str(t) for t in prop.GetTargets()])
            else:
                value = prop.Get() if prop else None
                values.append(None if value is None else np.asarray(value).tolist())
        found[str(prim.GetPath())] = values
    return found


def _scene(tmp_path):
    """A row of meshes across four tiles of 10 units, probes straddling the tile borders."""
    stage = new_stage(tmp_path / "row.usda")
    for k in range(8):
        add_grid(stage, f"/World/M{k}", 5.0 * k, 5.0 * k + 4, 5, 0, 4, 5)
    add_probe(stage, "/World/Probes/A", (-1, -1, -1), (17, 2, 5))
    add_probe(stage, "/World/Probes/B", (12, -1, -1), (41, 2, 5), importance=2)
    stage.GetRootLayer().Save()
    return tmp_path / "row.usda"


def test_tiles_follow_the_up_axis():
    assert tile_of(np.array([12.0, 99.0, -3.0]), 10, "Y") == (1, -1)
    assert tile_of(np.array([12.0, -3.0, 99.0]), 10, "Z") == (1, -1)


def test_a_tiled_bake_equals_a_one_machine_bake(tmp_path):
    scene = _scene(tmp_path)
    one, tiled = tmp_path / "one.usda", tmp_path / "tiled.usda"
    assert main(["bake", str(scene), "-o", str(one), "--quiet", "--no-fingerprints"]) == 0
    assert main(["bake", str(scene), "-o", str(tiled), "--quiet", "--tile", "10", "--jobs", "2"]) == 0
    assert _bindings(tiled) == _bindings(one) and len(_bindings(one)) == 8
    assert not (tmp_path / "tiled.tiles").exists()  # the tile layers are gone once stitched


def test_a_tiled_bake_on_a_local_dask_cluster(tmp_path, local_cluster):
    room = SAMPLES / "room.usda"
    one, tiled = tmp_path / "one.usda", tmp_path / "tiled.usda"
    assert main(["bake", str(room), "-o", str(one), "--quiet", "--no-fingerprints"]) == 0
    assert main(["bake", str(room), "-o", str(tiled), "--quiet", "--tile", "3",
                 "--executor", "dask", "--scheduler", local_cluster.scheduler_address]) == 0
    assert _bindings(tiled) == _bindings(one) and len(_bindings(one)) == 10


def test_a_bad_tile_size_is_a_usage_error(tmp_path, capsys):
    try:
        code = main(["bake", str(SAMPLES / "room.usda"), "-o", str(tmp_path / "o.usda"), "--tile", "0"])
    except SystemExit as exc:  # argparse's own exit
        code = exc.code
    assert code == 2
    assert "tile size '0' is not a number > 0" in capsys.readouterr().err
