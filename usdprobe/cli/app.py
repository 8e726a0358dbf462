"""The ``usdprobe`` command: parse arguments, call the library, render, map errors to exits.

Exit codes: 0 done; 2 a usage error or a file that cannot be opened or written (one
message on stderr, no traceback); 1 an internal error (a bug: set USDPROBE_DEBUG=1 for the
traceback); 128 + N ended by signal N (SIGINT 130, SIGTERM 143, SIGHUP 129: "usdprobe:
interrupted", the temporaries removed, the old output as it was).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys

from .. import __version__, plugin_path
from ..bake import allocator
from ..errors import UsageError, UsdProbeError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2


def _rules_help() -> str:
    from ..core.rules import RULES

    return "; ".join(f"{r.name}: {r.description}" for r in RULES.values())


def _rotation(args: argparse.Namespace) -> str:
    """``--rotation`` as given, else ``ignore``. The SPEC §9 engine rules fix rotation and
    scale themselves, so giving ``--rotation`` (or ``--scale``: parse it with default None so
    that this sees whether it was given) with one of them is a usage error."""
    from ..core.rules import ENGINE_RULES

    rule = getattr(args, "rule", None)
    if rule in ENGINE_RULES:
        for flag in ("rotation", "scale"):
            if getattr(args, flag, None) is not None:
                raise UsageError(f"--{flag} does not apply to rule {rule}: the engine rules "
                                 "(hdrp, godot, eevee, bevy) always honour the probe's rotation "
                                 f"(hdrp ignores its scale, the others apply it); drop --{flag}")
    return args.rotation or "ignore"


def _scale(args: argparse.Namespace) -> str:
    """``--scale`` as given, else ``honor`` (`_rotation` refuses it with an engine rule)."""
    _rotation(args)
    return args.scale or "honor"


def _run_bake(args: argparse.Namespace) -> int:
    from ..bake.files import bake_file
    from ..bake.options import BakeOptions, frame_range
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
    options = BakeOptions(rule=args.rule, rotation=_rotation(args), scale=_scale(args), time=args.time,
                          max_probes=args.max_probes, instancing=args.instancing, frames=frames,
                          mode=args.mode, texture_size=args.texture_size, uv=args.uv,
                          padding=args.padding, jobs=args.jobs, executor=args.executor,
                          scheduler=args.scheduler, primvars=args.primvars)
    if args.tile is not None:
        from ..bake.tiles import bake_tiled

        if args.in_place or args.incremental:
            raise UsageError("--tile writes a new output layer; drop --in-place and --incremental")
        report = bake_tiled(args.input, args.output, options, args.tile, workers=args.jobs)
        return _print_bake_report(report, args)
    bar = None if args.quiet else ProgressBar("baking")
    try:
        report = bake_file(args.input, args.output, in_place=args.in_place, options=options,
                           previous=args.incremental, fingerprints=not args.no_fingerprints,
                           frames_from_stage=args.frames == "stage", progress=bar)
    finally:
        if bar:
            bar.close()
    return _print_bake_report(report, args)


def _print_bake_report(report, args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    elif not args.quiet:
        for note in report.skipped:
            print(f"skipped {note.path}: {note.reason}", file=sys.stderr)
        for note in report.probes_excluded + report.probe_warnings:
            print(f"probe {note.path}: {note.reason}", file=sys.stderr)
        print(report.summary())
    return EXIT_OK


def _run_plugin_path(args: argparse.Namespace) -> int:
    from ..plugin import usdview_plugin_path

    print(usdview_plugin_path() if args.usdview else plugin_path())
    return EXIT_OK


def _run_validate(args: argparse.Namespace) -> int:
    from ..core.rules import get_rule
    from ..validation.files import text_report, validate_files

    if args.rule is not None:
        get_rule(args.rule)
    result = validate_files(args.inputs, strict=args.strict, check_bake=args.check_bake,
                            rotation=_rotation(args), scale=_scale(args), rule=args.rule)
    for _file, why in result.unopened:
        print(f"usdprobe: error: {why}", file=sys.stderr)
    if args.json:
        print(json.dumps(result.to_json(), indent=2, ensure_ascii=False))
    else:
        print(text_report(result))
    return result.exit_code(args.strict)


def _run_inspect(args: argparse.Namespace) -> int:
    from ..bake.options import BakeOptions
    from ..preview.explain import explain_prim
    from ..sink.layers import open_layer, open_stage

    options = BakeOptions(rule=args.rule, rotation=_rotation(args), scale=_scale(args), time=args.time,
                          max_probes=args.max_probes)
    options.validate()
    explanation = explain_prim(open_stage(open_layer(args.input)), args.prim, options)
    if args.json:
        print(json.dumps(explanation.to_json(), indent=2, ensure_ascii=False))
    else:
        print(explanation.to_text())
    return EXIT_OK


def _run_preview(args: argparse.Namespace) -> int:
    from ..bake.options import BakeOptions
    from ..preview.layer import PreviewOptions, open_preview_stage, preview_stage
    from ..sink.layers import check_output_path, open_layer, output_layer, save_output

    options = PreviewOptions(BakeOptions(rule=args.rule, rotation=_rotation(args), scale=_scale(args),
                                         time=args.time, max_probes=args.max_probes),
                             radiance=args.radiance, png=args.png)
    options.bake.validate()
    check_output_path(args.output, args.input, in_place=False)
    layer = open_layer(args.input)
    target = output_layer(layer, args.output)
    stage = open_preview_stage(target)
    report = preview_stage(stage, options)
    del stage  # the layer's sublayer is re-pointed next, without recomposing a stage
    save_output(target, layer, args.output)
    if args.json:
        print(json.dumps(report.to_json(), indent=2, ensure_ascii=False))
    else:
        for note in report.notes:
            print(f"note: {note}", file=sys.stderr)
        print(f"{report.summary()} → {args.output}" + (f", picture {args.png}" if args.png else ""))
    return EXIT_OK


def _number(convert, valid, message: str):
    """An argparse type: ``convert(text)`` when it parses and passes ``valid``, else one
    ``message`` (``{text}``: the text given) that says what would be valid."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not valid(value):
            raise argparse.ArgumentTypeError(message.format(text=repr(text)))
        return value
    return parse


