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

_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def nearest_covered(covered: np.ndarray, texels: int) -> np.ndarray:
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
    source: np.ndarray = np.full((h + 2, stride), -1, dtype=index)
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


def pad(values: np.ndarray, covered: np.ndarray, texels: int,
        background) -> tuple[np.ndarray, np.ndarray]:
    """Fill uncovered texels of ``values`` (N, M, C) from the nearest covered texel.

    ``covered`` (N, M) bool marks the texels that hold real values; up to ``texels`` rings
    around them are filled (module docstring), the rest is set to ``background`` (C,) —
    for probe weights that is 0 for every probe and 1 for the sky, so an unfilled texel
    reads as "environment only", never as more light. Returns (padded values, (N, M) bool
    of the texels that hold a value: covered or padded).
    """
    out = np.array(values, order="C")
    return out, fill_in_place(out, covered, texels, background)


def fill_in_place(values: np.ndarray, covered: np.ndarray, texels: int, background) -> np.ndarray:
    """`pad` into ``values`` itself (C-contiguous (N, M, C)): only the uncovered texels are
    written, from covered ones, so no second texture exists. Returns the (N, M) bool of the
    texels that hold a value."""
    if not values.flags.c_contiguous:
        raise ValueError("fill_in_place needs a C-contiguous (N, M, C) array")
    h, w, c = values.shape
    source = nearest_covered(covered, texels).reshape(-1)
    flat = values.reshape(h * w, c)  # a view: C-contiguous
    padded = np.flatnonzero((source >= 0) & ~np.asarray(covered, dtype=bool).reshape(-1))
    flat[padded] = flat[source[padded]]  # sources are covered texels: none is overwritten
    flat[source < 0] = np.asarray(background, dtype=values.dtype).reshape(c)
    return (source >= 0).reshape(h, w)
