"""Bake the 1,000-teapot scene of ../shared/assets in both instancing modes (run by hand).

usage: python benchmarks/bench_teapots.py [--repeat R]

Wraps teapotScene_layout.usd with four probes placed from its bounds (the tests' helper),
then runs `usdprobe bake` in a fresh process per run and reports the median wall time and
the peak RSS of the child for --instancing per-instance and uninstance.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

from harness import byte_compile_usdprobe  # the bake as pip installs it (byte-compiled)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENE = ROOT.parent / "shared/assets/usd-wg-assets/intent-vfx/scenes/teapotScene_layout.usd"
WORK = HERE / "_work"


def run_child(args: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one child process."""
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # the child: exec so that its RSS is its own
        os.execv(sys.executable, [sys.executable, *args])
    _, status, usage = os.wait4(pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"bake failed: {' '.join(args)}")
    return time.perf_counter() - start, usage.ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    from scenes import wrap_with_probes

    import usdprobe  # noqa: F401  registers the schemas before the helper opens a stage

    WORK.mkdir(exist_ok=True)
    byte_compile_usdprobe()
    wrapper = wrap_with_probes(SCENE, WORK / "teapots.wrap.usda")
    for mode in ("per-instance", "uninstance"):
        out = WORK / f"teapots.{mode}.usdc"
        runs = [run_child(["-m", "usdprobe", "bake", str(wrapper), "-o", str(out), "--quiet",
                           "--instancing", mode]) for _ in range(a.repeat)]
        wall = statistics.median(r[0] for r in runs)
        rss = max(r[1] for r in runs)
        print(f"{mode:>12}: {wall:6.2f} s wall (median of {a.repeat}), peak RSS {rss:6.0f} MiB, "
              f"output {out.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
