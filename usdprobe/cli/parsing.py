"""What the commands share: the parser class, argument types, the selection options and
the one place a command's arguments become `BakeOptions`."""

from __future__ import annotations

import argparse
import math
import signal

from ..core.rules import DEFAULT_RULE
from ..errors import UsageError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, 2
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # what a shell reports for a Unix tool killed by SIGPIPE


class Parser(argparse.ArgumentParser):
    """Usage errors as one line, like every other usage error (``--help`` shows the usage)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"usdprobe: error: {message} (see {self.prog} --help)\n")


def number(convert, valid, message: str):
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


frame_time = number(float, math.isfinite, "time {text} is not a finite number (e.g. 1 or 24.5)")
tile_size = number(float, lambda v: 0 < v < math.inf, "tile size {text} is not a number > 0 (stage units)")
count = number(int, lambda v: v >= 0, "{text} is not a whole number ≥ 0")
positive_int = number(int, lambda v: v >= 1, "{text} is not a whole number ≥ 1")
seconds = number(float, lambda v: 0 < v < math.inf, "{text} is not a number of seconds > 0")

SCALE_HELP = ("honor (default, USD: the probe's and its parents' scale apply to boxSize and "
              "boxOffset) or ignore (Unity: boxSize and boxOffset are world units); urp rules only")


def rules_help() -> str:
    from ..core.rules import RULES

    return "; ".join(f"{r.name}: {r.description}" for r in RULES.values())


def selection_parser() -> Parser:
    """The options that decide a selection, shared by bake, inspect and preview."""
    shared = Parser(add_help=False)
    group = shared.add_argument_group("selection (as the bake does it)")
    group.add_argument("--rule", default=DEFAULT_RULE, metavar="RULE",
                       help=f"engine rule (default {DEFAULT_RULE}). {rules_help()}")
    group.add_argument("--rotation", default=None, metavar="MODE",
                       help="ignore (default, Unity ≤ 6.2: world-aligned boxes) or honor "
                            "(oriented boxes, Unity 6.3's rotation option); urp rules only")
    group.add_argument("--scale", default=None, metavar="MODE", help=SCALE_HELP)
    group.add_argument("--time", type=frame_time, default=None, metavar="T",
                       help="time code to evaluate at (default: the earliest time)")
    group.add_argument("--max-probes", type=positive_int, default=None, metavar="N",
                       help="at most N probes per prim (urp binds at most 2 anyway)")
    return shared


def frame_modes(args: argparse.Namespace) -> tuple[str, str]:
    """``--rotation`` and ``--scale`` as given, else ``ignore`` and ``honor``. A rule that fixes
    both itself (the SPEC §9 engine rules) refuses either flag, which is why both parse with
    default None."""
    from ..core.rules import RULES, get_rule

    name = getattr(args, "rule", None)
    if name is not None and get_rule(name).honours_rotation:
        fixed = ", ".join(r.name for r in RULES.values() if r.honours_rotation)
        for flag in ("rotation", "scale"):
            if getattr(args, flag, None) is not None:
                raise UsageError(f"--{flag} does not apply to rule {name}: the engine rules "
                                 f"({fixed}) always honour the probe's rotation "
                                 f"(hdrp ignores its scale, the others apply it); drop --{flag}")
    return args.rotation or "ignore", args.scale or "honor"


def bake_options(args: argparse.Namespace, **fields):
    """The command's `BakeOptions`: the selection options given, plus ``fields``."""
    from ..bake.options import BakeOptions

    rotation, scale = frame_modes(args)
    return BakeOptions(rule=args.rule, rotation=rotation, scale=scale, time=args.time,
                       max_probes=args.max_probes, **fields)
