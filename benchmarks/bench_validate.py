"""``usdprobe validate`` as text against ``--json``, side by side in one run (run by hand).

usage: python benchmarks/bench_validate.py [--meshes 3000] [--probes 500] [--repeat 3]

Two scenes, generated once into benchmarks/_work/ (usda, as users write them):

* **outside**: N small meshes beyond the one probe, one RP014 finding each (issue 25: 3,000
  of them took 102 s as text and 3.5 s as JSON);
* **overlap**: P overlapping probes, every other one a hair larger, so each ties with half of
  the others (RP010; 500 of them took over 600 s as text), and one mesh.

Each command runs in a fresh process, text and JSON alternating, K times; the table gives
the median wall time of each and text ÷ JSON (1.0: the text report costs what the JSON does).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from harness import WORK, generated  # noqa: E402


def outside_scene(meshes: int):
    def make(path: Path) -> None:
        from scenes import add_grid, add_probe, new_stage

        import usdprobe  # noqa: F401  registers the schemas

        stage = new_stage(path)
        add_probe(stage, "/World/P", (-1, -1, -1), (1, 1, 1))
        for i in range(meshes):
            add_grid(stage, f"/World/M{i}", x0=10 + i, x1=10.5 + i, nx=2, nz=2)
        stage.Save()
    return make


def overlap_scene(probes: int):
    def make(path: Path) -> None:
        from scenes import add_grid, add_probe, new_stage

        import usdprobe  # noqa: F401

        stage = new_stage(path)
        for i in range(probes):
            add_probe(stage, f"/World/P{i}", (-1, -1, -1), (1 + 0.001 * (i % 2), 1, 1))
        add_grid(stage, "/World/G", x0=-0.5, x1=0.5, nx=2, nz=2)
        stage.Save()
    return make


def seconds(scene: Path, json: bool) -> float:
    command = [sys.executable, "-m", "usdprobe", "validate", str(scene), *(["--json"] if json else [])]
    started = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - started
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=3000)
    parser.add_argument("--probes", type=int, default=500)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenes = {
        f"outside ({args.meshes} RP014)": generated(WORK / f"validate_outside_{args.meshes}.usda",
                                                    outside_scene(args.meshes)),
        f"overlap ({args.probes} probes, RP010)": generated(
            WORK / f"validate_overlap_{args.probes}.usda", overlap_scene(args.probes)),
    }
    print(f"| scene | text | --json | text ÷ json |  (median of {args.repeat}, fresh processes)")
    print("|---|---:|---:|---:|")
    for name, scene in scenes.items():
        text, json = [], []
        for _ in range(args.repeat):
            text.append(seconds(scene, json=False))
            json.append(seconds(scene, json=True))
        t, j = statistics.median(text), statistics.median(json)
        print(f"| {name} | {t:.2f} s | {j:.2f} s | {t / j:.2f} |")


if __name__ == "__main__":
    main()
