"""``usdprobe validate``: check probes, cubemaps and baked bindings (SPEC §7)."""

from __future__ import annotations

import argparse
import json
import sys

from .parsing import SCALE_HELP


def add_parser(commands, selection) -> None:
    validate = commands.add_parser(
        "validate", help="check probes, cubemaps and baked bindings (codes RP001–RP021)",
        description="Report every problem of the probe setup and baked bindings of each INPUT "
                    "(codes RP001–RP021), plus the stock USD validators that apply. Exit 0: no "
                    "errors; 1: errors (or warnings with --strict); 2: a usage error or a file "
                    "that cannot be opened.",
        epilog="example: usdprobe validate samples/room.usda --json — every code is explained "
               "in the docs' validation page (docs/validation.md, "
               "https://usdprobe.readthedocs.io/en/latest/validation.html)")
    validate.add_argument("inputs", nargs="+", metavar="INPUT", help="stages to validate")
    validate.add_argument("--json", action="store_true",
                          help='print {"findings": [...], "summary": {...}} on stdout')
    validate.add_argument("--strict", action="store_true", help="exit 1 on warnings too")
    validate.add_argument("--check-bake", action="store_true",
                          help="re-bake in memory with each binding's recorded rule and report "
                               "stale weights (RP013)")
    validate.add_argument("--rule", default=None, metavar="RULE",
                          help="the rule the bake uses (default: the rule a bake recorded on the "
                               "stage, else urp): RP010's order key, RP016–RP021")
    validate.add_argument("--rotation", default=None, metavar="MODE",
                          help="the rotation mode the bake uses: ignore (default) or honor (RP011, "
                               "RP010, RP013)")
    validate.add_argument("--scale", default=None, metavar="MODE",
                          help="the scale mode the bake uses (RP010, RP011, RP013): " + SCALE_HELP)
    validate.add_argument("--uv", default=None, metavar="NAME",
                          help="check the UV set NAME for a texture bake (RP020: overlapping UVs); "
                               "default: only on a stage whose recorded bake is a texture bake")
    validate.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..core.rules import get_rule
    from ..validation.files import text_report, validate_files
    from .parsing import frame_modes
    from .progress import ProgressBar

    if args.rule is not None:
        get_rule(args.rule)
    rotation, scale = frame_modes(args)
    bar = ProgressBar("validating")
    try:
        result = validate_files(args.inputs, strict=args.strict, check_bake=args.check_bake,
                                rotation=rotation, scale=scale, rule=args.rule, uv=args.uv,
                                progress=bar)
    finally:
        bar.close()
    for _file, why in result.unopened:
        print(f"usdprobe: error: {why}", file=sys.stderr)
    if args.json:
        print(json.dumps(result.to_json(), indent=2, ensure_ascii=False))
    else:
        print(text_report(result))
    return result.exit_code(args.strict)
