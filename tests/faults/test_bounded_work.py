"""Work in proportion to the input (issue 25 items 12 and 13): the text report of ``validate``
costs what its JSON costs (one pass over the findings, not prims × findings), RP010 reports
each probe once however many it ties with, ``validate`` shows progress, and a texture bake
holds the result and one flag a texel, plus a band's temporaries, whatever its size."""

from __future__ import annotations

import io
import tracemalloc

import numpy as np
from scenes import add_grid, add_probe, new_stage

import usdprobe.validation.files as files
from usdprobe.cli import progress
from usdprobe.cli.app import main
from usdprobe.core.texels import texture_weights
from usdprobe.validation.files import text_report, validate_files


def _outside(tmp_path, meshes: int):
    path = tmp_path / "outside.usda"
    stage = new_stage(path)
    add_probe(stage, "/World/P", (-1, -1, -1), (1, 1, 1))
    for i in range(meshes):
        add_grid(stage, f"/World/M{i}", x0=10 + i, x1=10.5 + i, nx=2, nz=2)
    stage.Save()
    return path


def test_the_text_report_is_one_pass_over_the_findings(tmp_path, monkeypatch):
    result = validate_files([str(_outside(tmp_path, 300))])
    rp014 = [f for f in result.findings if f.code == "RP014"]
    assert len(rp014) == 300
    calls = 0
    prim_of = files.prim_of

    def counted(path):
        nonlocal calls
        calls += 1
        return prim_of(path)

    monkeypatch.setattr(files, "prim_of", counted)
    text = text_report(result)
    assert calls <= len(result.findings) + len(result.cubemaps)  # today: prims × findings
    assert text.count("RP014 info") == 300
    lines = text.splitlines()
    assert lines[1] == "  /World/M0" and lines[2].startswith("    RP014 info /World/M0: ")


def test_rp010_reports_each_probe_once_naming_its_ties(tmp_path):
    path = tmp_path / "overlap.usda"
    stage = new_stage(path)
    for i in range(60):  # every other probe a hair larger: each ties with 29 others
        add_probe(stage, f"/World/P{i}", (-1, -1, -1), (1 + 0.001 * (i % 2), 1, 1))
    add_grid(stage, "/World/G", x0=-0.5, x1=0.5, nx=2, nz=2)
    stage.Save()
    rp010 = [f for f in validate_files([str(path)]).findings if f.code == "RP010"]
    assert len(rp010) == 60  # today: 60 × 29 = 1,740
    first = next(f for f in rp010 if f.path == "/World/P0")
    assert first.message.startswith("overlaps /World/P2, /World/P4, /World/P6 and 26 more with "
                                    "equal importance (1) and equal volume (8)")


def test_validate_reports_progress_and_draws_it_on_a_terminal(tmp_path, monkeypatch, capsys):
    path = _outside(tmp_path, 20)
    seen = []
    validate_files([str(path)], progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1][0] == seen[-1][1] > 0
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:], strict=False))

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal = Terminal()
    real = progress.ProgressBar.__init__
    monkeypatch.setattr(progress.ProgressBar, "__init__", lambda self, label, stream=None, **_:
                        real(self, label, stream=terminal, delay=0))
    assert main(["validate", str(path)]) == 0
    assert terminal.getvalue().startswith("\rvalidating [") and terminal.getvalue().endswith("\n")
    assert "validating" not in capsys.readouterr().out


class _UV:
    name, interpolation, corner_count = "st", "vertex", 4
    values = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=np.float32)


def test_a_texture_bake_holds_the_result_and_a_band(tmp_path):
    n = 3072  # 9.4 M texels: today's whole-texture raster and padding add ~200 MB
    points = np.array([(0, 0, 0), (10, 0, 0), (10, 0, 10), (0, 0, 10)], dtype=np.float64)

    def weigh(p):
        w = np.clip(p[:, :1] / 10, 0, 1)
        return w, 1 - w[:, 0]

    tracemalloc.start()
    try:
        result = texture_weights(_UV(), None, points, np.array([[0, 1, 2], [0, 2, 3]]), weigh, 1,
                                 n, padding=4)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    held = result.channels.nbytes + n * n  # the result, and the covered flags
    assert result.texels == n * n
    assert peak - held < 64e6, f"{(peak - held) / 1e6:.0f} MB beyond the result"
    # Bit for bit what the weigher gives at texel centres (column c: u = (c + ½)/N).
    u = (np.arange(n) + 0.5) / n
    np.testing.assert_allclose(result.channels[0, :, 0], np.clip(u, 0, 1), atol=1e-6)
