"""The usdprobe command tunes glibc's malloc for its temporaries (usdprobe.bake.allocator);
a host that calls ``main`` keeps its own allocator settings, and so does a user who set
glibc's own variables."""

from __future__ import annotations

import platform
import signal
import sys

import pytest

from usdprobe import _early
from usdprobe.bake import allocator
from usdprobe.cli import app

glibc = pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                           reason="mallopt is glibc's")


@glibc
def test_tune_sets_the_thresholds(monkeypatch):
    for name in allocator._USER_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    assert allocator.tune() is True


@pytest.mark.parametrize("name", ["MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_",
                                  "GLIBC_TUNABLES"])
def test_the_users_own_malloc_settings_win(monkeypatch, name):
    monkeypatch.setenv(name, "1048576")
    assert allocator.tune() is False


@pytest.mark.parametrize("command", [True, False])
def test_only_the_command_tunes(monkeypatch, capsys, command):
    calls = []
    monkeypatch.setattr(allocator, "tune", lambda: calls.append(1) or True)
    monkeypatch.setattr(_early, "is_command", lambda: command)
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        with pytest.raises(SystemExit):
            app.main(["--version"])
    finally:  # a command ignores signals once done: pytest's process is not one
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    assert calls == ([1] if command else [])


# Run in a child: what the allocator does with a 4 MB array (mapped on its own, or from the
# heap) and with 8 MB of 100 KB ones freed (the heap trimmed back, or kept).
_PROBE = r"""
import ctypes, json, sys
import numpy as np
from usdprobe.bake import allocator

class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                               "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = MallInfo2

def state():
    before = libc.mallinfo2().hblkhd
    big = np.ones(4 << 20, np.uint8)
    mapped = libc.mallinfo2().hblkhd - before >= 4 << 20
    del big
    small = [np.ones(100_000, np.uint8) for _ in range(80)]
    peak = libc.mallinfo2().arena
    del small
    trimmed = peak - libc.mallinfo2().arena >= 4 << 20
    return [mapped, trimmed]

seen = {}
with allocator.tuned_for_task() as tuned:
    with allocator.tuned_for_task():
        pass
    seen["nested, inner ended"] = state()
    seen["tuned"] = tuned
seen["after"] = state()
print(json.dumps(seen))
"""


def _allocator_in_child(env: dict) -> dict:
    import json
    import os
    import subprocess

    child_env = {k: v for k, v in os.environ.items() if k not in allocator._USER_SETTINGS}
    out = subprocess.run([sys.executable, "-c", _PROBE], env={**child_env, **env},
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)


@glibc
def test_a_dask_task_tunes_while_it_runs_and_gives_the_worker_its_own_back():
    """A dask nanny sets MALLOC_TRIM_THRESHOLD_=65536 on its workers, under which a texture
    shard weighed 2.4× slower. While usdprobe tasks run (nested: until the last ends) a big
    temporary comes from the heap and freed memory stays; after, the worker's threshold is
    back: big arrays are mapped and freed memory is trimmed."""
    import ctypes

    if not hasattr(ctypes.CDLL(None), "mallinfo2"):
        pytest.skip("mallinfo2 needs glibc 2.33")
    seen = _allocator_in_child({"MALLOC_TRIM_THRESHOLD_": "65536"})
    assert seen == {"tuned": True, "nested, inner ended": [False, False], "after": [True, True]}


@glibc
def test_a_dask_task_leaves_the_users_tunables_alone():
    seen = _allocator_in_child({"GLIBC_TUNABLES": "glibc.malloc.trim_threshold=65536"})
    assert seen["tuned"] is False and seen["nested, inner ended"] == [True, True]
