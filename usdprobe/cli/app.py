"""The ``usdprobe`` command: one module per command (``bake``, ``validate``, ``inspect``,
``preview``, ``cubemaps``, ``view``, ``plugin-path``) over the shared parser of `parsing`; this
module builds the parser, runs the command and maps errors to exits.

Exit codes: 0 done; 2 a usage error or a file that cannot be opened or written (one
message on stderr, no traceback); 1 a worker that failed (one line: which and why) or an
internal error (a bug: set USDPROBE_DEBUG=1 for the traceback); 141 stdout's reader went
away (SIGPIPE's 128 + 13: ``| head``), quietly; 128 + N ended by signal N (SIGINT 130,
SIGTERM 143, SIGHUP 129: "usdprobe: interrupted", the temporaries removed, the old output as
it was; `usdprobe.runtime.signals`).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from .. import __version__
from ..errors import UsdProbeError, WorkerError
from ..runtime import signals
from . import bake, cubemaps, inspect, plugin_path, preview, validate, view
from .parsing import EXIT_BROKEN_PIPE, EXIT_INTERNAL, EXIT_USAGE, Parser, selection_parser

COMMANDS = (bake, validate, inspect, preview, cubemaps, view, plugin_path)  # --help lists them in this order


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="usdprobe",
        description="Reflection probes for USD: bake per-point probe weights the way "
                    "Unity URP selects and blends probes.")
    parser.add_argument("--version", action="version", version=f"usdprobe {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     parser_class=Parser)
    selection = selection_parser()
    for command in COMMANDS:
        command.add_parser(commands, selection)
    return parser


def _reader_gone() -> int:
    """Stdout's reader went away (``usdprobe inspect … | head``): stop quietly, as Unix tools
    do on SIGPIPE, with nothing left for Python to flush into the closed pipe at exit."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    return EXIT_BROKEN_PIPE


def main(argv: list[str] | None = None) -> int:
    """The ``usdprobe`` command: runs the command ``argv`` names (default: the process's
    arguments) and returns its exit status."""
    with signals.installed():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # here, so that a reader gone away is caught below, not at exit
        return code
    except BrokenPipeError:
        return _reader_gone()
    except WorkerError as exc:  # the bake failed, not the user's input: exit 1, one line
        print(f"usdprobe: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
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
