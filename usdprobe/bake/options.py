"""Bake options: what a bake computes (`BakeOptions`, each field that shapes the binding
marked for the record and the fingerprints), how it runs (`RunOptions`), and the time codes
of ``--frames``."""

from __future__ import annotations

import dataclasses
import os
import urllib.parse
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
# A bake reads every frame's probes, transforms and points up front (about 15 KB a frame on
# a one-quad scene, and 0.4 ms): 10,000 frames is 7 minutes at 24 fps.
MAX_FRAMES = 10_000
MAX_JOBS = 4096  # beyond this a --jobs value is a typo, not a process count
JOBS_PER_CORE = 4  # local processes beyond this many a core only compete for them
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")  # dask.distributed's networked comms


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
    ``timeout`` seconds fails the bake. Local processes are capped at `JOBS_PER_CORE` × the
    cores; ``note`` then says so."""

    jobs: int = 1
    executor: str = "process"
    scheduler: str | None = None
    timeout: float = DEFAULT_TIMEOUT
    note: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not 1 <= self.jobs <= MAX_JOBS:
            raise UsageError(f"--jobs {_shown(str(self.jobs))} must be a whole number from 1 to "
                             f"{MAX_JOBS} (processes)")
        check_choice("executor", self.executor, EXECUTORS)
        if self.executor == "dask" and not self.scheduler:
            raise UsageError("the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        if not self.timeout > 0:
            raise UsageError(f"timeout {self.timeout:g} must be a number of seconds > 0")
        if self.scheduler is not None:
            check_scheduler(self.scheduler)
        cores = os.cpu_count() or 1
        if self.executor == "process" and self.jobs > JOBS_PER_CORE * cores:
            cap = JOBS_PER_CORE * cores
            object.__setattr__(self, "note", f"--jobs {self.jobs} capped at {cap} ({JOBS_PER_CORE} "
                                             f"× {cores} core(s)): more processes than that only "
                                             "compete for the cores")
            object.__setattr__(self, "jobs", cap)

    @property
    def parallel(self) -> bool:
        return self.jobs > 1 or self.executor != "process"


def check_scheduler(address: str) -> None:
    """UsageError unless ``address`` is a dask scheduler's ``[SCHEME://]HOST:PORT``."""
    if address.startswith("inproc://"):  # an in-process cluster's: no host and port
        return
    url = address if "://" in address else f"tcp://{address}"
    try:
        parts = urllib.parse.urlsplit(url)
        port = parts.port
        why = None
        if parts.scheme not in SCHEDULER_SCHEMES:
            why = f"unknown scheme {parts.scheme!r} (available: {', '.join(SCHEDULER_SCHEMES)})"
        elif not parts.hostname:
            why = "no host"
        elif port is None:
            why = "no port"
        elif parts.path not in ("", "/") or parts.query or parts.fragment:
            why = "more than SCHEME://HOST:PORT"
    except ValueError as exc:  # a bad port, an unclosed [IPv6 address
        why = str(exc).lower()
    if why:
        raise UsageError(f"--scheduler {_shown(address)!r} is not a scheduler address ({why}); "
                         "give SCHEME://HOST:PORT, e.g. tcp://10.0.0.5:8786 or tcp://[::1]:8786")


def _shown(text: str, limit: int = 40) -> str:
    """``text`` for a message, cut in the middle when longer than ``limit`` characters."""
    return text if len(text) <= limit else f"{text[:limit // 2]}…{text[-limit // 4:]}"


def frame_range(text: str) -> tuple[float, ...]:
    """Time codes of ``A:B[:STEP]`` (A and B included, STEP default 1), at most `MAX_FRAMES`."""
    parts = text.split(":")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    shown = _shown(text)
    if len(numbers) not in (2, 3) or not np.isfinite(numbers).all():
        raise UsageError(f"frames {shown!r} is not A:B or A:B:STEP of finite numbers "
                         "(e.g. 1:48 or 1:48:2)")
    start, end = numbers[0], numbers[1]
    step = numbers[2] if len(numbers) == 3 else 1.0
    if not step > 0 or end < start:
        raise UsageError(f"frames {shown!r}: need A ≤ B and STEP > 0")
    span = (end - start) / step  # a float: 1:1e300 is no 300-digit count
    if not span + 1 <= MAX_FRAMES:
        count_text = f"{span + 1:.0f}" if span < 1e12 else f"{span + 1:.3g}"
        raise UsageError(f"frames {shown!r} gives {count_text} frames; at most {MAX_FRAMES} "
                         "in one bake (every frame is read up front): bake a shorter range, or "
                         "a larger STEP")
    count = int(np.floor(span + 1e-9)) + 1
    return tuple(float(start + i * step) for i in range(count))


def stage_frames(stage: Usd.Stage, name: str | None = None) -> tuple[tuple[float, ...], str | None]:
    """Every time code from the stage's start to its end (``--frames stage``), and a warning
    when the stage's end comes before its start (then only the start is baked, as USD plays
    such a stage: one frame)."""
    name = name or stage.GetRootLayer().identifier
    if not stage.HasAuthoredTimeCodeRange():
        raise UsageError(f"{name} has no startTimeCode/endTimeCode; give the frames as A:B[:STEP]")
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    warning = None
    if end < start:
        warning = (f"--frames stage: the endTimeCode {end:g} is before the startTimeCode "
                   f"{start:g}, so only time {start:g} was baked; fix the stage's time range or "
                   "give --frames A:B")
    return frame_range(f"{start!r}:{max(end, start)!r}"), warning
