"""Growth: time and memory of `usdprobe bake` from 10³ to 10⁶ items (issue 23.6; by hand).

usage: python benchmarks/bench_growth.py [--sizes 1000 10000 100000 1000000]
                                         [--families meshes instances instancer]
                                         [--repeat 3] [--repeat-big 1] [--json FILE] [--plot FILE]

Three families of scenes, generated once with the Sdf API into benchmarks/_work/ (usdc), each
item a 24-point cube (six quads, four points a face) on a jittered grid, with 8 probe boxes of
distinct sizes over the scene (each cube meets one or two):

* ``meshes``: N Mesh prims, each with its own translate (their points are the same local
  values, which usdc stores once);
* ``instances``: N native instances (instanceable prims referencing one prototype, a class
  holding the cube), each with its own translate: the bake writes one constant binding per
  instance root;
* ``instancer``: one PointInstancer of N instances of the cube: one item, N tuples.

Each size is measured in fresh processes, alternating (``--repeat`` runs; ``--repeat-big``
from 10⁵ items on):

* the **floor**, what the stage and the output must hold: open the stage (every prim
  composed), then hold the bake's own output as an in-memory layer (`Sdf.Layer.TransferContent`
  of the baked file into an anonymous layer, as the bake authors it) and export it as usdc;
* the **bake**: ``usdprobe bake SCENE -o OUT.usdc --quiet`` (defaults: urp, fingerprints).

Wall and CPU time (user + sys) and peak RSS of each child (``wait4``), medians [min–max];
the bake's own memory is its peak minus the floor's. Writes benchmarks/growth.json and the
log–log plot benchmarks/growth.png (needs matplotlib: pip install 'usdprobe[bench]') and
prints the table for benchmarks/README.md with the fitted log–log slopes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

import numpy as np
from harness import WORK, byte_compile_usdprobe, generated, run_child

HERE = Path(__file__).resolve().parent
FAMILIES = ("meshes", "instances", "instancer")
SIZES = (1_000, 10_000, 100_000, 1_000_000)
PROBES = 8
BIG = 100_000  # from this size on, --repeat-big runs


def _cube() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 0.5-wide cube as 24 points (4 per face), 6 quads: counts and indices."""
    corners = np.array([(x, y, z) for x in (-0.25, 0.25) for y in (-0.25, 0.25) for z in (-0.25, 0.25)])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    points = np.array([corners[i] for face in faces for i in face], np.float32)
    return points, np.full(6, 4, np.int32), np.arange(24, dtype=np.int32)


def _offsets(n: int, seed: int) -> tuple[np.ndarray, float]:
    """n jittered grid positions, one per unit cell of a cube of side ⌈n^⅓⌉ (float64), and that side."""
    side = int(np.ceil(n ** (1 / 3) - 1e-9))
    rng = np.random.default_rng(seed)
    cells = np.stack(np.unravel_index(np.arange(n), (side, side, side)), axis=1).astype(np.float64)
    return cells + 0.5 + rng.uniform(-0.2, 0.2, (n, 3)), float(side)


