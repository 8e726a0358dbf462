"""Who weighs a plan's items: this process (`in_process`), or `Workers` — local worker
processes or a dask.distributed scheduler (`executor_for`). An executor is called with the
stage before the bake plans (and edits) it, and returns what weighs the plan: a callable
that yields `Batch`es of outcomes in the plan's item order; `bake_stage` writes each as it
comes, so the output is identical whoever weighed.

In other processes: the parent has planned (read the stage, listed the items); it splits the
items into shards of neighbours (traversal order keeps subtrees together) and hands each
shard, with a `StageSource` that lets a worker open the same composed stage, to a worker. The
worker plans the same bake on its stage with the items it was given (no walk, no edits),
weighs them and returns them packed (`PackedResults`: two float32 arrays and plain tuples).
Workers must see the same files at the same paths, and have usdprobe installed.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd

from ..errors import UnreadablePrimError, UsageError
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

# Prims are weighed and written in batches: one ChangeBlock per batch, and memory bounded
# by the weights a batch holds (a few big meshes fill one as 64 small ones do).
BATCH = 64
BATCH_POINTS = 1 << 20


@dataclass(frozen=True, slots=True)
class Batch:
    """Outcomes of consecutive items of a plan, and the prototype problems the weigher met
    (a worker's own: the parent's are in its plan)."""

    results: Sequence[Outcome]
    problems: Sequence[tuple[str, str]] = ()


PlanWeigher = Callable[[BakePlan], Iterator[Batch]]
# The stage before the bake's own edits -> what weighs the plan.
Executor = Callable[[Usd.Stage], PlanWeigher]


def in_process(stage: Usd.Stage) -> PlanWeigher:
    """The executor that weighs here (the default)."""
    return weigh_here


def weigh_here(plan: BakePlan) -> Iterator[Batch]:
    """Weigh the plan's items here, a batch at a time (`BATCH` items or `BATCH_POINTS` weight
    rows, whichever comes first)."""
    results: list[Outcome] = []
    held = 0  # weight rows the batch holds
    for done, item in enumerate(plan.items, 1):
        result = weigh_item(plan, item)
        results.append(result)
        if isinstance(result, ItemResult):
            held += sum(len(w) for _, w, _ in result.binding.values)
        if len(results) == BATCH or held >= BATCH_POINTS or done == len(plan.items):
            yield Batch(results)
            results, held = [], 0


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
        else:
            root = Sdf.Layer.CreateAnonymous(".usda")
            root.ImportFromString(self.root_text)
        session = Sdf.Layer.CreateAnonymous(".usda")
        session.ImportFromString(self.session_text)
        return Usd.Stage.Open(root, session, Usd.Stage.LoadAll)


@dataclass(frozen=True, slots=True)
class Shard:
    """What a worker weighs: the bake's source and options, where its textures go, whether
    it fingerprints, and the (path, kind) pairs of its items."""

    source: StageSource
    options: BakeOptions
    textures: TexturePlace | None
    fingerprints: bool
    entries: tuple[tuple[str, str], ...]


# Per worker process: the plan it made last. A worker weighs several shards of one bake;
# opening the stage and reading every probe once per worker, not once per shard, is what
# lets parallel bakes over thousands of probes pay.
_worker_plan: dict[tuple, BakePlan] = {}


def weigh_shard(shard: Shard) -> tuple[PackedResults, list[tuple[str, str]]]:
    """Weigh a shard's items (runs in a worker); returns them packed in the order of its
    entries, and the prototype problems met. Items the parent de-instanced are read here
    through instance proxies, which read alike."""
    key = (shard.source, shard.options, shard.textures, shard.fingerprints)
    try:
        plan = _worker_plan.get(key)
        if plan is None:
            _worker_plan.clear()
            plan = _worker_plan[key] = plan_bake(shard.source.open(), shard.options, known=[],
                                                 textures=shard.textures,
                                                 fingerprints=shard.fingerprints)
        items = items_at(plan.stage, shard.entries)
    except UnreadablePrimError as exc:
        return PackedResults.of([Note(path, f"the worker could not read it: {exc}")
                                 for path, _ in shard.entries]), []
    results = PackedResults.of([weigh_item(plan, item) for item in items])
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
            fingerprint = None if f is None else (f.kind, f.digest, *map(float, f.lo), *map(float, f.hi))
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


# (function, argument tuples) -> the function's results in the order of the calls
Calls = Callable[[Callable, Sequence[tuple]], Iterator]


def process_calls(jobs: int) -> Calls:
    """Calls run by ``jobs`` local worker processes (`usdprobe.runtime.pools`: they die with
    the bake and are stopped on a signal)."""
    def run(function: Callable, calls: Sequence[tuple]) -> Iterator:
        with pools.process_pool(jobs, preload=["usdprobe.bake.executors"]) as pool:
            futures = [pool.submit(function, *call) for call in calls]
            for future in futures:  # in submission order: the output is written in stage order
                yield future.result()
    return run


def dask_calls(scheduler: str) -> Calls:
    """Calls run by the workers of the dask.distributed scheduler at ``scheduler``."""
    def run(function: Callable, calls: Sequence[tuple]) -> Iterator:
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("the dask executor needs dask.distributed: pip install "
                             "'usdprobe[dask]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise UsageError(f"cannot reach the dask scheduler at {scheduler}: {exc}") from None
        with client:
            futures = [client.submit(_in_dask_worker, function, *call, pure=False) for call in calls]
            for future in futures:
                yield future.result()
    return run


def _in_dask_worker(function: Callable, *args):
    """``function(*args)`` in a dask worker, with the bake's allocator settings meanwhile (the
    worker's own, set by its nanny, made a texture shard 2.4× slower)."""
    with allocator.tuned_for_task():
        return function(*args)


