"""The default bake (fingerprints) against `--no-fingerprints`, directly (run by hand).

usage: python benchmarks/bench_fingerprints.py [--meshes 10000] [--points 1000] [--repeat 9]

Issue 15's target 3: the default bake within 1.05× of ``--no-fingerprints``. The harness's
scene (generated once into _work/); the two bakes alternate in fresh processes; CPU (user +
sys) medians [min–max], the ratio of the medians and the run-by-run ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import harness  # noqa: E402  (the scene generator and child-process timing)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=10000)
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=9)
    a = ap.parse_args()
    scene = harness.generated(harness.WORK / f"scene2_{a.meshes}x{a.points}_p8.usdc",
                              lambda path: harness.generate(path, a.meshes, a.points, 8))
    bake = ["-m", "usdprobe", "bake", str(scene), "-o", str(harness.WORK / "fingerprints.usdc"),
            "--quiet"]
    harness.byte_compile_usdprobe()
    runs: dict[str, list] = {"default": [], "--no-fingerprints": []}
    for _ in range(a.repeat):
        runs["default"].append(harness.run_child(bake))
        runs["--no-fingerprints"].append(harness.run_child(bake + ["--no-fingerprints"]))
    print(f"{scene.name}, {a.repeat} alternating pairs, CPU s:")
    for name, r in runs.items():
        cpu = harness._stats(r, 2)
        print(f"  {name:18s} {cpu[0]:.3f} [{cpu[1]:.3f}–{cpu[2]:.3f}]")
    ratios = [d[2] / n[2] for d, n in zip(runs["default"], runs["--no-fingerprints"], strict=True)]
    medians = harness._stats(runs["default"], 2)[0] / harness._stats(runs["--no-fingerprints"], 2)[0]
    print(f"  ratio of medians {medians:.3f}; run by run {statistics.median(ratios):.3f} "
          f"[{min(ratios):.3f}–{max(ratios):.3f}] (goal ≤ 1.05)")


if __name__ == "__main__":
    main()
