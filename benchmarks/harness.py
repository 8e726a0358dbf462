"""Bake against the I/O floor (run by hand; not part of the test suite).

usage: python benchmarks/harness.py [--meshes N] [--points M] [--probes P] [--rule R]
                                    [--layout random|grid] [--repeat K] [--jobs J]
                                    [--json FILE] [--no-fingerprints] [--floor-faces]

A scene of N grid meshes with about M points each and P probes is generated once into
benchmarks/_work/ (usdc); ``--layout grid`` places the probes on a regular grid of identical
overlapping boxes (10 × 10 × 3 for P = 300) instead of random sizes, ``grid-distinct`` the
same grid with sizes 0.01 apart (so that volumes never tie). A reference bake, once
and untimed, records the bake's output sizes. Then, alternately and each in a fresh process:

* the plain I/O floor: open the stage, read every mesh's points and world transform into
  numpy, write one per-point float primvar per mesh into an overlay layer, save it (usdc);
* the **fair floor**: the same read (the points touched as the plain floor touches them:
  usdc maps uncompressed arrays, so an untouched one is never read), then the whole binding
  the bake writes, through Sdf,
  with the bake's sizes and varying values: the API schema, the relationship with the
  bake's targets, the rule, weights (n × k or constant k, as the bake wrote them) and sky
  (n or constant) — random values, so that usdc cannot deduplicate them;
* the bake: `usdprobe bake SCENE -o OUT.usdc --rule R [--jobs J]`.

Reported: medians of K runs with their range [min–max], wall and CPU time and peak RSS, and
every bake figure as a ratio to the fair floor (CPU time is the less noisy figure on a
shared machine).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

# usdprobe.tokens' names, spelt out: the floors must not pay for importing usdprobe.
BINDING_API = "ReflectionProbeBindingAPI"
PROBES_REL = "reflectionProbe:probes"
RULE = "reflectionProbe:rule"
WEIGHTS = "primvars:reflectionProbe:weights"
SKY_WEIGHT = "primvars:reflectionProbe:skyWeight"
HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"


def generate(path: Path, meshes: int, points: int, probes: int, seed: int = 7,
             layout: str = "random", group: int = 1000) -> None:
    """N grid meshes scattered in a square of side ~2√N, P boxes over them: random sizes, or
    (``layout="grid"``) identical overlapping boxes on a regular grid (side × side × 3); the
    meshes sit in Xform groups of ``group``."""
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
    angles = rng.uniform(0, 2 * np.pi, meshes)
    op_order = Vt.TokenArray(["xformOp:transform"])
    with Sdf.ChangeBlock():  # Sdf specs: 100k meshes in seconds, not minutes
        for k in range(meshes):
            spec = Sdf.CreatePrimInLayer(layer, f"/World/Geo/g{k // group}/m{k}")
            spec.specifier = Sdf.SpecifierDef
            spec.typeName = "Mesh"
            # Jittered points under a rotated, translated transform: every point's weights
            # differ, as on real assets (a flat grid at identity gives a few distinct
            # values, which usdc stores in a lookup table, and hides the cost of writing).
            local = grid * 1.5 - (0.75, 0, 0.75)
            local = (local + rng.normal(0, 0.01, local.shape)).astype(np.float32)
            c, s = np.cos(angles[k]), np.sin(angles[k])
            matrix = Gf.Matrix4d(*(float(x) for x in (c, 0, -s, 0, 0, 1, 0, 0, s, 0, c, 0,
                                                      *offsets[k], 1)))
            for name, type_name, value in (
                    ("points", Sdf.ValueTypeNames.Point3fArray, Vt.Vec3fArray.FromNumpy(local)),
                    ("faceVertexCounts", Sdf.ValueTypeNames.IntArray, counts),
                    ("faceVertexIndices", Sdf.ValueTypeNames.IntArray, indices),
                    ("xformOp:transform", Sdf.ValueTypeNames.Matrix4d, matrix)):
                Sdf.AttributeSpec(spec, name, type_name).default = value
            Sdf.AttributeSpec(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                              Sdf.VariabilityUniform).default = op_order
        for path in ("/World/Geo", *(f"/World/Geo/g{g}" for g in range(-(-meshes // group)))):
            parent = layer.GetPrimAtPath(path)
            parent.specifier = Sdf.SpecifierDef
            parent.typeName = "Xform"
    # Probe boxes scale with the scene so that each mesh meets a few of them.
    scale = extent / max(np.sqrt(probes), 1.0)
    if layout in ("grid", "grid-distinct"):  # side × side × 3 boxes reaching into their neighbours
        side_n = max(1, int(round(np.sqrt(probes / 3))))
        step = np.array([extent / side_n, 0.1 * extent / 3, extent / side_n])
        centres = (np.stack(np.meshgrid(*(np.arange(c) + 0.5 for c in (side_n, 3, side_n)),
                                        indexing="ij"), -1).reshape(-1, 3) * step)[:probes]
        sizes = np.broadcast_to(step * 1.5 + (0, 2, 0), centres.shape)
        if layout == "grid-distinct":  # the same grid, no two volumes alike: no area ranking
            sizes = sizes + 0.01 * np.arange(len(centres))[:, None] * (1, 0, 0)
        importances = np.ones(len(centres), int)
        blend = float(np.min(step[[0, 2]]) * 0.1)
    else:
        centres = np.array([rng.uniform(0, extent, 3) * (1, 0.1, 1) for _ in range(probes)])
        sizes = np.array([rng.uniform(scale * 0.6, scale * 1.6, 3) * (1, 0.3, 1) + (0, 2, 0)
                          for _ in range(probes)])
        importances = rng.integers(1, 3, probes)
        blend = float(scale * 0.1)
    for k, (centre, size) in enumerate(zip(centres, sizes, strict=True)):
        x = UsdGeom.Xform.Define(stage, f"/World/Probes/p{k}")
        x.AddTranslateOp().Set(Gf.Vec3d(*centre))
        prim = x.GetPrim()
        prim.ApplyAPI("ReflectionProbeAPI")
        prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*size))
        prim.GetAttribute("reflectionProbe:importance").Set(int(importances[k]))
        prim.GetAttribute("reflectionProbe:blendDistance").Set(blend)
    layer.Save()


def in_child(work: Callable[..., object], *args) -> None:
    """``work(*args)`` in a forked child process, so that what it builds never swells this
    process: a child forked or spawned from it starts on this process's memory map, and
    Linux counts that map's peak in the child's ``ru_maxrss`` (the peak RSS we report)."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            work(*args)
            code = 0
        except BaseException:
            import traceback

            traceback.print_exc()
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"{getattr(work, '__name__', work)} failed in its child process")