@dataclass(frozen=True, slots=True)
class Workers:
    """An executor that weighs shards in other processes: ``calls`` runs them (local
    processes or dask), ``jobs`` sizes the shards (at least two per job)."""

    calls: Calls
    jobs: int
    name: str  # for the report's note: "process" or "dask"

    def __call__(self, stage: Usd.Stage) -> PlanWeigher:
        # Before the bake's own edits (uninstancing): a worker reads the items the parent
        # de-instanced through instance proxies, which read alike.
        source = StageSource.of(stage)
        return lambda plan: self._weigh(source, plan)

    def _weigh(self, source: StageSource, plan: BakePlan) -> Iterator[Batch]:
        entries = [(i.path, str(i.kind)) for i in plan.items]
        work = shards(entries, self.jobs)
        plan.report.notes.append(f"weighed in {len(work)} shard(s) by the {self.name} executor "
                                 f"({self.jobs} job(s), process {os.getpid()} wrote the results)")
        options = plan.options
        calls = [(Shard(source, options, plan.textures, plan.fingerprints, tuple(s)),) for s in work]
        for packed, problems in self.calls(weigh_shard, calls):
            yield Batch(packed.unpack(), problems)


def executor_for(run: RunOptions) -> Executor:
    """The executor ``run`` asks for: this process, local worker processes, or dask."""
    if run.executor == "dask":
        assert run.scheduler is not None  # RunOptions checks it
        return Workers(dask_calls(run.scheduler), max(run.jobs, 2), "dask")
    if run.jobs > 1:
        return Workers(process_calls(run.jobs), run.jobs, "process")
    return in_process


def run_calls(function: Callable, calls: Sequence[tuple], run: RunOptions) -> Iterator:
    """``function(*call)`` for each call, by ``run``'s executor (every parallel job of usdprobe
    — shards of a bake, tiles — runs through here); results in the order of ``calls``."""
    if run.executor == "dask":
        assert run.scheduler is not None
        return dask_calls(run.scheduler)(function, calls)
    return process_calls(run.jobs)(function, calls)

