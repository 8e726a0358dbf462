"""Probe volumes in world space (SPEC §3): the box a probe influences, as plain numbers.

A `ProbeVolume` is built from the probe's local-to-world matrix and its schema values by
`probe_volume`; it knows nothing of USD. Both rotation modes share one representation: a
point's coordinates in the box frame are ``(p - origin) @ axes.T`` and the box spans
``[lo, hi]`` there. For ``ignore`` the frame is the world itself (origin 0, identity axes,
lo/hi the world AABB), so the weight is computed exactly as the URP shader does,
``min(p - boxMin, boxMax - p)``; for ``honor`` the frame is the probe's oriented box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .arrays import Array, FloatArray, FloatingArray
from .probe_fields import ProbeFields

ROTATION_MODES = ("ignore", "honor")
# --scale honor: USD's convention (a prim's transform applies to what it authors); ignore:
# Unity's (box size and offset are world units whatever the GameObject's scale).
SCALE_MODES = ("honor", "ignore")

# Rows of a transform whose pairwise |cos| exceeds this are sheared (not a rotation).
_SHEAR_TOLERANCE = 1e-6
_SHEARED = "transform is sheared: its rotation is ignored"


@dataclass(frozen=True, slots=True)
class ProbeVolume:
    """One probe's influence box in world space, with the values the rules rank by."""

    path: str
    importance: int
    blend_distance: float
    origin: FloatArray  # (3,) frame origin in world space
    axes: FloatArray  # (3, 3) rows: the frame's unit axes in world space
    lo: FloatArray  # (3,) box minimum in the frame
    hi: FloatArray  # (3,) box maximum in the frame
    aligned: bool  # frame is the world frame (rotation ignored or none present)
    fields: ProbeFields | None = None  # the probe as authored, for the SPEC §9 engine rules
    world_lo: FloatArray = field(init=False)  # (3,) world AABB of the box
    world_hi: FloatArray = field(init=False)
    volume: float = field(init=False)  # product of the three world sizes (CPU ranking key)
    diagonal_squared: float = field(init=False)  # |diagonal|², the shader's and Forward+'s size

    def __post_init__(self) -> None:
        if self.aligned:
            world_lo, world_hi = self.lo, self.hi
        else:
            centre = self.centre
            reach = np.abs(self.axes).T @ ((self.hi - self.lo) / 2)
            world_lo, world_hi = centre - reach, centre + reach
        size = self.hi - self.lo
        object.__setattr__(self, "world_lo", world_lo)
        object.__setattr__(self, "world_hi", world_hi)
        # (s0·s1)·s2 as np.prod multiplies, without its dispatch (a volume is made per probe)
        object.__setattr__(self, "volume", float(size[0] * size[1] * size[2]))
        object.__setattr__(self, "diagonal_squared", float(size @ size))

    @property
    def size(self) -> FloatArray:
        size: FloatArray = self.hi - self.lo
        return size

    @property
    def centre(self) -> FloatArray:
        centre: FloatArray = self.origin + ((self.lo + self.hi) / 2) @ self.axes
        return centre

    def to_frame(self, points: FloatingArray) -> FloatingArray:
        """World points (n, 3) in the box frame, where the box is ``[lo, hi]``."""
        if self.aligned:
            return points
        local: FloatArray = (self.axes @ (points.T - self.origin[:, None])).T
        return local


def box_distance(volume: ProbeVolume, points: FloatingArray) -> float:
    """The smallest distance from any of ``points`` (n, 3, world) to the probe's box, as
    oriented as the volume is (0 when a point is inside or on it; inf without points)."""
    if not len(points):
        return float("inf")
    local = volume.to_frame(np.asarray(points, dtype=np.float64))
    outside = np.maximum(np.maximum(volume.lo - local, local - volume.hi), 0.0)
    return float(np.sqrt(np.einsum("ij,ij->i", outside, outside).min()))


def aabb_gap(volume: ProbeVolume, lo: FloatingArray, hi: FloatingArray) -> float:
    """The distance between the box's world AABB and the AABB [lo, hi]: a lower bound of
    `box_distance` for points inside [lo, hi] (the box lies inside its AABB)."""
    gap = np.maximum(0.0, np.maximum(volume.world_lo - hi, lo - volume.world_hi))
    return float(np.linalg.norm(gap))


