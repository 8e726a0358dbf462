"""One process against `--jobs 2` and dask on compute-heavy bakes (run by hand; not a test).

usage: python benchmarks/bench_parallel.py [--repeat 3] [--case CASE|all]

Issue 15's and 23's cases where parallelism should pay, each baked in fresh processes,
alternating: one process, ``--jobs N`` for N from 2 to the machine's cores, and ``--executor
dask`` on a real local cluster (``dask scheduler`` and ``dask worker --nworkers 2 --nthreads
1`` as their own commands) started once by this script and warmed up by one untimed bake:

* ``1000x10000`` and ``10000x1000``: `harness.generate`'s scenes (meshes × points, 8
  probes), ``urp``;
* ``texture``: 8 grid meshes of 257² points with vertex UVs, 16 probes,
  ``--mode texture --texture-size 1024`` (8 EXRs of 1024² texels);
* ``forward-plus``: 1,000 meshes × 10,000 points under 4,096 probes, ``--rule
  urp-forward-plus`` (`harness.generate`).

Reported: wall-time medians [min–max] (dask's workers are not this script's children, so
only wall time compares; the CPU is the command's own, without its workers); every
output is checked equal to the one-process bake's (the layers' text, with the texture
folder's name made the same). Writes benchmarks/parallel.json and the speed-up plot
benchmarks/parallel.png (against workers; `--jobs N` is the bake's process and N − 1 helpers).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"
sys.path.insert(0, str(HERE))

import harness  # noqa: E402  (the scene generator and child-process timing)


def generate_textured(path: Path, meshes: int = 8, side: int = 257, seed: int = 7) -> None:
    """``meshes`` jittered grids of side² points, 20 units square, in rows of four, with
    linear vertex UVs; two probes of random sizes per mesh over them."""
    from bench_texture import define_probe, define_textured_mesh, grid_topology, new_stage

    rng = np.random.default_rng(seed)
    u, v, st, counts, indices = grid_topology(side)
    stage = new_stage(path)
    for k in range(meshes):
        x, z = (k % 4) * 20.0, (k // 4) * 20.0
        points = np.stack([u.ravel() * 20 + x, rng.normal(0, 0.05, u.size), v.ravel() * 20 + z],
                          axis=1)
        define_textured_mesh(stage, f"/World/Geo/m{k}", points, counts, indices, st)
    rows = (meshes + 3) // 4
    for i in range(2 * meshes):
        translate = (rng.uniform(0, 80), rng.uniform(0, 1), rng.uniform(0, 20 * rows))
        define_probe(stage, f"/World/Probes/p{i}", translate, rng)
    stage.GetRootLayer().Save()


CASES = ("1000x10000", "10000x1000", "texture", "forward-plus")


def scene(case: str) -> tuple[Path, list[str]]:
    """The case's scene (generated once into _work/) and its bake arguments."""
    if case in ("1000x10000", "10000x1000"):  # issue 23's big-mesh and many-mesh scenes, urp
        meshes, points = map(int, case.split("x"))
        return (harness.generated(WORK / f"scene2_{meshes}x{points}_p8.usdc",
                                  lambda path: harness.generate(path, meshes, points, 8)), [])
    if case == "texture":
        return (harness.generated(WORK / "parallel_texture_8x257.usdc", generate_textured),
                ["--mode", "texture", "--texture-size", "1024"])
    return (harness.generated(WORK / "scene2_1000x10000_p4096.usdc",
                              lambda path: harness.generate(path, 1000, 10000, 4096)),
            ["--rule", "urp-forward-plus"])


def layer_text(path: Path) -> str:
    from pxr import Sdf

    text = Sdf.Layer.OpenAsAnonymous(str(path)).ExportToString()
    return text.replace(path.stem + ".textures", "TEXTURES")


