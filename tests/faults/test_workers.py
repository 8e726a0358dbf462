"""Workers that fail: a real ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1,
started and stopped by PID, killed (worker, nanny, scheduler) at random moments; the same
with ``--jobs 2`` helpers. Whatever happens, the bake either finishes with exactly the
one-process output, or fails with one line and exit 1 within its bounded wait — the old
output as it was, no temporary file, the input's layers untouched."""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from .scene import grids_scene

pytest.importorskip("distributed", reason="the dask executor tests need dask.distributed")

DASK = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
WORKER = [sys.executable, "-m", "distributed.cli.dask_worker"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"nothing listens on port {port}")


class Cluster:
    """A dask scheduler and its workers, each a process of its own (nanny + worker)."""

    def __init__(self, folder: Path, workers: int = 2, wrap: list[str] | None = None):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
        log = open(folder / "dask.log", "a")
        self.log = log
        self.scheduler = subprocess.Popen([*DASK, "--host", "127.0.0.1", "--port", str(self.port),
                                           "--dashboard-address", ":0"], stdout=log, stderr=log,
                                          env=env, start_new_session=True)
        _wait_port(self.port)
        self.nannies = [subprocess.Popen([*(wrap or []), *WORKER, self.address, "--nthreads", "1",
                                          "--nworkers", "1", "--dashboard-address", ":0",
                                          "--local-directory", str(folder / f"w{i}")],
                                         stdout=log, stderr=log, env=env, start_new_session=True)
                        for i in range(workers)]
        self._wait_workers(workers)

    def _wait_workers(self, count: int, timeout: float = 90.0) -> None:
        from distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(count, timeout=timeout)

    def worker_pids(self) -> list[int]:
        """The worker processes (children of the nannies)."""
        found = []
        for nanny in self.nannies:
            children = subprocess.run(["pgrep", "-P", str(nanny.pid)], capture_output=True,
                                      text=True).stdout.split()
            found += [int(c) for c in children]
        return found

    def stop(self) -> None:
        for process in [*self.nannies, self.scheduler]:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            process.wait(10)
        self.log.close()


@pytest.fixture
def scene(tmp_path):
    (tmp_path / "input").mkdir()
    return grids_scene(tmp_path / "input" / "grids.usda", meshes=160, side=60)


@pytest.fixture
def reference(scene, tmp_path):
    out = tmp_path / "reference.usda"
    done = subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o", str(out),
                           "--quiet", "--no-fingerprints"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out.read_text()


@pytest.fixture
def old_output(tmp_path):
    """An output that exists before the bake under test: a failed bake must keep it."""
    out = tmp_path / "out.usda"
    out.write_text("#usda 1.0\n# the previous output\n")
    return out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.iterdir())
            if p.is_file() and p.suffix in (".usda", ".usdc")}


def _bake(scene: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o", str(out),
                             "--quiet", "--no-fingerprints", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _outcome(proc: subprocess.Popen, out: Path, reference: str, old: str, scene: Path,
             inputs: dict[str, bytes], wait: float = 120) -> tuple[int, str]:
    """The bake finished with the one-process output, or failed in one line with the old
    output kept; either way nothing is left half-written and the input is untouched."""
    _, err = proc.communicate(timeout=wait)
    if proc.returncode == 2:  # the scheduler went before the bake reached it
        assert "cannot reach the dask scheduler" in err and len(err.strip().splitlines()) == 1, err
        assert out.read_text() == old and _snapshot(scene.parent) == inputs
        return 2, err
    assert proc.returncode in (0, 1), err
    if proc.returncode == 0:
        assert out.read_text() == reference
    else:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("usdprobe: error: "), err
        assert "internal error" not in err and "Traceback" not in err, err
        assert out.read_text() == old
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".usdprobe-")]
    assert _snapshot(scene.parent) == inputs
    return proc.returncode, err


@pytest.mark.parametrize("victim", ["worker", "nanny"])
def test_a_dask_worker_killed_at_a_random_moment(tmp_path, scene, reference, old_output, victim):
    cluster = Cluster(tmp_path)
    try:
        inputs, old = _snapshot(scene.parent), old_output.read_text()
        proc = _bake(scene, old_output, "--executor", "dask", "--scheduler", cluster.address,
                     "--timeout", "60")
        time.sleep(random.uniform(0.5, 2.0))
        pid = random.choice(cluster.worker_pids()) if victim == "worker" else \
            random.choice(cluster.nannies).pid
        if victim == "nanny":
            os.killpg(pid, signal.SIGKILL)  # the nanny and its worker together
        else:
            os.kill(pid, signal.SIGKILL)
        _outcome(proc, old_output, reference, old, scene, inputs)
    finally:
        cluster.stop()


