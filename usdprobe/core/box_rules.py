"""What a rule that weighs each probe's box as it is (the `ProbeVolume`: URP's two rules, or a
new rule built on them) derives from a stage's probes: order keys read from the volumes, the
stage order they give, the boxes as reach, and a note on each sphere probe (box only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import FloatArray, IntArray
from .engines.mapping import CORNER_BITS, box_edges
from .order import KeyOrder, Keys
from .selection import ProbeSet
from .volumes import ProbeVolume, VolumeIssue, overlaps_aabb


@dataclass(frozen=True, slots=True)
class BoxProbes:
    """`usdprobe.core.choice.RuleProbes` of a box rule: the boxes as they are."""

    keys: tuple[Keys | None, ...]
    order: tuple[int, ...]
    rank: IntArray  # probe → its place in ``order``
    reach_lo: FloatArray
    reach_hi: FloatArray
    issues: tuple[VolumeIssue, ...]
    volumes: tuple[ProbeVolume, ...]

    def guide(self, index: int) -> FloatArray | None:
        return None  # the ProbeVolume's box is what the rule weighs

    def inner(self, index: int) -> FloatArray | None:
        """The box shrunk by the blend distance on every side: a = 1 where min(dᵢ) ≥ blend
        (blend 0: the whole box, faces included, SPEC §4); None when the blend meets in the
        middle (RP003: the probe never reaches 100 %)."""
        v = self.volumes[index]
        blend = max(v.blend_distance, 0.0)
        if blend > 0 and not np.all(v.hi - v.lo > 2 * blend):
            return None
        return box_edges(v.origin + (v.lo + blend + CORNER_BITS * (v.hi - v.lo - 2 * blend)) @ v.axes)

    def meet(self, a: int, b: int) -> bool:
        va, vb = self.volumes[a], self.volumes[b]
        return overlaps_aabb(va, vb.world_lo, vb.world_hi) if vb.aligned else \
            overlaps_aabb(vb, va.world_lo, va.world_hi)


@dataclass(frozen=True, slots=True)
class BoxOrder:
    """A box rule's order: which `ProbeVolume` attribute each key reads (``values``), and how
    the keys compare (``order``); ``name`` is the rule's (what it derives is kept per rule),
    ``describes`` how a sphere probe's note names it ("a urp rule")."""

    name: str
    order: KeyOrder
    values: tuple[str, ...]
    describes: str

    def keys(self, volume: ProbeVolume) -> Keys:
        return tuple(float(getattr(volume, name)) for name in self.values)

    def probes(self, probes: ProbeSet) -> BoxProbes:
        """The rule's view of ``probes``, made once per ProbeSet."""
        return probes.derived(self.name, self._derive)

    def _derive(self, probes: ProbeSet) -> BoxProbes:
        volumes = probes.volumes
        keys = tuple(self.keys(v) for v in volumes)
        order = tuple(self.order.sort(range(len(volumes)), keys.__getitem__,
                                      lambda i: volumes[i].path))
        rank = np.empty(len(order), dtype=np.int64)
        rank[list(order)] = np.arange(len(order))
        lo = np.array([v.world_lo for v in volumes]).reshape(-1, 3)
        hi = np.array([v.world_hi for v in volumes]).reshape(-1, 3)
        spheres = tuple(  # SPEC §9 RP016: a sphere probe bakes as its bounding box
            VolumeIssue(v.path, f"sphere probe under {self.describes} (box only): baked as its "
                                f"bounding box ({2 * v.fields.radius:g} on each side)", False)
            for v in volumes if v.fields is not None and v.fields.sphere)
        return BoxProbes(keys, order, rank, lo, hi, spheres, volumes)
