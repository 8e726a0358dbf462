"""`bake_file`: everything ``usdprobe bake`` does, as one library call — open the input, build
the output layer over it (or bake in place), bake, store fingerprints and the options, save
atomically.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from pxr import Sdf

from ..errors import UsageError
from ..runtime import cleanup
from ..sink.layers import (
    check_in_place,
    check_output_path,
    check_writes,
    in_place_path,
    new_staging_folder,
    open_layer,
    open_stage,
    output_layer,
    save_in_place,
    save_output,
    texture_assets,
    write_layer_data,
)
from .executors import Executor, executor_for, head_start
from .incremental import bake_with_fingerprints
from .options import BakeOptions, RunOptions, stage_frames
from .plan import Progress, TexturePlace
from .recorded import OPTIONS_KEY, options_record
from .report import BakeReport, Note
from .run import bake_stage


def bake_file(input: str, output: str | None = None, *, in_place: bool = False,
              options: BakeOptions | None = None, previous: str | Sdf.Layer | None = None,
              fingerprints: bool = True, frames_from_stage: bool = False,
              progress: Progress | None = None, run: RunOptions = RunOptions()) -> BakeReport:
    """Bake the stage in the file ``input`` into ``output`` (a new layer whose first
    sublayer is ``input``), or into ``input`` itself with ``in_place``.

    ``previous`` (an earlier output of the same input) re-bakes only what changed since;
    ``fingerprints`` stores what such a later bake needs; ``frames_from_stage`` bakes the
    stage's own startTimeCode…endTimeCode; ``run`` says how (jobs, executor). The options
    are recorded in the output (`usdprobe.bake.recorded`). Nothing is written unless the
    whole bake succeeds.
    """
    options = options or BakeOptions()
    if in_place == bool(output):
        raise UsageError("give either an output (a new layer over the input) or in_place")
    if previous is not None and not fingerprints:
        raise UsageError("an incremental bake stores new fingerprints; keep fingerprints on")
    if frames_from_stage and (options.frames is not None or options.time is not None):
        raise UsageError("give either --time or --frames, not both")
    if output:
        check_output_path(output, input)
    with head_start(executor_for(run), os.path.abspath(input)) as executor:
        return _bake_file(input, output, options, previous, fingerprints, frames_from_stage,
                          progress, run, executor)


def _bake_file(input: str, output: str | None, options: BakeOptions, previous: str | Sdf.Layer | None,
               fingerprints: bool, frames_from_stage: bool, progress: Progress | None,
               run: RunOptions, executor: Executor) -> BakeReport:
    in_place = output is None
    layer = open_layer(input)
    if output is None:
        check_in_place(layer, input)
    # Held until the bake ends: the layers the check opened are the ones the stage composes.
    used = check_writes(layer, input, output)
    target = layer if output is None else output_layer(layer, output)
    staging, textures = None, None
    if options.mode == "texture":
        # The bake's own folder, which appears with its layer (`usdprobe.sink.layers.commit`).
        layer_file = in_place_path(layer) if output is None else Path(output).resolve()
        staging = new_staging_folder(layer_file)
        textures = TexturePlace(str(layer_file), str(staging))
    try:
        report = _bake_layer(target, options, input if frames_from_stage else None, previous,
                             fingerprints, progress, run, executor, textures)
        if output is None:
            save_in_place(layer, staging)
        else:
            save_output(target, layer, output, staging)
    except BaseException:
        cleanup.discard()
        raise
    del used
    if staging is not None:  # the report names the files as the committed layer does
        committed = texture_assets(target)
        for baked in report.baked:
            if baked.texture and "assets" in baked.texture and baked.path in committed:
                baked.texture["assets"] = committed[baked.path]
                baked.texture["asset"] = committed[baked.path][0]
    report.input = input
    report.output = input if in_place else output
    return report


def _bake_layer(layer: Sdf.Layer, options: BakeOptions, frames_of: str | None, previous,
                fingerprints: bool, progress: Progress | None, run: RunOptions,
                executor: Executor, textures: TexturePlace | None) -> BakeReport:
    """Bake a stage on ``layer``; the stage is gone on return, so the layer can be re-pointed
    (relative sublayer path) without USD recomposing it."""
    stage = open_stage(layer)
    warnings = []
    if frames_of:
        frames, warning = stage_frames(stage, frames_of)
        options = dataclasses.replace(options, frames=frames)
        warnings += [Note(frames_of, warning)] if warning else []
    record = {OPTIONS_KEY: options_record(options)}
    if fingerprints:  # the options go into the same customLayerData set as the fingerprints
        report = bake_with_fingerprints(stage, options, progress=progress, previous=previous,
                                        layer_data=record, executor=executor, textures=textures)
    else:
        report = bake_stage(stage, options, progress=progress, executor=executor,
                            textures=textures)
        write_layer_data(layer, record)
    report.warnings[:0] = warnings
    if run.note:
        report.notes.append(run.note)
    return report
