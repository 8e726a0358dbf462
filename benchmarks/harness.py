"""Bake against the I/O floor (run by hand; not part of the test suite).

usage: python benchmarks/harness.py [--meshes N] [--points M] [--probes P] [--rule R]
                                    [--repeat K] [--jobs J] [--json FILE]

A scene of N grid meshes with about M points each and P probes is generated once into
benchmarks/_work/ (usdc). Then, alternately and each in a fresh process:

* the I/O floor: open the stage, read every mesh's points and world transform into numpy,
  write one per-point float primvar per mesh into an overlay layer, save it (usdc);
* the bake: `usdprobe bake SCENE -o OUT.usdc --rule R [--jobs J]`.

Reported: medians of K runs, the bake/floor ratios of wall time and of peak RSS.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"


def generate(path: Path, meshes: int, points: int, probes: int, seed: int = 7) -> None:
    """N grid meshes scattered in a square of side ~2√N, P random boxes over them."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    import usdprobe  # noqa: F401  registers the schemas

    rng = np.random.default_rng(seed)
    side = max(2, int(round(np.sqrt(points))))
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side))
    grid = np.stack([u.ravel(), np.zeros(u.size), v.ravel()], axis=1).astype(np.float32)
    i, j = np.meshgrid(np.arange(side - 1), np.arange(side - 1))
    a = (j * side + i).ravel()
    quads = np.stack([a, a + 1, a + side + 1, a + side], axis=1).astype(np.int32)
    counts = Vt.IntArray.FromNumpy(np.full(len(quads), 4, np.int32))
    indices = Vt.IntArray.FromNumpy(quads.ravel())
    extent = float(np.ceil(np.sqrt(meshes))) * 2.0
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, "Y")
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    offsets = (rng.uniform(0, extent, (meshes, 3)) * (1, 0.1, 1)).astype(np.float32)
    with Sdf.ChangeBlock():  # Sdf specs: 100k meshes in seconds, not minutes
        for k in range(meshes):
            spec = Sdf.CreatePrimInLayer(layer, f"/World/Geo/g{k // 1000}/m{k}")
            spec.specifier = Sdf.SpecifierDef
            spec.typeName = "Mesh"
            for name, type_name, value in (
                    ("points", Sdf.ValueTypeNames.Point3fArray,
                     Vt.Vec3fArray.FromNumpy(grid * 1.5 + offsets[k])),
                    ("faceVertexCounts", Sdf.ValueTypeNames.IntArray, counts),
                    ("faceVertexIndices", Sdf.ValueTypeNames.IntArray, indices)):
                Sdf.AttributeSpec(spec, name, type_name).default = value
        for path in ("/World/Geo", *(f"/World/Geo/g{g}" for g in range((meshes + 999) // 1000))):
            group = layer.GetPrimAtPath(path)
            group.specifier = Sdf.SpecifierDef
            group.typeName = "Xform"
    # Probe boxes scale with the scene so that each mesh meets a few of them.
    scale = extent / max(np.sqrt(probes), 1.0)
    for k in range(probes):
        x = UsdGeom.Xform.Define(stage, f"/World/Probes/p{k}")
        x.AddTranslateOp().Set(Gf.Vec3d(*rng.uniform(0, extent, 3) * (1, 0.1, 1)))
        prim = x.GetPrim()
        prim.ApplyAPI("ReflectionProbeAPI")
        size = rng.uniform(scale * 0.6, scale * 1.6, 3) * (1, 0.3, 1) + (0, 2, 0)
        prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*size))
        prim.GetAttribute("reflectionProbe:importance").Set(int(rng.integers(1, 3)))
        prim.GetAttribute("reflectionProbe:blendDistance").Set(float(scale * 0.1))
    layer.Save()


def io_floor(scene: str, out: str) -> None:
    """Read every mesh's points and world transform; write one float per point per mesh."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.Open(scene, Usd.Stage.LoadAll)
    code = Usd.TimeCode.EarliestTime()
    xforms = UsdGeom.XformCache(code)
    overlay = Sdf.Layer.CreateAnonymous(".usdc")
    batch = []

    def flush():
        with Sdf.ChangeBlock():
            for path, values in batch:
                spec = Sdf.CreatePrimInLayer(overlay, path)
                attr = Sdf.AttributeSpec(spec, "primvars:floor", Sdf.ValueTypeNames.FloatArray)
                attr.default = Vt.FloatArray.FromNumpy(values)
                attr.SetInfo("interpolation", "vertex")
        batch.clear()

    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(code))
        matrix = np.array(xforms.GetLocalToWorldTransform(prim))
        batch.append((prim.GetPath(), (points[:, 0] * matrix[0, 0]).astype(np.float32)))
        if len(batch) == 256:
            flush()
    flush()
    overlay.Export(out)


def run_child(args: list[str]) -> tuple[float, float, float]:
    """(wall seconds, peak RSS MiB, CPU seconds) of one child process (and its children).

    CPU time is reported beside wall time because it is far less disturbed by other work
    on a shared 2-core machine.
    """
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.execv(sys.executable, [sys.executable, *args])
    _, status, usage = os.wait4(pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"child failed: {' '.join(args)}")
    return time.perf_counter() - start, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime


def measure(meshes: int, points: int, probes: int, rule: str, repeat: int,
            jobs: int = 1, extra: tuple[str, ...] = ()) -> dict:
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"scene_{meshes}x{points}_p{probes}.usdc"
    if not scene.exists():
        generate(scene, meshes, points, probes)
    floor_cmd = [__file__, "--floor", str(scene), str(WORK / "floor.usdc")]
    bake_cmd = ["-m", "usdprobe", "bake", str(scene), "-o", str(WORK / "bake.usdc"), "--quiet",
                "--rule", rule, *extra] + (["--jobs", str(jobs)] if jobs > 1 else [])
    floors, bakes = [], []
    for _ in range(repeat):  # alternate, so that machine noise hits both alike
        floors.append(run_child(floor_cmd))
        bakes.append(run_child(bake_cmd))
    floor_t = statistics.median(f[0] for f in floors)
    bake_t = statistics.median(b[0] for b in bakes)
    floor_m = statistics.median(f[1] for f in floors)
    bake_m = statistics.median(b[1] for b in bakes)
    floor_c = statistics.median(f[2] for f in floors)
    bake_c = statistics.median(b[2] for b in bakes)
    return {"meshes": meshes, "points": points, "probes": probes, "rule": rule, "jobs": jobs,
            "bake_args": list(extra),
            "floor_s": floor_t, "bake_s": bake_t, "time_ratio": bake_t / floor_t,
            "floor_cpu_s": floor_c, "bake_cpu_s": bake_c, "cpu_ratio": bake_c / floor_c,
            "floor_mib": floor_m, "bake_mib": bake_m, "memory_ratio": bake_m / floor_m,
            "bake_us_per_mesh": 1e6 * bake_t / meshes}


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--floor":
        io_floor(sys.argv[2], sys.argv[3])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=1000)
    ap.add_argument("--points", type=int, default=10000)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rule", default="urp")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", help="append the result as one JSON line to this file")
    ap.add_argument("--no-fingerprints", action="store_true",
                    help="bake with --no-fingerprints (no --incremental support, less hashing)")
    a = ap.parse_args()
    extra = ("--no-fingerprints",) if a.no_fingerprints else ()
    r = measure(a.meshes, a.points, a.probes, a.rule, a.repeat, a.jobs, extra)
    args = " ".join(r["bake_args"])
    print(f"{r['meshes']} meshes × {r['points']} points, {r['probes']} probes, rule {r['rule']}, "
          f"jobs {r['jobs']} {args}: floor {r['floor_s']:.2f} s / {r['floor_mib']:.0f} MiB, "
          f"bake {r['bake_s']:.2f} s / {r['bake_mib']:.0f} MiB → ×{r['time_ratio']:.2f} time, "
          f"×{r['memory_ratio']:.2f} memory; CPU {r['floor_cpu_s']:.2f} s vs "
          f"{r['bake_cpu_s']:.2f} s → ×{r['cpu_ratio']:.2f}")
    if a.json:
        with open(a.json, "a") as f:
            f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
