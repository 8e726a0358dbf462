"""``usdprobe validate`` as a command: exit codes, the exact JSON shape, text output, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT, SAMPLES

from usdprobe.cli.app import main

BAD = SAMPLES / "bad"
CLEAN = SAMPLES / "clean" / "probe_box.usda"
ROOM = SAMPLES / "room.usda"


def sample(code: str) -> str:
    return str(next(BAD.glob(f"{code}_*.usda")))


def run(capsys, *args):
    code = main(["validate", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("args, expected", [
    ((CLEAN,), 0),
    ((ROOM,), 0),  # RP010 and RP011 (scaled SofaRig) warnings only
    ((ROOM, "--strict"), 1),
    ((sample("RP003"),), 0),
    ((sample("RP003"), "--strict"), 1),
    ((sample("RP014"), "--strict"), 0),  # info never fails
    ((sample("RP001"),), 1),
    ((CLEAN, sample("RP002")), 1),
    ((sample("RP013"),), 0),
    ((sample("RP013"), "--check-bake"), 1),
    ((sample("RP011"), "--rotation", "honor", "--strict"), 0),
    ((ROOM, "--scale", "sideways"), 2),
])
def test_exit_codes(capsys, args, expected):
    assert run(capsys, *args)[0] == expected


def test_json_is_exactly_the_spec_shape(capsys):
    code, out, _ = run(capsys, ROOM, sample("RP001"), "--json")
    data = json.loads(out)  # nothing but the object on stdout
    assert set(data) == {"findings", "summary"}
    assert data["summary"] == {"error": 1, "warning": 3, "info": 0}
    assert all(set(f) == {"file", "code", "severity", "path", "message"} for f in data["findings"])
    assert [(f["file"], f["code"], f["path"]) for f in data["findings"]] == [
        (str(ROOM), "RP010", "/World/Probes/Left"),
        (str(ROOM), "RP010", "/World/Probes/Right"),
        (str(ROOM), "RP011", "/World/Probes/SofaRig/Sofa"),
        (sample("RP001"), "RP001", "/World/Probe.reflectionProbe:boxSize"),
    ]
    assert code == 1


def test_json_clean(capsys):
    code, out, err = run(capsys, CLEAN, "--json")
    assert json.loads(out) == {"findings": [], "summary": {"error": 0, "warning": 0, "info": 0}}
    assert code == 0 and err == ""


def test_text_groups_by_file_and_prim(capsys):
    code, out, _ = run(capsys, sample("RP012"), CLEAN)
    lines = out.splitlines()
    assert lines[:3] == [
        sample("RP012"),
        "  /World/Floor",
        "    RP012 error /World/Floor.primvars:reflectionProbe:weights: vertex weights have 3 "
        "values; expected 4 points × 1 targets = 4",
    ]
    assert f"{CLEAN}" in lines
    assert "    (note) /World/Probe.reflectionProbe:cubemap: lat-long, 128×64, cube faces 32 px, " \
           "half, lin_rec709 (from file)" in lines
    assert lines[-1] == "1 error(s), 0 warning(s), 0 info in 2 file(s)"


@pytest.mark.usd_diagnostics_expected
@pytest.mark.parametrize("name, content, says", [
    ("missing.usda", None, "no such file"),
    ("notes.txt", "hello", "not a USD file"),
    ("corrupt.usda", "#usda 1.0\ndef Xform \"A\" {{{ nonsense", "cannot be read as USD"),
    ("folder.usda", "dir", "is a folder"),
])
def test_files_that_cannot_be_opened_exit_2_with_a_message(capsys, tmp_path, name, content, says):
    path = tmp_path / name
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_text(content)
    code, out, err = run(capsys, path, CLEAN, "--json")
    assert code == 2
    assert f"usdprobe: error: {path}: {says}" in err
    assert "Traceback" not in err
    assert json.loads(out)["summary"] == {"error": 0, "warning": 0, "info": 0}  # others still ran


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["validate"])
    assert exc.value.code == 2
    assert run(capsys, CLEAN, "--rotation", "sideways")[0] == 2


def test_console_script_keeps_stdout_clean():
    proc = subprocess.run([sys.executable, "-m", "usdprobe", "validate", sample("RP005"), "--json"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 1
    data = json.loads(proc.stdout)
    assert [f["code"] for f in data["findings"]] == ["RP005"]
    assert "Traceback" not in proc.stderr
