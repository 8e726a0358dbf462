"""How the ``usdprobe`` command ends on SIGINT, SIGTERM and SIGHUP: workers stopped,
temporaries removed, one line, exit 128 + N — and a finished bake is never undone.

`installed` wraps a command: it handles the signals while the command runs (a signal that
came while usdprobe was imported, held by `usdprobe.runtime.early`, is acted on at once),
tunes the allocator when the process is usdprobe's own, and afterwards puts the handlers
back (a host that called ``main``) or ignores the signals (the command is done: Python
resets its handlers while it shuts down, and a late signal must not turn a finished bake
into a killed one).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

from . import allocator, cleanup, early, pools


def _silent(_args) -> None:
    pass


def interrupted(signum: int, _frame=None) -> None:
    """End the process for a signal: workers stopped, temporaries removed, one line, 128 + N.

    The command ends the process itself rather than raise, because USD's module loader
    swallows an exception raised inside it (a Ctrl-C there would be lost); ``main`` called
    from another program raises KeyboardInterrupt instead, once cleaned up. Once the output
    is in place (`cleanup.committed`) the bake is done, and the signal is ignored.
    """
    if cleanup.committed():
        return
    for sig in cleanup.SIGNALS:  # a second signal must not interrupt the clean-up
        signal.signal(sig, signal.SIG_IGN)
    # Killing the workers breaks the pool under its manager thread, which would print
    # that as a traceback before our one line: what dies with the bake stays silent.
    threading.excepthook = _silent
    sys.unraisablehook = _silent
    pools.stop_all()
    if early.is_command():  # a host's tracker is the host's
        pools.stop_resource_tracker()
    cleanup.discard()
    try:
        os.write(2, b"\nusdprobe: interrupted\n" if getattr(sys.stderr, "isatty", lambda: False)()
                 else b"usdprobe: interrupted\n")
    finally:
        if early.is_command():
            os._exit(128 + signum)
    raise KeyboardInterrupt  # main() called by a host program: the host decides


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """Run the block as the command runs: signals handled as `interrupted` says (on the main
    thread only), the allocator tuned when the process is usdprobe's own."""
    on_main = threading.current_thread() is threading.main_thread()
    previous = {}
    if on_main:
        for sig in cleanup.SIGNALS:  # ignored ones (nohup, a background job) stay ignored
            handler = signal.getsignal(sig)
            if sig == signal.SIGTERM or handler is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, interrupted)
        for signum in early.take():
            interrupted(signum)
    if early.is_command():  # the process is ours: not a host that called main()
        allocator.tune()
    try:
        yield
    finally:
        done = signal.SIG_IGN if early.is_command() else None
        for sig, handler in previous.items():
            signal.signal(sig, done or (handler if handler is not None else signal.SIG_DFL))
