"""A cubemap whose header claims far more pixels than its file holds (issue 25 item 10):
``validate`` judges size and layout from the header (RP006, RP007) without decoding, and the
radiance preview refuses images above its stated size with one line. Each command runs in a
child process under a 3 GB address-space limit: decoding the 60000 × 30000 PNG would need
5.4 GB, which fails the allocation (an internal error) before the fix."""

from __future__ import annotations

import json
import resource
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from pxr import Sdf
from scenes import add_grid, add_probe, new_stage

from usdprobe.preview.radiance import PREVIEW_LIMIT_PIXELS
from usdprobe.source.cubemap import DECODE_LIMIT_PIXELS

ADDRESS_SPACE = 3 << 30


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def forged_png(path: Path, width: int, height: int, size: int) -> Path:
    """An 8-bit RGB PNG whose IHDR says ``width`` × ``height``, holding a fraction of one row
    of pixel data, padded with a text chunk to exactly ``size`` bytes."""
    head = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
    data = _chunk(b"IDAT", zlib.compress(b"\0" + b"\x10" * 3000, 9))
    end = _chunk(b"IEND", b"")
    pad = size - len(head) - len(data) - len(end) - 12 - 5
    assert pad >= 0
    path.write_bytes(head + data + _chunk(b"tEXt", b"note\0" + b"x" * pad) + end)
    assert path.stat().st_size == size
    return path


def probe_scene(path: Path, cubemap: str) -> Path:
    stage = new_stage(path)
    add_grid(stage, "/World/Floor", nx=3, nz=3)
    probe = add_probe(stage, "/World/Probe", (-1, -1, -1), (11, 3, 11))
    probe.GetAttribute("reflectionProbe:cubemap").Set(Sdf.AssetPath(cubemap))
    stage.Save()
    return path


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def usdprobe(*args: str) -> subprocess.CompletedProcess:
    """``python -m usdprobe ARGS`` in a child process under the address-space limit."""
    return subprocess.run([sys.executable, "-m", "usdprobe", *args], capture_output=True,
                          text=True, timeout=120, preexec_fn=_limited)


def _findings(result) -> dict[str, str]:
    assert result.returncode in (0, 1), result.stderr
    return {f["code"]: f["message"] for f in json.loads(result.stdout)["findings"]}


def test_the_limits_are_what_the_readme_states():
    assert DECODE_LIMIT_PIXELS == 8192 * 4096 and PREVIEW_LIMIT_PIXELS == 4096 * 4096


def test_a_header_of_60000_by_30000_in_140_bytes_is_rp006_without_decoding(tmp_path):
    forged_png(tmp_path / "huge.png", 60000, 30000, 140)
    scene = probe_scene(tmp_path / "scene.usda", "./huge.png")
    found = _findings(usdprobe("validate", str(scene), "--json"))
    assert set(found) == {"RP006"}, found
    assert "claims 60000×30000 pixels (1,800,000,000) in a file of 140 bytes" in found["RP006"]
    assert "truncated or its header is wrong" in found["RP006"]


def test_a_huge_header_of_no_layout_is_rp007_from_the_header(tmp_path):
    # 60002 × 30000: 2.00007 : 1, no layout; 4 KB can hold 1.8 G pixels by the header rule
    forged_png(tmp_path / "odd.png", 60002, 30000, 4096)
    scene = probe_scene(tmp_path / "scene.usda", "./odd.png")
    found = _findings(usdprobe("validate", str(scene), "--json"))
    assert set(found) == {"RP007"}, found
    assert "is 60002×30000" in found["RP007"]


def test_a_plausible_huge_lat_long_is_judged_from_its_header(tmp_path):
    forged_png(tmp_path / "big.png", 60000, 30000, 4096)
    scene = probe_scene(tmp_path / "scene.usda", "./big.png")
    result = usdprobe("validate", str(scene))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "lat-long, 60000×30000, cube faces 15000 px, uint8" in result.stdout
    assert "pixels not decoded (over 33,554,432): judged from the header" in result.stdout


@pytest.mark.parametrize("size, why", [
    (140, "cannot hold them"),  # read_cubemap refuses it as unreadable
    (4096, "more than the radiance preview reads (16,777,216 pixels, e.g. 4096×2048)"),
])
def test_the_radiance_preview_refuses_a_huge_cubemap_in_one_line(tmp_path, size, why):
    forged_png(tmp_path / "huge.png", 60000, 30000, size)
    scene = probe_scene(tmp_path / "scene.usda", "./huge.png")
    result = usdprobe("preview", str(scene), "-o", str(tmp_path / "preview.usda"), "--radiance")
    assert result.returncode == 0, result.stderr
    (line,) = [ln for ln in result.stderr.splitlines() if "huge.png" in ln]
    assert line.startswith("note: probe /World/Probe: cubemap ./huge.png: ") and why in line
    assert line.endswith("; the sky is shown")
