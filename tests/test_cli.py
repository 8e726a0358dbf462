"""The usdprobe command end to end: files written, input untouched, errors and exit codes."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES, SHARED
from pxr import Sdf, Usd
from scenes import weights_of

from usdprobe.cli.app import main
from usdprobe.cli.progress import ProgressBar

ROOM = SAMPLES / "room.usda"


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def room(tmp_path):
    """A private copy of the samples, so tests can check and change the files."""
    shutil.copytree(SAMPLES, tmp_path / "samples")
    return tmp_path / "samples" / "room.usda"


def test_bake_sample_writes_a_layer_over_the_input(room, tmp_path, capsys):
    before = digest(room.parent)
    out = tmp_path / "out" / "room.probes.usda"
    out.parent.mkdir()
    assert main(["bake", str(room), "-o", str(out)]) == 0
    assert digest(room.parent) == before  # the input is never modified
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../samples/room.usda"]
    source = Sdf.Layer.FindOrOpen(str(room))
    for key in ("defaultPrim", "upAxis", "metersPerUnit"):
        assert layer.pseudoRoot.GetInfo(key) == source.pseudoRoot.GetInfo(key)
    # The layer holds only the bake's opinions: overs, nothing defined.
    specs = []
    layer.Traverse("/", lambda p: specs.append(layer.GetObjectAtPath(p)))
    prims = [s for s in specs if isinstance(s, Sdf.PrimSpec)]
    assert prims and all(p.specifier == Sdf.SpecifierOver for p in prims)
    stage = Usd.Stage.Open(str(out))
    # Hand-derived slots of the sample room (samples/README.md): the table probe has the
    # higher importance; Left and Right tie on importance and volume, Right holds more of
    # the table's area.
    table = stage.GetPrimAtPath("/World/Props/Table/Geom")
    assert weights_of(table)[0] == ["/World/Probes/Table", "/World/Probes/Right"]
    ceiling = stage.GetPrimAtPath("/World/Room/Ceiling")
    assert weights_of(ceiling)[0] == ["/World/Probes/Left", "/World/Probes/Right"]
    out_text = capsys.readouterr().out
    assert out_text.startswith("baked 10 prim(s) with rule urp")


def test_every_sample_mesh_is_bound_in_range(room, tmp_path):
    out = tmp_path / "room.probes.usdc"
    assert main(["bake", str(room), "-o", str(out), "--quiet"]) == 0
    stage = Usd.Stage.Open(str(out))
    meshes = [p for p in stage.Traverse() if p.GetTypeName() == "Mesh"]
    assert len(meshes) == 10
    for prim in meshes:
        targets, w, sky = weights_of(prim)
        assert targets, prim.GetPath()
        assert w.min() >= 0 and w.max() <= 1 and sky.min() >= 0
        assert np.all(w.sum(axis=1) + sky <= 1 + 1e-6)


def test_json_report(room, tmp_path, capsys):
    out = tmp_path / "room.probes.usda"
    assert main(["bake", str(room), "-o", str(out), "--json", "--rule", "urp-forward-plus"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rule"] == "urp-forward-plus" and report["rotation"] == "ignore"
    assert report["output"] == str(out)
    assert report["counts"]["meshes"] == 10 and report["counts"]["skipped"] == 0
    assert report["counts"]["probes"] == 6
    assert {p["path"] for p in report["prims"]} >= {"/World/Props/Ball/Geom", "/World/Room/Floor"}
    assert set(report["timings"]) >= {"read", "weigh", "write", "total"}


def test_in_place_authors_into_the_input(room):
    assert main(["bake", str(room), "--in-place", "--quiet"]) == 0
    stage = Usd.Stage.Open(str(room))
    assert weights_of(stage.GetPrimAtPath("/World/Room/Floor"))[0]
    assert not any(p.name.startswith(".") for p in room.parent.iterdir())  # no temp files


def test_progress_bar_draws_only_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        bar = ProgressBar("baking", stream=stream, delay=0)
        bar(5, 10)
        bar.close()
    assert tty.getvalue() == "\rbaking [###############---------------] 5/10\n"
    assert pipe.getvalue() == ""


@pytest.mark.parametrize("args,message", [
    (["bake", "missing.usda", "-o", "x.usda"], "missing.usda: no such file"),
    (["bake", "{room}", "-o", "x.usda", "--rule", "unreal"],
     "unknown rule 'unreal'; available: urp, urp-forward-plus, hdrp, godot, eevee, bevy"),
    (["bake", "{room}", "-o", "x.usda", "--rule", "hdrp", "--rotation", "honor"],
     "--rotation does not apply to rule hdrp: the engine rules (hdrp, godot, eevee, bevy) always "
     "honour the probe's rotation (hdrp ignores its scale, the others apply it); drop --rotation"),
    (["bake", "{room}", "-o", "x.usda", "--rotation", "yes"],
     "unknown rotation mode 'yes'; available: ignore, honor"),
    (["bake", "{room}"], "give either -o OUTPUT (a new layer over INPUT) or --in-place"),
    (["bake", "{room}", "-o", "x.usda", "--in-place"], "give either -o OUTPUT"),
    (["bake", "{room}", "-o", "{room}"], "is the input; use --in-place"),
    (["bake", "{room}", "-o", "x.txt"], "extension must be one of .usda, .usdc, .usd"),
    (["bake", "{room}", "-o", "nowhere/x.usda"], "does not exist"),
    (["bake", "{notusd}", "-o", "x.usda"], "not a USD file"),
    (["bake", "{corrupt}", "-o", "x.usda"], "cannot be read as USD"),
])
@pytest.mark.usd_diagnostics_expected
def test_user_errors_exit_2_with_one_message(room, tmp_path, monkeypatch, capsys, args, message):
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "corrupt.usda").write_text("#usda 1.0\ndef Xform \"A\" {\n  float x = \n")
    names = {"room": str(room), "notusd": str(tmp_path / "notes.txt"),
             "corrupt": str(tmp_path / "corrupt.usda")}
    monkeypatch.chdir(tmp_path)
    assert main([a.format(**names) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("usdprobe: error: ") and message in err[-1]
    assert not any("Traceback" in line for line in err)
    assert not (tmp_path / "x.usda").exists()


def test_bad_argument_values_exit_2(room, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bake", str(room), "-o", "x.usda", "--max-probes", "zero"])
    assert exc.value.code == 2
    assert "'zero' is not a whole number ≥ 1" in capsys.readouterr().err


def test_failed_write_leaves_no_partial_output(room, tmp_path, capsys):
    blocker = tmp_path / "taken.usda"
    blocker.mkdir()  # a folder where the output file should go: the final rename fails
    assert main(["bake", str(room), "-o", str(blocker), "--quiet"]) == 2
    assert "could not be written" in capsys.readouterr().err
    assert blocker.is_dir() and list(blocker.iterdir()) == []
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_failed_bake_keeps_a_previous_output(tmp_path, capsys):
    out = tmp_path / "out.usda"
    out.write_text("#usda 1.0\n")
    (tmp_path / "bad.usda").write_text("#usda 1.0\ndef \"A\" {\n")
    assert main(["bake", str(tmp_path / "bad.usda"), "-o", str(out)]) == 2
    assert out.read_text() == "#usda 1.0\n"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "usdprobe", *args], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, "PYTHONWARNINGS": "error"})


def test_python_m_usdprobe_and_the_console_script(tmp_path):
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("usdprobe ")
    r = run("bake", str(ROOM), "-o", str(tmp_path / "o.usda"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # no USD warnings on the sample
    script = shutil.which("usdprobe", path=str(Path(sys.executable).parent))
    if script:  # installed (not merely importable from the checkout)
        r = subprocess.run([script, "plugin-path"], capture_output=True, text=True)
        assert r.returncode == 0 and (Path(r.stdout.strip()) / "plugInfo.json").is_file()


@pytest.mark.skipif(not (SHARED / "conformance" / "check.py").exists(),
                    reason="../shared/conformance is not beside this checkout")
def test_public_conformance_scenes(tmp_path):
    r = subprocess.run([sys.executable, str(SHARED / "conformance" / "check.py"),
                        "--usdprobe", f"{sys.executable} -m usdprobe", "--keep", str(tmp_path),
                        "--v2"],
                       capture_output=True, text=True, cwd=Path(__file__).parent.parent)
    assert r.returncode == 0, r.stdout[-3000:]
    # v2: the blend-0 faces-and-edges scenes, baked with --scale honor and ignore as well.
    assert r.stdout.strip().splitlines()[-1] == "28 passed, 0 failed"


def test_frames_stage_uses_the_stage_time_range(tmp_path, capsys):
    lbs = SHARED / "assets/openusd/testUsdSkelBakeSkinning/lbs.usda"
    if not lbs.exists():
        pytest.skip("../shared/assets is not beside the checkout")
    out = tmp_path / "lbs.probes.usda"
    assert main(["bake", str(lbs), "-o", str(out), "--frames", "stage", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == [float(t) for t in range(1, 31)]  # startTimeCode 1, end 30
    assert main(["bake", str(ROOM), "-o", str(out), "--frames", "stage"]) == 2
    assert "room.usda has no startTimeCode/endTimeCode" in capsys.readouterr().err
    assert main(["bake", str(ROOM), "-o", str(out), "--frames", "1:2", "--time", "1"]) == 2
    assert "either --time or --frames" in capsys.readouterr().err


def _validator_findings(path: Path) -> set[tuple[str, str, tuple[str, ...]]]:
    """(validator, error name, prim sites) from every validator in USD's registry."""
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    stage = Usd.Stage.Open(str(path))
    found = set()
    for error in UsdValidation.ValidationContext(validators).Validate(stage):
        validator = error.GetValidator()
        sites = tuple(sorted(str(s.GetPrim().GetPath()) for s in error.GetSites() if s.IsPrim()))
        found.add((validator.GetMetadata().name if validator else "", error.GetName(), sites))
    return found


@pytest.mark.parametrize("sample", ["room.usda", "clean/probe_box.usda"])
def test_usd_validators_find_nothing_new_on_the_output(tmp_path, sample):
    out = tmp_path / "baked.usda"
    assert main(["bake", str(SAMPLES / sample), "-o", str(out), "--quiet"]) == 0
    before, after = _validator_findings(SAMPLES / sample), _validator_findings(out)
    assert after <= before, after - before


@pytest.mark.parametrize("crate", [False, True])
def test_in_place_keeps_a_usd_files_encoding(tmp_path, crate):
    src = tmp_path / "scene.usd"
    layer = Sdf.Layer.FindOrOpen(str(SAMPLES / "clean" / "probe_box.usda"))
    layer.Export(str(src), args={"format": "usdc" if crate else "usda"})
    assert main(["bake", str(src), "--in-place", "--quiet"]) == 0
    head = src.read_bytes()[:8]
    assert head.startswith(b"PXR-USDC") if crate else head.startswith(b"#usda")
    assert "ReflectionProbeBindingAPI" in Sdf.Layer.OpenAsAnonymous(str(src)).ExportToString()
