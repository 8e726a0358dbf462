"""`bake_file`: everything ``usdprobe bake`` does, as one library call — open the input, build
the output layer over it (or bake in place), bake, store fingerprints and the options, save
atomically.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pxr import Sdf

from ..errors import UsageError
from ..sink.layers import (
    check_output_path,
    discard_pending,
    in_place_path,
    new_staging_folder,
    open_layer,
    open_stage,
    output_layer,
    save_in_place,
    save_output,
)
from .incremental import bake_with_fingerprints
from .options import BakeOptions, stage_frames
from .recorded import OPTIONS_KEY, options_record, record_options
from .report import BakeReport
from .run import Progress, bake_stage


def bake_file(input: str, output: str | None = None, *, in_place: bool = False,
              options: BakeOptions | None = None, previous: str | Sdf.Layer | None = None,
              fingerprints: bool = True, frames_from_stage: bool = False,
              progress: Progress | None = None) -> BakeReport:
    """Bake the stage in the file ``input`` into ``output`` (a new layer whose first
    sublayer is ``input``), or into ``input`` itself with ``in_place``.

    ``previous`` (an earlier output of the same input) re-bakes only what changed since;
    ``fingerprints`` stores what such a later bake needs; ``frames_from_stage`` bakes the
    stage's own startTimeCode…endTimeCode. The options are recorded in the output
    (`usdprobe.bake.recorded`). Nothing is written unless the whole bake succeeds.
    """
    options = options or BakeOptions()
    if in_place == bool(output):
        raise UsageError("give either an output (a new layer over the input) or in_place")
    if previous is not None and not fingerprints:
        raise UsageError("an incremental bake stores new fingerprints; keep fingerprints on")
    if frames_from_stage and (options.frames is not None or options.time is not None):
        raise UsageError("give either --time or --frames, not both")
    if options.texture_layer is None:
        options = dataclasses.replace(options, texture_layer=str(Path(output or input).resolve()))
    options.validate()
    if output:
        check_output_path(output, input)
    layer = open_layer(input)
    target = layer if output is None else output_layer(layer, output)
    staging = None
    if options.mode == "texture" and options.texture_folder is None:
        # The bake's own folder, which appears with its layer (`usdprobe.sink.layers.commit`).
        layer_file = in_place_path(layer) if output is None else Path(output).resolve()
        staging = new_staging_folder(layer_file)
        options = dataclasses.replace(options, texture_layer=str(layer_file),
                                      texture_folder=str(staging))
    try:
        report = _bake_layer(target, options, input if frames_from_stage else None, previous,
                             fingerprints, progress)
        if output is None:
            folder = save_in_place(layer, staging)
        else:
            folder = save_output(target, layer, output, staging)
    except BaseException:
        discard_pending()
        raise
    if folder is not None and staging is not None:  # the report names the committed folder
        old, new = f"/{staging.name}/", f"/{folder.name}/"
        for baked in report.baked:
            if baked.texture and "asset" in baked.texture:
                baked.texture["asset"] = baked.texture["asset"].replace(old, new)
            if baked.texture and "assets" in baked.texture:
                baked.texture["assets"] = [a.replace(old, new) for a in baked.texture["assets"]]
    report.input = input
    report.output = input if in_place else output
    return report


def _bake_layer(layer: Sdf.Layer, options: BakeOptions, frames_of: str | None,
                previous, fingerprints: bool, progress: Progress | None) -> BakeReport:
    """Bake a stage on ``layer``; the stage is gone on return, so the layer can be re-pointed
    (relative sublayer path) without USD recomposing it."""
    stage = open_stage(layer)
    if frames_of:
        options = dataclasses.replace(options, frames=stage_frames(stage, frames_of))
    if fingerprints:  # the options go into the same customLayerData set as the fingerprints
        return bake_with_fingerprints(stage, options, progress=progress, previous=previous,
                                      layer_data={OPTIONS_KEY: options_record(options)})
    report = bake_stage(stage, options, progress=progress)
    record_options(layer, options)
    return report
