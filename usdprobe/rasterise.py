"""UV rasterisation: which UV triangle covers each texel centre, and where in it (SPEC §5).

Pure numpy. Texel (col, row) of an N × N texture has its centre at
``uv = ((col + 0.5) / N, 1 − (row + 0.5) / N)``: row 0 is the top of the image, as
``UsdUVTexture`` reads it. `rasterise` returns, per texel, the index of the covering
triangle (−1 when none) and the barycentric coordinates of the centre in it, so that any
per-corner quantity (world position, …) interpolates to the texel.

Coverage is decided with a consistent fill rule: the edge function of an edge shared by two
triangles is evaluated from the same (canonically ordered) endpoints for both, and a centre
that lies exactly on an edge or a vertex belongs to the triangle that contains the centre
nudged by an infinitesimal (ε, ε²) — the top-left rule of GPU rasterisers, stated as a
perturbation. So a closed UV island covers every centre exactly once, and only true overlaps
count as overlaps.

Degenerate input, and what happens to it:

* a triangle with any UV outside [0, 1] (or NaN) is ignored and counted in ``outside``
  (UDIM tiles and wrapped UVs are not baked);
* a triangle of zero UV area is ignored and counted in ``degenerate``;
* overlapping UV islands: the triangle with the higher index (the later one) wins; the
  texels covered more than once are counted in ``overlapping``;
* no triangles: every texel is uncovered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Candidate texels (triangle × bounding-box texel) tested per numpy chunk: bounds memory
# (about 200 bytes per candidate) while keeping the per-chunk Python overhead negligible.
CHUNK_TEXELS = 1 << 20
# Candidate ranges are widened by this many texels: far more than the rounding of the
# range computation (≈ 1e-12 texels for UVs in [0, 1]), far less than a texel, so only
# centres the exact edge test may accept are tested.
_MARGIN = 1e-6


@dataclass(frozen=True, slots=True)
class Raster:
    """Per-texel coverage of an N × N texture by UV triangles.

    ``triangle`` (N, N) int64 holds the index of the covering triangle in the input, −1 for
    texels no triangle covers; ``barycentric`` (N, N, 3) float64 the weights of the
    triangle's three corners at the texel centre (zeros where uncovered); ``overlapping``
    the number of texels covered by more than one triangle; ``outside`` and ``degenerate``
    the numbers of triangles ignored for UVs outside [0, 1] and for zero UV area.
    """

    size: int
    triangle: np.ndarray
    barycentric: np.ndarray
    overlapping: int
    outside: int
    degenerate: int

    @property
    def covered(self) -> np.ndarray:
        """(N, N) bool: the texels some triangle covers."""
        return self.triangle >= 0

    @property
    def texels(self) -> int:
        """How many texels are covered."""
        return int(np.count_nonzero(self.triangle >= 0))


def texel_centres(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(u of each column (N,), v of each row (N,)) of the texel centres; row 0 is v ≈ 1."""
    centres = (np.arange(size, dtype=np.float64) + 0.5) / size
    return centres, 1.0 - centres


def _edge_functions(uv: np.ndarray, side: np.ndarray):
    """Per edge k (opposite corner k) and triangle: coefficients (A, B, C), each (3, m), of
    f = A·u + B·v + C, positive inside the triangle and proportional to the barycentric of
    corner k; and (3, m) bool, whether a centre exactly on the edge belongs to the triangle."""
    u = [np.ascontiguousarray(uv[:, i, 0]) for i in range(3)]
    v = [np.ascontiguousarray(uv[:, i, 1]) for i in range(3)]
    a, b, c = np.empty((3, len(uv))), np.empty((3, len(uv))), np.empty((3, len(uv)))
    on_edge = np.empty((3, len(uv)), dtype=bool)
    for k in range(3):
        su, sv, eu, ev = u[(k + 1) % 3], v[(k + 1) % 3], u[(k + 2) % 3], v[(k + 2) % 3]
        # Canonical order (lexicographic in u, then v) makes the shared edge of two
        # neighbours evaluate bit-identically, so a centre on it is in exactly one.
        forward = (su < eu) | ((su == eu) & (sv < ev))
        pu, pv = np.where(forward, su, eu), np.where(forward, sv, ev)
        du, dv = np.where(forward, eu, su) - pu, np.where(forward, ev, sv) - pv
        # ±1 factors are exact: the triangle's own sense and its orientation (inside > 0).
        sign = np.where(forward, side, -side)
        a[k] = -dv * sign
        b[k] = du * sign
        c[k] = (dv * pu - du * pv) * sign
        # Nudge by (ε, ε²): cross(d, (ε, ε²)) has the sign of −dv, or of du when dv = 0.
        nudge = np.where(dv != 0, -np.sign(dv), np.sign(du))
        on_edge[k] = nudge * sign > 0
    return a, b, c, on_edge


