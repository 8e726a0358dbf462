"""Imported first by the fork server of usdprobe's worker pools (`pools.process_pool`): the
server ends with the bake that started it, each worker it forks ends with the server and
leaves Ctrl-C (sent to the whole terminal group) to the bake, which stops its workers itself.
Workers keep the server's allocator settings."""

from __future__ import annotations

import os
import signal
import sys

from . import allocator
from .pools import die_with_parent


def _in_forkserver() -> bool:
    return any("multiprocessing.forkserver import main" in a for a in getattr(sys, "orig_argv", ()))


def _worker_started() -> None:
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


if _in_forkserver():
    die_with_parent(signal.SIGKILL)
    os.register_at_fork(after_in_child=_worker_started)
    allocator.tune()
