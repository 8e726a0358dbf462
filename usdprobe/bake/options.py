"""Bake options: how to bake (`BakeOptions`, checked by `BakeOptions.validate`), and the
time codes of ``--frames``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd

from ..core.rules import get_rule
from ..core.volumes import ROTATION_MODES, SCALE_MODES
from ..errors import UsageError, check_choice
from ..source.walk import bake_time
from ..tokens import PRIMVAR_LAYOUTS

INSTANCING_MODES = ("per-instance", "uninstance")
MODES = ("vertex", "texture")
EXECUTORS = ("process", "dask")  # usdprobe.bake.executors.EXECUTORS holds the implementations
DEFAULT_TEXTURE_SIZE = 512
# Texture mode's UV set and padding (SPEC §5 defaults); here, not in `texture`, so that a
# vertex bake never imports the rasteriser.
DEFAULT_UV = "st"
DEFAULT_PADDING = 4


def check_uv_name(name: str) -> str:
    """The primvar name of the UV set (``st`` or ``primvars:st`` → ``st``); UsageError if invalid."""
    base = name.removeprefix("primvars:")
    if not base or not Sdf.Path.IsValidNamespacedIdentifier(base):
        raise UsageError(f"--uv {name!r} is not a primvar name (expected e.g. 'st' or 'uv:map1')")
    return base


@dataclass(frozen=True, slots=True)
class BakeOptions:
    """How to bake.

    ``time`` None means the stage's earliest time code. ``frames`` (time codes, in the
    stage's own units) bakes time samples instead and overrides ``time``.
    """

    rule: str = "urp"
    rotation: str = "ignore"
    scale: str = "honor"  # "ignore": box size and offset in world units, as Unity (SPEC §3)
    time: float | None = None
    max_probes: int | None = None
    instancing: str = "per-instance"
    frames: tuple[float, ...] | None = None
    mode: str = "vertex"
    texture_size: int = DEFAULT_TEXTURE_SIZE
    uv: str = DEFAULT_UV
    padding: int = DEFAULT_PADDING
    texture_layer: str | None = None  # the layer textures are relative to (default: edit target's)
    texture_folder: str | None = None  # where they are written (default: beside texture_layer)
    jobs: int = 1  # processes that weigh items (usdprobe.bake.executors)
    executor: str = "process"  # how jobs run: "process" (local) or "dask" (a dask scheduler)
    scheduler: str | None = None  # the dask scheduler address
    # Gather the fingerprints `--incremental` needs in the same pass (report.fingerprints);
    # not part of the result, so not part of `options_digest`.
    fingerprints: bool = False
    primvars: str = "packed"  # PRIMVAR_LAYOUTS: packed weights, one primvar per slot, or both

    def validate(self) -> None:
        get_rule(self.rule)
        check_choice("primvar layout", self.primvars, PRIMVAR_LAYOUTS)
        check_choice("mode", self.mode, MODES)
        if self.mode == "texture":
            if not 1 <= self.texture_size <= 16384:
                raise UsageError(f"texture size {self.texture_size} must be from 1 to 16384")
            if self.padding < 0:
                raise UsageError(f"padding {self.padding} must be ≥ 0 texels")
            if self.frames is not None:
                raise UsageError("texture mode bakes one time; give --time, not --frames")
            check_uv_name(self.uv)
        check_choice("instancing mode", self.instancing, INSTANCING_MODES)
        check_choice("rotation mode", self.rotation, ROTATION_MODES)
        check_choice("scale mode", self.scale, SCALE_MODES)
        if self.max_probes is not None and self.max_probes < 1:
            raise UsageError(f"max probes {self.max_probes} must be at least 1")
        if self.jobs < 1:
            raise UsageError(f"jobs {self.jobs} must be at least 1")
        check_choice("executor", self.executor, EXECUTORS)
        if self.executor == "dask" and not self.scheduler:
            raise UsageError("the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        if self.frames is not None and len(self.frames) == 0:
            raise UsageError("frames is empty; give at least one time code")

    def time_codes(self) -> list[Usd.TimeCode]:
        if self.frames is not None:
            return [Usd.TimeCode(t) for t in self.frames]
        return [bake_time(self.time)]


def frame_range(text: str) -> tuple[float, ...]:
    """Time codes of ``A:B[:STEP]`` (A and B included, STEP default 1)."""
    parts = text.split(":")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) not in (2, 3) or not np.isfinite(numbers).all():
        raise UsageError(f"frames {text!r} is not A:B or A:B:STEP of finite numbers "
                         "(e.g. 1:48 or 1:48:2)")
    start, end = numbers[0], numbers[1]
    step = numbers[2] if len(numbers) == 3 else 1.0
    if not step > 0 or end < start:
        raise UsageError(f"frames {text!r}: need A ≤ B and STEP > 0")
    count = int(np.floor((end - start) / step + 1e-9)) + 1
    if count > 100_000:
        raise UsageError(f"frames {text!r} gives {count} frames; at most 100000")
    return tuple(float(start + i * step) for i in range(count))


def stage_frames(stage: Usd.Stage, name: str | None = None) -> tuple[float, ...]:
    """Every time code from the stage's start to its end (``--frames stage``)."""
    if not stage.HasAuthoredTimeCodeRange():
        raise UsageError(f"{name or stage.GetRootLayer().identifier} has no "
                         "startTimeCode/endTimeCode; "
                         "give the frames as A:B[:STEP]")
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    return frame_range(f"{start!r}:{max(end, start)!r}")