def generated(scene: Path, make: Callable[[Path], None]) -> Path:
    """``scene``, made by ``make`` (in a child process: `in_child`) first if it does not
    exist: beside it and renamed, so that a failed run leaves none behind."""
    if not scene.exists():
        scene.parent.mkdir(exist_ok=True)
        partial = scene.with_name("partial_" + scene.name)
        in_child(make, partial)
        partial.rename(scene)
    return scene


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


def record_shapes(scene: str, baked: str, out: str) -> None:
    """The sizes the bake wrote, per mesh in the stage's traversal order, for the fair floor:
    targets (indices into the probe paths, −1 padded), whether weights and sky are constant."""
    from pxr import Sdf, Usd, UsdGeom

    stage = Usd.Stage.Open(scene, Usd.Stage.LoadAll)
    layer = Sdf.Layer.FindOrOpen(baked)
    probe_paths: dict[str, int] = {}
    rows = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        spec = layer.GetPrimAtPath(prim.GetPath())
        if spec is None:
            rows.append((-1, [], False, False))
            continue
        rel = spec.relationships.get(PROBES_REL)
        targets = [probe_paths.setdefault(str(t), len(probe_paths))
                   for t in (rel.targetPathList.explicitItems if rel else [])]
        weights, sky = spec.attributes.get(WEIGHTS), spec.attributes.get(SKY_WEIGHT)
        rows.append((len(targets), targets,
                     weights is not None and weights.GetInfo("interpolation") == "constant",
                     sky.GetInfo("interpolation") == "constant"))
    width = max([len(r[1]) for r in rows] + [1])
    targets = np.full((len(rows), width), -1, np.int32)
    for i, r in enumerate(rows):
        targets[i, :len(r[1])] = r[1]
    np.savez(out, k=np.array([r[0] for r in rows], np.int32), targets=targets,
             weights_constant=np.array([r[2] for r in rows]),
             sky_constant=np.array([r[3] for r in rows]),
             probe_paths=np.array(sorted(probe_paths, key=probe_paths.get) or [""]))