def rasterise(uv_triangles: np.ndarray, size: int) -> Raster:
    """Cover the texel centres of an N × N texture (N = ``size``) with UV triangles (m, 3, 2).

    Works on chunks of (triangle, bounding-box row) spans with numpy; see the module
    docstring for the texel convention, the fill rule and the degenerate cases.
    """
    if size < 1:
        raise ValueError(f"texture size {size} must be at least 1")
    uv = np.asarray(uv_triangles, dtype=np.float64).reshape(-1, 3, 2)
    n = size
    in_unit = np.all((uv >= 0.0) & (uv <= 1.0), axis=(1, 2))  # NaN compares False
    area2 = ((uv[:, 1, 0] - uv[:, 0, 0]) * (uv[:, 2, 1] - uv[:, 0, 1])
             - (uv[:, 1, 1] - uv[:, 0, 1]) * (uv[:, 2, 0] - uv[:, 0, 0]))
    usable = in_unit & (area2 != 0.0)
    outside = int(np.count_nonzero(~in_unit))
    degenerate = int(np.count_nonzero(in_unit & (area2 == 0.0)))

    owner = np.full(n * n, -1, dtype=np.int64)
    bary = np.zeros((3, n * n), dtype=np.float64)  # planes: scattered into contiguously
    multi = np.zeros(n * n, dtype=bool)

    index = np.flatnonzero(usable)
    lo, hi = uv[index].min(axis=1), uv[index].max(axis=1)
    # The texel centres inside each triangle's UV bounds (a hair wider); small triangles of
    # dense meshes often hold none and cost nothing further.
    col0 = np.clip(np.ceil(lo[:, 0] * n - 0.5 - _MARGIN), 0, n - 1).astype(np.int64)
    col1 = np.clip(np.floor(hi[:, 0] * n - 0.5 + _MARGIN), 0, n - 1).astype(np.int64)
    row0 = np.clip(np.ceil((1.0 - hi[:, 1]) * n - 0.5 - _MARGIN), 0, n - 1).astype(np.int64)
    row1 = np.clip(np.floor((1.0 - lo[:, 1]) * n - 0.5 + _MARGIN), 0, n - 1).astype(np.int64)
    rows = np.maximum(row1 - row0 + 1, 0) * (col1 >= col0)
    some = rows > 0
    index, col0, col1, row0, rows = index[some], col0[some], col1[some], row0[some], rows[some]
    if len(index):
        a, b, c, on_edge = _edge_functions(uv[index], np.sign(area2[index]))
        span_tri = np.repeat(np.arange(len(index)), rows)
        span_row = row0[span_tri] + np.arange(len(span_tri)) - np.repeat(np.cumsum(rows) - rows, rows)
        span_col0, span_col1 = _row_intervals(n, span_tri, span_row, a, b, c)
        span_col0 = np.maximum(span_col0, col0[span_tri])
        span_width = np.maximum(np.minimum(span_col1, col1[span_tri]) - span_col0 + 1, 0)
        keep = span_width > 0
        span_tri, span_row = span_tri[keep], span_row[keep]
        span_col0, span_width = span_col0[keep], span_width[keep]
        ends = np.cumsum(span_width)
        total = int(ends[-1]) if len(ends) else 0
        cuts = np.searchsorted(ends, np.arange(CHUNK_TEXELS, total, CHUNK_TEXELS), "right")
        bounds = np.concatenate([[0], cuts, [len(span_tri)]])
        for first, last in zip(bounds[:-1], bounds[1:], strict=True):
            if last > first:
                _cover_spans(n, span_tri[first:last], span_row[first:last],
                             span_col0[first:last], span_width[first:last],
                             (a, b, c, on_edge), index, owner, bary, multi)

    return Raster(size, owner.reshape(n, n), np.ascontiguousarray(bary.T).reshape(n, n, 3),
                  int(np.count_nonzero(multi)), outside, degenerate)


def _row_intervals(n, tri, row, a, b, c):
    """Per (triangle, row) span, the columns whose centres can be inside: the interval where
    every edge function is ≥ 0, widened by `_MARGIN`. The rounding of the intercept
    −(B·v + C)/A is ≈ 1e-16 once clipped to the texture, so the margin never drops a
    centre that the exact test in `_cover_spans` would accept."""
    y = 1.0 - (row + 0.5) / n
    left = np.full(len(tri), -np.inf)
    right = np.full(len(tri), np.inf)
    for k in range(3):
        slope = a[k, tri]
        cross = -(b[k, tri] * y + c[k, tri]) / np.where(slope != 0, slope, 1.0)
        left = np.where(slope > 0, np.maximum(left, cross), left)
        right = np.where(slope < 0, np.minimum(right, cross), right)
    first = np.ceil(np.clip(left, -1.0, 2.0) * n - 0.5 - _MARGIN)
    last = np.floor(np.clip(right, -1.0, 2.0) * n - 0.5 + _MARGIN)
    return first.astype(np.int64), last.astype(np.int64)


def _cover_spans(n, tri, row, col0, width, edges, index, owner, bary, multi):
    """Test one chunk of spans' texel centres and record the hits (later triangles win)."""
    a, b, c, on_edge = edges
    total = int(width.sum())
    col = np.repeat(col0 - (np.cumsum(width) - width), width) + np.arange(total)
    x = (col + 0.5) / n
    y = 1.0 - (row + 0.5) / n
    inside = np.ones(total, dtype=bool)
    f = np.empty((3, total))
    for k in range(3):  # per span the row's part B·v + C is shared; per texel add A·u
        fk = np.repeat(a[k, tri], width) * x + np.repeat(b[k, tri] * y + c[k, tri], width)
        inside &= (fk > 0) | ((fk == 0) & np.repeat(on_edge[k, tri], width))
        f[k] = fk
    if not inside.any():
        return
    hit = np.flatnonzero(inside)
    span = np.repeat(np.arange(len(tri)), width)[hit]
    texel = row[span] * n + col[hit]
    source = index[tri[span]]
    f = f[:, hit]
    before = owner[texel]
    # A texel hit twice in one chunk, or hit again after an earlier chunk, is an overlap;
    # the highest triangle index wins (chunks run in triangle order).
    np.maximum.at(owner, texel, source)
    win = owner[texel] == source
    multi[texel[(before >= 0) | ~win]] = True
    if win.all():
        bary[:, texel] = f / f.sum(axis=0)
    else:
        fw = f[:, win]
        bary[:, texel[win]] = fw / fw.sum(axis=0)
