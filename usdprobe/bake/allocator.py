"""glibc's allocator tuned for a bake's temporaries, in usdprobe's own processes only (the
command and its --jobs workers).

Weighing, the area tie-break and texture mode make many short-lived numpy arrays of
100 KB – 30 MB. glibc serves blocks above its mmap threshold (128 KB, raised only as big
blocks are freed) with fresh mappings and trims the top of its heap eagerly, so such an
array is often faulted in page by page again. A fixed 32 MB mmap threshold and a 128 MB
trim threshold keep them in the heap (issue 15: −5 % CPU on probe grids, −8 % on ten
1 M-point meshes, −9 % in texture mode, ≤ 2 % on the rest; peak RSS +1–2 %).
"""

from __future__ import annotations

import ctypes
import os
import sys

MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 128 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
# The user's own tuning wins (glibc reads these when the process starts).
_USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")


def tune() -> bool:
    """Set the thresholds, unless this is not glibc or the user tuned malloc already;
    whether they were set."""
    if not sys.platform.startswith("linux") or any(v in os.environ for v in _USER_SETTINGS):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # no C library, or one without mallopt (musl)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