def fair_floor(scene: str, shapes: str, out: str, faces: bool = False) -> None:
    """Read every mesh's points and world transform; write the binding the bake wrote for it
    (API schema, relationship, rule, weights and sky at the bake's sizes, random values).
    ``faces``: read faceVertexCounts and faceVertexIndices too, which the bake must (SPEC:
    a mesh whose face indices are out of range or do not match the counts is skipped)."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    shape = np.load(shapes)
    ks, target_table = shape["k"], shape["targets"]
    weights_constant, sky_constant = shape["weights_constant"], shape["sky_constant"]
    probe_paths = [Sdf.Path(str(p)) for p in shape["probe_paths"]]
    rng = np.random.default_rng(1)
    stage = Usd.Stage.Open(scene, Usd.Stage.LoadAll)
    code = Usd.TimeCode.EarliestTime()
    xforms = UsdGeom.XformCache(code)
    overlay = Sdf.Layer.CreateAnonymous(".usdc")
    overlay.subLayerPaths.append(scene)
    float_array = Sdf.ValueTypeNames.FloatArray
    batch = []

    def flush():
        with Sdf.ChangeBlock():
            for path, k, targets, weights, w_constant, sky, s_constant in batch:
                spec = Sdf.CreatePrimInLayer(overlay, path)
                spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[BINDING_API]))
                rel = Sdf.RelationshipSpec(spec, PROBES_REL, custom=False)
                rel.targetPathList.explicitItems = [probe_paths[t] for t in targets]
                rule = Sdf.AttributeSpec(spec, RULE, Sdf.ValueTypeNames.Token,
                                         Sdf.VariabilityUniform, declaresCustom=False)
                rule.default = "urp"
                if k:
                    attr = Sdf.AttributeSpec(spec, WEIGHTS, float_array, declaresCustom=False)
                    attr.default = Vt.FloatArray.FromNumpy(weights)
                    attr.SetInfo("interpolation", "constant" if w_constant else "vertex")
                    attr.SetInfo("elementSize", int(k))
                attr = Sdf.AttributeSpec(spec, SKY_WEIGHT, float_array, declaresCustom=False)
                attr.default = Vt.FloatArray.FromNumpy(sky)
                attr.SetInfo("interpolation", "constant" if s_constant else "vertex")
                attr.SetInfo("elementSize", 1)  # as the bake writes it (elementSize always)
        batch.clear()

    meshes = (prim for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh))
    for index, prim in enumerate(meshes):
        points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(code))
        matrix = np.array(xforms.GetLocalToWorldTransform(prim))
        # The plain floor's read, value for value. usdc hands back uncompressed points as a
        # view of its memory-mapped file: a floor that never touches them reads nothing (no
        # page is faulted in) and would not be "the same read".
        _touched = (points[:, 0] * matrix[0, 0]).astype(np.float32)
        if faces:  # usdc decompresses integer arrays as it reads them: the read is the work
            _faces = [np.asarray(prim.GetAttribute(name).Get(code))
                      for name in ("faceVertexCounts", "faceVertexIndices")]
        k = int(ks[index])
        if k < 0:  # the bake skipped it
            continue
        n = len(points)
        weights = rng.random(k if weights_constant[index] else n * k, dtype=np.float32)
        sky = rng.random(1 if sky_constant[index] else n, dtype=np.float32)
        batch.append((prim.GetPath(), k, target_table[index, :k], weights,
                      weights_constant[index], sky, sky_constant[index]))
        if len(batch) == 256:
            flush()
    flush()
    overlay.Export(out)


def byte_compile_usdprobe() -> None:
    """Byte-compile the usdprobe package the children import, as pip does when it installs it.

    An editable install run with PYTHONDONTWRITEBYTECODE (as on this project's machine)
    otherwise compiles every usdprobe module from source in every bake process: ~35 ms a
    process that no installed copy pays, and the floors (numpy and USD only) never pay."""
    import compileall
    import importlib.util

    spec = importlib.util.find_spec("usdprobe")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        compileall.compile_dir(folder, quiet=1)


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


def _stats(runs: list[tuple[float, float, float]], column: int) -> tuple[float, float, float]:
    """(median, min, max) of one column of run_child results."""
    values = [r[column] for r in runs]
    return statistics.median(values), min(values), max(values)


def measure(meshes: int, points: int, probes: int, rule: str, repeat: int,
            jobs: int = 1, extra: tuple[str, ...] = (), layout: str = "random",
            floor_faces: bool = False) -> dict:
    """Alternate the plain floor, the fair floor and the bake ``repeat`` times each."""
    WORK.mkdir(exist_ok=True)
    stem = f"scene2_{meshes}x{points}_p{probes}" + ("" if layout == "random" else f"_{layout}")
    scene = generated(WORK / f"{stem}.usdc",
                      lambda path: generate(path, meshes, points, probes, layout=layout))
    bake_cmd = ["-m", "usdprobe", "bake", str(scene), "-o", str(WORK / "bake.usdc"), "--quiet",
                "--rule", rule, *extra] + (["--jobs", str(jobs)] if jobs > 1 else [])
    shapes = WORK / f"{stem}_{rule}.shapes.npz"
    if not shapes.exists():  # one untimed reference bake: the sizes the fair floor writes
        run_child(bake_cmd[:6] + ["--rule", rule, "--no-fingerprints"])
        in_child(record_shapes, str(scene), str(WORK / "bake.usdc"), str(shapes))
    commands = {"plain": [__file__, "--floor", str(scene), str(WORK / "floor.usdc")],
                "fair": [__file__, "--fair-floor", str(scene), str(shapes),
                         str(WORK / "fair.usdc"), *(["faces"] if floor_faces else [])],
                "bake": bake_cmd}
    runs: dict[str, list] = {name: [] for name in commands}
    byte_compile_usdprobe()
    for _ in range(repeat):  # alternate, so that machine noise hits all alike
        for name, cmd in commands.items():
            runs[name].append(run_child(cmd))
    r = {"meshes": meshes, "points": points, "probes": probes, "rule": rule, "jobs": jobs,
         "layout": layout, "bake_args": list(extra), "repeat": repeat, "floor_faces": floor_faces,
         "output_mb": {name: os.path.getsize(WORK / f) / 1e6
                       for name, f in (("plain", "floor.usdc"), ("fair", "fair.usdc"),
                                       ("bake", "bake.usdc"))}}
    for name in commands:
        for column, key in ((0, "s"), (2, "cpu_s"), (1, "mib")):
            median, lo, hi = _stats(runs[name], column)
            r[f"{name}_{key}"], r[f"{name}_{key}_range"] = median, (lo, hi)
    # Every bake figure against the fair floor; ranges are the ratios of run i to run i.
    for key, column in (("time", 0), ("cpu", 2), ("memory", 1)):
        ratios = [b[column] / f[column] for b, f in zip(runs["bake"], runs["fair"], strict=True)]
        r[f"{key}_ratio"] = statistics.median(ratios)
        r[f"{key}_ratio_range"] = (min(ratios), max(ratios))
    r["fair_vs_plain_cpu"] = r["fair_cpu_s"] / r["plain_cpu_s"]
    r["floor_s"], r["floor_mib"] = r["fair_s"], r["fair_mib"]  # the fair floor is the floor
    r["bake_us_per_mesh"] = 1e6 * r["bake_s"] / meshes
    r["bake_cpu_us_per_mesh"] = 1e6 * r["bake_cpu_s"] / meshes
    return r


def describe(r: dict) -> str:
    """One line per measurement: medians [min–max] and the bake against the fair floor."""
    def fig(name, key, unit, digits=2):
        lo, hi = r[f"{name}_{key}_range"]
        return f"{r[f'{name}_{key}']:.{digits}f} [{lo:.{digits}f}–{hi:.{digits}f}] {unit}"

    def ratio(key):
        lo, hi = r[f"{key}_ratio_range"]
        return f"×{r[f'{key}_ratio']:.2f} [{lo:.2f}–{hi:.2f}]"

    args = " ".join(r["bake_args"])
    lines = [f"{r['meshes']} meshes × {r['points']} points, {r['probes']} probes "
             f"({r['layout']}), rule {r['rule']}, jobs {r['jobs']} {args}; medians of "
             f"{r['repeat']}" + ("; the fair floor reads the faces too" if r.get("floor_faces")
                                 else "") + ":"]
    for name in ("plain", "fair", "bake"):
        lines.append(f"  {name:>5}: wall {fig(name, 's', 's')}, CPU {fig(name, 'cpu_s', 's')}, "
                     f"peak {fig(name, 'mib', 'MiB', 0)}, output {r['output_mb'][name]:.1f} MB")
    lines.append(f"  bake / fair floor: wall {ratio('time')}, CPU {ratio('cpu')}, "
                 f"memory {ratio('memory')}; fair / plain CPU ×{r['fair_vs_plain_cpu']:.2f}")
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--floor":
        io_floor(sys.argv[2], sys.argv[3])
        return
    if len(sys.argv) in (5, 6) and sys.argv[1] == "--fair-floor":
        fair_floor(sys.argv[2], sys.argv[3], sys.argv[4], faces=sys.argv[5:] == ["faces"])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=1000)
    ap.add_argument("--points", type=int, default=10000)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rule", default="urp")
    ap.add_argument("--layout", choices=("random", "grid", "grid-distinct"), default="random",
                    help="probe boxes of random sizes, a grid of identical ones, or the same "
                         "grid with sizes that differ by 0.01 (no ties)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", help="append the result as one JSON line to this file")
    ap.add_argument("--no-fingerprints", action="store_true",
                    help="bake with --no-fingerprints (no --incremental support, less hashing)")
    ap.add_argument("--floor-faces", action="store_true",
                    help="the fair floor also reads each mesh's faceVertexCounts and "
                         "faceVertexIndices, as the bake must to skip bad topology")
    a = ap.parse_args()
    extra = ("--no-fingerprints",) if a.no_fingerprints else ()
    r = measure(a.meshes, a.points, a.probes, a.rule, a.repeat, a.jobs, extra, a.layout,
                a.floor_faces)
    print(describe(r))
    if a.json:
        with open(a.json, "a") as f:
            f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
