"""The scaling table and plot: 1k / 10k / 100k meshes × 8 / 100 / 1,000 probes (by hand).

usage: python benchmarks/scaling.py [--points 100] [--repeat 3] [--max-meshes 100000]

Runs `harness.measure` for every combination (scenes are generated once into
benchmarks/_work/), writes benchmarks/scaling.json, prints a Markdown table for
benchmarks/README.md and draws benchmarks/scaling.png (needs matplotlib:
pip install 'usdprobe[bench]').
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from harness import measure

HERE = Path(__file__).resolve().parent
MESHES = (1_000, 10_000, 100_000)
PROBES = (8, 100, 1_000)


def table(rows: list[dict]) -> str:
    """Medians with [min–max] over the alternating runs; ratios are run-by-run (CPU: user +
    sys of the child, which the shared machine disturbs less than wall time)."""
    def rng(r, key, digits=2):
        lo, hi = r[f"{key}_range"]
        return f"{r[key]:.{digits}f} [{lo:.{digits}f}–{hi:.{digits}f}]"

    lines = ["| meshes | probes | fair floor CPU s | bake CPU s | bake / floor, CPU | bake / floor, wall "
             "| bake CPU µs per mesh | floor → bake MiB |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['meshes']:,} | {r['probes']:,} | {rng(r, 'fair_cpu_s')} "
                     f"| {rng(r, 'bake_cpu_s')} | {rng(r, 'cpu_ratio')} | {rng(r, 'time_ratio')} "
                     f"| {r['bake_cpu_us_per_mesh']:.0f} | {r['fair_mib']:.0f} → {r['bake_mib']:.0f} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_time, ax_mesh) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    for probes in PROBES:
        sel = [r for r in rows if r["probes"] == probes]
        if not sel:
            continue
        meshes = [r["meshes"] for r in sel]
        ax_time.plot(meshes, [r["bake_s"] for r in sel], "o-", label=f"bake, {probes} probes")
        ax_mesh.plot(meshes, [r["bake_us_per_mesh"] for r in sel], "o-", label=f"{probes} probes")
    floor = [r for r in rows if r["probes"] == PROBES[0]]
    ax_time.plot([r["meshes"] for r in floor], [r["floor_s"] for r in floor], "k--",
                 label="fair floor")
    for ax in (ax_time, ax_mesh):
        ax.set_xscale("log")
        ax.set_xlabel("meshes")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    ax_time.set_yscale("log")
    ax_time.set_ylabel("wall time (s), median")
    ax_time.set_title("bake vs the fair floor")
    ax_mesh.set_ylabel("bake wall time per mesh (µs)")
    ax_mesh.set_title("cost per mesh (flat = no meshes × probes term)")
    fig.tight_layout()
    fig.savefig(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-meshes", type=int, default=MESHES[-1])
    a = ap.parse_args()
    rows = []
    for meshes in (m for m in MESHES if m <= a.max_meshes):
        for probes in PROBES:
            row = measure(meshes, a.points, probes, "urp", a.repeat)  # the default bake
            print(f"{meshes:>7} meshes, {probes:>5} probes: bake {row['bake_s']:.2f} s, "
                  f"floor {row['floor_s']:.2f} s, {row['bake_us_per_mesh']:.0f} µs/mesh", flush=True)
            rows.append(row)
    (HERE / "scaling.json").write_text(json.dumps(rows, indent=1))
    print(table(rows))
    plot(rows, HERE / "scaling.png")


if __name__ == "__main__":
    main()
