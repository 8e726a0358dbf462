"""Who weighs a plan's items: this process (`in_process`), or `Workers` — this process with
local helper processes, or the workers of a dask.distributed scheduler (`executor_for`).

An executor is called with the stage before the bake plans (and edits) it and returns a
`Weighing`: called with the plan, it yields `Batch`es of outcomes in the plan's item order
(`bake_stage` writes each as it comes, so the output is identical whoever weighed), and
``close`` ends its helpers.

With helpers, the items are cut into shards of neighbours (traversal order keeps subtrees
together). A helper opens the same composed stage (`StageSource`) — it starts doing so while
the parent plans — plans the same bake with the items it is given (no walk, no edits),
weighs them and returns them packed (`PackedResults`). Local helpers take shards from the end
of the list while this process weighs from the front (it writes too, so the two balance:
nobody idles); dask workers take every shard. Workers must see the same files at the same
paths, and have usdprobe installed. A helper that fails for a reason of its own (it dies,
cannot open the input, does not answer within ``RunOptions.timeout``) fails the bake with a
`WorkerError` (a dead local helper's shards are retried once on a fresh pool first).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from pxr import Sdf, Usd

from ..errors import UnreadablePrimError, UsageError, WorkerError
from ..runtime import allocator, pools
from ..sink.binding import BindingValues
from ..source.instances import prototype_problems
from ..source.kinds import ItemKind
from ..source.walk import items_at
from .fingerprints import ItemPrint
from .options import BakeOptions, RunOptions
from .plan import BakePlan, TexturePlace, plan_bake
from .report import Note
from .weigh import ItemResult, Outcome, weigh_item
from .write import WrittenShard, write_shard, writes_apart

# Prims are weighed and written in batches: one ChangeBlock per batch, and memory bounded
# by the weights a batch holds (a few big meshes fill one as 64 small ones do).
BATCH = 64
BATCH_POINTS = 1 << 20


@dataclass(frozen=True, slots=True)
class Batch:
    """Outcomes of consecutive items of a plan, and the prototype problems the weigher met
    (a helper's own: the parent's are in its plan); or, ``written``, those items as a helper
    wrote them already (`usdprobe.bake.write.write_shard`), for the bake to merge."""

    results: Sequence[Outcome]
    problems: Sequence[tuple[str, str]] = ()
    written: WrittenShard | None = None


class Weighing(Protocol):
    """What an executor returns: the batches of a plan, then ``close``."""

    def __call__(self, plan: BakePlan) -> Iterator[Batch]: ...

    def close(self) -> None: ...


# The stage before the bake's own edits -> what weighs the plan.
Executor = Callable[[Usd.Stage], Weighing]


def weigh_here(plan: BakePlan, items: Sequence | None = None) -> Iterator[Batch]:
    """Weigh ``items`` (default: the plan's) in this process, a batch at a time (`BATCH`
    items or `BATCH_POINTS` weight rows, whichever comes first)."""
    items = plan.items if items is None else items
    results: list[Outcome] = []
    held = 0  # weight rows the batch holds
    for done, item in enumerate(items, 1):
        result = weigh_item(plan, item)
        results.append(result)
        if isinstance(result, ItemResult):
            held += sum(len(w) for _, w, _ in result.binding.values)
        if len(results) == BATCH or held >= BATCH_POINTS or done == len(items):
            yield Batch(results)
            results, held = [], 0


class _Here:
    """The default weighing: this process alone."""

    def __call__(self, plan: BakePlan) -> Iterator[Batch]:
        return weigh_here(plan)

    def close(self) -> None:
        pass


def in_process(stage: Usd.Stage) -> Weighing:
    """The executor that weighs in this process (the default)."""
    return _Here()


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
            return cls(None, root.ExportToString(), stage.GetSessionLayer().ExportToString())
        if root.dirty:
            raise UsageError(f"{root.identifier} has unsaved changes, which other processes "
                             "would not see: save it first or bake with jobs=1")
        return cls(root.identifier, None, stage.GetSessionLayer().ExportToString())

    def open(self) -> Usd.Stage:
        import usdprobe  # noqa: F401  registers the schemas in a fresh worker

        if self.root is not None:
            root = Sdf.Layer.FindOrOpen(self.root)
            if root is None:
                raise WorkerError(f"a worker (pid {os.getpid()}) cannot open {self.root}: "
                                  "workers must see the input at the same path")
        else:
            root = Sdf.Layer.CreateAnonymous(".usda")
            root.ImportFromString(self.root_text)
            for sublayer in root.subLayerPaths:  # the input, by its absolute path
                if Sdf.Layer.FindOrOpen(sublayer) is None:
                    raise WorkerError(f"a worker (pid {os.getpid()}) cannot open {sublayer}: "
                                      "workers must see the input at the same path")
        session = Sdf.Layer.CreateAnonymous(".usda")
        session.ImportFromString(self.session_text)
        return Usd.Stage.Open(root, session, Usd.Stage.LoadAll)


@dataclass(frozen=True, slots=True)
class Shard:
    """What a helper weighs: the bake's source and options, where its textures go, whether
    it fingerprints, the (path, kind) pairs of its items, and whether it writes them too
    (into a layer of its own: `usdprobe.bake.write.writes_apart`)."""

    source: StageSource
    options: BakeOptions
    textures: TexturePlace | None
    fingerprints: bool
    entries: tuple[tuple[str, str], ...]
    write: bool = False


# Per helper process, the stage it opened for a bake and the plan it made of it. A helper
# weighs several shards of one bake; opening the stage and reading every probe once per
# helper, not once per shard, is what lets parallel bakes over thousands of probes pay.
_opened: dict[str, Any] = {}


# The input layer a helper opened before the bake sent its stage (`preopen`): held until a
# stage composes it, so that opening that stage does not read the file again.
_held: dict[str, Sdf.Layer] = {}


def preopen(path: str) -> int:
    """Open the input layer ``path`` in this helper while the bake still checks, opens and
    plans its stage; its pid."""
    _held[path] = Sdf.Layer.FindOrOpen(path)
    return os.getpid()


def _stage_of(source: StageSource) -> Usd.Stage:
    if _opened.get("source") != source:
        _opened.clear()
        try:
            stage = source.open()
            _held.clear()  # the stage holds its layers now
        except WorkerError:
            raise
        except Exception as exc:  # the input as this helper sees it: its reason, not a prim's
            raise WorkerError(f"a worker (pid {os.getpid()}) cannot open the input: "
                              f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}") from None
        _opened.update(source=source, stage=stage)
    opened: Usd.Stage = _opened["stage"]
    return opened


def warm(source: StageSource) -> int:
    """Open the bake's stage in this helper ahead of its first shard; its pid."""
    _stage_of(source)
    return os.getpid()


