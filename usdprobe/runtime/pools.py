"""usdprobe's local worker processes: a forkserver whose workers die with the bake, and the
means to stop them all at any moment (a signal handler does).

Workers fork from a fresh server that imported usdprobe once: fast to start, and no process
holding USD's threads or stages is ever forked. Server and workers ask Linux to end them when
their parent ends (`die_with_parent`), so a killed bake leaves no process behind.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor

_running: list[ProcessPoolExecutor] = []  # the pools open now (`stop_all`)


def die_with_parent(signum: int = signal.SIGKILL) -> None:
    """Ask Linux to send ``signum`` to this process when its parent ends, however it ends
    (``prctl(PR_SET_PDEATHSIG)``); elsewhere a no-op."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signum, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    if os.getppid() == 1:  # the parent ended before the request took effect
        os.kill(os.getpid(), signum)


@contextlib.contextmanager
def process_pool(workers: int, preload: Sequence[str] = ()) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` processes forked from a server that first imports
    `usdprobe.runtime.worker` (each worker dies with the server, the server with us), then
    ``preload``; `stop_all` may kill it at any moment until the block ends."""
    import multiprocessing
    from multiprocessing import forkserver

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["usdprobe.runtime.worker", *preload])
    # Started here, in the caller's thread (without waiting for its imports): Linux ties the
    # server's `die_with_parent` to the thread that forks it, and a pool's first processes
    # may be started from another thread (`usdprobe.bake.executors.head_start`), whose end
    # would kill the server and every worker.
    forkserver.ensure_running()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    _running.append(pool)
    try:
        with pool:
            yield pool
    finally:
        _running.remove(pool)


def stop_all() -> None:
    """Kill this process's workers and fork server, and unlink the pools' semaphores (a
    signal handler ends the bake). Safe at any moment, a pool half made or half shut down
    included."""
    mp = _MultiprocessingInternals()
    if mp.forkserver_pid:  # first, so that no worker is half started (its children die with it)
        with contextlib.suppress(OSError):
            os.kill(mp.forkserver_pid, signal.SIGKILL)
    processes = [p for pool in list(_running) for p in mp.pool_processes(pool)]
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(1)
    mp.run_finalizers()


def deaths(pool: ProcessPoolExecutor) -> str:
    """Which of a broken pool's processes ended, and how ("process 123 killed by SIGKILL")."""
    ended = []
    for process in _MultiprocessingInternals.pool_processes(pool):
        code = process.exitcode
        if code is None or code == 0:
            continue
        how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        if code == -signal.SIGKILL:
            how += ", as the out-of-memory killer does"
        ended.append(f"process {process.pid} {how}")
    return "; ".join(ended) or "a helper process ended unexpectedly"


def stop_resource_tracker() -> None:
    """Kill multiprocessing's resource tracker (the usdprobe command's, as it ends on a
    signal; a host's tracker is the host's). It shares our stderr and outlives us by a
    moment: a semaphore made in the instant the signal came (registered, its finalizer not
    yet run) would have it print a "leaked semaphore" warning after our one line. Every
    other one `stop_all` has unlinked."""
    pid = _MultiprocessingInternals().tracker_pid
    if pid:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


class _MultiprocessingInternals:
    """The parts of CPython's multiprocessing that have no public API and that stopping a
    bake on a signal needs, read in this one place (none is imported here: a module not
    yet loaded holds nothing to stop):

    * the fork server's pid (``forkserver._forkserver._forkserver_pid``), killed first so that
      no worker is half started;
    * a ``ProcessPoolExecutor``'s processes (``_processes``): Python 3.11's pool can only be
      shut down politely, which waits for the running tasks;
    * ``util._run_finalizers(0)``, which unlinks the pools' named semaphores (else the
      resource tracker reports them as leaked);
    * the resource tracker's pid (``resource_tracker._resource_tracker._pid``).
    """

    def __init__(self) -> None:
        modules = sys.modules
        server = getattr(modules.get("multiprocessing.forkserver"), "_forkserver", None)
        self.forkserver_pid = getattr(server, "_forkserver_pid", None)
        tracker = getattr(modules.get("multiprocessing.resource_tracker"), "_resource_tracker", None)
        self.tracker_pid = getattr(tracker, "_pid", None)
        self._util = modules.get("multiprocessing.util")

    @staticmethod
    def pool_processes(pool: ProcessPoolExecutor) -> list:
        return list((getattr(pool, "_processes", None) or {}).values())

    def run_finalizers(self) -> None:
        if self._util is not None:
            self._util._run_finalizers(0)
