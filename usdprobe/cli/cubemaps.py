"""``usdprobe cubemaps``: each probe's cubemap as a lat-long EXR, for DCCs whose environment
nodes read lat-long images only (`usdprobe.preview.latlong`)."""

from __future__ import annotations

import argparse
import json
import sys

from .parsing import EXIT_OK, number

latlong_width = number(int, lambda v: 2 <= v <= 16384 and v % 2 == 0,
                       "lat-long width {text} is not an even whole number from 2 to 16384")


def add_parser(commands, selection) -> None:
    cubemaps = commands.add_parser(
        "cubemaps", help="write each probe's cubemap as a lat-long EXR (for Blender and other DCCs)",
        description="Write the cubemap of every probe of INPUT (any SPEC §6 layout: lat-long, "
                    "cross, strip, cube file) into DIR as a lat-long OpenEXR named after the "
                    "probe's path (/World/Probes/Room → World_Probes_Room.exr), each texel the "
                    "source texel its direction falls in, values decoded to linear. Probes "
                    "without a readable cubemap are skipped with the reason.",
        epilog="example: usdprobe cubemaps samples/room.usda --latlong -o room.cubemaps")
    cubemaps.add_argument("input", metavar="INPUT", help="the stage (.usda, .usdc, .usd, .usdz)")
    cubemaps.add_argument("--latlong", action="store_true", required=True,
                          help="write lat-long (equirectangular, 2:1) images (the one format so far; "
                               "required)")
    cubemaps.add_argument("-o", "--output", required=True, metavar="DIR",
                          help="the folder to write into (created if missing)")
    cubemaps.add_argument("--width", type=latlong_width, default=None, metavar="W",
                          help="lat-long width in pixels, height W/2 (default: four faces of the "
                               "source, a lat-long source's own width; at most 8192)")
    cubemaps.add_argument("--json", action="store_true",
                          help='print {"cubemaps": [...], "skipped": [...]} on stdout')
    cubemaps.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..preview.latlong import latlong_cubemaps
    from ..sink.layers import open_layer, open_stage

    stage = open_stage(open_layer(args.input))
    report = latlong_cubemaps(stage, args.output, args.width, input_name=args.input)
    if args.json:
        print(json.dumps(report.to_json(), indent=2, ensure_ascii=False))
        return EXIT_OK
    for probe, reason in report.skipped:
        print(f"skipped {probe}: {reason}", file=sys.stderr)
    for written in report.written:
        w, h = written.size
        print(f"{written.file}: {written.probe} (@{written.cubemap}@, {written.layout}) as "
              f"{w}×{h} lat-long, {written.colour_space}")
    print(report.summary())
    return EXIT_OK
