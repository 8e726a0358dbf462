"""Refresh after moving one probe, live and between runs, against a full bake (run by hand).

usage: python benchmarks/bench_incremental.py [--meshes 1000] [--points 1000] [--probes 8]
                                              [--rule urp] [--moves 5]

The scene is bench_bake.py's (N grid meshes scattered over a square, P random probes), in
memory. Timed: a full bake; `LiveBake.refresh` after moving one probe (repeated ``--moves``
times, a different probe each time) with the number of meshes the probe touched; and
`incremental_bake` against the full bake's layer after the same kind of move. The goal is a
refresh that costs in proportion to the meshes the probe touches, not to the scene.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

import usdprobe  # noqa: F401  registers the schemas first

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import WORK, generate

from usdprobe.bake.incremental import bake_with_fingerprints, incremental_bake
from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.live.engine import LiveBake


def _move(stage: Usd.Stage, rng, path: str) -> None:
    op = UsdGeom.Xformable(stage.GetPrimAtPath(path)).GetOrderedXformOps()[0]
    old = np.array(op.Get())
    op.Set(Gf.Vec3d(*(old + rng.uniform(-3, 3, 3) * (1, 0, 1))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=1000)
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rule", default="urp")
    ap.add_argument("--moves", type=int, default=5)
    a = ap.parse_args()
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"scene_{a.meshes}x{a.points}_p{a.probes}.usdc"
    if not scene.exists():
        generate(scene, a.meshes, a.points, a.probes)
    options = BakeOptions(rule=a.rule)
    rng = np.random.default_rng(3)
    probes = [f"/World/Probes/p{i}" for i in range(a.probes)]

    # Full bake, on a fresh in-memory copy of the scene.
    stage = Usd.Stage.Open(Sdf.Layer.OpenAsAnonymous(str(scene)))
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    t0 = time.perf_counter()
    full = bake_stage(stage, options)
    full_s = time.perf_counter() - t0
    print(f"scene: {a.meshes} meshes × ~{a.points} points, {a.probes} probes, rule {a.rule}")
    print(f"  full bake:                 {full_s:8.3f} s ({len(full.baked)} prims)")

    # Live: the engine's first bake, then one probe moved per refresh.
    stage = Usd.Stage.Open(Sdf.Layer.OpenAsAnonymous(str(scene)))
    t0 = time.perf_counter()
    live = LiveBake(stage, options)
    print(f"  live, first bake:          {time.perf_counter() - t0:8.3f} s (bake + fingerprints)")
    rows = []
    for i in range(a.moves):
        _move(stage, rng, probes[i % len(probes)])
        result = live.refresh()
        rows.append((result.seconds, len(result.paths)))
        each = result.seconds / max(len(result.paths), 1) * 1e3
        print(f"  live refresh, move {probes[i % len(probes)]:<16} {result.seconds:8.3f} s, "
              f"{len(result.paths):4d} meshes touched ({each:.2f} ms each)")
    live.close()
    median = statistics.median(s for s, _ in rows)
    touched = statistics.median(n for _, n in rows)
    print(f"  live refresh median:       {median:8.3f} s for a median {touched:.0f} meshes "
          f"(full bake per mesh × touched ≈ {full_s / len(full.baked) * touched:.3f} s); "
          f"{full_s / median:.1f}× faster than a full bake")

    # Between runs: full bake with fingerprints into a layer, move a probe, incremental bake.
    stage = Usd.Stage.Open(Sdf.Layer.OpenAsAnonymous(str(scene)))
    previous = Sdf.Layer.CreateAnonymous("previous.usda")
    stage.GetSessionLayer().TransferContent(previous)
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    t0 = time.perf_counter()
    bake_with_fingerprints(stage, options)
    with_prints = time.perf_counter() - t0
    previous.TransferContent(stage.GetSessionLayer())
    stage.GetSessionLayer().Clear()
    _move(stage, rng, probes[0])
    t0 = time.perf_counter()
    report = incremental_bake(stage, previous, options)
    inc_s = time.perf_counter() - t0
    inc = report.incremental
    print(f"  full bake + fingerprints:  {with_prints:8.3f} s")
    print(f"  --incremental after 1 move:{inc_s:8.3f} s ({inc['rebaked']} re-baked, {inc['reused']} "
          f"reused; fingerprints {report.timings['fingerprint']:.3f} s)")


if __name__ == "__main__":
    main()
