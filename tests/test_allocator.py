"""The usdprobe command tunes glibc's malloc for its temporaries (usdprobe.runtime.allocator);
a host that calls ``main`` keeps its own allocator settings, and so does a user who set
glibc's own variables."""

from __future__ import annotations

import platform
import signal
import sys

import pytest

from usdprobe.cli import app
from usdprobe.runtime import allocator
from usdprobe.runtime import early as _early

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



@pytest.fixture
def mallopt_calls(monkeypatch):
    """mallopt's (parameter, value) calls, recorded instead of made (the thresholds cannot be
    read back from glibc)."""
    calls: list[tuple[int, int]] = []
    monkeypatch.setattr(allocator, "_mallopt", lambda: lambda p, v: calls.append((p, v)) or 1)
    for name in allocator._USER_SETTINGS:
        monkeypatch.delenv(name, raising=False)
    return calls


SET = [(-3, 32 << 20), (-1, 128 << 20)]  # M_MMAP_THRESHOLD, M_TRIM_THRESHOLD


def test_a_dask_task_tunes_while_it_runs_and_gives_the_worker_its_own_back(monkeypatch,
                                                                            mallopt_calls):
    """A dask nanny sets MALLOC_TRIM_THRESHOLD_=65536 on its workers, under which a texture
    shard weighed 2.4× slower. The bake's thresholds hold while usdprobe tasks run (nested or
    in threads: until the last ends); then the worker's trim threshold and glibc's mmap one."""
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with allocator.tuned_for_task() as tuned:
        with allocator.tuned_for_task():
            assert mallopt_calls == SET
        assert mallopt_calls == SET
    assert tuned is True
    assert mallopt_calls == SET + [(-3, 128 << 10), (-1, 65536)]


def test_tasks_in_threads_share_one_tuning(mallopt_calls):
    import threading

    started, release = threading.Barrier(3), threading.Event()

    def task():
        with allocator.tuned_for_task():
            started.wait()
            release.wait()

    threads = [threading.Thread(target=task) for _ in range(2)]
    for t in threads:
        t.start()
    started.wait()
    assert mallopt_calls == SET
    release.set()
    for t in threads:
        t.join()
    assert mallopt_calls == SET + [(-3, 128 << 10), (-1, 128 << 10)]  # glibc's own trim: no env


@pytest.mark.parametrize("value", ["lots", "-5"])
def test_an_unreadable_worker_trim_threshold_gets_glibcs_back(monkeypatch, mallopt_calls, value):
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", value)
    with allocator.tuned_for_task():
        pass
    assert mallopt_calls[-1] == (-1, 128 << 10)


@pytest.mark.parametrize("name", ["MALLOC_MMAP_THRESHOLD_", "GLIBC_TUNABLES"])
def test_a_dask_task_leaves_the_users_own_settings_alone(monkeypatch, mallopt_calls, name):
    monkeypatch.setenv(name, "1048576")
    with allocator.tuned_for_task() as tuned:
        pass
    assert tuned is False and mallopt_calls == []


@glibc
def test_a_dask_task_tunes_the_real_allocator():
    """In a child (the thresholds stay as set): glibc accepts every value set and restored."""
    import subprocess

    code = ("from usdprobe.runtime import allocator\n"
            "calls = []\n"
            "real = allocator._mallopt\n"
            "allocator._mallopt = lambda: (lambda p, v: calls.append(real()(p, v)) or calls[-1])\n"
            "with allocator.tuned_for_task() as tuned:\n"
            "    pass\n"
            "print(tuned, calls)\n")
    import os

    env = {k: v for k, v in os.environ.items() if k not in allocator._USER_SETTINGS}
    env["MALLOC_TRIM_THRESHOLD_"] = "65536"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert out.split() == ["True", "[1,", "1,", "1,", "1]"]