def test_the_scheduler_killed_mid_bake_fails_in_one_line(tmp_path, scene, reference, old_output):
    cluster = Cluster(tmp_path)
    try:
        inputs, old = _snapshot(scene.parent), old_output.read_text()
        proc = _bake(scene, old_output, "--executor", "dask", "--scheduler", cluster.address,
                     "--timeout", "8")
        time.sleep(random.uniform(0.5, 1.5))
        os.killpg(cluster.scheduler.pid, signal.SIGKILL)
        started = time.time()
        code, _ = _outcome(proc, old_output, reference, old, scene, inputs, wait=90)
        assert time.time() - started < 30  # a bounded wait, whichever way it went
    finally:
        cluster.stop()


def test_every_worker_gone_fails_after_the_bounded_wait(tmp_path, scene, reference, old_output):
    cluster = Cluster(tmp_path)
    try:
        inputs, old = _snapshot(scene.parent), old_output.read_text()
        for nanny in cluster.nannies:
            os.killpg(nanny.pid, signal.SIGKILL)
        started = time.time()
        proc = _bake(scene, old_output, "--executor", "dask", "--scheduler", cluster.address,
                     "--timeout", "5")
        code, err = _outcome(proc, old_output, reference, old, scene, inputs, wait=60)
        assert code == 1 and "answered within 5 s" in err, err
        assert time.time() - started < 40
    finally:
        cluster.stop()


def test_a_scheduler_that_never_answers_fails_after_the_bounded_wait(tmp_path, scene, reference,
                                                                     old_output):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted = []
    threading.Thread(target=lambda: accepted.append(server.accept()), daemon=True).start()
    try:
        inputs, old = _snapshot(scene.parent), old_output.read_text()
        started = time.time()
        proc = _bake(scene, old_output, "--executor", "dask", "--scheduler",
                     f"tcp://127.0.0.1:{server.getsockname()[1]}", "--timeout", "4")
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1 and "did not answer within 4 s" in err, err
        assert len(err.strip().splitlines()) == 1 and time.time() - started < 30
        assert old_output.read_text() == old and _snapshot(scene.parent) == inputs
    finally:
        server.close()


@pytest.mark.skipif(os.geteuid() != 0 or not Path("/usr/bin/unshare").exists(),
                    reason="hiding the input from a worker needs a mount namespace (root, unshare)")
def test_a_worker_that_cannot_see_the_input_fails_the_bake(tmp_path, scene, reference, old_output):
    """A worker in a mount namespace where the input's folder is an empty tmpfs: it cannot
    open the input, and the bake says so instead of leaving its prims unbound."""
    hide = ["unshare", "--mount", "--propagation", "private", "sh", "-c",
            f'mount -t tmpfs none "{scene.parent}" && exec "$0" "$@"']
    cluster = Cluster(tmp_path, workers=1, wrap=hide)
    try:
        inputs, old = _snapshot(scene.parent), old_output.read_text()
        proc = _bake(scene, old_output, "--executor", "dask", "--scheduler", cluster.address,
                     "--timeout", "60")
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 1 and "cannot open" in err, err
        assert len(err.strip().splitlines()) == 1
        assert old_output.read_text() == old and _snapshot(scene.parent) == inputs
    finally:
        cluster.stop()


def _helpers(bake: subprocess.Popen) -> list[int]:
    """The bake's helper processes: the children of its fork server."""
    pids = subprocess.run(["pgrep", "-g", str(bake.pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in pids if int(p) != bake.pid and
            "forkserver" not in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
            if Path(f"/proc/{p}").exists()]


def test_a_jobs_helper_killed_once_is_retried(tmp_path, scene, reference, old_output):
    inputs, old = _snapshot(scene.parent), old_output.read_text()
    proc = _bake(scene, old_output, "--jobs", "2")
    deadline = time.time() + 30
    while not _helpers(proc) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(random.uniform(0.2, 0.8))
    for pid in _helpers(proc)[:1]:
        os.kill(pid, signal.SIGKILL)
    code, err = _outcome(proc, old_output, reference, old, scene, inputs)
    assert code == 0 or "killed by SIGKILL" in err, err  # retried once on a fresh pool


def test_a_jobs_helper_killed_again_and_again_fails_saying_so(tmp_path, scene, reference, old_output):
    inputs, old = _snapshot(scene.parent), old_output.read_text()
    proc = _bake(scene, old_output, "--jobs", "2")
    stop = time.time() + 60

    def keep_killing() -> None:
        while proc.poll() is None and time.time() < stop:
            for pid in _helpers(proc):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.05)

    killer = threading.Thread(target=keep_killing, daemon=True)
    killer.start()
    code, err = _outcome(proc, old_output, reference, old, scene, inputs)
    killer.join()
    # (The parent may weigh everything itself before a helper is ever up: exit 0 is fine.)
    assert code == 0 or "killed by SIGKILL" in err, err
