"""Cost per point of every rule's select + weigh against urp (run by hand).

usage: python benchmarks/bench_rules.py [--meshes 1000] [--points 10000] [--probes 8]
                                        [--repeat 3] [--bake]

The scene is harness.py's (N grid meshes, P random probes), generated once into
benchmarks/_work/. Every mesh's world surface is read once; then, per rule, the time of
``rule.select`` + ``rule.weigh`` over all meshes (what the rule itself costs, no USD) is
the fastest of ``--repeat`` runs (the least disturbed by other work on a shared machine;
the median is shown too), reported per point and against urp. ``--bake`` also times
the whole in-process ``bake_stage`` per rule (read + weigh + author).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

import usdprobe  # noqa: F401  registers the schemas first

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import WORK, generate

from usdprobe.bake.options import BakeOptions
from usdprobe.bake.run import bake_stage
from usdprobe.core.rules import RULES
from usdprobe.source.meshes import read_surface
from usdprobe.source.probes import read_probes
from usdprobe.source.walk import renderable_prims


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=1000)
    ap.add_argument("--points", type=int, default=10000)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bake", action="store_true", help="also time bake_stage per rule")
    a = ap.parse_args()
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"scene_{a.meshes}x{a.points}_p{a.probes}.usdc"
    if not scene.exists():
        generate(scene, a.meshes, a.points, a.probes)
    stage = Usd.Stage.Open(str(scene))
    code = Usd.TimeCode.EarliestTime()
    xforms = UsdGeom.XformCache(code)
    items = [i for i in renderable_prims(stage, code)[0] if i.kind == "mesh"]
    surfaces = [read_surface(i.prim, code, xforms) for i in items]
    points = sum(len(s.points) for s in surfaces)
    print(f"{len(surfaces)} meshes, {points:,} points, {a.probes} probes; best of {a.repeat}")
    base = None
    for name, rule in RULES.items():
        runs, slots = [], 0
        for _ in range(a.repeat):
            probes, _ = read_probes(stage, code, "ignore", xforms)  # fresh: no cached mapping
            t0 = time.perf_counter()
            slots = 0
            for surface in surfaces:
                slots += len(rule.select(surface, probes, None).chosen)  # selects and weighs
            runs.append(time.perf_counter() - t0)
        t = min(runs)
        base = base or t
        line = (f"{name:>17}: select+weigh {t:6.2f} s (median {statistics.median(runs):.2f}), "
                f"{1e9 * t / points:6.1f} ns/point, ×{t / base:4.2f} urp, "
                f"{slots / len(surfaces):.2f} probes bound per mesh")
        if a.bake:
            bakes = []
            for _ in range(a.repeat):
                fresh = Usd.Stage.Open(Sdf.Layer.OpenAsAnonymous(str(scene)))
                fresh.SetEditTarget(Usd.EditTarget(fresh.GetSessionLayer()))
                t0 = time.perf_counter()
                bake_stage(fresh, BakeOptions(rule=name))
                bakes.append(time.perf_counter() - t0)
            line += f"; bake_stage {min(bakes):6.2f} s"
        print(line, flush=True)


if __name__ == "__main__":
    main()
