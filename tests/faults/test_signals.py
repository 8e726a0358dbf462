"""Signals at random moments of a bake: exit 128 + N, one line, the old output as it was,
no temporary file, no texture folder of the interrupted bake, no process left behind."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .scene import grids_scene

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("signals")
    return grids_scene(folder / "grids.usda", meshes=24, side=40)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _live_children(pgid: int) -> list[str]:
    """Processes of the bake's process group still running (zombies are dead)."""
    ps = subprocess.run(["ps", "-o", "pid=,stat=,args=", "-g", str(pgid)], capture_output=True,
                        text=True).stdout
    return [line for line in ps.splitlines() if line.split()[1][0] != "Z"]


def _gone(pgid: int, timeout: float = 5.0) -> bool:
    """Whether the bake's processes are all gone within ``timeout`` (a loaded machine may
    take a moment to deliver the parent-death signals)."""
    deadline = time.time() + timeout
    while _live_children(pgid):
        if time.time() > deadline:
            return False
        time.sleep(0.05)
    return True


def _default_sigint() -> None:
    """A child of a shell's background job inherits SIGINT ignored (and usdprobe keeps it so,
    as it should): give the bakes under test the default a terminal gives them."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _bake(scene: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o", str(out),
                             "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=_default_sigint)


def _before_usdprobe(code: int, sig: int, err: str, delay: float) -> bool:
    """Whether the signal came in Python's own start-up, before usdprobe was imported (a
    loaded machine can stretch those few milliseconds): Python's defaults apply there, and
    nothing has been touched (the caller checks the folder)."""
    default = code == -sig or (sig == signal.SIGINT and "KeyboardInterrupt" in err)
    return default and delay < 0.3


CASES = [("vertex", ()), ("texture", ("--mode", "texture", "--texture-size", "32")),
         ("vertex-jobs", ("--jobs", "2")),
         ("texture-jobs", ("--mode", "texture", "--texture-size", "32", "--jobs", "2"))]


@pytest.mark.parametrize("name,extra", CASES, ids=[c[0] for c in CASES])
def test_signals_at_random_moments(scene, tmp_path, name, extra):
    folder = tmp_path / "out"
    folder.mkdir()
    out = folder / "grids.probes.usda"
    first = _bake(scene, out, *extra)
    assert first.wait(60) == 0, first.stderr.read()
    took = time.perf_counter()
    again = _bake(scene, folder / "timing.usda", *extra)
    again.wait(60)
    took = time.perf_counter() - took
    for leftover in folder.glob("timing*"):
        subprocess.run(["rm", "-rf", str(leftover)], check=True)
    before = _snapshot(folder)
    rng = random.Random(f"{name}-13")
    for _ in range(5):
        sig = rng.choice(SIGNALS)
        delay = rng.uniform(0.05, took * 1.1)
        bake = _bake(scene, out, *extra)
        time.sleep(delay)
        bake.send_signal(sig)
        _, err = bake.communicate(timeout=30)
        assert _gone(bake.pid), f"{sig!r} at {delay:.2f}s left {_live_children(bake.pid)}"
        after = _snapshot(folder)
        if bake.returncode == 0:  # the signal came once the output was in place
            assert "grids.probes.usda" in after
            before = after
            continue
        assert after == before, f"{sig!r} at {delay:.2f}s changed the output folder"
        if _before_usdprobe(bake.returncode, sig, err, delay):
            continue
        assert bake.returncode == 128 + sig, (sig, delay, bake.returncode, err)
        assert err == "usdprobe: interrupted\n", (sig, delay, err)
        assert not [p for p in folder.rglob(".*")], "temporary files left"


def test_a_killed_parent_takes_its_workers_along(scene, tmp_path):
    bake = _bake(scene, tmp_path / "o.usda", "--jobs", "2")
    time.sleep(1.2)
    bake.send_signal(signal.SIGKILL)
    bake.communicate(timeout=10)  # the pipes close: nobody holds them open any more
    assert _gone(bake.pid), _live_children(bake.pid)


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_full_disk_leaves_the_old_output(scene, tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = disk / "o.usda"
        out.write_text("#usda 1.0\n")
        r = subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o", str(out)],
                           capture_output=True, text=True)  # the layer alone needs > 1 MB
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and "::" not in r.stderr, r.stderr
        assert "No space left on device" in r.stderr and ".cpp" not in r.stderr, r.stderr
        assert len(r.stderr) < len(str(out)) + 150, r.stderr
        assert out.read_text() == "#usda 1.0\n"
        assert sorted(p.name for p in disk.iterdir()) == ["o.usda"]
    finally:
        subprocess.run(["umount", str(disk)])




def test_a_read_only_output_folder(scene, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "o.usda").write_text("#usda 1.0\n")
    if os.geteuid() == 0:  # root ignores permission bits: make the folder's file system read-only
        if subprocess.run(["mount", "--bind", "-o", "ro", str(folder), str(folder)],
                          capture_output=True).returncode:
            pytest.skip("cannot bind-mount read-only here")
    else:
        folder.chmod(0o555)
    try:
        r = subprocess.run([sys.executable, "-m", "usdprobe", "bake", str(scene), "-o",
                            str(folder / "o.usda")], capture_output=True, text=True)
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and "::" not in r.stderr, r.stderr
        assert len(r.stderr) < 2 * len(str(folder)) + 150 and ".cpp" not in r.stderr, r.stderr
        assert sorted(p.name for p in folder.iterdir()) == ["o.usda"]
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(folder)])
        else:
            folder.chmod(0o755)


def test_two_concurrent_bakes_to_one_output(scene, tmp_path):
    out = tmp_path / "o.usda"
    texture = ("--mode", "texture", "--texture-size", "16")
    bakes = [_bake(scene, out, *texture), _bake(scene, out, *texture, "--jobs", "2")]
    for bake in bakes:
        assert bake.wait(60) == 0, bake.stderr.read()
    from pxr import Sdf, Usd

    layer = Sdf.Layer.OpenAsAnonymous(str(out))
    assert layer
    stage = Usd.Stage.Open(str(out))
    asset = stage.GetPrimAtPath("/World/G0").GetAttribute(
        "primvars:reflectionProbe:weightsTexture").Get()
    assert Path(asset.resolvedPath).is_file()
    assert len(list((tmp_path / "o.textures").iterdir())) == 1  # one folder: the layer's
    assert not [p for p in tmp_path.rglob(".*")]


def test_an_early_ctrl_c_is_not_lost(tmp_path):
    """While Python and USD load (where USD's module loader used to swallow it)."""
    big = grids_scene(tmp_path / "big.usda", meshes=160, side=60)  # bakes for well over 0.45 s
    out = tmp_path / "out" / "o.usda"
    out.parent.mkdir()
    for delay in (0.12, 0.18, 0.24, 0.3, 0.36, 0.45):  # the windows where it was lost
        bake = _bake(big, out)
        time.sleep(delay)
        bake.send_signal(signal.SIGINT)
        _, err = bake.communicate(timeout=30)
        assert not list(out.parent.iterdir())
        if _before_usdprobe(bake.returncode, signal.SIGINT, err, delay):
            continue
        assert (bake.returncode, err) == (130, "usdprobe: interrupted\n"), delay


def test_a_library_import_keeps_the_default_handlers():
    code = ("import signal, usdprobe; "
            "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler, "
            "signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       preexec_fn=_default_sigint)
    assert r.stdout.split() == ["True", "True"], r.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_tiled_bake_stopped_midway_leaves_no_tiles_and_no_workers(scene, tmp_path, sig):
    """--tile runs its jobs through the bake's executors: a signal once the tile folder
    exists (the pool is starting or weighing) ends it cleanly, like any bake."""
    out = tmp_path / "tiled.usda"
    tiles = tmp_path / "tiled.tiles"
    proc = _bake(scene, out, "--tile", "2", "--jobs", "2")
    deadline = time.time() + 30
    while not tiles.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.skip("the tiled bake finished before the signal could be sent")
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # the signal came after the output was in place: it is ignored
        assert out.exists() and not tiles.exists()
        return
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines() == ["usdprobe: interrupted"]
    assert not out.exists() and not tiles.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    assert _gone(proc.pid), _live_children(proc.pid)


def test_the_interrupted_command_stops_its_resource_tracker():
    # The tracker shares the bake's stderr: once the command ends on a signal it must not
    # print "leaked semaphore" warnings after usdprobe's one line.
    code = ("import os\n"
            "from multiprocessing import resource_tracker\n"
            "from usdprobe.runtime.pools import stop_resource_tracker\n"
            "resource_tracker.ensure_running()\n"
            "pid = resource_tracker._resource_tracker._pid\n"
            "stop_resource_tracker()\n"
            "_, status = os.waitpid(pid, 0)\n"
            "print(os.WIFSIGNALED(status) and os.WTERMSIG(status))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(int(signal.SIGKILL))
