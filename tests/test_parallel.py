"""--jobs and the dask executor give exactly the one-process bake."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import SAMPLES, SHARED
from pxr import Sdf, Usd
from scenes import wrap_with_probes

from usdprobe.bake.executors import StageSource, executor_for, shards
from usdprobe.bake.options import BakeOptions, RunOptions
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
        bake_stage(stage, BakeOptions(), executor=executor_for(RunOptions(jobs=2)))


def test_stage_source_round_trips_an_anonymous_root(tmp_path):
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(str(SAMPLES / "room.usda"))
    from pxr import Usd
    stage = Usd.Stage.Open(layer)
    again = StageSource.of(stage).open()
    assert again.GetPrimAtPath("/World/Props/Table/Geom")


def test_shards_are_contiguous_and_cover_everything():
    """About eight shards per process (they balance however the items' sizes vary), each at
    most 512 items, neighbours together."""
    paths = [f"/p{i}" for i in range(100)]
    parts = shards(paths, 2)
    assert [p for part in parts for p in part] == paths and len(parts) == 16
    assert shards(paths[:3], 4) == [["/p0"], ["/p1"], ["/p2"]]
    many = shards(list(range(10_000)), 2)
    assert len(many) == 20 and max(map(len, many)) == 500


def test_dask_executor_on_a_local_cluster(tmp_path, local_cluster):
    one = bake_text(SAMPLES / "room.usda", tmp_path / "one.usda")
    two = bake_text(SAMPLES / "room.usda", tmp_path / "two.usda", "--executor", "dask",
                    "--scheduler", local_cluster.scheduler_address)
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


def test_packed_results_round_trip_every_field():
    """A shard's results travel as `PackedResults`: unpacked, they equal what the worker
    computed (float32 values, every frame, the fingerprint, skipped prims as notes)."""
    import pickle

    from usdprobe.bake.executors import PackedResults
    from usdprobe.bake.plan import plan_bake
    from usdprobe.bake.report import Note
    from usdprobe.bake.weigh import weigh

    stage = Usd.Stage.Open(str(SAMPLES / "room.usda"))
    plan = plan_bake(stage, BakeOptions(frames=(1.0, 2.0), primvars="both"), fingerprints=True)
    results = weigh(plan, plan.items) + [Note("/World/Gone", "a reason")]
    back = pickle.loads(pickle.dumps(PackedResults.of(results))).unpack()
    assert len(back) == len(results)
    for got, want in zip(back, results, strict=True):
        if isinstance(want, Note):
            assert got == want
            continue
        assert got.kind is want.kind and got.texture == want.texture
        b, w = got.binding, want.binding
        assert (b.path, b.probes, b.rule, b.layout, b.textures) == \
            (w.path, w.probes, w.rule, w.layout, w.textures)
        assert len(b.values) == len(w.values) == 2
        for (t, weights, sky), (t0, weights0, sky0) in zip(b.values, w.values, strict=True):
            assert t == t0 and weights.dtype == np.float32 and weights.shape == np.shape(weights0)
            np.testing.assert_array_equal(weights, np.asarray(weights0, np.float32))
            np.testing.assert_array_equal(sky, np.asarray(sky0, np.float32))
        f, f0 = got.fingerprint, want.fingerprint
        assert (f.kind, f.digest) == (f0.kind, f0.digest)
        np.testing.assert_array_equal(f.lo, f0.lo)
        np.testing.assert_array_equal(f.hi, f0.hi)


@pytest.mark.parametrize("options", [
    BakeOptions(), BakeOptions(frames=(1.0, 2.0), primvars="both"),
    BakeOptions(rule="urp-forward-plus", rotation="honor", primvars="slots")])
def test_a_shard_a_helper_writes_merges_into_what_the_bake_writes(options):
    """With ``--jobs``, a helper authors its shard into a layer of its own and the bake copies
    the specs (`write_shard`, `merge_shard`): the output layer, the report and the fingerprints
    equal those of writing the same results in the bake itself."""
    import pickle

    from usdprobe.bake.plan import plan_bake
    from usdprobe.bake.weigh import weigh
    from usdprobe.bake.write import finish, merge_shard, write, write_shard, writes_apart

    def bake(apart: bool):
        out = Sdf.Layer.CreateAnonymous(".usda")
        out.subLayerPaths.append(str(SAMPLES / "room.usda"))
        stage = Usd.Stage.Open(out)
        assert writes_apart(stage)
        plan = plan_bake(stage, options, fingerprints=True)
        results = weigh(plan, plan.items)
        if apart:  # two shards, each written apart and sent as a helper's would be
            for part in (results[:3], results[3:]):
                merge_shard(plan, pickle.loads(pickle.dumps(write_shard(plan, part))))
        else:
            write(plan, results)
        report = finish(plan)
        return out.ExportToString(), report.baked, report.skipped, report.fingerprints

    here, apart = bake(False), bake(True)
    assert here[0] == apart[0] and "ReflectionProbeBindingAPI" in here[0]
    assert here[1:3] == apart[1:3] and here[1]
    assert here[3].to_dict() == apart[3].to_dict()


def test_shards_are_not_written_apart_into_an_input_baked_in_place(tmp_path):
    """In place, the edit target holds the prims' own specs, which a copied spec would
    replace: helpers then send values and the bake writes them."""
    from usdprobe.bake.write import writes_apart

    shutil.copytree(SAMPLES, tmp_path / "s")
    assert not writes_apart(Usd.Stage.Open(str(tmp_path / "s" / "room.usda")))


class _AtOnce:
    """Helpers that run each call as it is submitted (in this process): every shard handed
    to them is finished before the bake weighs its next one."""

    def __init__(self):
        self.calls = 0

    def submit(self, function, *args):
        from concurrent.futures import Future

        future = Future()
        future.set_result(function(*args))
        self.calls += 1
        return future

    def resolve(self, future):
        return future

    def result(self, future):
        return future.result()

    def close(self):
        pass


def test_helpers_that_finish_their_shards_get_more_at_once():
    """The bake keeps its helpers ``2 × helpers`` shards ahead, counting only shards not done:
    helpers that finish at once take every shard but the bake's first (counting finished
    ones too, they took two until the bake itself reached them, and the bake weighed nearly
    all); the batches still come in stage order."""
    from usdprobe.bake.executors import _Weighing
    from usdprobe.bake.plan import plan_bake

    out = Sdf.Layer.CreateAnonymous(".usda")
    out.subLayerPaths.append(str(SAMPLES / "room.usda"))
    stage = Usd.Stage.Open(out)
    helpers = _AtOnce()
    weighing = _Weighing(helpers, StageSource.of(stage), 2, True, "test")
    weighing._join()  # the warm-ups are submitted on a thread: shards go to helpers once warm
    plan = plan_bake(stage, BakeOptions())
    work = shards([(i.path, str(i.kind)) for i in plan.items], 2)
    batches = list(weighing(plan))
    written = [b for b in batches if b.written is not None]
    assert len(work) > 3 and len(written) == len(work) - 1 == helpers.calls - 1  # one warm-up
    order = [r.binding.path for b in batches if b.written is None for r in b.results]
    order += [p.path for b in written for p in b.written.baked]
    assert order == [i.path for i in plan.items]


def test_helpers_started_ahead_end_with_a_bake_refused_before_weighing(tmp_path, capsys):
    """`--jobs` starts its helpers before the bake checks and opens the input
    (`executors.head_start`); a bake refused by those checks ends them too."""
    psutil = pytest.importorskip("psutil")
    import os
    import time

    shutil.copytree(SAMPLES, tmp_path / "s")
    top = tmp_path / "s" / "top.usda"
    top.write_text('#usda 1.0\n(\n    subLayers = [@room.usda@]\n)\n')

    def helpers() -> set[int]:  # the fork server's children (it and the resource tracker stay)
        return {p.pid for p in psutil.Process().children(recursive=True) if p.ppid() != os.getpid()}

    assert main(["bake", str(top), "-o", str(tmp_path / "s" / "room.usda"), "--jobs", "2",
                 "--quiet"]) == 2
    assert "room.usda" in capsys.readouterr().err
    deadline = time.time() + 10
    while helpers() and time.time() < deadline:
        time.sleep(0.1)
    assert not helpers()