def weigh_shard(shard: Shard) -> tuple[PackedResults | WrittenShard, list[tuple[str, str]]]:
    """Weigh a shard's items (runs in a helper); returns them packed in the order of its
    entries (or, ``shard.write``, written into a layer of the helper's own), and the
    prototype problems met. Items the parent de-instanced are read here through instance
    proxies, which read alike. A prim the parent listed that this helper cannot find is the
    helper's problem (another version of the input): `WorkerError`."""
    stage = _stage_of(shard.source)
    key = (shard.options, shard.textures, shard.fingerprints)
    if _opened.get("key") != key:
        _opened.update(key=key, plan=plan_bake(stage, shard.options, known=[], textures=shard.textures,
                                               fingerprints=shard.fingerprints))
    plan: BakePlan = _opened["plan"]
    try:
        items = items_at(plan.stage, shard.entries)
    except UnreadablePrimError as exc:
        raise WorkerError(f"a worker (pid {os.getpid()}) sees another stage than the bake: "
                          f"{exc}") from None
    outcomes = [weigh_item(plan, item) for item in items]
    results = write_shard(plan, outcomes) if shard.write else PackedResults.of(outcomes)
    return results, prototype_problems([f.prototypes for f in plan.frames])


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
    def of(cls, results: Sequence[Outcome]) -> PackedResults:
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
            fingerprint = None if f is None else (f.kind, f.digest, *map(float, f.lo), *map(float, f.hi),
                                                  f.elements)
            rows.append((str(r.kind), b.path, b.probes, b.rule, b.layout, b.textures, tuple(shapes),
                         r.texture, fingerprint))

        def joined(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, np.float32)

        return cls(rows, joined(weights), joined(sky))

    def unpack(self) -> list[Outcome]:
        """The results, their arrays views of the two arrays."""
        out: list[Outcome] = []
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
                fingerprint[0], fingerprint[1], np.array(fingerprint[2:5]), np.array(fingerprint[5:8]),
                elements=fingerprint[8])
            out.append(ItemResult(ItemKind(kind), BindingValues(path, probes, rule, tuple(values),
                                                                textures, layout),
                                  texture, item_print))
        return out


