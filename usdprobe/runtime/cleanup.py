"""The temporaries of the bake in progress, removed unless its output was committed.

The sinks register each temporary file and folder they make (`remove_unless_finished`); the
one that puts the output in place calls `mark_committed`. `discard` removes what is
registered: on an error, and from the signal handler (`usdprobe.runtime.signals`), which
leaves a committed bake alone. One process bakes one output at a time, so this is process
state, kept here and nowhere else.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)  # what the command handles

_pending: list[Path] = []
_committed = False


def remove_unless_finished(path: Path) -> None:
    """Remove ``path`` (a file or folder made for this bake) if the bake ends before its
    output is in place (`discard`, also on a signal)."""
    _pending.append(path)


def discard() -> None:
    """Remove the temporary files and the uncommitted folders of this process."""
    while _pending:
        path = _pending.pop()
        with contextlib.suppress(OSError):
            if path.suffix == ".textures":  # created for this bake: removed once empty
                path.rmdir()
            elif path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink()


def begin() -> None:
    """A new output is on its way: a signal from now on undoes it."""
    global _committed
    _committed = False


def mark_committed() -> None:
    """The output is in place: nothing registered so far is removed any more."""
    global _committed
    _committed = True
    _pending.clear()


def committed() -> bool:
    """Whether this process has put its output in place (a signal then no longer undoes it)."""
    return _committed


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Delay SIGINT, SIGTERM and SIGHUP (main thread only) while an output switches."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
