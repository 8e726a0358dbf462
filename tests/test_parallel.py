"""--jobs and the dask executor give exactly the one-process bake."""

from __future__ import annotations

import shutil

import pytest
from conftest import SAMPLES, SHARED
from pxr import Sdf
from scenes import wrap_with_probes

from usdprobe.bake.executors import StageSource, shards
from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.cli.app import main
from usdprobe.errors import UsageError
from usdprobe.sink.layers import open_layer, open_stage

TEAPOTS = SHARED / "assets/usd-wg-assets/intent-vfx/scenes/teapotScene_layout.usd"


def bake_text(src, out, *args) -> str:
    assert main(["bake", str(src), "-o", str(out), "--quiet", *args]) == 0
    return out.read_text()


@pytest.mark.parametrize("extra", [[], ["--rule", "urp-forward-plus", "--rotation", "honor"]])
def test_jobs_give_the_same_layer_on_the_sample(tmp_path, extra):
    one = bake_text(SAMPLES / "room.usda", tmp_path / "one.usda", *extra)
    two = bake_text(SAMPLES / "room.usda", tmp_path / "two.usda", "--jobs", "2", *extra)
    assert one == two


@pytest.mark.skipif(not TEAPOTS.exists(), reason="../shared/assets is not beside the checkout")
@pytest.mark.parametrize("instancing", ["per-instance", "uninstance"])
def test_jobs_give_the_same_layer_on_instanced_teapots(tmp_path, instancing):
    wrapper = wrap_with_probes(TEAPOTS, tmp_path / "teapots.wrap.usda")
    one = bake_text(wrapper, tmp_path / "one.usda", "--instancing", instancing)
    two = bake_text(wrapper, tmp_path / "two.usda", "--instancing", instancing, "--jobs", "2")
    assert one == two


def test_jobs_with_frames_and_in_place(tmp_path):
    lbs = SHARED / "assets/openusd/testUsdSkelBakeSkinning/lbs.usda"
    if not lbs.exists():
        pytest.skip("../shared/assets is not beside the checkout")
    wrapper = wrap_with_probes(lbs, tmp_path / "lbs.wrap.usda")
    one = bake_text(wrapper, tmp_path / "one.usda", "--frames", "1:30:3")
    two = bake_text(wrapper, tmp_path / "two.usda", "--frames", "1:30:3", "--jobs", "2")
    assert one == two
    room = tmp_path / "room"
    shutil.copytree(SAMPLES, room)
    assert main(["bake", str(room / "room.usda"), "--in-place", "--jobs", "2", "--quiet"]) == 0
    assert "ReflectionProbeBindingAPI" in (room / "room.usda").read_text()


def test_unsaved_root_layers_are_refused(tmp_path):
    shutil.copytree(SAMPLES, tmp_path / "s")
    stage = open_stage(open_layer(str(tmp_path / "s" / "room.usda")))
    stage.GetPrimAtPath("/World/Probes/Left").SetActive(False)
    with pytest.raises(UsageError, match="unsaved changes"):
        bake_stage(stage, BakeOptions(jobs=2))


def test_stage_source_round_trips_an_anonymous_root(tmp_path):
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(str(SAMPLES / "room.usda"))
    from pxr import Usd
    stage = Usd.Stage.Open(layer)
    again = StageSource.of(stage).open()
    assert again.GetPrimAtPath("/World/Props/Table/Geom")


def test_shards_are_contiguous_and_cover_everything():
    paths = [f"/p{i}" for i in range(10)]
    parts = shards(paths, 2)
    assert [p for part in parts for p in part] == paths and len(parts) == 4
    assert shards(paths[:3], 4) == [["/p0"], ["/p1"], ["/p2"]]


def test_dask_executor_on_a_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        one = bake_text(SAMPLES / "room.usda", tmp_path / "one.usda")
        two = bake_text(SAMPLES / "room.usda", tmp_path / "two.usda", "--executor", "dask",
                        "--scheduler", cluster.scheduler_address)
    assert one == two


def test_executor_usage_errors(tmp_path, capsys):
    out = str(tmp_path / "o.usda")
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", out, "--executor", "dask"]) == 2
    assert "needs --scheduler ADDRESS" in capsys.readouterr().err
    assert main(["bake", str(SAMPLES / "room.usda"), "-o", out, "--executor", "ray"]) == 2
    assert "unknown executor 'ray'; available: process, dask" in capsys.readouterr().err


def test_jobs_in_texture_mode_write_the_same_textures(tmp_path):
    import OpenImageIO as oiio

    args = ["--mode", "texture", "--texture-size", "16"]
    one = bake_text(SAMPLES / "room.usda", tmp_path / "one.usda", *args)
    two = bake_text(SAMPLES / "room.usda", tmp_path / "two.usda", *args, "--jobs", "2")
    assert one.replace("one.textures", "X") == two.replace("two.textures", "X")
    def files(folder):
        return sorted(str(p.relative_to(folder)) for p in folder.rglob("*.exr"))

    names = files(tmp_path / "one.textures")
    assert names and names == files(tmp_path / "two.textures")  # same digest, same folder name
    for name in names:
        a = oiio.ImageBuf(str(tmp_path / "one.textures" / name)).get_pixels(oiio.FLOAT)
        b = oiio.ImageBuf(str(tmp_path / "two.textures" / name)).get_pixels(oiio.FLOAT)
        assert (a == b).all()
