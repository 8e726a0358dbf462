"""Texture padding: uncovered texels take the value of the nearest covered texel (SPEC §5).

Pure numpy. Bilinear filtering and mip-maps read texels outside the UV islands; padding
extends every island outwards so those reads see the island's own values instead of the
background. The fill grows in rings: ring r holds the uncovered texels at chessboard
(8-neighbour) distance r from the covered ones, for r = 1 … ``texels``. Each ring is filled
in one vectorised step; a texel takes the value of the covered texel nearest to it
(Euclidean, in texel units) among those its already-filled 8 neighbours carry, with ties
going to the first neighbour in the order up-left, up, up-right, left, right, down-left,
down, down-right — deterministic, and the exact nearest covered texel in all but rare
diagonal ties. Texels beyond the padding keep ``background``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .arrays import Array, BoolArray, IndexArray

_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def nearest_covered(covered: BoolArray, texels: int) -> IndexArray:
    """(N, M) int32 (int64 past 2³¹ texels): per texel the flat index (row · M + col) of the
    covered texel whose value it takes — itself when covered — or −1 beyond ``texels`` rings
    of padding."""
    covered = np.asarray(covered, dtype=bool)
    if texels < 0:
        raise ValueError(f"padding {texels} must be ≥ 0 texels")
    h, w = covered.shape
    stride = w + 2
    # A one-texel border of −1 ("never filled") lets neighbours be plain flat offsets.
    index = np.int32 if h * w < 2 ** 31 else np.int64  # half the memory of int64 indices
    source: IndexArray = np.full((h + 2, stride), -1, dtype=index)
    source[1:-1, 1:-1] = np.where(covered, np.arange(h * w, dtype=index).reshape(h, w), -1)
    flat = source.reshape(-1)
    interior = np.zeros((h + 2, stride), dtype=bool)
    interior[1:-1, 1:-1] = True
    offsets = np.array([dy * stride + dx for dy, dx in _NEIGHBOURS])
    for _ in range(texels):
        filled = source >= 0
        grown = np.zeros_like(filled)
        for dy, dx in _NEIGHBOURS:  # 8-neighbour dilation by shifted views
            grown[max(dy, 0):h + 2 + min(dy, 0), max(dx, 0):stride + min(dx, 0)] |= \
                filled[max(-dy, 0):h + 2 + min(-dy, 0), max(-dx, 0):stride + min(-dx, 0)]
        ring = np.flatnonzero(grown & ~filled & interior)
        if not len(ring):
            break
        ring_row, ring_col = ring // stride - 1, ring % stride - 1
        best = np.full(len(ring), -1, dtype=index)
        best_d = np.full(len(ring), np.inf)
        for offset in offsets:  # all gathers read the previous ring's state
            s = flat[ring + offset]
            d = np.where(s >= 0, (ring_row - s // w) ** 2 + (ring_col - s % w) ** 2, np.inf)
            better = d < best_d
            best = np.where(better, s, best)
            best_d = np.where(better, d, best_d)
        flat[ring] = best
    return source[1:-1, 1:-1].copy()


def pad(values: Array, covered: BoolArray, texels: int,
        background: ArrayLike) -> tuple[Array, BoolArray]:
    """Fill uncovered texels of ``values`` (N, M, C) from the nearest covered texel.

    ``covered`` (N, M) bool marks the texels that hold real values; up to ``texels`` rings
    around them are filled (module docstring), the rest is set to ``background`` (C,) —
    for probe weights that is 0 for every probe and 1 for the sky, so an unfilled texel
    reads as "environment only", never as more light. Returns (padded values, (N, M) bool
    of the texels that hold a value: covered or padded).
    """
    out = np.array(values, order="C")
    return out, fill_in_place(out, covered, texels, background)


def fill_in_place(values: Array, covered: BoolArray, texels: int, background: ArrayLike) -> BoolArray:
    """`pad` into ``values`` itself (C-contiguous (N, M, C)): only the uncovered texels are
    written, from covered ones, so no second texture exists. Returns the (N, M) bool of the
    texels that hold a value."""
    reached = np.zeros(np.shape(covered), dtype=bool)
    _fill_bands(values, covered, texels, background, reached)
    return reached


def fill_counted(values: Array, covered: BoolArray, texels: int, background: ArrayLike) -> int:
    """`fill_in_place`, returning only how many texels hold a value (covered or padded): no
    array the size of the texture beyond ``values`` and ``covered``."""
    return _fill_bands(values, covered, texels, background, None)


# Texels padded per pass (about 12 bytes a texel of temporaries): each pass finds the sources
# of its rows in those rows and ``texels`` rows either side (a texel's source is at most
# ``texels`` rings away, and so is every texel its rings pass through), so passes give
# exactly the whole-texture result.
BAND_TEXELS = 1 << 20


def _fill_bands(values: Array, covered: BoolArray, texels: int, background: ArrayLike,
                reached: BoolArray | None) -> int:
    if not values.flags.c_contiguous:
        raise ValueError("fill_in_place needs a C-contiguous (N, M, C) array")
    if texels < 0:
        raise ValueError(f"padding {texels} must be ≥ 0 texels")
    h, w, c = values.shape
    covered = np.asarray(covered, dtype=bool)
    flat = values.reshape(h * w, c)  # a view: C-contiguous
    fill = np.asarray(background, dtype=values.dtype).reshape(c)
    halo = min(texels, h)
    rows = max(1, BAND_TEXELS // max(w, 1), 2 * halo)  # halos at most double the work
    count = 0
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        top, bottom = max(0, r0 - halo), min(h, r1 + halo)
        local = nearest_covered(covered[top:bottom], texels)[r0 - top:r1 - top].reshape(-1)
        found = local >= 0
        band = flat[r0 * w:r1 * w]  # a view
        padded = np.flatnonzero(found & ~covered[r0:r1].reshape(-1))
        # Sources are covered texels (none is overwritten), found in the window's rows.
        band[padded] = flat[local[padded].astype(np.int64) + top * w]
        band[~found] = fill
        count += int(np.count_nonzero(found))
        if reached is not None:
            reached[r0:r1] = found.reshape(r1 - r0, w)
    return count