@dataclass(frozen=True, slots=True)
class VolumeIssue:
    """Why a probe takes no part, or was taken differently than authored."""

    path: str
    reason: str
    excluded: bool  # True: the probe takes no part in the bake


def probe_volume(
    path: str,
    matrix: Array,
    box_size: ArrayLike,
    box_offset: ArrayLike,
    importance: int,
    blend_distance: float,
    rotation: str = "ignore",
    fields: ProbeFields | None = None,
    scale_mode: str = "honor",
) -> tuple[ProbeVolume | None, VolumeIssue | None]:
    """The world volume of a probe (SPEC §3) and, when there is one, what is wrong with it:
    `probe_volumes` of one probe.

    ``matrix`` is the 4×4 local-to-world transform with row vectors, as Gf gives it.
    ``scale_mode="ignore"`` takes every sᵢ as 1 (box size and offset in world units, as
    Unity does); the axes of an oriented box are still M's normalised rows.
    Policies: a non-finite transform or box offset, or a box with a world size ≤ 0 (or NaN)
    on any axis, is excluded and reported;
    a negative blend distance is excluded and reported; with ``rotation="honor"`` a
    sheared transform is reported and its volume taken as with ``ignore``. ``fields`` (the
    probe as authored, SPEC §9) defaults to these arguments with the §9 fallbacks.
    """
    _check_modes(rotation, scale_mode)
    return probe_volumes([path], np.asarray(matrix, dtype=np.float64)[None], np.asarray(box_size)[None],
                         np.asarray(box_offset)[None], [importance], [blend_distance], rotation,
                         [fields], scale_mode)[0]


def _exclusion(path: str, m: FloatArray, box_offset: FloatArray, world_size: FloatArray,
               blend_distance: float) -> VolumeIssue:
    """Why a probe the batch found bad takes no part, in words (the first problem found)."""
    if not np.isfinite(m).all():  # (before the size: a NaN scale would be blamed on the box)
        return VolumeIssue(path, "its transform is not finite (a translate, rotate or "
                                 "scale holds inf or NaN)", True)
    if not np.isfinite(box_offset).all():
        offset = ", ".join(f"{v:g}" for v in box_offset)
        return VolumeIssue(path, f"boxOffset ({offset}) is not finite", True)
    if not np.all(np.isfinite(world_size)) or np.any(world_size <= 0):
        sizes = ", ".join(f"{v:g}" for v in world_size)
        return VolumeIssue(path, f"box size in world space is ({sizes}): every axis must be > 0", True)
    what = "is not a finite number" if not np.isfinite(blend_distance) else "is negative"
    return VolumeIssue(path, f"blendDistance {blend_distance:g} {what}; it must be "
                             "a distance ≥ 0", True)


def _check_modes(rotation: str, scale_mode: str) -> None:
    if rotation not in ROTATION_MODES:
        raise ValueError(f"unknown rotation mode {rotation!r}; available: {', '.join(ROTATION_MODES)}")
    if scale_mode not in SCALE_MODES:
        raise ValueError(f"unknown scale mode {scale_mode!r}; available: {', '.join(SCALE_MODES)}")


_ORIGIN = np.zeros(3)
_ORIGIN.flags.writeable = False
_IDENTITY = np.eye(3)
_IDENTITY.flags.writeable = False