_frame_time = _number(float, math.isfinite, "time {text} is not a finite number (e.g. 1 or 24.5)")
_tile_size = _number(float, lambda v: 0 < v < math.inf,
                     "tile size {text} is not a number > 0 (stage units)")
_count = _number(int, lambda v: v >= 0, "{text} is not a whole number ≥ 0")
_positive_int = _number(int, lambda v: v >= 1, "{text} is not a whole number ≥ 1")


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line, like every other usage error (``--help`` shows the usage)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"usdprobe: error: {message} (see {self.prog} --help)\n")


_SCALE_HELP = ("honor (default, USD: the probe's and its parents' scale apply to boxSize and "
               "boxOffset) or ignore (Unity: boxSize and boxOffset are world units); urp rules only")


def _selection_options() -> _Parser:
    """The options that decide a selection, shared by bake, inspect and preview."""
    shared = _Parser(add_help=False)
    group = shared.add_argument_group("selection (as the bake does it)")
    group.add_argument("--rule", default="urp", metavar="RULE",
                       help=f"engine rule (default urp). {_rules_help()}")
    group.add_argument("--rotation", default=None, metavar="MODE",
                       help="ignore (default, Unity ≤ 6.2: world-aligned boxes) or honor "
                            "(oriented boxes, Unity 6.3's rotation option); urp rules only")
    group.add_argument("--scale", default=None, metavar="MODE", help=_SCALE_HELP)
    group.add_argument("--time", type=_frame_time, default=None, metavar="T",
                       help="time code to evaluate at (default: the earliest time)")
    group.add_argument("--max-probes", type=_positive_int, default=None, metavar="N",
                       help="at most N probes per prim (urp binds at most 2 anyway)")
    return shared


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="usdprobe",
        description="Reflection probes for USD: bake per-point probe weights the way "
                    "Unity URP selects and blends probes.")
    parser.add_argument("--version", action="version", version=f"usdprobe {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     parser_class=_Parser)
    selection = _selection_options()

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
                           "R, G, B, A, four a file)")
    bake.add_argument("--texture-size", type=_positive_int, default=512, metavar="N",
                      help="texture mode: N × N texels per mesh (default 512)")
    bake.add_argument("--uv", default="st", metavar="NAME",
                      help="texture mode: the UV primvar to bake along (default st)")
    bake.add_argument("--padding", type=_count, default=4, metavar="TEXELS",
                      help="texture mode: texels filled around UV islands from the nearest covered "
                           "texel (default 4)")
    bake.add_argument("--tile", type=_tile_size, default=None, metavar="SIZE",
                      help="bake by ground-plane tiles of SIZE stage units, each an independent "
                           "job (--jobs N local processes, or --executor dask), stitched into "
                           "OUTPUT (docs/distributed.md)")
    bake.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                      help="weigh prims in N processes (default 1); the results are identical")
    bake.add_argument("--executor", default="process", metavar="NAME",
                      help="process (default: local processes) or dask (a dask.distributed "
                           "scheduler given by --scheduler; needs usdprobe[dask])")
    bake.add_argument("--scheduler", metavar="ADDRESS",
                      help="the dask scheduler, e.g. tcp://10.0.0.5:8786 (with --executor dask)")
    bake.add_argument("--json", action="store_true", help="print the bake report as JSON on stdout")
    bake.add_argument("--quiet", action="store_true", help="print nothing but errors")
    bake.add_argument("--no-fingerprints", action="store_true",
                      help="do not store the input fingerprints that --incremental needs (saves "
                           "hashing every mesh: about 5 %% of a plain bake's time)")
    bake.add_argument("--incremental", metavar="PREVIOUS",
                      help="re-bake only the prims whose inputs changed since PREVIOUS (an earlier "
                           "output of this input; its fingerprints say what changed) and copy "
                           "the other bindings from it")
    bake.set_defaults(run=_run_bake)

    validate = commands.add_parser(
        "validate", help="check probes, cubemaps and baked bindings (codes RP001–RP019, see the README)",
        description="Report every problem of the probe setup and baked bindings of each INPUT "
                    "(codes RP001–RP019), plus the stock USD validators that apply. Exit 0: no "
                    "errors; 1: errors (or warnings with --strict); 2: a usage error or a file "
                    "that cannot be opened.",
        epilog="example: usdprobe validate samples/room.usda --json")
    validate.add_argument("inputs", nargs="+", metavar="INPUT", help="stages to validate")
    validate.add_argument("--json", action="store_true",
                          help='print {"findings": [...], "summary": {...}} on stdout')
    validate.add_argument("--strict", action="store_true", help="exit 1 on warnings too")
    validate.add_argument("--check-bake", action="store_true",
                          help="re-bake in memory with each binding's recorded rule and report "
                               "stale weights (RP013)")
    validate.add_argument("--rule", default=None, metavar="RULE",
                          help="the rule the bake uses (default: the rule a bake recorded on the "
                               "stage, else urp): RP010's order key, RP016–RP019")
    validate.add_argument("--rotation", default=None, metavar="MODE",
                          help="the rotation mode the bake uses: ignore (default) or honor (RP011, "
                               "RP010, RP013)")
    validate.add_argument("--scale", default=None, metavar="MODE",
                          help="the scale mode the bake uses (RP010, RP011, RP013): " + _SCALE_HELP)
    validate.set_defaults(run=_run_validate)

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
    inspect.set_defaults(run=_run_inspect)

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
    preview.set_defaults(run=_run_preview)

    path = commands.add_parser(
        "plugin-path", help="print the folder to add to PXR_PLUGINPATH_NAME",
        description="Print the folder holding usdprobe's plugInfo.json, for hosts (usdview, "
                    "DCCs) that should know the schemas without importing usdprobe.",
        epilog='example: export PXR_PLUGINPATH_NAME="$(usdprobe plugin-path):'
               '$(usdprobe plugin-path --usdview)"')
    path.add_argument("--usdview", action="store_true",
                      help="print the folder of the usdview plugin (the Reflection Probes menu) instead")
    path.set_defaults(run=_run_plugin_path)
    return parser


