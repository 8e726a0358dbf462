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
