"""Parallel and distributed bakes: items weighed in other processes, written here.

The parent reads the stage once to list the bake items, splits them into shards of
neighbouring prims (traversal order keeps subtrees together), and hands each shard, with a
`StageSource` that lets a worker open the same composed stage, to an executor. A worker
builds its own bake on its own stage and returns its `ItemResult`s packed (`PackedResults`:
two float32 arrays and plain tuples); the parent writes them into its edit target exactly
as a one-process bake would, so results are identical to ``jobs=1``.

Executors live in `EXECUTORS`: ``process`` (a local pool, spawned so that no USD thread
state is forked) and ``dask`` (a dask.distributed scheduler: workers must see the same
files at the same paths, and have usdprobe installed).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import time
import uuid
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd

from ..errors import UnreadablePrimError, UsageError
from ..sink.binding import BindingValues
from ..source.instances import prototype_problems
from ..source.kinds import ItemKind
from ..source.walk import items_at
from .fingerprints import ItemPrint
from .options import BakeOptions
from .report import BakeReport, Note
from .run import ItemResult, Progress, _Bake


@dataclass(frozen=True, slots=True)
class StageSource:
    """Enough to open the same composed stage in another process.

    A file-backed root layer is opened by its path; an anonymous one (the CLI's output layer,
    which holds only metadata and absolute sublayer paths until it is saved) travels as
    text. The session layer travels as text.
    """

    root: str | None
    root_text: str | None
    session_text: str
    # One per bake: a long-lived (dask) worker must not reuse a stage opened for another bake.
    bake_id: str = field(default_factory=lambda: uuid.uuid4().hex)

    @classmethod
    def of(cls, stage: Usd.Stage) -> StageSource:
        root = stage.GetRootLayer()
        if root.anonymous:
            source = cls(None, root.ExportToString(), stage.GetSessionLayer().ExportToString())
        elif root.dirty:
            raise UsageError(f"{root.identifier} has unsaved changes, which other processes "
                             "would not see: save it first or bake with jobs=1")
        else:
            source = cls(root.identifier, None, stage.GetSessionLayer().ExportToString())
        return source

    def open(self) -> Usd.Stage:
        import usdprobe  # noqa: F401  registers the schemas in a fresh worker

        if self.root is not None:
            root = Sdf.Layer.FindOrOpen(self.root)
        else:
            root = Sdf.Layer.CreateAnonymous(".usda")
            root.ImportFromString(self.root_text)
        session = Sdf.Layer.CreateAnonymous(".usda")
        session.ImportFromString(self.session_text)
        return Usd.Stage.Open(root, session, Usd.Stage.LoadAll)


# Per worker process: the stage and bake state it opened last. A worker weighs several shards
# of one bake; opening the stage and reading every probe once per worker, not once per shard,
# is what lets parallel bakes over thousands of probes pay.
_OPENED: dict = {}


def compute_shard(source: StageSource, options: BakeOptions,
                  entries: Sequence[tuple[str, str]]) -> tuple[PackedResults,
                                                             list[tuple[str, str]]]:
    """Weigh the bake items ``entries`` ((path, kind) pairs the parent found) of the stage
    ``source`` opens (runs in a worker): no walk of the stage, no edits to it.

    Returns the results in the order of ``entries`` and the prototype problems met. Items
    the parent de-instanced are read here through instance proxies, which read alike.
    """
    local = dataclasses.replace(options, jobs=1, executor="process")
    key = (source, local)
    try:
        bake = _OPENED.get(key)
        if bake is None:
            _OPENED.clear()
            bake = _OPENED[key] = _Bake(source.open(), local, known=[])
        items = items_at(bake.stage, entries)
    except UnreadablePrimError as exc:
        return PackedResults.of([Note(path, f"the worker could not read it: {exc}")
                                 for path, _ in entries]), []
    results = PackedResults.of([bake.compute(item) for item in items])
    problems = prototype_problems([f.prototypes for f in bake.frames])
    return results, problems


@dataclass(frozen=True, slots=True)
class PackedResults:
    """A shard's results as few objects for the trip back: every weight and sky value in two
    float32 arrays (what is written anyway), the rest as plain tuples. Pickling thousands of
    small dataclasses holding numpy arrays cost ~28 µs an item each way, on the parent's
    side serially."""

    rows: list[tuple]  # per result: ("note", path, reason) or the fields of an ItemResult
    weights: np.ndarray
    sky: np.ndarray

    @classmethod
    def of(cls, results: Sequence[ItemResult | Note]) -> PackedResults:
        rows: list[tuple] = []
        weights: list[np.ndarray] = []
        sky: list[np.ndarray] = []
        for r in results:
            if isinstance(r, Note):
                rows.append(("note", r.path, r.reason))
                continue
            b, f = r.binding, r.fingerprint
            shapes = []
            for t, w, s in b.values:
                w, s = np.asarray(w, np.float32), np.asarray(s, np.float32)
                weights.append(w.reshape(-1))
                sky.append(s.reshape(-1))
                shapes.append((t, w.shape, s.shape))
            fingerprint = None if f is None else (f.kind, f.digest, *map(float, f.lo), *map(float, f.hi))
            rows.append((str(r.kind), b.path, b.probes, b.rule, b.layout, b.textures, tuple(shapes),
                         r.texture, fingerprint))

        def joined(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, np.float32)

        return cls(rows, joined(weights), joined(sky))

    def unpack(self) -> list[ItemResult | Note]:
        """The results, their arrays views of the two arrays."""
        out: list[ItemResult | Note] = []
        w_at = s_at = 0
        for row in self.rows:
            if row[0] == "note":
                out.append(Note(row[1], row[2]))
                continue
            kind, path, probes, rule, layout, textures, shapes, texture, fingerprint = row
            values = []
            for t, w_shape, s_shape in shapes:
                w_size, s_size = int(np.prod(w_shape)), int(np.prod(s_shape))
                values.append((t, self.weights[w_at:w_at + w_size].reshape(w_shape),
                               self.sky[s_at:s_at + s_size].reshape(s_shape)))
                w_at, s_at = w_at + w_size, s_at + s_size
            item_print = None if fingerprint is None else ItemPrint(
                fingerprint[0], fingerprint[1], np.array(fingerprint[2:5]), np.array(fingerprint[5:8]))
            out.append(ItemResult(ItemKind(kind), BindingValues(path, probes, rule, tuple(values),
                                                                textures, layout),
                                  texture, item_print))
        return out


def shards(entries: Sequence, count: int, largest: int = 2048) -> list[list]:
    """Contiguous runs of ``entries`` (neighbours in traversal share subtrees): at least two
    per job, to balance the load, and at most ``largest`` items each, so that the parent
    starts writing soon after the workers start weighing (a worker opens the stage and reads
    the probes once per bake, not per shard, so small shards cost little)."""
    runs = max(2 * max(1, count), -(-len(entries) // largest))
    runs = max(1, min(runs, len(entries)))
    bounds = np.linspace(0, len(entries), runs + 1).astype(int)
    return [list(entries[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


# (function, argument tuples, options) -> the function's results in the order of the calls
Executor = Callable[[Callable, Sequence[tuple], BakeOptions], Iterator]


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


def _in_forkserver() -> bool:
    return any("multiprocessing.forkserver import main" in a for a in getattr(sys, "orig_argv", ()))


def _worker_started() -> None:
    """In each process the server forks: die with the server, and leave Ctrl-C (sent to the
    whole terminal group) to the bake, which stops its workers itself."""
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


if _in_forkserver():  # the server preloads this module: it ends with the bake that started it
    die_with_parent(signal.SIGKILL)
    os.register_at_fork(after_in_child=_worker_started)
    from . import allocator

    allocator.tune()  # the workers fork from here, and keep its allocator settings

_POOLS: list = []  # the process pools running now (`stop_workers`)


def stop_workers() -> None:
    """Kill this process's workers and fork server, and unlink the pools' semaphores (a
    signal handler ends the bake). Safe at any moment, a pool half made or half shut down
    included."""
    forkserver = sys.modules.get("multiprocessing.forkserver")
    server = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
    if server:  # first, so that no worker is half started (its children die with it)
        with contextlib.suppress(OSError):
            os.kill(server, signal.SIGKILL)
    for pool in list(_POOLS):
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            if process.is_alive():
                process.kill()
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.join(1)
    # The pools' semaphores are named and unlinked by finalizers: run them, or the
    # resource tracker reports them as leaked.
    util = sys.modules.get("multiprocessing.util")
    if util is not None:
        util._run_finalizers(0)


def stop_resource_tracker() -> None:
    """Kill multiprocessing's resource tracker (the usdprobe command's, as it ends on a
    signal; a host's tracker is the host's). It shares our stderr and outlives us by a
    moment: a semaphore made in the instant the signal came (registered, its finalizer not
    yet run) would have it print a "leaked semaphore" warning after our one line. Every
    other one `stop_workers` has unlinked."""
    tracker = sys.modules.get("multiprocessing.resource_tracker")
    pid = getattr(getattr(tracker, "_resource_tracker", None), "_pid", None)
    if pid:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def _process_pool(function: Callable, calls: Sequence[tuple], options: BakeOptions) -> Iterator:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # Workers fork from a fresh server that imported usdprobe once: fast to start, and no
    # process holding USD's threads or stages is ever forked. Server and workers ask to
    # die with their parent, so a killed bake leaves no process behind.
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["usdprobe.bake.executors"])
    pool = ProcessPoolExecutor(max_workers=options.jobs, mp_context=context)
    _POOLS.append(pool)  # until it has shut down: `stop_workers` may be called at any moment
    try:
        with pool:
            futures = [pool.submit(function, *call) for call in calls]
            for future in futures:  # in submission order: the output is written in stage order
                yield future.result()
    finally:
        _POOLS.remove(pool)


def _dask(function: Callable, calls: Sequence[tuple], options: BakeOptions) -> Iterator:
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("the dask executor needs dask.distributed: pip install "
                         "'usdprobe[dask]'") from None
    try:
        client = Client(options.scheduler, timeout="10s")
    except OSError as exc:
        raise UsageError(f"cannot reach the dask scheduler at {options.scheduler}: {exc}") from None
    with client:
        futures = [client.submit(_in_dask_worker, function, *call, pure=False) for call in calls]
        for future in futures:
            yield future.result()


def _in_dask_worker(function: Callable, *args):
    """``function(*args)`` in a dask worker, with the bake's allocator settings meanwhile (the
    worker's own, set by its nanny, made a texture shard 2.4× slower)."""
    from . import allocator

    with allocator.tuned_for_task():
        return function(*args)


