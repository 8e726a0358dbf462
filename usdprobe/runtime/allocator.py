"""glibc's allocator tuned for a bake's temporaries, in usdprobe's own processes only (the
command and its --jobs workers).

Weighing, the area tie-break and texture mode make many short-lived numpy arrays of
100 KB – 30 MB. glibc serves blocks above its mmap threshold (128 KB, raised only as big
blocks are freed) with fresh mappings and trims the top of its heap eagerly, so such an
array is often faulted in page by page again. A fixed 32 MB mmap threshold and a 128 MB
trim threshold keep them in the heap (issue 15: −5 % CPU on probe grids, −8 % on ten
1 M-point meshes, −9 % in texture mode, ≤ 2 % on the rest; peak RSS +1–2 %).

A dask worker is a long-lived process that is not usdprobe's: `tuned_for_task` sets the
same thresholds only while a usdprobe task runs there, and puts the worker's back after.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator

MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 128 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
# The user's own tuning wins (glibc reads these when the process starts).
_USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")


# glibc's defaults, which a dask worker's allocator gets back after a task. A worker started
# with MALLOC_TRIM_THRESHOLD_ (dask's default) has a fixed 128 KiB mmap threshold already:
# setting the trim threshold turns glibc's dynamic thresholds off, as setting either does.
_GLIBC_MMAP_THRESHOLD = _GLIBC_TRIM_THRESHOLD = 128 << 10


def tune() -> bool:
    """Set the thresholds, unless this is not glibc or the user tuned malloc already;
    whether they were set."""
    if any(v in os.environ for v in _USER_SETTINGS):
        return False
    return _set(MMAP_THRESHOLD, TRIM_THRESHOLD)


def _mallopt():
    """glibc's mallopt, or None (not Linux, no C library, or one without it: musl)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return None
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt


def _set(mmap_threshold: int, trim_threshold: int) -> bool:
    mallopt = _mallopt()
    return mallopt is not None and bool(mallopt(_M_MMAP_THRESHOLD, mmap_threshold)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, trim_threshold))


# The usdprobe tasks running now in this (dask worker) process: the first sets the
# thresholds, the last puts the worker's back.
_tasks = 0
_tasks_lock = threading.Lock()
# A dask nanny sets this on every worker it starts (its `pre-spawn-environ` default, 64 KiB,
# to hand freed memory back): with it a texture shard weighed 2.4× slower (3.5 against
# 1.45 s CPU for four 1024² meshes), each big temporary faulted in afresh.
_WORKER_TRIM = "MALLOC_TRIM_THRESHOLD_"


@contextlib.contextmanager
def tuned_for_task() -> Iterator[bool]:
    """The bake's thresholds while the block runs, in a process that is not usdprobe's (a
    dask worker); then the worker's own trim threshold (its MALLOC_TRIM_THRESHOLD_, else
    glibc's), glibc's mmap threshold and a trim of the freed memory. Yields whether it
    tuned: not when the user set MALLOC_MMAP_THRESHOLD_ or GLIBC_TUNABLES, or without glibc."""
    global _tasks
    if any(v in os.environ for v in _USER_SETTINGS if v != _WORKER_TRIM) or _mallopt() is None:
        yield False
        return
    with _tasks_lock:
        _tasks += 1
        if _tasks == 1:
            _set(MMAP_THRESHOLD, TRIM_THRESHOLD)
    try:
        yield True
    finally:
        with _tasks_lock:
            _tasks -= 1
            if _tasks == 0:
                _set(_GLIBC_MMAP_THRESHOLD, _worker_trim_threshold())
                with contextlib.suppress(OSError, AttributeError):
                    ctypes.CDLL(None).malloc_trim(0)


def _worker_trim_threshold() -> int:
    try:
        value = int(os.environ.get(_WORKER_TRIM, _GLIBC_TRIM_THRESHOLD))
    except ValueError:  # glibc ignores a value it cannot read
        return _GLIBC_TRIM_THRESHOLD
    return value if value >= 0 else _GLIBC_TRIM_THRESHOLD
