"""``usdprobe bake``: bake probe weights into a new layer over INPUT (or in place)."""

from __future__ import annotations

import argparse
import json
import sys

from ..bake.options import DEFAULT_TIMEOUT
from ..errors import UsageError
from .parsing import EXIT_OK, count, positive_int, seconds, tile_size


def add_parser(commands, selection) -> None:
    bake = commands.add_parser(
        "bake", parents=[selection], help="bake probe weights into a new layer over INPUT (or in place)",
        description="Select probes per mesh and write per-point weights as primvars "
                    "(primvars:reflectionProbe:weights / skyWeight) into OUTPUT, a new layer "
                    "whose first sublayer is INPUT.",
        epilog="example: usdprobe bake samples/room.usda -o room.probes.usda --rule urp")
    bake.add_argument("input", metavar="INPUT", help="the stage to bake (.usda, .usdc, .usd, .usdz)")
    bake.add_argument("-o", "--output", metavar="OUTPUT",
                      help="the layer to write (.usda, .usdc or .usd); INPUT is not modified")
    bake.add_argument("--in-place", action="store_true",
                      help="author into INPUT's root layer instead of a new layer")
    bake.add_argument("--frames", metavar="A:B[:STEP]",
                      help="bake time samples at time codes A, A+STEP, ... B (the stage's own "
                           "time codes), or 'stage' for its startTimeCode to endTimeCode; results "
                           "that do not change are written once, as defaults")
    bake.add_argument("--instancing", default="per-instance", metavar="MODE",
                      help="per-instance (default: each native instance root gets constant "
                           "weights, the area-weighted mean over its meshes) or uninstance "
                           "(instanceable = false where needed, then per-point weights)")
    bake.add_argument("--primvars", default="packed", metavar="LAYOUT",
                      help="packed (default: primvars:reflectionProbe:weights with elementSize = "
                           "probes), slots (one float primvar per slot, weight0 … weight{k-1}: for "
                           "Blender and other readers that ignore elementSize) or both")
    bake.add_argument("--mode", default="vertex", metavar="MODE",
                      help="vertex (default: one weight tuple per point) or texture (half-float "
                           "EXRs per mesh under OUTPUT-stem.textures/: w0 … w{k-1}, sky in channels "
                           "R, G, B, A, four a file, never fewer than three: zero padding)")
    bake.add_argument("--texture-size", type=positive_int, default=512, metavar="N",
                      help="texture mode: N × N texels per mesh (default 512)")
    bake.add_argument("--uv", default="st", metavar="NAME",
                      help="texture mode: the UV primvar to bake along (default st)")
    bake.add_argument("--padding", type=count, default=4, metavar="TEXELS",
                      help="texture mode: texels filled around UV islands from the nearest covered "
                           "texel (default 4)")
    bake.add_argument("--tile", type=tile_size, default=None, metavar="SIZE",
                      help="bake by ground-plane tiles of SIZE stage units, each an independent "
                           "job (--jobs N local processes, or --executor dask), stitched into "
                           "OUTPUT (docs/distributed.md)")
    bake.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                      help="weigh prims in N processes: this one and N − 1 helpers (default 1); "
                           "the results are identical")
    bake.add_argument("--executor", default="process", metavar="NAME",
                      help="process (default: local processes) or dask (a dask.distributed "
                           "scheduler given by --scheduler; needs usdprobe[dask])")
    bake.add_argument("--scheduler", metavar="ADDRESS",
                      help="the dask scheduler, e.g. tcp://10.0.0.5:8786 (with --executor dask)")
    bake.add_argument("--timeout", type=seconds, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                      help="how long to wait for a helper process or a dask worker to answer "
                           f"before the bake fails (default {DEFAULT_TIMEOUT:g})")
    bake.add_argument("--json", action="store_true", help="print the bake report as JSON on stdout")
    bake.add_argument("--quiet", action="store_true", help="print nothing but errors")
    bake.add_argument("--no-fingerprints", action="store_true",
                      help="do not store the input fingerprints that --incremental needs (saves "
                           "hashing every mesh: about 5 %% of a plain bake's time)")
    bake.add_argument("--incremental", metavar="PREVIOUS",
                      help="re-bake only the prims whose inputs changed since PREVIOUS (an earlier "
                           "output of this input; its fingerprints say what changed) and copy "
                           "the other bindings from it")
    bake.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..bake.files import bake_file
    from ..bake.options import RunOptions, frame_range
    from .parsing import bake_options
    from .progress import ProgressBar

    if args.incremental and args.no_fingerprints:
        raise UsageError("--incremental stores new fingerprints; drop --no-fingerprints")
    if args.scheduler and args.executor != "dask":
        raise UsageError(f"--scheduler {args.scheduler} is for --executor dask; the "
                         f"{args.executor} executor takes no scheduler")
    if args.frames is not None and args.time is not None:
        raise UsageError("give either --time or --frames, not both")
    if args.in_place == bool(args.output):
        raise UsageError("give either -o OUTPUT (a new layer over INPUT) or --in-place")
    frames = frame_range(args.frames) if args.frames not in (None, "stage") else None
    options = bake_options(args, instancing=args.instancing, frames=frames, mode=args.mode,
                           texture_size=args.texture_size, uv=args.uv, padding=args.padding,
                           primvars=args.primvars)
    run = RunOptions(jobs=args.jobs, executor=args.executor, scheduler=args.scheduler,
                     timeout=args.timeout)
    if run.note and not args.quiet:
        print(f"usdprobe: note: {run.note}", file=sys.stderr)
    if args.tile is not None:
        from ..bake.tiles import bake_tiled

        if args.in_place or args.incremental:
            raise UsageError("--tile writes a new output layer; drop --in-place and --incremental")
        report = bake_tiled(args.input, args.output, options, args.tile, run)
        return print_report(report, args)
    bar = None if args.quiet else ProgressBar("baking")
    try:
        report = bake_file(args.input, args.output, in_place=args.in_place, options=options,
                           previous=args.incremental, fingerprints=not args.no_fingerprints,
                           frames_from_stage=args.frames == "stage", progress=bar, run=run)
    finally:
        if bar:
            bar.close()
    return print_report(report, args)


def print_report(report, args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    elif not args.quiet:
        for note in report.skipped:
            print(f"skipped {note.path}: {note.reason}", file=sys.stderr)
        for note in report.probes_excluded + report.probe_warnings:
            print(f"probe {note.path}: {note.reason}", file=sys.stderr)
        for note in report.warnings:
            print(f"warning {note.path}: {note.reason}", file=sys.stderr)
        print(report.summary())
    return EXIT_OK
