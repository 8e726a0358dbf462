"""A uniform grid over probe boxes, so a prim meets only the probes near it (no pxr).

Selection asks, for every prim, which probe boxes meet its bounds. Testing every probe is
O(prims × probes); the grid makes it O(prims × probes nearby). Cells are about the median
probe size; a probe spanning more than `_MAX_CELLS_PER_PROBE` cells is kept on a short
"large" list that every query tests instead of filling the grid.
"""

from __future__ import annotations

import numpy as np

_MIN_PROBES = 32  # below this a plain vectorised scan is as fast
_MAX_CELLS_PER_PROBE = 64
_MAX_CELLS_PER_QUERY = 512  # a larger query falls back to the scan


class ProbeGrid:
    """Candidate probes per query box: a superset of the ones that meet it, never fewer."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.count = len(lo)
        self.enabled = self.count >= _MIN_PROBES and np.isfinite(lo).all() and np.isfinite(hi).all()
        if not self.enabled:
            return
        self.origin = lo.min(axis=0)
        extent = hi.max(axis=0) - self.origin
        self.cell = np.maximum(np.median(hi - lo, axis=0), np.maximum(extent, 1e-9) / 1024)
        first = self._cell_of(lo)
        last = self._cell_of(hi)
        spans = np.prod(last - first + 1, axis=1)
        self.large = np.flatnonzero(spans > _MAX_CELLS_PER_PROBE)
        cells: dict[tuple[int, int, int], list[int]] = {}
        for probe in np.flatnonzero(spans <= _MAX_CELLS_PER_PROBE):  # a loop per probe, once
            (x0, y0, z0), (x1, y1, z1) = first[probe], last[probe]
            for x in range(x0, x1 + 1):
                for y in range(y0, y1 + 1):
                    for z in range(z0, z1 + 1):
                        cells.setdefault((x, y, z), []).append(int(probe))
        self.cells = {key: np.array(value) for key, value in cells.items()}

    def _cell_of(self, points: np.ndarray) -> np.ndarray:
        return np.floor((points - self.origin) / self.cell).astype(np.int64)

    def candidates(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """Probe indices that may meet [lo, hi], or None: test them all."""
        if not self.enabled:
            return None
        (x0, y0, z0), (x1, y1, z1) = self._cell_of(lo), self._cell_of(hi)
        if (x1 - x0 + 1) * (y1 - y0 + 1) * (z1 - z0 + 1) > _MAX_CELLS_PER_QUERY:
            return None
        found = [self.large]
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                for z in range(z0, z1 + 1):
                    hit = self.cells.get((x, y, z))
                    if hit is not None:
                        found.append(hit)
        return np.unique(np.concatenate(found)) if len(found) > 1 else self.large