_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _silent(_args) -> None:
    pass


def _interrupted(signum: int, _frame=None) -> None:
    """End the process for a signal: workers stopped, temporaries removed, one line, 128 + N.

    The command ends the process itself rather than raise, because USD's module loader
    swallows an exception raised inside it (a Ctrl-C there would be lost); ``main`` called
    from another program raises KeyboardInterrupt instead, once cleaned up. Once the output
    is in place (`committed`) the bake is done, and the signal is ignored.
    """
    # Only modules already imported can hold workers or temporaries (and one may be half
    # imported when the signal comes).
    layers = sys.modules.get("usdprobe.sink.layers")
    if getattr(layers, "committed", lambda: False)():
        return
    for sig in _SIGNALS:  # a second signal must not interrupt the clean-up
        signal.signal(sig, signal.SIG_IGN)
    # Killing the workers breaks the pool under its manager thread, which would print
    # that as a traceback before our one line: what dies with the bake stays silent.
    import threading

    threading.excepthook = _silent
    sys.unraisablehook = _silent
    from .. import _early

    executors = sys.modules.get("usdprobe.bake.executors")
    stop_workers = getattr(executors, "stop_workers", None)
    if stop_workers:
        stop_workers()
    stop_tracker = getattr(executors, "stop_resource_tracker", None)
    if stop_tracker and _early.is_command():  # a host's tracker is the host's
        stop_tracker()
    discard_pending = getattr(layers, "discard_pending", None)
    if discard_pending:
        discard_pending()
    try:
        os.write(2, b"\nusdprobe: interrupted\n" if getattr(sys.stderr, "isatty", lambda: False)()
                 else b"usdprobe: interrupted\n")
    finally:
        if _early.is_command():
            os._exit(128 + signum)
    raise KeyboardInterrupt  # main() called by a host program: the host decides


