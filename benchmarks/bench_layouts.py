"""Write time of each primvar layout on many small meshes (run by hand).

usage: python benchmarks/bench_layouts.py [--meshes 3000]

In memory: N 3 × 3 grid meshes in a row under one probe. Timed: the bake's ``write`` phase
(the sink) with ``--primvars packed``, ``slots`` and ``both``, best of three, and packed with
the sink's scan for stale binding primvars switched off, which is what that scan costs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from pxr import Usd
from scenes import add_grid, add_probe

import usdprobe  # noqa: F401  registers the schemas first
import usdprobe.sink.binding as binding
from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=3000)
    args = parser.parse_args()
    stage = Usd.Stage.CreateInMemory()
    for i in range(args.meshes):
        add_grid(stage, f"/World/M{i}", i, i + 1, 3, 0, 1, 3)
    add_probe(stage, "/World/P", (-1, -1, -1), (args.meshes + 1, 1, 2), blend=5)

    def write_seconds(layout: str) -> float:
        best = float("inf")
        for _ in range(3):  # a fresh stage on the same root layer: an empty session layer
            fresh = Usd.Stage.Open(stage.GetRootLayer())
            fresh.SetEditTarget(Usd.EditTarget(fresh.GetSessionLayer()))
            best = min(best, bake_stage(fresh, BakeOptions(primvars=layout)).timings["write"])
        return best

    for layout in ("packed", "slots", "both"):
        print(f"{layout:>6}: write {write_seconds(layout):.3f} s for {args.meshes} meshes")
    scan = binding._stale_names
    binding._stale_names = lambda stack, spec, fresh: set()
    try:
        print(f"packed without the stale scan: write {write_seconds('packed'):.3f} s")
    finally:
        binding._stale_names = scan


if __name__ == "__main__":
    main()
