"""What a rule decides, as records: the probes it derives from a stage (`RuleProbes`), its
choice for one surface (`Selection`: probes and weights), and why each candidate got its
place (`Choice`, what ``usdprobe inspect`` shows)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from .arrays import FloatArray
from .order import Keys
from .volumes import VolumeIssue


@dataclass(frozen=True, slots=True)
class Selection:
    """A rule's choice for one surface: the bound probes in slot order (indices into the
    ProbeSet) and their effective weights (n, k) and sky weight (n,) at the surface's points,
    computed once: the bake, texture mode and ``inspect`` read them from here."""

    chosen: tuple[int, ...]
    weights: FloatArray
    sky: FloatArray


class RuleProbes(Protocol):
    """What a rule derives once from a stage's probes (`ProbeSet.derived` keeps it per rule):
    each probe's order keys (None: the rule takes it no part), the stage order they give
    (keys, then path), the world box each probe can weigh, and the probes the rule leaves out
    or reads otherwise than authored."""

    @property
    def keys(self) -> tuple[Keys | None, ...]: ...

    @property
    def order(self) -> tuple[int, ...]: ...

    @property
    def reach_lo(self) -> FloatArray: ...  # (P, 3)

    @property
    def reach_hi(self) -> FloatArray: ...  # (P, 3)

    @property
    def issues(self) -> tuple[VolumeIssue, ...]: ...

    def guide(self, index: int) -> FloatArray | None:
        """World segments (m, 2, 3) drawing probe ``index`` as the rule weighs it (None: the
        ProbeVolume's own box, or a probe the rule leaves out)."""

    def inner(self, index: int) -> FloatArray | None:
        """World segments (m, 2, 3) drawing the part of probe ``index``'s volume where its own
        blend is full (before the rule combines probes, and before a weight factor), so that
        the blend band is what lies between it and `guide`; None where the blend is full
        nowhere (it never reaches 1), or for a probe the rule leaves out."""

    def meet(self, a: int, b: int) -> bool:
        """Whether the volumes of probes ``a`` and ``b``, as the rule weighs them, overlap (so
        that a prim can be a candidate of both: RP010)."""


@dataclass(frozen=True, slots=True)
class Placement:
    """One candidate's place in a rule's order and why."""

    probe: int  # index into the ProbeSet's volumes
    decided_by: str  # the key that put it ahead of the next candidate ("-" for the last)
    reason: str  # that comparison, and what became of the candidate, in words
    max_weight: float | None  # its largest effective weight at a point (None: not weighed)


@dataclass(frozen=True, slots=True)
class Choice:
    """A rule's explanation of one prim's binding."""

    order: tuple[Placement, ...]  # every candidate, in the rule's order
    chosen: tuple[int, ...]  # the bound probes, in slot order
    sky: FloatArray  # sky weight per point
    notes: tuple[str, ...] = ()