def probe_volumes(
    paths: Sequence[str],
    matrices: Array,
    box_sizes: Array,
    box_offsets: Array,
    importances: Sequence[int],
    blend_distances: Sequence[float],
    rotation: str = "ignore",
    fields: Sequence[ProbeFields | None] | None = None,
    scale_mode: str = "honor",
) -> list[tuple[ProbeVolume | None, VolumeIssue | None]]:
    """The world volumes of many probes ((P, 4, 4) matrices, (P, 3) box sizes and offsets,
    P importances, blend distances and fields; the policies of `probe_volume`), in order:
    the arithmetic runs once over all of them."""
    if paths:  # (as probe_volume: a wrong mode is an error once there is a probe to take)
        _check_modes(rotation, scale_mode)
    count = len(paths)
    fields = [None] * count if fields is None else fields
    m = np.asarray(matrices, dtype=np.float64).reshape(count, 4, 4)
    sizes = np.asarray(box_sizes, dtype=np.float64).reshape(count, 3)
    offsets = np.asarray(box_offsets, dtype=np.float64).reshape(count, 3)
    blends = np.asarray(blend_distances, dtype=np.float64).reshape(count)
    rows, translation = m[:, :3, :3], m[:, 3, :3]
    row_lengths = np.linalg.norm(rows, axis=2)
    scale = row_lengths if scale_mode == "honor" else np.ones((count, 3))
    world_size = scale * sizes
    with np.errstate(invalid="ignore", over="ignore"):  # rows with an issue are redone below
        centre = translation + scale * offsets
        half = world_size / 2
        lo, hi = centre - half, centre + half
        bad = (~np.isfinite(m).all(axis=(1, 2)) | ~np.isfinite(offsets).all(axis=1)
               | ~np.isfinite(world_size).all(axis=1) | (world_size <= 0).any(axis=1)
               | ~np.isfinite(blends) | (blends < 0))
    oriented = np.zeros(count, dtype=bool)
    if rotation == "honor":
        with np.errstate(divide="ignore", invalid="ignore"):  # a zero row reads as sheared
            axes = rows / row_lengths[:, :, None]
            cosines = np.abs(axes @ axes.transpose(0, 2, 1) - np.eye(3))
            oriented = cosines.max(axis=(1, 2)) <= _SHEAR_TOLERANCE
            # boxOffset · M; with the scale ignored, the offset along the unit axes.
            origin = (offsets[:, None, :] @ (rows if scale_mode == "honor" else axes))[:, 0] \
                + translation
            low = -half
        for shared in (axes, origin, low, half):
            shared.flags.writeable = False
    for shared in (lo, hi):
        shared.flags.writeable = False  # rows are shared by the volumes
    out: list[tuple[ProbeVolume | None, VolumeIssue | None]] = []
    for i, path in enumerate(paths):
        if bad[i]:
            out.append((None, _exclusion(path, m[i], offsets[i], world_size[i], float(blends[i]))))
            continue
        probe = fields[i]
        if probe is None:
            probe = ProbeFields(m[i], sizes[i], offsets[i], float(blends[i]))
        if oriented[i]:
            out.append((ProbeVolume(path, int(importances[i]), float(blends[i]), origin[i],
                                    axes[i], low[i], half[i], aligned=False, fields=probe), None))
            continue
        issue = VolumeIssue(path, _SHEARED, False) if rotation == "honor" else None
        out.append((ProbeVolume(path, int(importances[i]), float(blends[i]), _ORIGIN, _IDENTITY,
                                lo[i], hi[i], aligned=True, fields=probe), issue))
    return out


def overlaps_aabb(volume: ProbeVolume, lo: FloatingArray, hi: FloatingArray) -> bool:
    """Whether the probe's box meets the world AABB [lo, hi] (closed intervals).

    Oriented boxes use the exact separating-axis test: the 3 world axes, the 3 box axes and
    their 9 cross products.
    """
    if np.any(volume.world_hi < lo) or np.any(volume.world_lo > hi):
        return False
    if volume.aligned:
        return True
    a_centre = (lo + hi) / 2
    a_half = (hi - lo) / 2
    b_centre = volume.centre
    b_half = (volume.hi - volume.lo) / 2
    b_axes = volume.axes
    axes = [np.eye(3)[i] for i in range(3)] + [b_axes[i] for i in range(3)]
    for i in range(3):
        for j in range(3):
            c = np.cross(np.eye(3)[i], b_axes[j])
            if c @ c > 1e-12:
                axes.append(c)
    d = b_centre - a_centre
    for axis in axes:
        ra = a_half @ np.abs(axis)
        rb = b_half @ np.abs(b_axes @ axis)
        if abs(d @ axis) > ra + rb:
            return False
    return True
