"""A renderable prim as plain arrays: world points, triangles and bounds, no USD."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class Surface:
    """The geometry the rules see for one prim at one time.

    ``points`` are world-space (n, 3) float64; ``triangles`` index them (m, 3), fan
    triangulated with holes removed; ``lo``/``hi`` are the world AABB of the points.
    """

    path: str
    points: np.ndarray
    triangles: np.ndarray
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if len(self.points):
            lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        else:  # empty bounds: no box can meet them
            lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def triangle_corners(self) -> np.ndarray:
        """World triangles (m, 3, 3)."""
        return self.points[self.triangles]
