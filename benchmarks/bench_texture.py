"""Per-texel cost of the texture bake against the per-point cost of the vertex bake (run by hand).

usage: python benchmarks/bench_texture.py [--side S] [--size N] [--probes P] [--rule urp]
                                          [--padding 4] [--repeat R] [--against-exr]

One grid mesh of S × S points (linear vertex UVs over [0, 1]²) and P overlapping probes
are generated into benchmarks/_work/. The vertex bake (`bake_stage`, read + select + weigh
+ author) is timed per point; the texture bake of the same mesh with the same rule and
selection (read UVs, rasterise, interpolate, weigh, pad, and write the EXR) per texel of an
N × N texture. With the defaults points and texels are both about a million. The goal is a
per-sample ratio ≤ 3.

``--against-exr`` measures issue 15's texture target instead: `usdprobe bake --mode texture`
against a process that writes EXRs of the same shapes and channels (`write_weights_exr`,
random values) and nothing else, in alternating fresh processes: CPU (user + sys) and peak
RSS medians [min–max] and their run-by-run ratios (goals 3× and 1.5×).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usdprobe  # noqa: F401  registers the schemas first

WORK = Path(__file__).resolve().parent / "_work"
sys.path.insert(0, str(WORK.parent))  # harness, for --against-exr


def grid_topology(side: int):
    """A side × side grid over [0, 1]²: its (u, v) coordinates (side, side), its linear vertex
    UVs, faceVertexCounts and faceVertexIndices (quads), the last three as Vt arrays."""
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side))
    st = Vt.Vec2fArray.FromNumpy(np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float32))
    quads = np.arange(side * side).reshape(side, side)
    faces = np.stack([quads[:-1, :-1], quads[:-1, 1:], quads[1:, 1:], quads[1:, :-1]], axis=-1)
    counts = Vt.IntArray.FromNumpy(np.full(faces.shape[0] * faces.shape[1], 4, np.int32))
    return u, v, st, counts, Vt.IntArray.FromNumpy(faces.reshape(-1).astype(np.int32))


def new_stage(path: Path) -> Usd.Stage:
    """A Y-up stage in a new layer at ``path``, /World its default prim."""
    stage = Usd.Stage.Open(Sdf.Layer.CreateNew(str(path)))
    UsdGeom.SetStageUpAxis(stage, "Y")
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    return stage


def define_textured_mesh(stage: Usd.Stage, path: str, points: np.ndarray, counts, indices, st) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.GetFaceVertexCountsAttr().Set(counts)
    mesh.GetFaceVertexIndicesAttr().Set(indices)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            "vertex").Set(st)


def define_probe(stage: Usd.Stage, path: str, translate, rng: np.random.Generator) -> None:
    """A probe at ``translate`` with a random box (6–14), importance (1–2) and blend distance
    (0.5–2), drawn from ``rng`` in that order."""
    probe = UsdGeom.Xform.Define(stage, path)
    probe.AddTranslateOp().Set(Gf.Vec3d(*translate))
    prim = probe.GetPrim()
    prim.ApplyAPI("ReflectionProbeAPI")
    prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*rng.uniform(6, 14, 3)))
    prim.GetAttribute("reflectionProbe:importance").Set(int(rng.integers(1, 3)))
    prim.GetAttribute("reflectionProbe:blendDistance").Set(float(rng.uniform(0.5, 2)))


def generate(path: Path, side: int, probes: int, seed: int = 7) -> None:
    rng = np.random.default_rng(seed)
    u, v, st, counts, indices = grid_topology(side)
    points = np.stack([u.ravel() * 20, np.zeros(u.size), v.ravel() * 20], axis=1)
    stage = new_stage(path)
    define_textured_mesh(stage, "/World/Floor", points, counts, indices, st)
    for i in range(probes):
        define_probe(stage, f"/World/Probes/p{i}", rng.uniform(0, 20, 3) * (1, 0.05, 1), rng)
    stage.GetRootLayer().Save()


def vertex_bake(scene: Path, rule: str) -> tuple[float, int]:
    from usdprobe.bake.options import BakeOptions
    from usdprobe.bake.run import bake_stage

    stage = Usd.Stage.Open(str(scene))
    stage.SetEditTarget(stage.GetSessionLayer())
    t0 = time.perf_counter()
    report = bake_stage(stage, BakeOptions(rule=rule))
    return time.perf_counter() - t0, sum(p.points for p in report.baked)


def _floor(stage, rule_name: str):
    """(prim, time code, surface, rule, selected volumes) of the benchmark's floor mesh."""
    from usdprobe.core.rules import get_rule
    from usdprobe.source.meshes import read_surface
    from usdprobe.source.probes import read_probes
    from usdprobe.source.walk import bake_time

    code = bake_time(None)
    xforms = UsdGeom.XformCache(code)
    probes, _ = read_probes(stage, code, "ignore", xforms)
    prim = stage.GetPrimAtPath("/World/Floor")
    surface = read_surface(prim, code, xforms)
    rule = get_rule(rule_name)
    return prim, code, surface, rule, [probes.volumes[i] for i in rule.select(surface, probes, None).chosen]


