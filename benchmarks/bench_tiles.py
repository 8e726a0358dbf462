"""Tiled bakes against the untiled bake, side by side (run by hand; issue 23 target 3).

usage: python benchmarks/bench_tiles.py [--meshes 2000] [--points 1024] [--tiles 9 81 800]
                                        [--repeat 3] [--dask-demo]

harness.py's scene (N jittered grid meshes over a square of side ~2√N, 8 probes). Alternating
fresh processes: the untiled bake (``--jobs 2``) and ``--tile SIZE --jobs 2`` for tile sizes
that cut the square into about the asked numbers of tiles. Reported per case: wall and CPU
(the command with every process it started, sampled: `run_tree`), peak RSS of the largest
process, and the target's terms: tiled CPU against 1.3 × the untiled CPU + T × 50 ms.
Each tiled output is checked value-equal to the untiled one.

``--dask-demo``: the 1,000 × 10,000-point scene (10 M points) baked in 16 tiles on a dask
LocalCluster of two one-thread workers whose memory limit is ``--share`` (90 %) of the untiled
bake's peak RSS: the workers' own peaks are reported (each tile job opens only its tile's
prims).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import harness  # noqa: E402  (the scene generator and child-process timing)

WORK = harness.WORK


def _values(path: Path) -> dict:
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    out = {}
    for prim in stage.Traverse():
        rel = prim.GetRelationship("reflectionProbe:probes")
        if rel:
            out[str(prim.GetPath())] = (
                tuple(map(str, rel.GetTargets())),
                *(np.asarray(prim.GetAttribute(n).Get()).tobytes()
                  for n in ("primvars:reflectionProbe:weights", "primvars:reflectionProbe:skyWeight")
                  if prim.GetAttribute(n).HasValue()))
    return out


def run_tree(args: list[str]) -> tuple[float, float, float]:
    """(wall s, peak RSS MiB of the largest process, CPU s of the process and every process
    it started) of one command: its helpers live under a fork server that is never waited
    for, so rusage misses them; their CPU times are sampled every 20 ms instead (what a
    helper spends in its last 20 ms is missed)."""
    import subprocess
    import time

    import psutil

    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, *args])
    root = psutil.Process(child.pid)
    cpu: dict[int, float] = {}
    rss: dict[int, float] = {}
    while child.poll() is None:
        try:
            tree = [root, *root.children(recursive=True)]
        except psutil.NoSuchProcess:
            break
        for process in tree:
            try:
                times, memory = process.cpu_times(), process.memory_info()
            except psutil.NoSuchProcess:
                continue
            cpu[process.pid] = times.user + times.system
            rss[process.pid] = max(rss.get(process.pid, 0.0), memory.rss / 2**20)
        time.sleep(0.02)
    wall = time.perf_counter() - start
    if child.returncode:
        raise SystemExit(f"child failed: {' '.join(args)}")
    return wall, max(rss.values(), default=0.0), sum(cpu.values())


def _fmt(runs: list[tuple[float, float, float]], column: int, unit: str = "s") -> str:
    median, lo, hi = harness._stats(runs, column)
    return f"{median:.2f} [{lo:.2f}–{hi:.2f}] {unit}"


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def dask_demo(repeat: int, share: float) -> None:
    import dask
    import distributed

    scene = harness.generated(WORK / "scene2_1000x10000_p8.usdc",
                              lambda p: harness.generate(p, 1000, 10000, 8))
    untiled = harness.run_child(["-m", "usdprobe", "bake", str(scene), "-o",
                                 str(WORK / "tiles_untiled.usdc"), "--quiet", "--no-fingerprints"])
    limit = int(share * untiled[1] * 2**20)
    extent = math.ceil(math.sqrt(1000)) * 2.0
    size = extent / 4  # 4 × 4 tiles
    print(f"untiled 1,000 × 10,000: wall {untiled[0]:.2f} s, peak {untiled[1]:.0f} MiB; dask "
          f"workers limited to {limit / 2**20:.0f} MiB each, tile size {size:g} (16 tiles)")
    # The limit only: no pause or spill before it (a paused worker holds its tile forever);
    # the nanny still ends a worker that passes 95 % of it.
    with dask.config.set({"distributed.worker.memory.target": False,
                          "distributed.worker.memory.spill": False,
                          "distributed.worker.memory.pause": False}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     memory_limit=limit, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        for _ in range(repeat):
            wall, _, cpu = harness.run_child(
                ["-m", "usdprobe", "bake", str(scene), "-o", str(WORK / "tiles_dask.usdc"),
                 "--quiet", "--tile", str(size), "--executor", "dask", "--scheduler",
                 cluster.scheduler_address])
            peaks = client.run(_peak_rss_mib)
            print(f"  tiled on dask: wall {wall:.2f} s (the command's own CPU {cpu:.2f} s); worker "
                  f"peaks {', '.join(f'{p:.0f}' for p in peaks.values())} MiB")
    same = _values(WORK / "tiles_dask.usdc") == _values(WORK / "tiles_untiled.usdc")
    print(f"  output equal to the untiled bake's: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=2000)
    ap.add_argument("--points", type=int, default=1024)
    ap.add_argument("--tiles", type=int, nargs="+", default=[9, 81, 800])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dask-demo", action="store_true")
    ap.add_argument("--share", type=float, default=0.9,
                    help="--dask-demo: each worker's memory limit as a share of the untiled peak")
    ap.add_argument("--json", type=Path, help="append one JSON line per case to this file")
    a = ap.parse_args()
    harness.byte_compile_usdprobe()
    if a.dask_demo:
        dask_demo(a.repeat, a.share)
        return
    scene = harness.generated(WORK / f"scene2_{a.meshes}x{a.points}_p8.usdc",
                              lambda p: harness.generate(p, a.meshes, a.points, 8))
    extent = math.ceil(math.sqrt(a.meshes)) * 2.0
    base = ["-m", "usdprobe", "bake", str(scene), "--quiet", "--no-fingerprints", "--jobs", "2"]
    untiled_out = WORK / "tiles_untiled.usdc"
    commands = {"untiled": base + ["-o", str(untiled_out)]}
    for count in a.tiles:
        size = extent / math.sqrt(count)
        commands[f"{count} tiles"] = base + ["-o", str(WORK / f"tiles_{count}.usdc"), "--tile",
                                             f"{size:.6g}"]
    runs: dict[str, list] = {name: [] for name in commands}
    for _ in range(a.repeat):
        for name, command in commands.items():
            runs[name].append(run_tree(command))
    expected = _values(untiled_out)
    untiled_cpu = statistics.median(r[2] for r in runs["untiled"])
    print(f"{a.meshes} meshes × {a.points} points, 8 probes, --jobs 2; medians of {a.repeat}")
    print("| bake | wall | CPU (with its helpers) | peak RSS | CPU target: 1.3 × untiled + T × 50 ms "
          "| equal |")
    print("|---|---:|---:|---:|---:|---|")
    for name, command in commands.items():
        tiles = 0 if name == "untiled" else int(name.split()[0])
        target = 1.3 * untiled_cpu + tiles * 0.05
        same = _values(Path(command[command.index("-o") + 1])) == expected
        cpu = statistics.median(r[2] for r in runs[name])
        print(f"| {name} | {_fmt(runs[name], 0)} | {_fmt(runs[name], 2)} | {_fmt(runs[name], 1, 'MiB')} | "
              f"{'' if not tiles else f'{target:.2f} s ({cpu / target:.2f} of it)'} | {same} |")
        if a.json:
            with a.json.open("a") as f:
                f.write(json.dumps({"bench": "tiles", "case": name, "runs": runs[name],
                                    "equal": same}) + "\n")


if __name__ == "__main__":
    main()
