"""A probe as authored (SPEC §2 and §9): its transform and every schema value a rule reads.

`ProbeVolume` (SPEC §3) is the URP view of a probe; the §9 engine rules map the same probe
onto their own volumes (`usdprobe.core.engines.mapping`) from these fields, so each keeps
the transform, the box as authored and the six §9 properties with their fallbacks applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..tokens import FALLBACKS, RADIUS, WEIGHT
from .arrays import FloatArray

SHAPES = ("box", "sphere")
RADIUS_FALLBACK = float(FALLBACKS[RADIUS])  # type: ignore[arg-type]
WEIGHT_FALLBACK = float(FALLBACKS[WEIGHT])  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class ProbeFields:
    """One probe's local description. ``falloff`` None = not authored (each rule derives it).

    Values are stored as the bake uses them: an unknown shape is ``box``, ``weight`` is
    clamped into [0, 1] and ``falloff`` into (0, 1] (SPEC §9 RP019); a NaN falloff counts as
    not authored. ``blend_positive``/``blend_negative`` are the per-face blends (+X +Y +Z /
    −X −Y −Z), each face ``blend_distance`` when not authored.
    """

    matrix: FloatArray  # (4, 4) local-to-world, row vectors (Gf)
    box_size: FloatArray  # (3,) as authored, local units
    box_offset: FloatArray  # (3,)
    blend_distance: float
    shape: str = "box"
    radius: float = RADIUS_FALLBACK
    blend_positive: FloatArray | None = None
    blend_negative: FloatArray | None = None
    weight: float = WEIGHT_FALLBACK
    falloff: float | None = None
    intensity: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "matrix", np.asarray(self.matrix, dtype=np.float64).reshape(4, 4))
        set_(self, "box_size", np.asarray(self.box_size, dtype=np.float64).reshape(3))
        set_(self, "box_offset", np.asarray(self.box_offset, dtype=np.float64).reshape(3))
        if self.shape not in SHAPES:
            set_(self, "shape", "box")
        for name in ("blend_positive", "blend_negative"):
            value = getattr(self, name)
            value = np.array((self.blend_distance,) * 3) if value is None else \
                np.asarray(value, dtype=np.float64).reshape(3)
            set_(self, name, value)
        weight = float(self.weight)
        set_(self, "weight", min(max(weight, 0.0), 1.0) if math.isfinite(weight) else WEIGHT_FALLBACK)
        if self.falloff is not None:
            falloff = float(self.falloff)
            set_(self, "falloff", None if math.isnan(falloff) else min(falloff, 1.0))

    @property
    def sphere(self) -> bool:
        return self.shape == "sphere"

    def urp_box_size(self) -> FloatArray:
        """The box the box-only rules use: a sphere is its bounding box (2r, 2r, 2r)."""
        return np.full(3, 2.0 * self.radius) if self.sphere else self.box_size

    def digest_values(self) -> FloatArray:
        """Every value as one float array (for fingerprints: a change of any dirties)."""
        return np.concatenate([
            self.matrix.ravel(), self.box_size, self.box_offset, self.blend_positive,
            self.blend_negative,
            [self.blend_distance, float(self.sphere), self.radius, self.weight,
             np.nan if self.falloff is None else self.falloff, self.intensity]])