EXECUTORS: dict[str, Executor] = {"process": _process_pool, "dask": _dask}


def run_calls(function: Callable, calls: Sequence[tuple], options: BakeOptions) -> Iterator:
    """``function(*call)`` for each call, by ``options.executor`` with ``options.jobs`` local
    processes (or the dask scheduler); results come back in the order of ``calls``. Every
    parallel job of usdprobe (shards of a bake, tiles) runs through here, so all get the
    workers that die with the bake and `stop_workers` on a signal."""
    return EXECUTORS[options.executor](function, calls, options)


def bake_in_parallel(stage: Usd.Stage, options: BakeOptions, progress: Progress | None = None,
                     paths: Collection[str] | None = None) -> BakeReport:
    """`bake_stage` with the items weighed by ``options.executor`` in ``options.jobs`` workers."""
    source = StageSource.of(stage)  # before the bake's own edits (uninstancing)
    bake = _Bake(stage, options, paths)
    if bake.textures:  # workers write textures beside the parent's layer, wherever they open it
        options = dataclasses.replace(options, texture_layer=bake.textures.layer)
    entries = [(str(i.prim.GetPath()), i.kind) for i in bake.items]
    work = shards(entries, options.jobs if options.executor == "process" else max(options.jobs, 2))
    bake.report.notes.append(f"weighed in {len(work)} shard(s) by the {options.executor} executor "
                             f"({options.jobs} job(s), process {os.getpid()} wrote the results)")
    done, problems = 0, []
    started = time.perf_counter()
    for packed, shard_problems in run_calls(compute_shard, [(source, options, s) for s in work],
                                            options):
        results = packed.unpack()
        bake.write(results)
        problems.extend(shard_problems)
        done += len(results)
        if progress:
            progress(done, len(entries))
    bake.report.timings["weigh"] = time.perf_counter() - started - bake.report.timings["write"]
    return bake.finish(problems)
