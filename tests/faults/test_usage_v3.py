"""Usage errors that read as internal errors, work bounded up front, and the smaller faults of
issue 25 (items 8, 13, 14): one line and exit 2 for absurd ``--jobs``, malformed
``--scheduler``, ``--frames`` past the bound and ``--tile`` sizes that would name tiles with
300 digits; ``--jobs`` capped with a note; ``| head`` quiet; ``--frames stage`` with its end
before its start warns; a sublayer cycle is a warning, not ``skipped /``; tiled outputs are
byte-identical between runs and timed."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pxr import Sdf, Usd
from scenes import add_grid, add_probe, new_stage

from usdprobe.cli.app import main

from .snapshot import Snapshot

MAX_FRAMES = 10_000  # usdprobe.bake.options.MAX_FRAMES
JOBS_PER_CORE = 4  # usdprobe.bake.options.JOBS_PER_CORE


def _exit(argv) -> int:
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return exc.code


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "scene.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (21, 3, 21))
    for i in range(3):
        for j in range(3):
            add_grid(stage, f"/World/G{i}{j}", x0=i * 7, x1=i * 7 + 5, z0=j * 7, z1=j * 7 + 5,
                     nx=3, nz=3)
    stage.Save()
    return path


def _short_one_line(capsys, *fragments) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usdprobe: error:"), err
    assert "internal error" not in err, err
    assert not re.search(r"\d{21}", err), f"a number of more than 20 digits: {err}"
    for fragment in fragments:
        assert fragment in err, err
    return err


@pytest.mark.parametrize("args,fragment", [
    (["--jobs", "99999999999999999999"], "must be a whole number from 1 to"),
    (["--executor", "dask", "--scheduler", "tcp://localhost"], "(no port)"),
    (["--executor", "dask", "--scheduler", "tcp://[::1"], "is not a scheduler address"),
    (["--executor", "dask", "--scheduler", "10.0.0.5"], "(no port)"),
    (["--executor", "dask", "--scheduler", "tcp://h:99999"], "is not a scheduler address"),
    (["--frames", f"1:{MAX_FRAMES + 1}"], f"at most {MAX_FRAMES} in one bake"),
    (["--frames", "0:1e300"], "gives 1e+300 frames"),
    (["--tile", "1e-300"], "is too small for this stage"),
])
def test_usage_errors_are_one_short_line(scene, tmp_path, capsys, args, fragment):
    snap = Snapshot(scene)
    started = time.perf_counter()
    assert _exit(["bake", scene, "-o", tmp_path / "o.usda", *args]) == 2
    assert time.perf_counter() - started < 30  # refused up front, not after the work
    _short_one_line(capsys, fragment)
    assert not (tmp_path / "o.usda").exists() and not (tmp_path / "o.tiles").exists()
    snap.assert_unchanged()


def test_jobs_beyond_a_multiple_of_the_cores_are_capped_with_a_note(scene, tmp_path, capsys):
    cap = JOBS_PER_CORE * (os.cpu_count() or 1)
    assert main(["bake", str(scene), "-o", str(tmp_path / "o.usda"), "--jobs", str(cap + 1),
                 "--json"]) == 0
    captured = capsys.readouterr()
    note = f"--jobs {cap + 1} capped at {cap}"
    assert note in captured.err
    assert any(note in n for n in json.loads(captured.out)["notes"])


@pytest.mark.parametrize("command", ["inspect", "validate"])
def test_a_reader_that_goes_away_ends_the_command_quietly(tmp_path, command):
    path = tmp_path / "many.usda"
    stage = new_stage(path)
    for i in range(400):  # pages of candidates and findings: more than a pipe holds
        add_probe(stage, f"/World/P{i}", (-1, -1, -1), (1, 1, 1))
    add_grid(stage, "/World/G", x0=-0.5, x1=0.5, nx=2, nz=2)
    stage.Save()
    argv = {"inspect": ["--prim", "/World/G", "--rule", "urp-forward-plus"], "validate": []}[command]
    process = subprocess.Popen([sys.executable, "-m", "usdprobe", command, str(path), *argv],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout is not None and process.stderr is not None
    process.stdout.readline()  # `| head -1`
    process.stdout.close()
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141, err  # 128 + SIGPIPE, as a shell reports `yes | head`
    assert err == "", err


def test_frames_stage_with_its_end_before_its_start_warns(scene, tmp_path, capsys):
    stage = Usd.Stage.Open(str(scene))
    stage.SetStartTimeCode(10)
    stage.SetEndTimeCode(1)
    stage.Save()
    out = tmp_path / "o.usda"
    assert main(["bake", str(scene), "-o", str(out), "--frames", "stage", "--json"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["frames"] == [10.0]
    (warning,) = report["warnings"]
    assert warning["path"] == str(scene)
    assert "endTimeCode 1 is before the startTimeCode 10" in warning["reason"]
    assert main(["bake", str(scene), "-o", str(out), "--frames", "stage"]) == 0
    assert f"warning {scene}: --frames stage:" in capsys.readouterr().err


@pytest.mark.usd_diagnostics_expected  # USD warns about the cycle as it composes
def test_a_sublayer_cycle_is_a_warning_not_a_skipped_prim(tmp_path, capsys):
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    a.write_text('#usda 1.0\n(\n    subLayers = [@./b.usda@]\n)\ndef Xform "World" {}\n')
    b.write_text('#usda 1.0\n(\n    subLayers = [@./a.usda@]\n)\n')
    snap = Snapshot(a)
    assert main(["bake", str(a), "-o", str(tmp_path / "o.usda"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [s for s in report["skipped"] if s["path"] == "/"] == []
    (warning,) = report["warnings"]
    assert warning["path"].endswith("a.usda")
    assert "has cycles" in warning["reason"] and "fix the subLayers" in warning["reason"]
    snap.assert_unchanged()


def test_tiled_outputs_are_the_same_bytes_every_run_and_timed(scene, tmp_path):
    outputs = []
    for seed in ("1", "2", "3"):  # Python's string hashing differs in every process
        out = tmp_path / f"t{seed}.usda"
        done = subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o",
                               str(out), "--tile", "7", "--jobs", "2", "--json"],
                              capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": seed})
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["timings"]["total"] > 0
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1] == outputs[2]
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "t1.usda"))
    assert len(layer.GetPrimAtPath("/World").nameChildren) == 9
