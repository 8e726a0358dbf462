"""``bake --incremental`` after one edit of the input file, against a full bake of the same
edited input, side by side (run by hand; issue 23 target 1).

usage: python benchmarks/bench_incremental.py [--meshes 2000] [--points 1024] [--probes 8]
                                              [--group 10] [--repeat 3] [--only EDIT ...]

The scene is harness.py's (N jittered grid meshes in Xform groups of ``--group``, P random
probes), as usdc. For each edit — one mesh's points, one mesh's transform, the transform of
one mesh's parent group, one mesh made invisible, one probe moved, one probe's intensity
(which ``urp`` does not read) — the input file is restored and baked (PREVIOUS: a full bake
followed by an incremental one with nothing changed, a chain's steady state; with
``--after-full`` the full bake itself), then edited and saved. Then, alternating, ``bake
INPUT -o INC --incremental PREVIOUS`` and ``bake INPUT -o FULL`` of the edited input run,
each two ways: as fresh ``usdprobe`` processes (the command a pipeline runs: Python, USD and
usdprobe start-up of ~0.35 s included) and in this process through
`usdprobe.bake.files.bake_file` (the bake's own work: read, diff, re-bake, write the output
file). Medians of ``--repeat`` with [min–max]; each incremental output is checked equal to
the full one (bindings compared value for value).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, Vt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import WORK, byte_compile_usdprobe, generate, generated, run_child

EDITS = ("points", "transform", "parent", "visibility", "probe", "intensity")
MESH, GROUP, PROBE = "/World/Geo/g7/m77", "/World/Geo/g7", "/World/Probes/p3"


def edit(layer: Sdf.Layer, kind: str) -> None:
    """One edit of the input layer, through Sdf (as a DCC's save would leave it)."""
    mesh = Sdf.Path(MESH)
    if kind == "points":
        attr = layer.GetAttributeAtPath(mesh.AppendProperty("points"))
        attr.default = Vt.Vec3fArray.FromNumpy(np.asarray(attr.default, np.float32) + np.float32(0.02))
    elif kind == "transform":
        attr = layer.GetAttributeAtPath(mesh.AppendProperty("xformOp:transform"))
        matrix = Gf.Matrix4d(attr.default)
        matrix.SetTranslateOnly(matrix.ExtractTranslation() + Gf.Vec3d(0.3, 0, 0.3))
        attr.default = matrix
    elif kind == "parent":
        spec = layer.GetPrimAtPath(GROUP)
        Sdf.AttributeSpec(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3).default = Gf.Vec3d(0.4, 0, 0)
        Sdf.AttributeSpec(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                          Sdf.VariabilityUniform).default = Vt.TokenArray(["xformOp:translate"])
    elif kind == "visibility":
        Sdf.AttributeSpec(layer.GetPrimAtPath(mesh), "visibility", Sdf.ValueTypeNames.Token,
                          Sdf.VariabilityVarying).default = "invisible"
    elif kind == "probe":
        attr = layer.GetAttributeAtPath(Sdf.Path(PROBE).AppendProperty("xformOp:translate"))
        attr.default = Gf.Vec3d(attr.default) + Gf.Vec3d(2.0, 0, 1.0)
    elif kind == "intensity":
        spec = layer.GetPrimAtPath(PROBE)
        Sdf.AttributeSpec(spec, "reflectionProbe:intensity", Sdf.ValueTypeNames.Float).default = 0.5
    else:
        raise ValueError(kind)


def _bindings(path: Path) -> dict:
    """Every prim's binding in a bake output, composed: targets, weights and sky."""
    stage = Usd.Stage.Open(str(path))
    out = {}
    for prim in stage.Traverse():
        rel = prim.GetRelationship("reflectionProbe:probes")
        if not rel:
            continue
        values = [prim.GetAttribute(n).Get() for n in ("primvars:reflectionProbe:weights",
                                                       "primvars:reflectionProbe:skyWeight")]
        out[str(prim.GetPath())] = (tuple(map(str, rel.GetTargets())),
                                    *(None if v is None else np.asarray(v).tobytes() for v in values))
    return out


def _in_process(source: Path, out: Path, previous: Path | None) -> tuple[float, dict]:
    from usdprobe.bake.files import bake_file

    t0 = time.perf_counter()
    report = bake_file(str(source), str(out), previous=str(previous) if previous else None)
    return time.perf_counter() - t0, report.incremental or {}


def _cli(source: Path, out: Path, previous: Path | None) -> tuple[float, float]:
    args = ["-m", "usdprobe", "bake", str(source), "-o", str(out), "--quiet"]
    if previous is not None:
        args += ["--incremental", str(previous)]
    wall, _, cpu = run_child(args)
    return wall, cpu


def _fmt(values: list[float]) -> str:
    return f"{statistics.median(values):6.3f} s [{min(values):.3f}–{max(values):.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=int, default=2000)
    ap.add_argument("--points", type=int, default=1024)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--group", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", nargs="+", choices=EDITS, default=list(EDITS))
    ap.add_argument("--after-full", action="store_true",
                    help="PREVIOUS is a full bake (which records file digests only), not an "
                         "incremental one")
    ap.add_argument("--json", type=Path, help="append one JSON line per edit to this file")
    a = ap.parse_args()
    byte_compile_usdprobe()
    scene = generated(WORK / f"scene_{a.meshes}x{a.points}_p{a.probes}_g{a.group}.usdc",
                      lambda p: generate(p, a.meshes, a.points, a.probes, group=a.group))
    work = WORK / "incremental"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    source, previous = work / "in.usdc", work / "previous.usdc"
    inc_out, full_out = work / "inc.usdc", work / "full.usdc"
    print(f"scene: {a.meshes} meshes × {a.points} points in groups of {a.group}, {a.probes} probes, "
          f"urp; medians of {a.repeat} [min–max]; load {os.getloadavg()[0]:.1f}; PREVIOUS "
          f"{'a full bake' if a.after_full else 'an incremental bake'}")
    print(f"{'edit':>10} | {'in process: incremental':>28} {'full':>26} {'ratio':>6} | "
          f"{'fresh process: incremental':>28} {'full':>26} {'ratio':>6} (CPU ratio) | read, re-baked")
    for kind in a.only:
        # A new file (a new inode): a usdc layer still open maps the old one.
        shutil.copyfile(scene, work / "copy.usdc")
        os.replace(work / "copy.usdc", source)
        layer = Sdf.Layer.FindOrOpen(str(source))
        layer.Reload()
        # PREVIOUS: the input before the edit, baked in full then incrementally (nothing changed:
        # the chain's steady state, spec digests taken), or with --after-full the full bake.
        _in_process(source, previous, None)
        if not a.after_full:
            _in_process(source, work / "chain.usdc", previous)
            os.replace(work / "chain.usdc", previous)
        edit(layer, kind)
        layer.Save()
        del layer
        runs: dict[str, list[float]] = {k: [] for k in ("inc", "full", "inc_cli", "full_cli",
                                                         "inc_cpu", "full_cpu")}
        counts: dict = {}
        for r in range(a.repeat):
            order = ("inc", "full") if r % 2 == 0 else ("full", "inc")
            for which in order:
                seconds, counts_now = _in_process(source, inc_out if which == "inc" else full_out,
                                                  previous if which == "inc" else None)
                runs[which].append(seconds)
                counts = counts_now or counts
            for which in order:
                wall, cpu = _cli(source, inc_out if which == "inc" else full_out,
                                 previous if which == "inc" else None)
                runs[f"{which}_cli"].append(wall)
                runs[f"{which}_cpu"].append(cpu)
        same = _bindings(inc_out) == _bindings(full_out)
        ratio = statistics.median(runs["inc"]) / statistics.median(runs["full"])
        cli = statistics.median(runs["inc_cli"]) / statistics.median(runs["full_cli"])
        cpu = statistics.median(runs["inc_cpu"]) / statistics.median(runs["full_cpu"])
        print(f"{kind:>10} | {_fmt(runs['inc']):>28} {_fmt(runs['full']):>26} {ratio:5.2f}× | "
              f"{_fmt(runs['inc_cli']):>28} {_fmt(runs['full_cli']):>26} {cli:5.2f}× ({cpu:.2f}×) | "
              f"{counts.get('read')}, {counts.get('rebaked')} {counts.get('reasons')}"
              f"{'' if same else '  OUTPUTS DIFFER'}")
        if a.json:
            with a.json.open("a") as f:
                f.write(json.dumps({"bench": "incremental", "edit": kind, "meshes": a.meshes,
                                    "points": a.points, "runs": runs, "counts": counts,
                                    "equal": same}) + "\n")
        if not same:
            raise SystemExit(f"{kind}: the incremental output differs from the full bake")


if __name__ == "__main__":
    main()
