"""The bake: plan, weigh, write (`usdprobe.bake.plan`, `.weigh`, `.write`), with the weighing
run by an executor — in this process by default, or by `usdprobe.bake.executors`.

`bake_stage` is the library's one entry point for baking; it writes into the stage's current
edit target and returns a `BakeReport`. The CLI adds files around it (`usdprobe.bake.files`).
With several frames, every item is weighed at each frame against that frame's probes,
transforms and points; the frames are then merged into one binding.
"""

from __future__ import annotations

import time as _time
from collections.abc import Collection, Iterator, Sequence

from pxr import Usd

from ..core.selection import ProbeSet
from .executors import Batch, Executor, in_process
from .options import BakeOptions
from .plan import Progress, TexturePlace, Walked, plan_bake
from .report import BakeReport
from .write import finish, merge_shard, write


def bake_stage(stage: Usd.Stage, options: BakeOptions = BakeOptions(),
               progress: Progress | None = None, paths: Collection[str] | None = None, *,
               executor: Executor = in_process, textures: TexturePlace | None = None,
               fingerprints: bool = False, walked: Walked | None = None,
               probes: Sequence[ProbeSet] | None = None) -> BakeReport:
    """Bake reflection-probe weights for every renderable prim of ``stage``.

    Opinions go into the stage's current edit target. A prim that cannot be read is
    skipped with its reason and the rest still bakes. ``progress(done, total)`` is called
    after each batch of prims. ``paths`` limits the bake to those bake items (mesh, instance
    root or PointInstancer paths); the others are neither weighed nor written. ``executor``
    weighs the items (`usdprobe.bake.executors`: this process, local processes or dask);
    ``textures`` says where a texture bake's files go; ``fingerprints`` gathers what a later
    ``--incremental`` bake needs (``report.fingerprints``); ``walked`` (`bake_items`' result
    for a caller that walked the stage already) saves a second walk; ``probes`` (one
    `ProbeSet` per bake time) are taken instead of read (a tile job's masked stage).
    """
    weighing = executor(stage)  # before the plan edits the stage
    try:
        plan = plan_bake(stage, options, paths=paths, textures=textures, fingerprints=fingerprints,
                         walked=walked, probes=probes)
        done, problems = 0, list[tuple[str, str]]()
        batches: Iterator[Batch] = weighing(plan)
        while True:
            t0 = _time.perf_counter()
            batch = next(batches, None)
            plan.report.timings["weigh"] += _time.perf_counter() - t0
            if batch is None:
                break
            if batch.written is not None:
                merge_shard(plan, batch.written)
                done += len(batch.written.baked) + len(batch.written.skipped)
            else:
                write(plan, batch.results)
                done += len(batch.results)
            problems.extend(batch.problems)
            if progress:
                progress(done, len(plan.items))
    finally:
        weighing.close()
    return finish(plan, problems)