@contextlib.contextmanager
def dask_cluster(workers: int) -> Iterator[str]:
    """A real local dask cluster: ``dask scheduler`` and ``dask worker`` (one thread each) as
    commands of their own, as a user starts them; yields the scheduler's address."""
    import distributed

    file = WORK / "parallel_scheduler.json"
    file.unlink(missing_ok=True)
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    dask = str(Path(sys.executable).parent / "dask")  # the command distributed installs
    started = [subprocess.Popen([dask, "scheduler", "--port", "0", "--dashboard-address", ":0",
                                 "--scheduler-file", str(file)], **quiet)]
    try:
        deadline = time.time() + 60
        while not file.exists() or not file.read_text().strip():
            if time.time() > deadline or started[0].poll() is not None:
                raise RuntimeError("the dask scheduler did not start")
            time.sleep(0.1)
        started.append(subprocess.Popen(
            [dask, "worker", "--scheduler-file", str(file), "--nworkers", str(workers),
             "--nthreads", "1", "--no-dashboard"], **quiet))
        with distributed.Client(scheduler_file=str(file), timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)
            address = client.scheduler.address
        yield address
    finally:
        for proc in reversed(started):
            proc.terminate()
            proc.wait(30)


def plot(rows: list[dict], path: Path) -> None:
    """Speed-up (one process's wall / the run's) against workers, one line a case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for k, case in enumerate(dict.fromkeys(r["case"] for r in rows)):
        sel = [r for r in rows if r["case"] == case and r["executor"] == "process"]
        ax.plot([r["workers"] for r in sel], [r["speedup"] for r in sel], "o-", color=f"C{k}",
                label=f"{case}: --jobs")
        for r in rows:
            if r["case"] == case and r["executor"] == "dask":
                ax.plot([r["workers"]], [r["speedup"]], "s", color=f"C{k}", mfc="none",
                        label=f"{case}: dask")
    top = max(r["workers"] for r in rows)
    ax.plot([1, top], [1, top], ":", color="grey", label="linear")
    ax.set_xlabel("workers (1: one process)")
    ax.set_ylabel("speed-up of wall time")
    ax.set_xticks(range(1, top + 1))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"usdprobe bake on {os.cpu_count()} cores")
    fig.tight_layout()
    fig.savefig(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", choices=(*CASES, "all"), default="all")
    ap.add_argument("--json", type=Path, default=HERE / "parallel.json")
    ap.add_argument("--plot", type=Path, default=HERE / "parallel.png",
                    help="the speed-up plot (needs matplotlib: pip install 'usdprobe[bench]')")
    a = ap.parse_args()
    import json

    harness.byte_compile_usdprobe()
    cases = CASES if a.case == "all" else (a.case,)
    cores = os.cpu_count() or 2
    rows: list[dict] = []
    with dask_cluster(2) as address:
        for case in cases:
            path, args = scene(case)
            modes = {"one process": ("process", 1, [])}
            for n in range(2, max(cores, 2) + 1):
                modes[f"--jobs {n}"] = ("process", n, ["--jobs", str(n)])
            modes["dask, 2 workers"] = ("dask", 2, ["--executor", "dask", "--scheduler", address])

            def command(mode, case=case, modes=modes, path=path, args=args):
                out = WORK / f"parallel_{case}_{list(modes).index(mode)}.usdc"
                return out, ["-m", "usdprobe", "bake", str(path), "-o", str(out), "--quiet",
                             *args, *modes[mode][2]]

            harness.run_child(command("dask, 2 workers")[1])  # the workers open the stage once
            runs: dict[str, list] = {mode: [] for mode in modes}
            for _ in range(a.repeat):
                for mode in modes:
                    runs[mode].append(harness.run_child(command(mode)[1]))
            reference = layer_text(command("one process")[0])
            one = harness._stats(runs["one process"], 0)[0]
            print(f"\n{case}: {path.name} {' '.join(args)} (medians of {a.repeat}, [min–max])")
            print("| run | wall s | × one process | CPU s (the command alone) | same output |\n"
                  "|---|---|---|---|---|")
            for mode, (executor, workers, _) in modes.items():
                wall = harness._stats(runs[mode], 0)
                cpu = statistics.median(r[2] for r in runs[mode])
                same = layer_text(command(mode)[0]) == reference
                print(f"| {mode} | {wall[0]:.2f} [{wall[1]:.2f}–{wall[2]:.2f}] | {wall[0] / one:.2f} "
                      f"| {cpu:.2f} | {same} |", flush=True)
                rows.append({"case": case, "run": mode, "executor": executor, "workers": workers,
                             "wall_s": wall[0], "wall_range": wall[1:], "cpu_s": cpu,
                             "speedup": one / wall[0], "same": same})
    a.json.write_text(json.dumps(rows, indent=1) + "\n")
    plot(rows, a.plot)


if __name__ == "__main__":
    main()
