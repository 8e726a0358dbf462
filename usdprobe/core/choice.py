"""What a rule says about its choice for one prim: every candidate in the rule's order, the key
that placed it, the probes kept and the sky weight (what ``usdprobe inspect`` shows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    sky: np.ndarray  # sky weight per point
    notes: tuple[str, ...] = ()
