"""Bake options: what a bake computes (`BakeOptions`, each field that shapes the binding
marked for the record and the fingerprints), how it runs (`RunOptions`), and the time codes
of ``--frames``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pxr import Usd

from ..core.rules import DEFAULT_RULE, Rule, get_rule
from ..core.texels import DEFAULT_PADDING
from ..core.volumes import ROTATION_MODES, SCALE_MODES
from ..errors import UsageError, check_choice
from ..source.uv import DEFAULT_UV, check_uv_name
from ..source.walk import bake_time
from ..tokens import PRIMVAR_LAYOUTS

INSTANCING_MODES = ("per-instance", "uninstance")
MODES = ("vertex", "texture")
EXECUTORS = ("process", "dask")  # usdprobe.bake.executors.executor_for makes them
DEFAULT_TEXTURE_SIZE = 512
DEFAULT_TIMEOUT = 600.0  # seconds a bake waits for a helper's answer (--timeout)
MAX_TEXTURE_SIZE = 16384


def _recorded(key: str, default):
    """A field that shapes the binding: recorded in the output as ``key`` and part of the
    fingerprints' options digest (`usdprobe.bake.recorded`, `usdprobe.bake.fingerprints`)."""
    return field(default=default, metadata={"recorded": key})


@dataclass(frozen=True, slots=True)
class BakeOptions:
    """What a bake computes: every field shapes the bindings it writes (how it runs is
    `RunOptions`). Checked once, when made: an invalid one cannot exist.

    ``time`` None means the stage's earliest time code. ``frames`` (time codes, in the
    stage's own units) bakes time samples instead and overrides ``time``. A rule that fixes
    the probe's frame itself (`usdprobe.core.rules.Rule.honours_rotation`) ignores
    ``rotation`` and ``scale``.
    """

    rule: str = _recorded("rule", DEFAULT_RULE)
    rotation: str = _recorded("rotation", "ignore")
    # "ignore": box size and offset in world units, as Unity takes them (SPEC §3)
    scale: str = _recorded("scale", "honor")
    time: float | None = _recorded("time", None)
    max_probes: int | None = _recorded("maxProbes", None)
    instancing: str = _recorded("instancing", "per-instance")
    frames: tuple[float, ...] | None = _recorded("frames", None)
    mode: str = _recorded("mode", "vertex")
    texture_size: int = _recorded("textureSize", DEFAULT_TEXTURE_SIZE)
    uv: str = _recorded("uv", DEFAULT_UV)
    padding: int = _recorded("padding", DEFAULT_PADDING)
    primvars: str = _recorded("primvars", "packed")  # PRIMVAR_LAYOUTS: packed, one primvar per slot, or both

    def __post_init__(self) -> None:
        get_rule(self.rule)
        check_choice("primvar layout", self.primvars, PRIMVAR_LAYOUTS)
        check_choice("mode", self.mode, MODES)
        if self.mode == "texture":
            if not 1 <= self.texture_size <= MAX_TEXTURE_SIZE:
                raise UsageError(f"texture size {self.texture_size} must be from 1 to {MAX_TEXTURE_SIZE}")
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
        if self.frames is not None and len(self.frames) == 0:
            raise UsageError("frames is empty; give at least one time code")

    def time_codes(self) -> list[Usd.TimeCode]:
        if self.frames is not None:
            return [Usd.TimeCode(t) for t in self.frames]
        return [bake_time(self.time)]

    def rotation_for(self, rule: Rule) -> str:
        """The rotation mode the bake uses: ``honor`` for a rule that fixes it, else ours."""
        return "honor" if rule.honours_rotation else self.rotation


def recorded_fields() -> list[tuple[str, str]]:
    """(field name, recorded key) of every option that shapes a binding, in field order."""
    return [(f.name, f.metadata["recorded"]) for f in dataclasses.fields(BakeOptions)
            if "recorded" in f.metadata]


@dataclass(frozen=True, slots=True)
class RunOptions:
    """How a bake runs, not what it computes: ``jobs`` processes weigh items, by the
    ``executor`` (``process``: this process and jobs − 1 local helpers; ``dask``: the
    workers of the scheduler at ``scheduler``); a helper that does not answer within
    ``timeout`` seconds fails the bake."""

    jobs: int = 1
    executor: str = "process"
    scheduler: str | None = None
    timeout: float = DEFAULT_TIMEOUT

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise UsageError(f"jobs {self.jobs} must be at least 1")
        check_choice("executor", self.executor, EXECUTORS)
        if self.executor == "dask" and not self.scheduler:
            raise UsageError("the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        if not self.timeout > 0:
            raise UsageError(f"timeout {self.timeout:g} must be a number of seconds > 0")

    @property
    def parallel(self) -> bool:
        return self.jobs > 1 or self.executor != "process"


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
