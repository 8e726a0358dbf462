"""Signals that arrive while usdprobe and USD load are held for the command, not lost.

USD's module loader reports and swallows an exception raised inside it, so a Ctrl-C during
``import pxr`` would vanish (and the bake run to the end). While the package imports, the
default SIGINT, SIGTERM and SIGHUP handlers are replaced by one that records the signal;
then a library import gets its handlers back (and the held signal delivered), while the
``usdprobe`` command keeps the record until its ``main`` installs its own handlers.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any  # (only light modules: this runs before anything else is imported)

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_held: list[int] = []
_previous: dict[int, Any] = {}


def _record(signum: int, _frame) -> None:
    _held.append(signum)


def hold() -> None:
    """Record, rather than act on, the signals whose handlers are still the defaults."""
    for sig in _SIGNALS:
        current = signal.getsignal(sig)
        if current in (signal.default_int_handler, signal.SIG_DFL):
            try:
                signal.signal(sig, _record)
            except ValueError:  # not the main thread: signals are not ours to handle
                return
            _previous[sig] = current


def is_command() -> bool:
    """Whether this process is the ``usdprobe`` command (script or ``python -m usdprobe``)."""
    argv = getattr(sys, "orig_argv", [])
    name = os.path.splitext(os.path.basename(sys.argv[0]))[0] if sys.argv else ""
    return name == "usdprobe" or argv[1:3] == ["-m", "usdprobe"]


def release() -> None:
    """The package is imported: hand the signals back (library) or keep them (command)."""
    if not _previous or is_command():
        return
    for sig, handler in _previous.items():
        if signal.getsignal(sig) is _record:
            signal.signal(sig, handler)
    _previous.clear()
    for signum in take():
        signal.raise_signal(signum)


def take() -> list[int]:
    """The signals held so far (each once), forgetting them."""
    held = list(dict.fromkeys(_held))
    _held.clear()
    return held
