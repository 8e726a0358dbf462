"""``usdprobe inspect``: explain which probes a prim binds and why (SPEC §8)."""

from __future__ import annotations

import argparse
import json

from .parsing import EXIT_OK


def add_parser(commands, selection) -> None:
    inspect = commands.add_parser(
        "inspect", parents=[selection], help="explain which probes a prim binds and why",
        description="List every candidate probe of one prim with its importance, volume, area "
                    "inside the box, rank and whether it was selected, and which key decided "
                    "each place.",
        epilog="example: usdprobe inspect samples/room.usda --prim /World/Props/Table/Geom")
    inspect.add_argument("input", metavar="INPUT", help="the stage (.usda, .usdc, .usd, .usdz)")
    inspect.add_argument("--prim", required=True, metavar="PATH",
                         help="a mesh, a native instance root, or a PointInstancer instance PATH[i]")
    inspect.add_argument("--json", action="store_true",
                         help='print {"prim", "rule", "rotation", "candidates": [...]} on stdout')
    inspect.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..preview.explain import explain_prim
    from ..sink.layers import open_layer, open_stage
    from .parsing import bake_options

    options = bake_options(args)
    explanation = explain_prim(open_stage(open_layer(args.input)), args.prim, options)
    if args.json:
        print(json.dumps(explanation.to_json(), indent=2, ensure_ascii=False))
    else:
        print(explanation.to_text())
    return EXIT_OK