def generate(path: Path, family: str, n: int, seed: int = 11) -> None:
    """The ``family`` scene of ``n`` items (see the module's docstring) at ``path``."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    import usdprobe  # noqa: F401  registers the schemas

    points, counts, indices = _cube()
    offsets, side = _offsets(n, seed)
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, "Y")
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    vt_points = Vt.Vec3fArray.FromNumpy(points)
    vt_counts, vt_indices = Vt.IntArray.FromNumpy(counts), Vt.IntArray.FromNumpy(indices)
    names = Sdf.ValueTypeNames

    def mesh(spec: Sdf.PrimSpec) -> None:
        spec.specifier = Sdf.SpecifierDef
        spec.typeName = "Mesh"
        for name, type_name, value in (("points", names.Point3fArray, vt_points),
                                       ("faceVertexCounts", names.IntArray, vt_counts),
                                       ("faceVertexIndices", names.IntArray, vt_indices)):
            Sdf.AttributeSpec(spec, name, type_name).default = value

    def place(spec: Sdf.PrimSpec, offset) -> None:
        Sdf.AttributeSpec(spec, "xformOp:translate", names.Double3).default = Gf.Vec3d(*offset)
        Sdf.AttributeSpec(spec, "xformOpOrder", names.TokenArray,
                          Sdf.VariabilityUniform).default = Vt.TokenArray(["xformOp:translate"])

    def groups(root: str, kind: str) -> None:  # 1,000 items a group, as large scenes nest them
        for p in (root, *(f"{root}/g{g}" for g in range((n + 999) // 1000))):
            group = layer.GetPrimAtPath(p)
            group.specifier, group.typeName = Sdf.SpecifierDef, kind

    with Sdf.ChangeBlock():  # Sdf specs: a million prims in minutes, not hours
        if family == "meshes":
            for k, offset in enumerate(offsets.tolist()):
                spec = Sdf.CreatePrimInLayer(layer, f"/World/Geo/g{k // 1000}/m{k}")
                mesh(spec)
                place(spec, offset)
            groups("/World/Geo", "Xform")
        elif family == "instances":
            proto = Sdf.CreatePrimInLayer(layer, "/Prototypes/Cube")
            proto.specifier, proto.typeName = Sdf.SpecifierClass, "Xform"
            mesh(Sdf.CreatePrimInLayer(layer, "/Prototypes/Cube/Geom"))
            reference = Sdf.Reference(primPath="/Prototypes/Cube")
            for k, offset in enumerate(offsets.tolist()):
                spec = Sdf.CreatePrimInLayer(layer, f"/World/Inst/g{k // 1000}/i{k}")
                spec.specifier, spec.typeName = Sdf.SpecifierDef, "Xform"
                spec.referenceList.Prepend(reference)
                spec.instanceable = True
                place(spec, offset)
            groups("/World/Inst", "Xform")
        elif family == "instancer":
            spec = Sdf.CreatePrimInLayer(layer, "/World/Scatter")
            spec.specifier, spec.typeName = Sdf.SpecifierDef, "PointInstancer"
            holder = Sdf.CreatePrimInLayer(layer, "/World/Scatter/Prototypes")
            holder.specifier = Sdf.SpecifierDef
            mesh(Sdf.CreatePrimInLayer(layer, "/World/Scatter/Prototypes/Cube"))
            rel = Sdf.RelationshipSpec(spec, "prototypes", custom=False)
            rel.targetPathList.Prepend(Sdf.Path("/World/Scatter/Prototypes/Cube"))
            Sdf.AttributeSpec(spec, "protoIndices", names.IntArray).default = \
                Vt.IntArray.FromNumpy(np.zeros(n, np.int32))
            Sdf.AttributeSpec(spec, "positions", names.Point3fArray).default = \
                Vt.Vec3fArray.FromNumpy(offsets.astype(np.float32))
        else:
            raise SystemExit(f"unknown family {family!r}; one of {', '.join(FAMILIES)}")
    rng = np.random.default_rng(seed + 1)
    # 2 × 2 × 2 boxes of distinct sizes over the scene, reaching into their neighbours.
    half = side / 2
    for k, corner in enumerate(np.stack(np.unravel_index(np.arange(PROBES), (2, 2, 2)), 1)):
        x = UsdGeom.Xform.Define(stage, f"/World/Probes/p{k}")
        x.AddTranslateOp().Set(Gf.Vec3d(*((corner + 0.5) * half)))
        prim = x.GetPrim()
        prim.ApplyAPI("ReflectionProbeAPI")
        size = half * rng.uniform(1.1, 1.3, 3)
        prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*size))
        prim.GetAttribute("reflectionProbe:blendDistance").Set(float(half * 0.1))
    layer.Save()


def floor(scene: str, baked: str, out: str) -> None:
    """What the stage and the output must hold: the stage opened (every prim composed), the
    bake's output held as an in-memory layer and exported as usdc."""
    from pxr import Sdf, Usd

    stage = Usd.Stage.Open(scene)
    prims = sum(1 for _ in stage.Traverse())
    held = Sdf.Layer.CreateAnonymous(".usdc")
    held.TransferContent(Sdf.Layer.FindOrOpen(baked))
    held.Export(out)
    assert prims


def _stats(values: list[float]) -> tuple[float, float, float]:
    return statistics.median(values), min(values), max(values)


def measure(family: str, n: int, repeat: int) -> dict:
    """Alternate the floor and the bake ``repeat`` times on the family's scene of n items."""
    WORK.mkdir(exist_ok=True)
    scene = generated(WORK / f"growth_{family}_{n}.usdc", lambda path: generate(path, family, n))
    baked, held = WORK / f"growth_{family}_{n}.baked.usdc", WORK / "growth_floor.usdc"
    bake = ["-m", "usdprobe", "bake", str(scene), "-o", str(baked), "--quiet"]
    # The bake first: the floor holds what it wrote.
    commands = {"bake": bake, "floor": [__file__, "--floor", str(scene), str(baked), str(held)]}
    runs: dict[str, list] = {name: [] for name in commands}
    for _ in range(repeat):
        for name, cmd in commands.items():
            runs[name].append(run_child(cmd))
    r: dict = {"family": family, "items": n, "repeat": repeat,
               "scene_mb": scene.stat().st_size / 1e6, "output_mb": baked.stat().st_size / 1e6}
    for name in ("floor", "bake"):
        for column, key in ((0, "s"), (2, "cpu_s"), (1, "mib")):
            r[f"{name}_{key}"], *rest = _stats([run[column] for run in runs[name]])
            r[f"{name}_{key}_range"] = rest
    r["added_mib"] = r["bake_mib"] - r["floor_mib"]
    r["bake_cpu_us_per_item"] = 1e6 * r["bake_cpu_s"] / n
    return r


def slope(rows: list[dict], key: str) -> float:
    """The least-squares slope of log(key) against log(items): 1 is linear."""
    x = np.log10([r["items"] for r in rows])
    y = np.log10([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0]) if len(rows) > 1 else float("nan")