def texture_bake(scene: Path, rule_name: str, size: int, padding: int) -> tuple[dict, int]:
    from usdprobe.core.texels import texture_weights
    from usdprobe.sink.texture_file import texture_path, write_weights_exr
    from usdprobe.source.meshes import read_mesh_arrays
    from usdprobe.source.uv import read_uv_primvar

    stage = Usd.Stage.Open(str(scene))
    t0 = time.perf_counter()
    prim, code, surface, rule, volumes = _floor(stage, rule_name)
    t1 = time.perf_counter()
    arrays = read_mesh_arrays(prim, code)
    result = texture_weights(read_uv_primvar(prim, code), arrays.corner_fans, surface.points,
                             arrays.fans(), lambda at: rule.weigh(at, volumes), len(volumes),
                             size, padding)
    t2 = time.perf_counter()
    write_weights_exr(texture_path(WORK / "bench.probes.usda", "/World/Floor"), result.channels,
                      result.names)
    t3 = time.perf_counter()
    return {"read+select": t1 - t0, "texels": t2 - t1, "exr": t3 - t2, "total": t3 - t0}, size * size


def weigh_only(scene: Path, rule_name: str, size: int) -> tuple[float, float, float]:
    """Kernel times: the rule per point, the rasterisation and the rule per texel."""
    from usdprobe.core.texels import texel_points, triangle_uvs
    from usdprobe.source.uv import read_uv_primvar

    stage = Usd.Stage.Open(str(scene))
    prim, code, surface, rule, volumes = _floor(stage, rule_name)
    t0 = time.perf_counter()
    rule.weigh(surface.points, volumes)
    t1 = time.perf_counter()
    uv = triangle_uvs(read_uv_primvar(prim, code), surface.triangles, surface.triangles,
                      len(surface.points))
    _, points = texel_points(uv, surface.points, surface.triangles, size)
    t2 = time.perf_counter()
    rule.weigh(points, volumes)
    t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2


def write_exrs_alone(folder: str, out: str) -> None:
    """Write EXRs of the shapes and channels of the baked ones in ``folder`` (random values),
    nothing else: the floor of texture mode."""
    import OpenImageIO as oiio

    from usdprobe.sink.texture_file import write_weights_exr

    for path in sorted(Path(folder).glob("*.exr")):
        spec = oiio.ImageInput.open(str(path)).spec()
        shape = (spec.height, spec.width, spec.nchannels)
        names = [spec.channelnames[i] for i in range(spec.nchannels)]
        values = np.random.default_rng(0).random(shape, dtype=np.float32) / shape[2]
        write_weights_exr(str(Path(out) / path.name), values, names)


