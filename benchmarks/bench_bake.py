"""Time the vertex bake on a generated scene (run by hand; not part of the test suite).

usage: python benchmarks/bench_bake.py [--meshes N] [--points M] [--probes P]
                                       [--rule urp] [--repeat R]

Generates N grid meshes of about M points each and P probes into a usdc file under
benchmarks/_work/, then runs the CLI's bake path in this process R times and reports the
median wall time per stage of the bake, points per second and peak RSS.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usdprobe  # noqa: F401  registers the schemas first

WORK = Path(__file__).resolve().parent / "_work"


def generate(path: Path, meshes: int, points: int, probes: int, seed: int = 7) -> None:
    rng = np.random.default_rng(seed)
    side = max(2, int(round(np.sqrt(points))))
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side))
    grid = np.stack([u.ravel(), np.zeros(u.size), v.ravel()], axis=1).astype(np.float32)
    quads = np.array([[j * side + i, j * side + i + 1, (j + 1) * side + i + 1, (j + 1) * side + i]
                      for j in range(side - 1) for i in range(side - 1)], np.int32)
    counts = Vt.IntArray.FromNumpy(np.full(len(quads), 4, np.int32))
    indices = Vt.IntArray.FromNumpy(quads.ravel())
    extent = float(np.ceil(np.sqrt(meshes))) * 2.0
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, "Y")
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    for i in range(meshes):
        mesh = UsdGeom.Mesh.Define(stage, f"/World/Geo/m{i}")
        offset = rng.uniform(0, extent, 3) * (1, 0.1, 1)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(grid * 1.5 + offset.astype(np.float32)))
        mesh.GetFaceVertexCountsAttr().Set(counts)
        mesh.GetFaceVertexIndicesAttr().Set(indices)
    for i in range(probes):
        x = UsdGeom.Xform.Define(stage, f"/World/Probes/p{i}")
        x.AddTranslateOp().Set(Gf.Vec3d(*rng.uniform(0, extent, 3) * (1, 0.1, 1)))
        prim = x.GetPrim()
        prim.ApplyAPI("ReflectionProbeAPI")
        size = rng.uniform(extent / 4, extent / 1.5, 3)
        prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*size))
        prim.GetAttribute("reflectionProbe:importance").Set(int(rng.integers(1, 3)))
        prim.GetAttribute("reflectionProbe:blendDistance").Set(float(rng.uniform(0.5, 2)))
    layer.Save()


def bake_once(scene: Path, out: Path, rule: str) -> dict[str, float]:
    from usdprobe.bake import BakeOptions, bake_stage
    from usdprobe.layers import open_layer, open_stage, output_layer, save_output

    t0 = time.perf_counter()
    layer = open_layer(str(scene))
    target = output_layer(layer, str(out))
    stage = open_stage(target)
    t1 = time.perf_counter()
    report = bake_stage(stage, BakeOptions(rule=rule))
    del stage
    t2 = time.perf_counter()
    save_output(target, layer, str(out))
    t3 = time.perf_counter()
    points = sum(p.points for p in report.baked)
    return {"open": t1 - t0, **{k: v for k, v in report.timings.items()}, "save": t3 - t2,
            "wall": t3 - t0, "points": points}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=1000)
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rule", default="urp")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"scene_{a.meshes}x{a.points}_p{a.probes}.usdc"
    if not scene.exists():
        generate(scene, a.meshes, a.points, a.probes)
    runs = [bake_once(scene, WORK / "out.usdc", a.rule) for _ in range(a.repeat)]
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"scene: {a.meshes} meshes, {int(med['points']):,} points, {a.probes} probes, rule {a.rule}")
    for key in ("open", "read", "weigh", "write", "total", "save", "wall"):
        print(f"  {key:>6}: {med[key]:8.3f} s")
    print(f"  {med['points'] / med['wall'] / 1e6:.2f} M points/s end to end; peak RSS {rss:.0f} MiB")


if __name__ == "__main__":
    main()
