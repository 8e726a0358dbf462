"""A sweep over probe boxes sorted by x, so a prim meets only the probes near it (no pxr).

Selection asks, for every prim, which probe boxes meet its bounds. Testing every probe is
O(prims × probes); sorting the probes by their lowest x once makes each query two binary
searches and a window of the probes whose x range can reach the query's — all numpy, no
Python loop per probe or cell. Probes far wider than the typical one (more than
`_WIDE` × the median x width) are kept on a short "large" list that every query takes, so
one huge box does not widen every window.
"""

from __future__ import annotations

import numpy as np

from .arrays import FloatArray, FloatingArray, IntArray

_MIN_PROBES = 32  # below this a plain vectorised scan is as fast
_WIDE = 4.0


class ProbeGrid:
    """Candidate probes per query box: a superset of the ones that meet it, never fewer."""

    def __init__(self, lo: FloatArray, hi: FloatArray) -> None:
        self.count = len(lo)
        self.enabled = self.count >= _MIN_PROBES and np.isfinite(lo).all() and np.isfinite(hi).all()
        if not self.enabled:
            return
        width = hi[:, 0] - lo[:, 0]
        limit = _WIDE * max(float(np.median(width)), 1e-12)
        self.large = np.flatnonzero(width > limit)
        small = np.flatnonzero(width <= limit)
        self.order = small[np.argsort(lo[small, 0], kind="stable")]
        self.sorted_lo = np.ascontiguousarray(lo[self.order, 0])
        # Widened far beyond the rounding of hi − lo, so touching boxes are never missed.
        magnitude = float(max(np.abs(lo).max(), np.abs(hi).max()))
        self.reach = (float(width[small].max()) if len(small) else 0.0) * (1 + 1e-9) \
            + 1e-9 * magnitude

    def candidates(self, lo: FloatingArray, hi: FloatingArray) -> IntArray | None:
        """Probe indices that may meet [lo, hi] (in no particular order), or None: test all."""
        if not self.enabled:
            return None
        # A probe whose lowest x exceeds hi.x, or is below lo.x − reach (so its highest x is
        # below lo.x), cannot meet the box.
        first = np.searchsorted(self.sorted_lo, lo[0] - self.reach, "left")
        last = np.searchsorted(self.sorted_lo, hi[0], "right")
        window = self.order[first:last]
        return np.concatenate([window, self.large]) if len(self.large) else window
