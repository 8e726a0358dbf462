"""Signals that arrive while usdprobe and USD load are held for the command, not lost.

USD's module loader reports and swallows an exception raised inside it, so a Ctrl-C during
``import pxr`` would vanish (and the bake run to the end). While the package imports, the
default SIGINT, SIGTERM and SIGHUP handlers are replaced by one that records the signal;
then a library import gets its handlers back (and the held signal delivered), while the
``usdprobe`` command keeps the record until its ``main`` installs its own handlers.
"""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path
from typing import Any

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_held: list[int] = []
_previous: dict[int, Any] = {}


def _record(signum: int, _frame) -> None:
    _held.append(signum)


def hold() -> None:
    """Record, rather than act on, the signals whose handlers are still the defaults."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in _SIGNALS:
        current = signal.getsignal(sig)
        if current in (signal.default_int_handler, signal.SIG_DFL):
            _previous[sig] = current
            signal.signal(sig, _record)


def is_command() -> bool:
    """Whether this process is the ``usdprobe`` command (script or ``python -m usdprobe``)."""
    argv = getattr(sys, "orig_argv", [])
    return Path(sys.argv[0]).stem == "usdprobe" or argv[1:3] == ["-m", "usdprobe"]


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