def table(rows: list[dict]) -> str:
    def fig(r, key, digits=2):
        lo, hi = r[f"{key}_range"]
        return f"{r[key]:.{digits}f} [{lo:.{digits}f}–{hi:.{digits}f}]" if r["repeat"] > 1 \
            else f"{r[key]:.{digits}f}"

    lines = ["| family | items | runs | floor CPU s | bake CPU s | bake wall s | µs CPU per item "
             "| floor MiB | bake MiB | bake adds MiB | output MB |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['family']} | {r['items']:,} | {r['repeat']} | {fig(r, 'floor_cpu_s')} "
                     f"| {fig(r, 'bake_cpu_s')} | {fig(r, 'bake_s')} | {r['bake_cpu_us_per_item']:.0f} "
                     f"| {r['floor_mib']:.0f} | {r['bake_mib']:.0f} | {r['added_mib']:.0f} "
                     f"| {r['output_mb']:.1f} |")
    lines += ["", "| family | slope: bake CPU | bake wall | floor CPU | bake peak RSS | floor peak RSS "
              "| (from 10⁴ on) bake CPU | bake RSS |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for family in dict.fromkeys(r["family"] for r in rows):
        sel = [r for r in rows if r["family"] == family]
        big = [r for r in sel if r["items"] >= 10_000]
        lines.append(f"| {family} | {slope(sel, 'bake_cpu_s'):.2f} | {slope(sel, 'bake_s'):.2f} "
                     f"| {slope(sel, 'floor_cpu_s'):.2f} | {slope(sel, 'bake_mib'):.2f} "
                     f"| {slope(sel, 'floor_mib'):.2f} | {slope(big, 'bake_cpu_s'):.2f} "
                     f"| {slope(big, 'bake_mib'):.2f} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_time, ax_mem) = plt.subplots(1, 2, figsize=(11, 4.4), dpi=110)
    for k, family in enumerate(dict.fromkeys(r["family"] for r in rows)):
        sel = [r for r in rows if r["family"] == family]
        items = [r["items"] for r in sel]
        colour = f"C{k}"
        ax_time.plot(items, [r["bake_cpu_s"] for r in sel], "o-", color=colour,
                     label=f"{family}: bake (slope {slope(sel, 'bake_cpu_s'):.2f})")
        ax_time.plot(items, [r["floor_cpu_s"] for r in sel], "x--", color=colour, alpha=0.6,
                     label=f"{family}: stage + output")
        ax_mem.plot(items, [r["bake_mib"] for r in sel], "o-", color=colour,
                    label=f"{family}: bake (slope {slope(sel, 'bake_mib'):.2f})")
        ax_mem.plot(items, [r["floor_mib"] for r in sel], "x--", color=colour, alpha=0.6,
                    label=f"{family}: stage + output")
    span = np.array([min(r["items"] for r in rows), max(r["items"] for r in rows)], float)
    base = min(r["bake_cpu_s"] for r in rows if r["items"] == span[0])
    ax_time.plot(span, base * span / span[0], ":", color="grey", label="linear")  # in the legend
    for ax, unit in ((ax_time, "CPU s (user + sys)"), (ax_mem, "peak RSS MiB")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("items")
        ax.set_ylabel(unit)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax_time.set_title("bake time per fresh process")
    ax_mem.set_title("peak memory per fresh process")
    fig.tight_layout()
    fig.savefig(path)


def main() -> None:
    if len(sys.argv) == 5 and sys.argv[1] == "--floor":
        floor(*sys.argv[2:])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--families", nargs="+", choices=FAMILIES, default=list(FAMILIES))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--repeat-big", type=int, default=1, help=f"runs from {BIG:,} items on")
    ap.add_argument("--json", default=str(HERE / "growth.json"),
                    help="rows are kept across runs: a row is replaced by a new one of its case")
    ap.add_argument("--plot", default=str(HERE / "growth.png"))
    a = ap.parse_args()
    WORK.mkdir(exist_ok=True)
    os.chdir(WORK)  # never a checkout's root: python -m puts the working directory on sys.path
    byte_compile_usdprobe()
    path = Path(a.json)
    rows = json.loads(path.read_text()) if path.exists() else []
    for family in a.families:
        for n in a.sizes:
            r = measure(family, n, a.repeat_big if n >= BIG else a.repeat)
            rows = [x for x in rows if (x["family"], x["items"]) != (family, n)] + [r]
            rows.sort(key=lambda x: (FAMILIES.index(x["family"]), x["items"]))
            path.write_text(json.dumps(rows, indent=1) + "\n")
            print(f"{family} {n:,}: bake CPU {r['bake_cpu_s']:.2f} s, wall {r['bake_s']:.2f} s, "
                  f"{r['bake_mib']:.0f} MiB (floor {r['floor_cpu_s']:.2f} s, {r['floor_mib']:.0f} MiB)",
                  flush=True)
    print(table(rows))
    plot(rows, Path(a.plot))


if __name__ == "__main__":
    main()