def _catch_signals() -> dict:
    """Handle SIGINT, SIGTERM and SIGHUP from now on; a signal that arrived while usdprobe
    was being imported (held by `usdprobe._early`) ends the process now."""
    from .. import _early

    previous = {}
    for sig in _SIGNALS:  # ignored ones (nohup, a background job) stay ignored
        handler = signal.getsignal(sig)
        if sig == signal.SIGTERM or handler is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _interrupted)
    for signum in _early.take():
        _interrupted(signum)
    return previous


def main(argv: list[str] | None = None) -> int:
    import threading

    from .. import _early

    on_main = threading.current_thread() is threading.main_thread()
    previous = _catch_signals() if on_main else {}
    if _early.is_command():  # the process is ours: not a host that called main()
        allocator.tune()
    try:
        return _main(argv)
    finally:

        # The command is done: a signal from now on (Python resets its handlers while it
        # shuts down) must not turn a finished bake into a killed one.
        done = signal.SIG_IGN if _early.is_command() else None
        for sig, handler in previous.items():
            signal.signal(sig, done or (handler if handler is not None else signal.SIG_DFL))


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except UsdProbeError as exc:
        print(f"usdprobe: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug: say so in one line unless debugging
        if os.environ.get("USDPROBE_DEBUG"):
            raise
        where = "".join(f" ({note})" for note in getattr(exc, "__notes__", ()))  # the prim, if any
        print(f"usdprobe: internal error{where}: {type(exc).__name__}: {exc} "
              "(set USDPROBE_DEBUG=1 for a traceback)", file=sys.stderr)
        return EXIT_INTERNAL
