"""`usdprobe view` on a big bake: the page's size, its build time and its time to first frame
in headless Chromium (run by hand; not a test).

usage: python benchmarks/bench_view.py [--meshes 1000] [--points 10000] [--probes 8]
                                       [--budget N ...] [--repeat 3]

The scene is harness.py's (N jittered grid meshes of M points, P probes), baked once with
``usdprobe bake`` into usdc. For each budget (default: the command's default, 1,000,000):

* build: ``usdprobe view BAKED -o PAGE.html --budget B`` in fresh processes, ``--repeat``
  times: wall and CPU time (user + sys) and peak RSS, medians with [min–max]; the page's size
  and the points it shows;
* open: the page in a fresh tab of one headless Chromium (Debian's ``chromium``, SwiftShader
  WebGL, driven by tests/browser.py), ``--repeat`` times: the time from navigation to the
  first frame drawn (the page's ``performance.now()`` at its first animation frame after the
  first render), and its parts (three.js loaded, data inflated, scene built, first render).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

import harness  # noqa: E402  (the scene generator and child-process timing)

DEFAULT_BUDGET = 1_000_000


def baked_scene(meshes: int, points: int, probes: int) -> Path:
    scene = harness.generated(WORK / f"view_{meshes}x{points}x{probes}.usdc",
                              lambda p: harness.generate(p, meshes, points, probes))
    baked = scene.with_name(scene.stem + ".probes.usdc")
    if not baked.exists():
        subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o", str(baked),
                        "--quiet"], check=True)
    return baked


def build(baked: Path, page: Path, budget: int, repeat: int) -> dict:
    runs = [harness.run_child(["-m", "usdprobe", "view", str(baked), "-o", str(page),
                               "--budget", str(budget)]) for _ in range(repeat)]
    return {"wall": harness._stats(runs, 0), "rss": harness._stats(runs, 1),
            "cpu": harness._stats(runs, 2), "bytes": page.stat().st_size}


def open_in_chromium(page: Path, repeat: int) -> dict:
    from browser import Browser, find_chromium

    executable = find_chromium()
    if executable is None:
        return {}
    firsts, parts = [], []
    with Browser(executable, timeout=300) as chromium:
        for _ in range(repeat):
            tab = chromium.page(1280, 800)
            tab.goto(page.as_uri(), "window.usdprobeView.ready || window.usdprobeView.error", timeout=300)
            error = tab.evaluate("window.usdprobeView.error")
            if error:
                raise SystemExit(f"{page}: {error}")
            firsts.append(tab.evaluate("window.usdprobeView.firstFrameMs") / 1000)
            parts.append(tab.evaluate("window.usdprobeView.timings"))
            shown = tab.evaluate("window.usdprobeView.meta.shown")
            errors = tab.errors()
            tab.close()
            if errors:
                raise SystemExit(f"{page}: console errors {errors}")
    median = {k: statistics.median(p[k] for p in parts) / 1000 for k in parts[0]}
    return {"first": (statistics.median(firsts), min(firsts), max(firsts)), "parts": median,
            "shown": shown}


def describe(budget: int, b: dict, o: dict) -> str:
    def span(t, unit="s", digits=2):
        return f"{t[0]:.{digits}f} {unit} [{t[1]:.{digits}f}–{t[2]:.{digits}f}]"

    lines = [f"budget {budget:,}: page {b['bytes'] / 1e6:.1f} MB, build {span(b['wall'])} wall, "
             f"{span(b['cpu'])} CPU, peak RSS {b['rss'][0]:.0f} MiB"]
    if o:
        p = o["parts"]
        lines.append(f"  first frame {span(o['first'])} ({o['shown']:,} points): HTML parsed "
                     f"{p['start']:.2f} s, three.js {p['three'] - p['start']:.2f} s, data "
                     f"{p['data'] - p['three']:.2f} s, scene {p['built'] - p['data']:.2f} s, "
                     f"first render {p['rendered'] - p['built']:.2f} s")
    else:
        lines.append("  (no chromium: time to first frame not measured)")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=1000)
    parser.add_argument("--points", type=int, default=10000)
    parser.add_argument("--probes", type=int, default=8)
    parser.add_argument("--budget", type=int, nargs="+", default=[DEFAULT_BUDGET])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    harness.byte_compile_usdprobe()
    baked = baked_scene(args.meshes, args.points, args.probes)
    print(f"{args.meshes:,} meshes × {args.points:,} points, {args.probes} probes: {baked}")
    for budget in args.budget:
        page = WORK / f"{baked.stem}.{budget}.html"
        b = build(baked, page, budget, args.repeat)
        o = open_in_chromium(page, args.repeat)
        print(describe(budget, b, o), flush=True)


if __name__ == "__main__":
    main()