def shards(entries: Sequence, count: int, largest: int = 512) -> list[list]:
    """Contiguous runs of ``entries`` (neighbours in traversal share subtrees): about eight
    per process, so that the processes balance however the items' sizes vary, and at most
    ``largest`` items each, so that results flow back (and are written) as the bake goes."""
    runs = max(8 * max(1, count), -(-len(entries) // largest))
    runs = max(1, min(runs, len(entries)))
    bounds = np.linspace(0, len(entries), runs + 1).astype(int)
    return [list(entries[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


class Helpers(Protocol):
    """Processes that run calls: ``submit`` returns a future; ``result`` waits for one
    (a bounded wait, a `WorkerError` on failure); ``close`` ends them."""

    def submit(self, function: Callable, *args: Any) -> Any: ...

    def resolve(self, future: Any) -> Any: ...

    def result(self, future: Any) -> Any: ...

    def close(self) -> None: ...


class LocalHelpers:
    """``count`` local processes (`usdprobe.runtime.pools`: they die with the bake and are
    stopped on a signal). A pool that breaks (a helper killed, as the OOM killer does) is made
    anew once and the calls not yet collected are submitted again; a second break fails the
    bake, saying which helper died of what."""

    def __init__(self, count: int, timeout: float):
        self.count, self.timeout = count, timeout
        self._context: Any = None
        self._pool: Any = None
        self._calls: dict[Future, tuple[Callable, tuple]] = {}
        self._renewed: dict[Future, Future] = {}
        self._restarted = False
        self._start()

    def _start(self) -> None:
        # Nothing preloaded: the fork server answers at once and each helper imports usdprobe
        # itself, in parallel with the bake (preloaded, the bake waited 0.2 s on the server).
        self._context = pools.process_pool(self.count)
        self._pool = self._context.__enter__()

    def submit(self, function: Callable, *args: Any) -> Future:
        future = self._pool.submit(function, *args)
        self._calls[future] = (function, args)
        return future

    def result(self, future: Future) -> Any:
        try:
            value = future.result(timeout=self.timeout)
        except FutureTimeout:
            raise WorkerError(f"no --jobs helper answered within {self.timeout:g} s (raise it with "
                              "--timeout)") from None
        except BrokenProcessPool:
            died = pools.deaths(self._pool)
            if self._restarted:
                raise WorkerError(f"a --jobs helper process died again ({died}); the bake "
                                  "stopped, the old output is kept") from None
            return self._retry(future)
        self._calls.pop(future, None)
        return value

    def _retry(self, broken: Future) -> Any:
        """Every call not collected yet, on a fresh pool; then ``broken``'s result."""
        self._restarted = True
        pending = list(self._calls.items())
        self._close_pool()
        self._start()
        self._calls = {}
        self._renewed = {old: self.submit(function, *args) for old, (function, args) in pending}
        return self.result(self._renewed[broken])

    def resolve(self, future: Future) -> Future:
        """The future standing for ``future`` after a retry (itself otherwise)."""
        return self._renewed.get(future, future)

    def _close_pool(self) -> None:
        context, self._context = self._context, None
        if context is not None:
            try:
                context.__exit__(None, None, None)
            except BrokenProcessPool:
                pass

    def close(self) -> None:
        self._close_pool()


class DaskHelpers:
    """The workers of the dask.distributed scheduler at ``address``: connecting and every
    result are waited for at most ``timeout`` seconds; a lost scheduler or worker is a
    `WorkerError`."""

    def __init__(self, address: str, timeout: float):
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("the dask executor needs dask.distributed: pip install "
                             "'usdprobe[dask]'") from None
        self.address, self.timeout = address, timeout
        # distributed logs a lost connection as a multi-line traceback on stderr; this bake
        # says what happened in one line instead (`WorkerError`). Restored on close.
        names = [n for n in [*_DASK_LOGGERS, *logging.Logger.manager.loggerDict]
                 if n.split(".")[0] in _DASK_LOGGERS]
        self._levels = {name: logging.getLogger(name).level for name in names}
        for name in names:  # dask's config gives its child loggers levels of their own
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        try:
            self.client = _connect(Client, address, timeout)
        except BaseException:
            self._restore_logging()
            raise

    def submit(self, function: Callable, *args: Any) -> Any:
        return self.client.submit(_in_dask_worker, function, *args, pure=False)

    def resolve(self, future: Any) -> Any:
        return future

    def result(self, future: Any) -> Any:
        try:
            return future.result(timeout=self.timeout)
        except WorkerError:
            raise
        except (TimeoutError, FutureTimeout):
            raise WorkerError(f"no dask worker of {self.address} answered within {self.timeout:g} s "
                              "(are its workers alive? raise the wait with --timeout)") from None
        except UsageError:
            raise
        except Exception as exc:  # KilledWorker, CommClosedError, a lost scheduler, …
            raise WorkerError(f"the dask executor at {self.address} failed: {type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:300]}") from None

    def close(self) -> None:
        try:
            self.client.close(timeout=min(self.timeout, 10))
        except Exception:  # a lost scheduler: nothing left to close
            pass
        self._restore_logging()

    def _restore_logging(self) -> None:
        for name, level in self._levels.items():
            logging.getLogger(name).setLevel(level)


_DASK_LOGGERS = ("distributed", "tornado", "asyncio")


def _connect(client_class: Any, address: str, timeout: float) -> Any:
    """A dask Client of ``address``, connected within ``timeout`` seconds (a scheduler that
    accepts and never answers would hold the connection forever)."""
    import threading

    done: dict[str, Any] = {}

    def connect() -> None:
        try:
            done["client"] = client_class(address, timeout=f"{timeout}s")
        except BaseException as exc:  # reported below, in this thread's caller
            done["error"] = exc

    thread = threading.Thread(target=connect, daemon=True, name="usdprobe-dask-connect")
    thread.start()
    thread.join(timeout + 1)
    if thread.is_alive():
        raise WorkerError(f"the dask scheduler at {address} accepted but did not answer within "
                          f"{timeout:g} s")
    if "error" in done:
        exc = done["error"]
        if isinstance(exc, (OSError, TimeoutError)):
            raise UsageError(f"cannot reach the dask scheduler at {address}: {exc}") from None
        raise WorkerError(f"the dask scheduler at {address} failed: {type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:300]}") from None
    return done["client"]


def _in_dask_worker(function: Callable, *args: Any) -> Any:
    """``function(*args)`` in a dask worker, with the bake's allocator settings meanwhile (the
    worker's own, set by its nanny, made a texture shard 2.4× slower)."""
    with allocator.tuned_for_task():
        return function(*args)


class _Weighing:
    """A plan weighed by helpers (and by this process too, ``local``)."""

    def __init__(self, helpers: Helpers, source: StageSource, processes: int, local: bool,
                 name: str):
        self.helpers, self.source, self.processes, self.local, self.name = \
            helpers, source, processes, local, name
        self.warming: list[Any] = []  # one warm-up call per helper
        self._submitting: threading.Thread | None = None
        count = processes - int(local)
        if local:  # on a thread: a pool still starting its first helper holds every submit
            # until the fork server answers (0.1 s of a 0.8 s bake)
            self._submitting = threading.Thread(target=self._warm, args=(count,),
                                                name="usdprobe-warm", daemon=True)
            self._submitting.start()
        else:
            self._warm(count)

    def _warm(self, count: int) -> None:
        self.warming.extend(self.helpers.submit(warm, self.source) for _ in range(count))

    def _warmed(self) -> bool:
        """Whether every helper has opened the stage (or failed to)."""
        return (self._submitting is None or not self._submitting.is_alive()) and \
            all(self.helpers.resolve(f).done() for f in self.warming)

    def _join(self) -> None:
        if self._submitting is not None:
            self._submitting.join()

    def __call__(self, plan: BakePlan) -> Iterator[Batch]:
        entries = [(i.path, str(i.kind)) for i in plan.items]
        work = shards(entries, self.processes)
        plan.report.notes.append(
            f"weighed in {len(work)} shard(s) by the {self.name} executor ({self.processes} "
            f"process(es){', this one among them' if self.local else ''}; process "
            f"{os.getpid()} wrote the results)")
        started = time.perf_counter()

        def ready() -> None:  # a helper that cannot open the input fails here
            self._join()
            while self.warming:
                self.helpers.result(self.warming.pop())
            plan.report.timings.setdefault("helpersReady", time.perf_counter() - started)

        if not self.local:  # else this process weighs while its helpers start
            ready()

        apart = writes_apart(plan.stage)  # helpers author their shards, the bake copies them

        def shard(i: int) -> Shard:
            return Shard(self.source, plan.options, plan.textures, plan.fingerprints, tuple(work[i]),
                         apart)

        if not self.local:  # the helpers take every shard, in order
            submitted = {i: self.helpers.submit(weigh_shard, shard(i)) for i in range(len(work))}
        else:
            submitted = {}
        # Local helpers take shards from the end, this process from the front: they meet
        # where their speeds say, and the output is still written in stage order. Shards go
        # to the helpers once they have opened the stage: a shard queued earlier would hold
        # this process at the meeting point when the bake is short (a helper starts in ~0.4 s).
        back = len(work) - 1
        ahead = 2 * (self.processes - 1)  # unfinished shards queued for the helpers at a time
        at = 0

        def queued(i: int) -> int:  # the helpers' shards beyond shard i not finished yet
            return sum(1 for j, f in submitted.items() if j > i and not self.helpers.resolve(f).done())

        for i in range(len(work)):
            while self.local and back > i and self._warmed() and queued(i) < ahead:
                submitted[back] = self.helpers.submit(weigh_shard, shard(back))
                back -= 1
            if i in submitted:
                ready()
                future = self.helpers.resolve(submitted.pop(i))
                done, problems = self.helpers.result(future)
                if isinstance(done, WrittenShard):
                    yield Batch((), problems, done)
                else:
                    yield Batch(done.unpack(), problems)
            else:
                yield from weigh_here(plan, plan.items[at:at + len(work[i])])
            at += len(work[i])

    def close(self) -> None:
        self._join()
        self.helpers.close()


@dataclass(frozen=True, slots=True)
class Workers:
    """An executor that weighs with helpers: ``run.jobs`` local processes (this one among
    them), or the dask scheduler ``run.scheduler``'s workers; ``early``, the helpers
    `head_start` started."""

    run: RunOptions
    early: Callable[[], Helpers] | None = field(default=None, compare=False)

    def __call__(self, stage: Usd.Stage) -> Weighing:
        # Before the bake's own edits (uninstancing): a helper reads the items the parent
        # de-instanced through instance proxies, which read alike.
        source = StageSource.of(stage)
        run = self.run
        helpers = self.early() if self.early is not None else None
        if run.executor == "dask":
            assert run.scheduler is not None  # RunOptions checks it
            return _Weighing(helpers or DaskHelpers(run.scheduler, run.timeout), source,
                             max(run.jobs, 2), False, "dask")
        return _Weighing(helpers or LocalHelpers(run.jobs - 1, run.timeout), source, run.jobs,
                         True, "process")


@contextlib.contextmanager
def head_start(executor: Executor, path: str) -> Iterator[Executor]:
    """``executor`` with its helpers started now, on a thread, while the bake checks, opens
    and plans its stage: local helpers each open the input layer ``path`` (`preopen`; started
    when the bake weighed, a helper spent its first 0.4 s importing and reading the file while
    the bake weighed alone), a dask client imports distributed and connects (0.3 s). The
    helpers end with the block, if the bake has not ended them."""
    if not isinstance(executor, Workers):
        yield executor
        return
    run = executor.run
    made: dict[str, Any] = {}

    def start() -> None:
        try:
            if run.executor == "dask":
                assert run.scheduler is not None  # RunOptions checks it
                made["helpers"] = DaskHelpers(run.scheduler, run.timeout)
            else:
                for _ in range(made["helpers"].count):
                    made["helpers"].submit(preopen, path)
        except BaseException as exc:  # raised where the bake takes its helpers
            made["error"] = exc

    if run.executor != "dask":  # made here: its fork server starts in this thread (pools.py)
        made["helpers"] = LocalHelpers(run.jobs - 1, run.timeout)
    starting = threading.Thread(target=start, name="usdprobe-head-start", daemon=True)
    starting.start()

    def take() -> Helpers:
        if run.executor == "dask":  # local helpers take submits while the thread still runs
            starting.join()
        if "error" in made:
            raise made["error"]
        taken: Helpers = made["helpers"]
        return taken

    try:
        yield Workers(run, take)
    finally:
        starting.join()
        if "helpers" in made:
            made["helpers"].close()


def executor_for(run: RunOptions) -> Executor:
    """The executor ``run`` asks for: this process, local helpers, or dask."""
    return Workers(run) if run.parallel else in_process


def run_calls(function: Callable, calls: Sequence[tuple], run: RunOptions) -> Iterator:
    """``function(*call)`` for each call by ``run``'s helpers (``run.jobs`` local processes,
    or dask; every parallel job of usdprobe but a bake's own shards — tiles — runs through
    here); results in the order of ``calls``, failures as `WorkerError`."""
    helpers: Helpers
    if run.executor == "dask":
        assert run.scheduler is not None  # RunOptions checks it
        helpers = DaskHelpers(run.scheduler, run.timeout)
    else:
        helpers = LocalHelpers(run.jobs, run.timeout)
    try:
        futures = [helpers.submit(function, *call) for call in calls]
        for future in futures:
            yield helpers.result(helpers.resolve(future))
    finally:
        helpers.close()
