"""One process against `--jobs 2` and dask on compute-heavy bakes (run by hand; not a test).

usage: python benchmarks/bench_parallel.py [--repeat 3] [--case CASE|all]

Issue 15's and 23's cases where parallelism should pay, each baked in fresh processes,
alternating: one process, ``--jobs 2``, and ``--executor dask`` on a 2-worker LocalCluster
(one thread each) started once by this script and warmed up by one untimed bake:

* ``1000x10000`` and ``10000x1000``: `harness.generate`'s scenes (meshes × points, 8
  probes), ``urp``;
* ``texture``: 8 grid meshes of 257² points with vertex UVs, 16 probes,
  ``--mode texture --texture-size 1024`` (8 EXRs of 1024² texels);
* ``forward-plus``: 1,000 meshes × 10,000 points under 4,096 probes, ``--rule
  urp-forward-plus`` (`harness.generate`).

Reported: wall-time medians [min–max] (dask's workers are not this script's children, so
only wall time compares; the CPU is the command's own, without its workers); every
output is checked equal to the one-process bake's (the layers' text, with the texture
folder's name made the same).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", choices=(*CASES, "all"), default="all")
    a = ap.parse_args()
    import distributed

    harness.byte_compile_usdprobe()
    cases = CASES if a.case == "all" else (a.case,)
    before = dict(os.environ)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        # Starting its nannies, distributed puts its worker environment (MALLOC_TRIM_THRESHOLD_
        # = 65536, OMP_NUM_THREADS = 1, …) into this process's: the bakes run here must not
        # inherit it (under that trim threshold the one-process texture bake took 5.7 s, not 3).
        os.environ.clear()
        os.environ.update(before)
        for case in cases:
            path, args = scene(case)
            modes = {"one process": [], "--jobs 2": ["--jobs", "2"],
                     "dask, 2 workers": ["--executor", "dask", "--scheduler",
                                         cluster.scheduler_address]}

            def command(mode, case=case, modes=modes, path=path, args=args):
                out = WORK / f"parallel_{case}_{list(modes).index(mode)}.usdc"
                return out, ["-m", "usdprobe", "bake", str(path), "-o", str(out), "--quiet",
                             *args, *modes[mode]]

            harness.run_child(command("dask, 2 workers")[1])  # the workers open the stage once
            runs: dict[str, list] = {mode: [] for mode in modes}
            for _ in range(a.repeat):
                for mode in modes:
                    runs[mode].append(harness.run_child(command(mode)[1]))
            reference = layer_text(command("one process")[0])
            print(f"\n{case}: {path.name} {' '.join(args)} (medians of {a.repeat}, [min–max])")
            print("| run | wall s | CPU s (the command alone) | same output |\n|---|---|---|---|")
            for mode in modes:
                wall = harness._stats(runs[mode], 0)
                cpu = statistics.median(r[2] for r in runs[mode])
                same = layer_text(command(mode)[0]) == reference
                print(f"| {mode} | {wall[0]:.2f} [{wall[1]:.2f}–{wall[2]:.2f}] | {cpu:.2f} | {same} |")


if __name__ == "__main__":
    main()
