"""`--frames` against the fair floor of the same samples (run by hand; not a test).

usage: python benchmarks/bench_frames.py [--meshes 100] [--points 5000] [--frames 48] [--repeat 5]

The scene: N jittered grid meshes whose transforms are animated over frames 1…F (each
translates along x), 8 probes. The fair floor reads, at every frame, every mesh's points and
world transform, and writes the binding the bake wrote (API schema, relationship, rule, the
weights and sky at the bake's sizes and time samples) with random values through Sdf. The
bake is `usdprobe bake --frames 1:F` (default, and with --no-fingerprints). Fresh processes,
alternating; medians [min–max] of CPU and wall time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"
sys.path.insert(0, str(HERE))

import harness  # noqa: E402  (the scene generator and child-process timing)


def generate(path: Path, meshes: int, points: int, frames: int) -> None:
    from pxr import Gf, Usd, UsdGeom

    harness.generate(path, meshes, points, 8)
    stage = Usd.Stage.Open(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    for k, prim in enumerate(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)):
        op = UsdGeom.Xformable(prim).AddTranslateOp(opSuffix="anim")
        for f in range(1, frames + 1):
            op.Set(Gf.Vec3d(0.05 * f * (1 + k % 3), 0, 0), f)
    stage.GetRootLayer().Save()


def floor(scene: str, baked: str, out: str) -> None:
    """Read what the bake reads at every frame; write what it wrote, random values."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.Open(scene, Usd.Stage.LoadAll)
    frames = [float(f) for f in range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)]
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    for f in frames:
        xforms = UsdGeom.XformCache(f)
        for prim in meshes:
            np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(f))
            np.array(xforms.GetLocalToWorldTransform(prim))
    source = Sdf.Layer.FindOrOpen(baked)
    overlay = Sdf.Layer.CreateAnonymous(".usdc")
    overlay.subLayerPaths.append(scene)
    rng = np.random.default_rng(1)
    with Sdf.ChangeBlock():
        for prim in meshes:
            spec = source.GetPrimAtPath(prim.GetPath())
            if spec is None:
                continue
            out_spec = Sdf.CreatePrimInLayer(overlay, prim.GetPath())
            out_spec.SetInfo("apiSchemas", spec.GetInfo("apiSchemas"))
            for rel in spec.relationships:
                new = Sdf.RelationshipSpec(out_spec, rel.name, custom=False)
                new.targetPathList.explicitItems = list(rel.targetPathList.explicitItems)
            for attr in spec.attributes:
                new = Sdf.AttributeSpec(out_spec, attr.name, attr.typeName, attr.variability,
                                        declaresCustom=False)
                for key in ("interpolation", "elementSize"):
                    if attr.HasInfo(key):
                        new.SetInfo(key, attr.GetInfo(key))
                if attr.typeName != Sdf.ValueTypeNames.FloatArray or \
                        isinstance(attr.default, Sdf.ValueBlock):
                    new.default = attr.default
                    continue
                if attr.default is not None:
                    new.default = Vt.FloatArray.FromNumpy(rng.random(len(attr.default), np.float32))
                for t in source.ListTimeSamplesForPath(attr.path):
                    size = len(source.QueryTimeSample(attr.path, t))
                    overlay.SetTimeSample(new.path, t, Vt.FloatArray.FromNumpy(
                        rng.random(size, np.float32)))
    overlay.Export(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=100)
    parser.add_argument("--points", type=int, default=5000)
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    WORK.mkdir(exist_ok=True)
    scene = WORK / f"frames_{args.meshes}x{args.points}x{args.frames}.usdc"
    if not scene.exists():
        generate(scene, args.meshes, args.points, args.frames)
    baked = WORK / "frames_reference.usdc"
    span = f"1:{args.frames}"
    harness.run_child(["-m", "usdprobe", "bake", str(scene), "-o", str(baked), "--frames", span,
                       "--quiet"])
    runs: dict[str, list] = {"floor": [], "bake": [], "bake --no-fingerprints": []}
    harness.byte_compile_usdprobe()
    for _ in range(args.repeat):
        runs["floor"].append(harness.run_child([__file__, "--child-floor", str(scene), str(baked),
                                                str(WORK / "frames_floor.usdc")]))
        runs["bake"].append(harness.run_child(["-m", "usdprobe", "bake", str(scene), "-o",
                                               str(WORK / "frames_out.usdc"), "--frames", span,
                                               "--quiet"]))
        runs["bake --no-fingerprints"].append(harness.run_child(
            ["-m", "usdprobe", "bake", str(scene), "-o", str(WORK / "frames_out.usdc"), "--frames",
             span, "--quiet", "--no-fingerprints"]))
    base = statistics.median(r[2] for r in runs["floor"])
    for name, rs in runs.items():
        cpu = [r[2] for r in rs]
        wall = [r[0] for r in rs]
        print(f"{name:24s} CPU {statistics.median(cpu):6.2f} s [{min(cpu):.2f}–{max(cpu):.2f}] "
              f"({statistics.median(cpu) / base:.2f}× floor)  wall {statistics.median(wall):6.2f} s "
              f"[{min(wall):.2f}–{max(wall):.2f}]")


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child-floor":
        floor(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        main()
