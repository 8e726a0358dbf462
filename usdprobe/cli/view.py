"""``usdprobe view``: one self-contained HTML page to look at a bake in any browser, offline."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .parsing import EXIT_OK, number

budget = number(int, lambda v: v >= 1, "budget {text} is not a whole number ≥ 1 (points on the page)")
PAGE_SUFFIXES = (".html", ".htm")


def add_parser(commands, selection) -> None:
    from ..view import DEFAULT_BUDGET

    view = commands.add_parser(
        "view", parents=[selection],
        help="write one HTML page that shows a bake in any browser, offline",
        description="Write PAGE, one self-contained HTML file (three.js inside, no network) that "
                    "shows INPUT's bound prims coloured by dominant probe, one probe's weight or "
                    "the sky weight, each probe's volume, the weights and the reasons at a "
                    "clicked point, the validation findings and, for a --frames bake, a time "
                    "slider. INPUT without bindings is baked on the fly with the selection "
                    "options (not saved); a baked INPUT is shown with the options its bake "
                    "recorded.",
        epilog="example: usdprobe view room.probes.usda -o room.html --budget 500000")
    view.add_argument("input", metavar="INPUT", help="the stage, baked or not")
    view.add_argument("-o", "--output", metavar="PAGE",
                      help="the page to write (.html; default INPUT's name + .view.html here)")
    view.add_argument("--budget", type=budget, default=DEFAULT_BUDGET, metavar="POINTS",
                      help=f"at most POINTS points on the page, over all prims and frames "
                           f"(default {DEFAULT_BUDGET:,}); bigger stages are decimated, with a note")
    view.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..core.rules import DEFAULT_RULE
    from ..errors import UsageError
    from ..sink.layers import open_layer, open_stage
    from ..sink.page_file import check_page_path, write_page
    from ..view.page import render_page
    from ..view.scene import ViewOptions, gather_scene
    from .parsing import bake_options

    output = args.output or Path(args.input).name.rsplit(".", 1)[0] + ".view.html"
    if Path(output).suffix.lower() not in PAGE_SUFFIXES:
        raise UsageError(f"output {output}: a page is an .html file (e.g. -o view.html)")
    check_page_path(output)
    options = ViewOptions(bake_options(args), budget=args.budget)
    stage = open_stage(open_layer(args.input))
    scene = gather_scene(stage, args.input, options)
    path = write_page(output, render_page(scene))
    given = [f"--{name.replace('_', '-')}" for name in ("rotation", "scale", "time", "max_probes")
             if getattr(args, name, None) is not None]
    if args.rule != DEFAULT_RULE:
        given.insert(0, "--rule")
    if given and not scene.baked_on_the_fly:
        print(f"note: {args.input} holds bindings, shown as baked (rule {scene.options.rule}); "
              f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} only to a stage without bindings",
              file=sys.stderr)
    size = path.stat().st_size
    baked = "baked on the fly" if scene.baked_on_the_fly else "from the stage's bindings"
    shown = (f"{scene.shown:,} of {scene.points:,} points (decimated to the budget)"
             if scene.shown < scene.points else f"{scene.points:,} points")
    print(f"view ({baked}): {len(scene.prims)} prims, {len(scene.probes)} probes, {shown}, "
          f"{len(scene.findings)} findings → {output} ({size / 1e6:.1f} MB)")
    return EXIT_OK
