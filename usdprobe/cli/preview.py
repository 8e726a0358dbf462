"""``usdprobe preview``: a layer that shows the weights as displayColor and the probes as
guides (SPEC §8), and optionally a picture."""

from __future__ import annotations

import argparse
import json
import sys

from .parsing import EXIT_OK


def add_parser(commands, selection) -> None:
    preview = commands.add_parser(
        "preview", parents=[selection],
        help="write a layer that shows the weights as displayColor, probes as guides",
        description="Write PREVIEW, a layer over INPUT in which every bound prim shows its probe "
                    "weights as primvars:displayColor (one palette colour per probe, the sky "
                    "grey) and every probe has a guide child drawing its box. INPUT without "
                    "bindings is baked on the fly (not saved).",
        epilog="example: usdprobe preview samples/room.usda -o room.preview.usda --png room.png")
    preview.add_argument("input", metavar="INPUT", help="the stage, baked or not")
    preview.add_argument("-o", "--output", required=True, metavar="PREVIEW",
                         help="the layer to write (.usda, .usdc or .usd)")
    preview.add_argument("--png", metavar="FILE", help="also write a picture: top and front views")
    preview.add_argument("--radiance", action="store_true",
                         help="show what each point reflects (cubemap irradiance) instead of probe colours")
    preview.add_argument("--json", action="store_true", help="print the preview report as JSON")
    preview.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..preview.layer import PreviewOptions, open_preview_stage, preview_stage
    from ..sink.layers import check_output_path, check_writes, open_layer, output_layer, save_output
    from .parsing import bake_options

    options = PreviewOptions(bake_options(args), radiance=args.radiance, png=args.png)
    check_output_path(args.output, args.input, in_place=False)
    layer = open_layer(args.input)
    picture = [(args.png, f"--png {args.png}")] if args.png else []
    used = check_writes(layer, args.input, args.output, files=picture)
    target = output_layer(layer, args.output)
    stage = open_preview_stage(target)
    report = preview_stage(stage, options)
    del stage  # the layer's sublayer is re-pointed next, without recomposing a stage
    save_output(target, layer, args.output)
    del used
    if args.json:
        print(json.dumps(report.to_json(), indent=2, ensure_ascii=False))
    else:
        for note in report.notes:
            print(f"note: {note}", file=sys.stderr)
        print(f"{report.summary()} → {args.output}" + (f", picture {args.png}" if args.png else ""))
    return EXIT_OK
