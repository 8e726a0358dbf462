"""Baking by spatial tiles: each tile of the ground plane is baked by an independent job into
its own layer, and the tiles are stitched into the one output layer (docs/distributed.md).

A bake item belongs to the tile that holds the centre of its world bounds, so every item is
in exactly one tile. A binding depends only on the item and the probes (SPEC §4), and every
tile job reads the whole probe set, so each tile bakes its items exactly as a one-machine
bake does and the stitched layer equals it. Jobs run in local processes or on a
dask.distributed scheduler; each opens the input itself (workers must see the same files at
the same paths) and writes ``OUTPUT-stem.tiles/tile_I_J.usdc``; the parent only lists items,
then copies each baked prim's opinions from the tile layers into the output.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom

from ..core.selection import ProbeSet
from ..errors import UnreadablePrimError, UsageError
from ..runtime import cleanup
from ..sink.instancing import instancing_off_in
from ..sink.layers import (
    check_output_path,
    check_writes,
    open_layer,
    open_stage,
    output_layer,
    save_output,
    write_layer_data,
)
from ..sink.stitch import stitch
from ..source.instances import checked_instancer
from ..source.items import read_frames
from ..source.kinds import ItemKind
from ..source.walk import composition_problems, layer_stack_problems, renderable_prims
from .executors import run_calls
from .options import BakeOptions, RunOptions
from .plan import bake_items
from .recorded import OPTIONS_KEY, options_record
from .report import BakedPrim, BakeReport, Note
from .run import bake_stage
from .write import block_composers


@dataclass(frozen=True, slots=True)
class TileJob:
    """One tile: its key, the items it bakes, where its layer goes, and the instance roots
    above its items that the bake turns instancing off on (its masked stage cannot tell:
    the prims that shadow them may lie in other tiles)."""

    key: tuple[int, int]
    paths: tuple[str, ...]
    layer: str
    uninstanced: tuple[str, ...] = ()


def tile_of(centre: np.ndarray, size: float, up: str) -> tuple[int, int]:
    """The ground-plane tile (i, j) holding ``centre``: x and z for a Y-up stage, x and y for Z-up."""
    ground = (centre[0], centre[2]) if up == "Y" else (centre[0], centre[1])
    return int(np.floor(ground[0] / size)), int(np.floor(ground[1] / size))


def plan_tiles(stage: Usd.Stage, options: BakeOptions, size: float, folder: Path,
               uninstanced: Sequence[str] = ()) -> tuple[list[TileJob], list[Note]]:
    """The items of ``stage`` grouped by tile (bounds from USD's BBoxCache: authored extents
    where present, so the parent does not read every point), each tile with the
    ``uninstanced`` roots above its items, and the prims the walk skips."""
    codes = options.time_codes()
    items, skipped = renderable_prims(stage, codes[0], codes[1:])
    cache = UsdGeom.BBoxCache(codes[0], [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
    groups: dict[tuple[int, int], list[str]] = {}
    up = str(UsdGeom.GetStageUpAxis(stage))
    centres = []
    for item in items:
        try:
            if item.kind is ItemKind.POINT_INSTANCER:  # (USD would warn about a bad index)
                checked_instancer(UsdGeom.PointInstancer(item.prim), codes[0])
            box = cache.ComputeWorldBound(item.prim).ComputeAlignedRange()
        except (Tf.ErrorException, UnreadablePrimError):  # the item's tile job says why
            box = Gf.Range3d()
        centre = np.zeros(3) if box.IsEmpty() else (np.array(box.GetMin()) + np.array(box.GetMax())) / 2
        if not np.isfinite(centre).all():  # inf or NaN in a transform: skipped by its tile job
            centre = np.zeros(3)
        centres.append(centre)
    _check_tile_numbers(np.array(centres).reshape(-1, 3), size)
    for item, centre in zip(items, centres, strict=True):
        groups.setdefault(tile_of(centre, size, up), []).append(item.path)
    roots = set(uninstanced)

    def above(paths: list[str]) -> tuple[str, ...]:
        found = {str(a) for p in paths for a in Sdf.Path(p).GetPrefixes() if str(a) in roots}
        return tuple(sorted(found))

    jobs = [TileJob(key, tuple(paths), str(folder / f"tile_{key[0]}_{key[1]}.usdc"), above(paths))
            for key, paths in sorted(groups.items())]
    return jobs, [Note(s.path, s.reason) for s in [*skipped, *composition_problems(stage)]]


MAX_TILE_NUMBER = 2 ** 31  # tile numbers name the tile layers: short, and exact in any int


def _check_tile_numbers(centres: np.ndarray, size: float) -> None:
    """UsageError, before any job runs, when ``size`` is so small for these item centres that
    tile numbers would run past ±`MAX_TILE_NUMBER` (``--tile 1e-300``: 300-digit names)."""
    reach = float(np.abs(centres).max(initial=0.0))
    if reach / size < MAX_TILE_NUMBER:
        return
    raise UsageError(f"--tile {size:.3g} is too small for this stage: its meshes lie up to "
                     f"{reach:.3g} stage units from the origin, which makes more than 2³¹ tiles a "
                     f"side; give a size of at least {reach / MAX_TILE_NUMBER:.3g}")


def bake_tile(input: str, options: BakeOptions, job: TileJob,
              probes: Sequence[ProbeSet]) -> tuple[dict, int]:
    """Bake one tile's items into its own layer (runs in a worker): on a stage masked to
    them (and what their relationships target), with the ``probes`` the parent read once
    per bake time. Returns its report as JSON and how many prims its stage composed."""
    import usdprobe  # noqa: F401  registers the schemas in a fresh worker

    layer = _input_layer(input)
    target = output_layer(layer, job.layer)
    instancing_off_in(target, job.uninstanced)
    stage = open_stage(target, only=job.paths)
    composed = sum(1 for _ in stage.TraverseAll())
    report = bake_stage(stage, options, paths=set(job.paths), probes=probes)
    del stage
    save_output(target, layer, job.layer)
    return report.to_json(), composed


# Per worker, the input layer it opened last and the file's identity then: the tiles of one
# bake open it once per worker, not once per tile (a 100 MB usdc takes ~0.2 s to open).
_opened: dict[str, tuple[tuple[int, int, int], Sdf.Layer]] = {}


def _input_layer(input: str) -> Sdf.Layer:
    st = os.stat(input)
    identity = (st.st_ino, st.st_size, st.st_mtime_ns)
    kept = _opened.get(input)
    if kept is None or kept[0] != identity:
        _opened.clear()
        _opened[input] = (identity, open_layer(input))
    return _opened[input][1]


def bake_tiled(input: str, output: str, options: BakeOptions, tile_size: float,
               run: RunOptions = RunOptions(jobs=2)) -> BakeReport:
    """Bake ``input`` into ``output`` tile by tile (``tile_size`` in stage units) by ``run``'s
    executor (local processes, or dask); the output equals a one-machine bake's (without
    fingerprints: a tiled output is not an ``--incremental`` PREVIOUS)."""
    started = time.perf_counter()
    if not tile_size > 0 or not np.isfinite(tile_size):
        raise UsageError(f"tile size {tile_size} must be a finite number > 0 (stage units)")
    if options.mode == "texture":
        raise UsageError("a tiled bake is vertex mode only; bake textures without --tile")
    if options.instancing == "uninstance":
        raise UsageError("a tiled bake keeps instancing; use --instancing per-instance")
    check_output_path(output, input)
    folder = Path(output).resolve().with_name(Path(output).stem + ".tiles")
    layer = open_layer(input)
    used = check_writes(layer, input, output, folders=[(folder, "the tiled bake's folder")])
    stage = open_stage(layer)
    stack_warnings = layer_stack_problems(stage)
    uninstanced, shadow_notes = _uninstance_shadowed(stage, options)
    jobs, walk_skipped = plan_tiles(stage, options, tile_size, folder, uninstanced)
    frames = read_frames(stage, options.time_codes(), options.rotation, options.scale)
    probes = list(dict.fromkeys(v.path for f in frames for v in f.probes.volumes))
    probe_sets = [f.probes for f in frames]
    read_issues = [i for f in frames for i in f.issues]  # the jobs report the rule's own
    prims_total = sum(1 for _ in stage.TraverseAll())
    del stage, frames, used
    folder.mkdir(exist_ok=True)
    cleanup.remove_unless_finished(folder)  # a signal mid-bake leaves no tile layers behind
    try:
        # The bake's own executors: tile workers die with the bake and stop on a signal too.
        results = list(run_calls(bake_tile, [(input, options, job, probe_sets) for job in jobs], run))
        reports = [r for r, _ in results]
        target = output_layer(layer, output)
        report = _merged_report(reports, options)
        report.probes = probes
        for issue in read_issues:
            _add_notes(report.probes_excluded if issue.excluded else report.probe_warnings,
                       [Note(issue.path, issue.reason)])
        report.skipped[:0] = walk_skipped
        stitch(target, {p["path"]: job.layer for job, r in zip(jobs, reports, strict=True)
                        for p in r["prims"]}, uninstanced)
        report.notes.extend(shadow_notes)
        report.notes.extend(block_composers(open_stage(target)))
        report.warnings.extend(Note(where, why) for where, why in stack_warnings)
        write_layer_data(target, {OPTIONS_KEY: options_record(options)})
        save_output(target, layer, output)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    report.input, report.output = input, output
    report.timings["total"] = time.perf_counter() - started
    composed = [c for _, c in results]
    report.notes.append(f"baked in {len(jobs)} tile(s) of {tile_size:g} stage units by the "
                        f"{run.executor} executor (process {os.getpid()} stitched them); a tile "
                        f"job composed at most {max(composed, default=0):,} of the stage's "
                        f"{prims_total:,} prims")
    return report


def _add_notes(notes: list[Note], more: list[Note]) -> None:
    for note in more:
        if all((n.path, n.reason) != (note.path, note.reason) for n in notes):
            notes.append(note)


def _uninstance_shadowed(stage: Usd.Stage, options: BakeOptions) -> tuple[list[str], list[str]]:
    """Uninstance, in ``stage``'s session layer, the instances a bake uninstances because their
    prototype would show another binding (`usdprobe.bake.plan.bake_items`; a tiled bake keeps
    instancing otherwise), so that the tiles are planned over the meshes the tile jobs bake;
    returns (instance root paths, report notes)."""
    target = stage.GetEditTarget()
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    try:
        _, _, notes = bake_items(stage, options)
    finally:
        stage.SetEditTarget(target)
    session, roots = stage.GetSessionLayer(), []

    def visit(path: Sdf.Path) -> None:
        if path.IsPrimPath() and session.GetPrimAtPath(path).GetInfo("instanceable") is False:
            roots.append(str(path))

    session.Traverse(Sdf.Path.absoluteRootPath, visit)
    return sorted(roots), notes


def _merged_report(reports: list[dict], options: BakeOptions) -> BakeReport:
    merged = BakeReport(options.rule, options.rotation,
                        "earliest" if options.time is None else options.time)
    if options.frames is not None:
        merged.time, merged.frames = "frames", list(options.frames)
    for r in reports:
        merged.baked.extend(BakedPrim(p["path"], ItemKind(p["kind"]), p["points"], tuple(p["probes"]),
                                      p["interpolation"], p.get("texture")) for p in r["prims"])
        merged.skipped.extend(Note(s["path"], s["reason"]) for s in r["skipped"])
        for key, notes in (("excluded", merged.probes_excluded), ("warnings", merged.probe_warnings)):
            for n in r["probes"][key]:
                if all(m.path != n["path"] for m in notes):
                    notes.append(Note(n["path"], n["reason"]))
    merged.baked.sort(key=lambda b: b.path)
    return merged