def against_exr(scene: Path, size: int, repeat: int) -> None:
    import harness

    out = WORK / "texture_vs_exr"
    (out / "alone").mkdir(parents=True, exist_ok=True)
    bake = ["-m", "usdprobe", "bake", str(scene), "-o", str(out / "bake.usda"), "--quiet",
            "--mode", "texture", "--texture-size", str(size)]
    harness.byte_compile_usdprobe()
    harness.run_child(bake)  # once, untimed: the EXRs whose shapes the floor writes
    folder = next((out / "bake.textures").iterdir())
    alone = [__file__, "--write-exrs", str(folder), str(out / "alone")]
    runs: dict[str, list] = {"alone": [], "bake": []}
    for _ in range(repeat):
        runs["alone"].append(harness.run_child(alone))
        runs["bake"].append(harness.run_child(bake))
    print(f"{scene.name}, {size}² texels, {repeat} alternating pairs: CPU s, peak MiB")
    for name, label in (("alone", "EXR write alone"), ("bake", "texture bake")):
        cpu, mib = harness._stats(runs[name], 2), harness._stats(runs[name], 1)
        print(f"  {label:16s} CPU {cpu[0]:.2f} [{cpu[1]:.2f}–{cpu[2]:.2f}]  {mib[0]:.0f} MiB")
    for column, what, goal in ((2, "CPU", 3), (1, "memory", 1.5)):
        r = [b[column] / a[column] for a, b in zip(runs["alone"], runs["bake"], strict=True)]
        print(f"  ratio {what}: {statistics.median(r):.2f}× [{min(r):.2f}–{max(r):.2f}] "
              f"(goal ≤ {goal}×)")


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--write-exrs":
        write_exrs_alone(sys.argv[2], sys.argv[3])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, default=1025)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rule", default="urp")
    ap.add_argument("--padding", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--against-exr", action="store_true",
                    help="the texture bake against writing the same EXRs alone (fresh processes)")
    a = ap.parse_args()
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"texture_scene_{a.side}_p{a.probes}.usdc"
    if not scene.exists():
        generate(scene, a.side, a.probes)
    if a.against_exr:
        against_exr(scene, a.size, a.repeat)
        return
    vertex = [vertex_bake(scene, a.rule) for _ in range(a.repeat)]
    v_time, points = statistics.median(t for t, _ in vertex), vertex[0][1]
    tex = [texture_bake(scene, a.rule, a.size, a.padding) for _ in range(a.repeat)]
    t_med = {k: statistics.median(r[0][k] for r in tex) for k in tex[0][0]}
    texels = tex[0][1]
    kernels = [weigh_only(scene, a.rule, a.size) for _ in range(a.repeat)]
    k_point, k_raster, k_texel = (statistics.median(k[i] for k in kernels) for i in range(3))
    per_point = v_time / points * 1e9
    per_texel = t_med["total"] / texels * 1e9
    print(f"mesh: {points:,} points, {2 * (a.side - 1) ** 2:,} triangles; texture {a.size}² = "
          f"{texels:,} texels; {a.probes} probes; rule {a.rule}; padding {a.padding}")
    print(f"  vertex bake  (bake_stage):         {v_time:7.3f} s  {per_point:7.0f} ns/point")
    print(f"  texture bake (read..write EXR):    {t_med['total']:7.3f} s  {per_texel:7.0f} ns/texel"
          f"   [read+select {t_med['read+select']:.3f}, texels {t_med['texels']:.3f}, "
          f"exr {t_med['exr']:.3f}]")
    print(f"  ratio per sample: {per_texel / per_point:.2f}× (goal ≤ 3×)")
    print(f"  kernels: rule per point {k_point / points * 1e9:.0f} ns, rasterise+interpolate "
          f"{k_raster / texels * 1e9:.0f} ns/texel, rule per texel {k_texel / texels * 1e9:.0f} ns")


if __name__ == "__main__":
    main()
