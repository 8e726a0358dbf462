"""UV rasterisation: which UV triangle covers each texel centre, and where in it (SPEC §5).

Pure numpy. Texel (col, row) of an N × N texture has its centre at
``uv = ((col + 0.5) / N, 1 − (row + 0.5) / N)``: row 0 is the top of the image, as
``UsdUVTexture`` reads it. `rasterise` returns, per texel, the index of the covering
triangle (−1 when none) and the barycentric coordinates of the centre in it, so that any
per-corner quantity (world position, …) interpolates to the texel; or only the triangles,
and `barycentrics` remakes the coordinates of any texels later, bit for bit (texture mode
interpolates a chunk of texels at a time).

Coverage is decided with a consistent fill rule: the edge function of edge s → e at a centre
c is evaluated as ``d × (2c − (s + e))`` with ``d = e − s``, which is exactly (bit for bit)
antisymmetric in s and e, so two triangles sharing an edge see the same value with opposite
signs whichever way each traverses it; and a centre that lies exactly on an edge or a vertex
belongs to the triangle that contains the centre nudged by an infinitesimal (ε, ε²) — the
top-left rule of GPU rasterisers, stated as a perturbation. So a closed UV island covers
every centre exactly once, and only true overlaps count as overlaps.

Two paths compute the same edge functions with the same floating-point operations, so
which path a triangle takes never changes a result: triangles whose UV bounds hold at most
`SMALL_CANDIDATES` texel centres (all of them on dense meshes, where most hold 0 or 1) are
tested one candidate centre per pass, a chunk of triangles at once; larger ones are cut
into (triangle, row) spans whose centres are tested in chunks of texels.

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

from .arrays import Array, BoolArray, ComplexArray, FloatArray, IndexArray, IntArray
from .topology import UniformFans

# Triangles classified (and, when their bounds hold few centres, tested) per numpy pass:
# small enough that a pass's temporaries stay in cache, large enough that the per-pass
# Python overhead is negligible.
CHUNK_TRIANGLES = 1 << 14
# Triangles whose UV bounds hold at most this many candidate centres are tested one
# candidate per pass, all triangles of a chunk at once (the common case on dense meshes:
# 0 or 1 candidate); larger ones go through the span path below.
SMALL_CANDIDATES = 16
# Candidate texels (triangle × bounding-box texel) tested per numpy chunk on the span path:
# bounds memory (about 200 bytes per candidate: 50 MB) while keeping the per-chunk Python
# overhead negligible.
CHUNK_TEXELS = 1 << 18
# Candidate ranges are widened by this many texels: far more than the rounding of the
# range computation (≈ 1e-12 texels for UVs in [0, 1]), far less than a texel, so only
# centres the exact edge test may accept are tested.
_MARGIN = 1e-6


@dataclass(frozen=True, slots=True)
class Raster:
    """Per-texel coverage of an N × N texture by UV triangles.

    ``triangle`` (N, N) int64 holds the index of the covering triangle in the input, −1 for
    texels no triangle covers; ``barycentric`` (N, N, 3) float64 the weights of the
    triangle's three corners at the texel centre (zeros where uncovered), or None when not
    kept (`barycentrics` gives the same values for any texels later); ``overlapping``
    the number of texels covered by more than one triangle; ``outside`` and ``degenerate``
    the numbers of triangles ignored for UVs outside [0, 1] and for zero UV area.
    """

    size: int
    triangle: IntArray
    barycentric: FloatArray | None
    overlapping: int
    outside: int
    degenerate: int

    @property
    def covered(self) -> BoolArray:
        """(N, N) bool: the texels some triangle covers."""
        return self.triangle >= 0

    @property
    def texels(self) -> int:
        """How many texels are covered."""
        return int(np.count_nonzero(self.triangle >= 0))


def texel_centres(size: int) -> tuple[FloatArray, FloatArray]:
    """(u of each column (N,), v of each row (N,)) of the texel centres; row 0 is v ≈ 1."""
    centres = (np.arange(size, dtype=np.float64) + 0.5) / size
    return centres, 1.0 - centres


# Rows of the per-triangle table `_edge_terms` fills: per edge k (opposite corner k, from
# corner k+1 to corner k+2), d = e − s (_DU, _DV) and s + e (_SU, _SV); the triangle's
# orientation σ = sign(area) (_SIGMA); and the candidate range (_C0, _R0: first column and
# row, _W, _H: how many), as floats.
_DU, _DV, _SU, _SV = 0, 3, 6, 9
_SIGMA, _C0, _R0, _W, _H = 12, 13, 14, 15, 16
_ROWS = 17


def _edge_terms(uv: FloatArray, n: int) -> tuple[FloatArray, BoolArray, BoolArray, BoolArray]:
    """Per triangle of ``uv`` (m, 3, 2): the table (`_ROWS`, m) described above; (3, m) bool,
    whether a centre exactly on edge k belongs to the triangle; and (m,) bool masks
    ``in_unit`` (every UV in [0, 1], no NaN) and ``usable`` (in_unit and a nonzero area).

    The edge function of edge k at a centre (x, y), doubled, is
    ``g = du·(2y − sv) − dv·(2x − su)``: 2 × cross(d, c − midpoint), proportional to the
    barycentric of corner k, exactly negated when s and e swap (d negates exactly, s + e
    does not change), so a shared edge gives both neighbours one value. ``σ·g > 0`` inside.
    """
    m = len(uv)
    t = np.empty((_ROWS, m))
    u = [uv[:, i, 0] for i in range(3)]
    v = [uv[:, i, 1] for i in range(3)]
    for k in range(3):
        s, e = (k + 1) % 3, (k + 2) % 3
        np.subtract(u[e], u[s], out=t[_DU + k])
        np.subtract(v[e], v[s], out=t[_DV + k])
        np.add(u[s], u[e], out=t[_SU + k])
        np.add(v[s], v[e], out=t[_SV + k])
    # The area with the corner-0 formula (what ``degenerate`` counts), its sign σ.
    area2 = t[_DU + 2] * -t[_DV + 1] - t[_DV + 2] * -t[_DU + 1]
    np.sign(area2, out=t[_SIGMA])
    lo_u = np.minimum(np.minimum(u[0], u[1]), u[2])
    hi_u = np.maximum(np.maximum(u[0], u[1]), u[2])
    lo_v = np.minimum(np.minimum(v[0], v[1]), v[2])
    hi_v = np.maximum(np.maximum(v[0], v[1]), v[2])
    in_unit = (lo_u >= 0.0) & (hi_u <= 1.0) & (lo_v >= 0.0) & (hi_v <= 1.0)  # NaN: False
    usable = in_unit & (area2 != 0.0)
    # The texel centres inside the UV bounds (a hair wider): columns (col + 0.5)/N ∈ [lo_u,
    # hi_u], rows 1 − (row + 0.5)/N ∈ [lo_v, hi_v]; within [0, N − 1] for UVs in [0, 1].
    np.ceil(lo_u * n - (0.5 + _MARGIN), out=t[_C0])
    np.floor(hi_u * n - (0.5 - _MARGIN), out=t[_W])
    np.ceil((1.0 - hi_v) * n - (0.5 + _MARGIN), out=t[_R0])
    np.floor((1.0 - lo_v) * n - (0.5 - _MARGIN), out=t[_H])
    t[_W] -= t[_C0] - 1.0
    t[_H] -= t[_R0] - 1.0
    # Nudged by (ε, ε²), g changes by 2·cross(d, (ε, ε²)): the sign of −dv, or of du when
    # dv = 0; the centre is the triangle's when that agrees with σ.
    on_edge = np.empty((3, m), dtype=bool)
    for k in range(3):
        du, dv = t[_DU + k], t[_DV + k]
        np.greater(t[_SIGMA] * (du * (dv == 0.0) - dv), 0.0, out=on_edge[k])
    return t, on_edge, in_unit, usable


def _inside(t: FloatArray, on_edge: BoolArray, x2: FloatArray,
            y2: FloatArray) -> tuple[BoolArray, FloatArray]:
    """Whether the centre (x2/2, y2/2) of each triangle (column of ``t``) is inside it, and
    the three edge functions σ·g (3, m), ≥ 0 there (the barycentrics up to a factor)."""
    f = np.empty((3, len(x2)))
    inside = np.ones(len(x2), dtype=bool)
    for k in range(3):
        g = f[k]
        np.subtract(t[_DU + k] * (y2 - t[_SV + k]), t[_DV + k] * (x2 - t[_SU + k]), out=g)
        g *= t[_SIGMA]
        inside &= (g > 0.0) | ((g == 0.0) & on_edge[k])
    return inside, f


@dataclass(frozen=True, slots=True)
class IndexedUVs:
    """UV triangles (m, 3, 2) kept as the UV values and (m, 3) indices into them, gathered a
    chunk at a time: the whole (m, 3, 2) float64 array (48 bytes a triangle, 100 MB for
    2 M triangles) never exists. Indexing gives the same rows the full array would."""

    pairs: ComplexArray  # (v,) complex128 or complex64: one (u, v) pair per value
    lookup: IndexArray | UniformFans  # (m, 3) indices into pairs (or rows made on demand)

    def __len__(self) -> int:
        return len(self.lookup)

    def __getitem__(self, key: slice | IndexArray) -> FloatArray:
        # float32 pairs (UVs as stored) convert exactly, a chunk at a time.
        rows = self.pairs.take(self.lookup[key])
        return rows.view(rows.real.dtype).reshape(-1, 3, 2).astype(np.float64, copy=False)


def rasterise(uv_triangles: Array | IndexedUVs, size: int, barycentric: bool = True) -> Raster:
    """Cover the texel centres of an N × N texture (N = ``size``) with UV triangles (m, 3, 2).

    Works on chunks of triangles with numpy (small triangles: one candidate centre per
    pass; large ones: chunks of (triangle, row) spans); see the module docstring for the
    texel convention, the fill rule and the degenerate cases. ``barycentric=False`` keeps
    only the covering triangles (24 bytes a texel less; see `barycentrics`). `RowBands`
    covers the same texture a band of rows at a time, bit for bit.
    """
    if size < 1:
        raise ValueError(f"texture size {size} must be at least 1")
    uv = _as_uvs(uv_triangles)
    owner, bary, multi, outside, degenerate = _cover_rows(
        uv, size, None, 0, size, barycentric)
    n = size
    return Raster(size, owner.reshape(n, n), None if bary is None else bary.reshape(n, n, 3),
                  int(np.count_nonzero(multi)), outside, degenerate)


def _cover_rows(uv: FloatArray | IndexedUVs, n: int, ids: IntArray | None, r0: int, r1: int,
                barycentric: bool) -> tuple[IntArray, FloatArray | None, BoolArray, int, int]:
    """Cover rows ``r0`` ≤ row < ``r1`` with the triangles ``ids`` of ``uv`` (None: all):
    (owner, barycentrics or None, covered-more-than-once, both flat over the rows' texels;
    triangles outside [0, 1], of zero area)."""
    texels = (r1 - r0) * n
    owner = np.full(texels, -1, dtype=np.int64)
    bary = np.zeros((texels, 3), dtype=np.float64) if barycentric else None
    multi = np.zeros(texels, dtype=bool)
    outside = degenerate = 0
    big = []
    count_all = len(uv) if ids is None else len(ids)
    with np.errstate(invalid="ignore", over="ignore"):  # unusable triangles compute junk
        for first in range(0, count_all, CHUNK_TRIANGLES):
            chunk_ids = np.arange(first, min(first + CHUNK_TRIANGLES, count_all)) \
                if ids is None else ids[first:first + CHUNK_TRIANGLES]
            chunk = uv[first:first + CHUNK_TRIANGLES] if ids is None else uv[chunk_ids]
            t, on_edge, in_unit, usable = _edge_terms(chunk, n)
            outside += len(chunk) - int(np.count_nonzero(in_unit))
            degenerate += int(np.count_nonzero(in_unit)) - int(np.count_nonzero(usable))
            count = t[_W] * t[_H]
            some = usable & (t[_W] >= 1.0) & (t[_H] >= 1.0)
            small = some & (count <= SMALL_CANDIDATES)
            big.append(chunk_ids[np.flatnonzero(some & ~small)])
            _cover_small(n, chunk_ids, t, on_edge, small, owner, bary, multi, r0, r1)
    big_triangles = np.concatenate(big) if big else np.zeros(0, dtype=np.int64)
    if len(big_triangles):
        _cover_big(n, uv, big_triangles, owner, bary, multi, r0, r1)
    return owner, bary, multi, outside, degenerate


# Texels per band of `RowBands`: a band's raster (owner and overlap flags, 9 bytes a texel)
# and the span path's candidates (`CHUNK_TEXELS`) stay near 70 MB whatever the texture
# size; a texture of at most this many texels (1448²) is one band.
BAND_TEXELS = 1 << 21


@dataclass(frozen=True, slots=True)
class BandCover:
    """One band of a texture covered (`RowBands.cover`): ``owner`` (rows, N) int64, the
    covering triangle of each texel (−1 where none); how many of its texels more than one
    triangle covers; and the triangles ignored for UVs outside [0, 1] or zero area, counted
    once over all bands (in band 0)."""

    first_row: int
    owner: IntArray
    overlapping: int
    outside: int
    degenerate: int


@dataclass(frozen=True, slots=True)
class RowBands:
    """A texture's UV triangles sorted into bands of ``rows`` texture rows, so that it can be
    covered a band at a time (`cover`): the same owners and overlaps as `rasterise`, bit for
    bit, without a raster of the whole texture. ``order`` holds triangle indices grouped by
    band (ascending within each), ``starts`` where each band's begin; a triangle whose
    candidate rows cross bands is in each of them. A texture of one band is not sorted
    (``order`` None: every triangle, as `rasterise` takes them)."""

    size: int
    rows: int
    order: IntArray | None
    starts: IntArray
    outside: int
    degenerate: int

    @classmethod
    def of(cls, uv_triangles: Array | IndexedUVs, size: int,
           texels: int = BAND_TEXELS) -> RowBands:
        """The bands of about ``texels`` texels of an N × N texture (N = ``size``)."""
        if size < 1:
            raise ValueError(f"texture size {size} must be at least 1")
        uv = _as_uvs(uv_triangles)
        n = size
        rows = max(1, min(n, texels // n))
        bands = -(-n // rows)
        if bands == 1:
            return cls(size, n, None, np.array([0, len(uv)]), 0, 0)
        ids, first_band, last_band = [], [], []
        outside = degenerate = 0
        with np.errstate(invalid="ignore", over="ignore"):
            for first in range(0, len(uv), CHUNK_TRIANGLES):
                t, _, in_unit, usable = _edge_terms(uv[first:first + CHUNK_TRIANGLES], n)
                outside += len(in_unit) - int(np.count_nonzero(in_unit))
                degenerate += int(np.count_nonzero(in_unit)) - int(np.count_nonzero(usable))
                some = np.flatnonzero(usable & (t[_W] >= 1.0) & (t[_H] >= 1.0))
                top = np.clip(t[_R0, some], 0, n - 1).astype(np.int64)
                bottom = np.clip(t[_R0, some] + t[_H, some] - 1, 0, n - 1).astype(np.int64)
                ids.append((first + some).astype(np.int64))
                first_band.append(top // rows)
                last_band.append(bottom // rows)
        tri = np.concatenate(ids) if ids else np.zeros(0, dtype=np.int64)
        lo = np.concatenate(first_band) if ids else np.zeros(0, dtype=np.int64)
        spans = (np.concatenate(last_band) if ids else lo) - lo + 1
        # One entry per (triangle, band) it reaches, grouped by band; stable: ascending ids.
        band = np.repeat(lo, spans) + np.arange(int(spans.sum())) - np.repeat(np.cumsum(spans) - spans, spans)
        tri = np.repeat(tri, spans)
        by_band = np.argsort(band, kind="stable")
        order, band = tri[by_band], band[by_band]
        starts = np.searchsorted(band, np.arange(bands + 1))
        return cls(size, rows, order, starts, outside, degenerate)

    def __len__(self) -> int:
        return len(self.starts) - 1

    def band_rows(self, band: int) -> tuple[int, int]:
        """(first row, row after the last) of band ``band``."""
        return band * self.rows, min(self.size, (band + 1) * self.rows)

    def cover(self, uv_triangles: Array | IndexedUVs, band: int) -> BandCover:
        """Band ``band`` covered by its triangles."""
        r0, r1 = self.band_rows(band)
        ids = None if self.order is None else self.order[self.starts[band]:self.starts[band + 1]]
        owner, _, multi, outside, degenerate = _cover_rows(_as_uvs(uv_triangles), self.size, ids,
                                                           r0, r1, False)
        if self.order is not None:  # counted once, when the bands were made
            outside, degenerate = (self.outside, self.degenerate) if band == 0 else (0, 0)
        return BandCover(r0, owner.reshape(r1 - r0, self.size), int(np.count_nonzero(multi)),
                         outside, degenerate)


def _as_uvs(uv_triangles: Array | IndexedUVs) -> FloatArray | IndexedUVs:
    return uv_triangles if isinstance(uv_triangles, IndexedUVs) else \
        np.asarray(uv_triangles, dtype=np.float64).reshape(-1, 3, 2)


def barycentrics(uv_triangles: Array | IndexedUVs, size: int, triangle: IntArray,
                 texels: IntArray) -> FloatArray:
    """(t, 3) barycentrics of the centres of ``texels`` (flat indices row · N + col) in the
    triangles ``triangle`` (t,) that cover them: bit for bit what `rasterise` records there,
    since both paths evaluate the edge functions with these operations. Lets a caller keep
    only ``Raster.triangle`` and interpolate a chunk of texels at a time."""
    t, _, _, _ = _edge_terms(_as_uvs(uv_triangles)[triangle], size)
    row, col = np.divmod(texels, size)
    x2 = (col + 0.5) / size * 2.0
    y2 = (1.0 - (row + 0.5) / size) * 2.0
    f = np.empty((3, len(texels)))
    for k in range(3):  # σ · (du·(y2 − sv) − dv·(x2 − su)), as `_inside` and `_cover_spans`
        np.subtract(t[_DU + k] * (y2 - t[_SV + k]), t[_DV + k] * (x2 - t[_SU + k]), out=f[k])
        f[k] *= t[_SIGMA]
    total = f[0] + f[1] + f[2]
    return np.stack([f[0] / total, f[1] / total, f[2] / total], axis=1)


def _cover_small(n: int, ids: IntArray, t: FloatArray, on_edge: BoolArray, small: BoolArray,
                 owner: IntArray, bary: FloatArray | None, multi: BoolArray, r0: int = 0,
                 r1: int | None = None) -> None:
    """Test the bounding-box centres of the chunk's ``small`` triangles (``ids``: their
    indices in the input), one candidate (column offset, row offset) per pass, in rows
    ``r0`` ≤ row < ``r1`` (texel indices count from row ``r0``); the table is compressed to
    the triangles that have the candidate when they are few."""
    r1 = n if r1 is None else r1
    banded = r0 > 0 or r1 < n
    index: IntArray | None  # None: the table is not compressed
    index = np.flatnonzero(small)
    if not len(index):
        return
    mask: BoolArray | None = small  # None once the table is compressed to the small ones
    if len(index) < len(small) // 2:
        t, on_edge, mask = t[:, index], on_edge[:, index], None
    else:
        index = None
    width = t[_W] if mask is None else np.where(mask, t[_W], 0.0)
    height = t[_H] if mask is None else np.where(mask, t[_H], 0.0)
    pick: BoolArray | None  # None: every triangle of the (compressed) table has the candidate
    for dr in range(int(height.max())):
        for dc in range(int(width.max())):
            pick = (width > dc) & (height > dr)
            sub_t, sub_edge, sub_index = t, on_edge, index
            if dr or dc:
                chosen = np.flatnonzero(pick)
                if not len(chosen):
                    continue
                if len(chosen) < len(pick) // 2:
                    sub_t, sub_edge, pick = t[:, chosen], on_edge[:, chosen], None
                    sub_index = chosen if index is None else index[chosen]
            col, row = sub_t[_C0] + dc, sub_t[_R0] + dr
            inside, f = _inside(sub_t, sub_edge, (col + 0.5) / n * 2.0,
                                (1.0 - (row + 0.5) / n) * 2.0)
            if pick is not None:
                inside &= pick
            if banded:
                inside &= (row >= r0) & (row < r1)
            hit = np.flatnonzero(inside)
            if not len(hit):
                continue
            source = ids[hit if sub_index is None else sub_index[hit]]
            texel = ((row[hit] - r0) * n + col[hit]).astype(np.int64)
            _record(texel, source, f[:, hit], owner, bary, multi)


def _cover_big(n: int, uv: FloatArray | IndexedUVs, index: IntArray, owner: IntArray,
               bary: FloatArray | None, multi: BoolArray, r0: int = 0, r1: int | None = None) -> None:
    """The span path for the triangles ``index`` of ``uv`` whose bounds hold many centres,
    in rows ``r0`` ≤ row < ``r1`` (texel indices count from row ``r0``)."""
    r1 = n if r1 is None else r1
    t, on_edge, _, _ = _edge_terms(uv[index], n)
    col0, row0 = t[_C0].astype(np.int64), t[_R0].astype(np.int64)
    col1 = col0 + t[_W].astype(np.int64) - 1
    top = np.maximum(row0, r0)
    rows = np.maximum(np.minimum(row0 + t[_H].astype(np.int64), r1) - top, 0)
    span_tri = np.repeat(np.arange(len(index)), rows)
    span_row = top[span_tri] + np.arange(len(span_tri)) - np.repeat(np.cumsum(rows) - rows, rows)
    span_col0, span_col1 = _row_intervals(n, span_tri, span_row, t)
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
                         t, on_edge, index, owner, bary, multi, r0)


def _row_intervals(n: int, tri: IntArray, row: IntArray, t: FloatArray) -> tuple[IntArray, IntArray]:
    """Per (triangle, row) span, the columns whose centres can be inside: the interval where
    every edge function is ≥ 0, widened by `_MARGIN`. Edges closer to horizontal than
    1 : 10⁴ are left to the bounds (their crossing is ill-conditioned); for the others the
    rounding of the crossing is ≈ 1e-12 texels, so the margin never drops a centre that
    the exact test in `_cover_spans` would accept."""
    y2 = (1.0 - (row + 0.5) / n) * 2.0
    left = np.full(len(tri), -np.inf)
    right = np.full(len(tri), np.inf)
    for k in range(3):
        du, dv = t[_DU + k, tri], t[_DV + k, tri]
        slope = -t[_SIGMA, tri] * dv  # of σ·g in x
        steep = np.abs(dv) * 1e4 >= np.abs(du)
        cross = (t[_SU + k, tri] + du * (y2 - t[_SV + k, tri]) / np.where(dv != 0, dv, 1.0)) / 2
        left = np.where(steep & (slope > 0), np.maximum(left, cross), left)
        right = np.where(steep & (slope < 0), np.minimum(right, cross), right)
    first = np.ceil(np.clip(left, -1.0, 2.0) * n - 0.5 - _MARGIN)
    last = np.floor(np.clip(right, -1.0, 2.0) * n - 0.5 + _MARGIN)
    return first.astype(np.int64), last.astype(np.int64)


def _cover_spans(n: int, tri: IntArray, row: IntArray, col0: IntArray, width: IntArray, t: FloatArray,
                 on_edge: BoolArray, index: IntArray, owner: IntArray, bary: FloatArray | None,
                 multi: BoolArray, r0: int = 0) -> None:
    """Test one chunk of spans' texel centres and record the hits."""
    total = int(width.sum())
    col = np.repeat(col0 - (np.cumsum(width) - width), width) + np.arange(total)
    x2 = (col + 0.5) / n * 2.0
    y2 = (1.0 - (row + 0.5) / n) * 2.0
    inside = np.ones(total, dtype=bool)
    f = np.empty((3, total))
    sigma = np.repeat(t[_SIGMA, tri], width)
    for k in range(3):  # per span the row's part du·(2y − sv) is shared
        du, dv, su, sv = t[_DU + k, tri], t[_DV + k, tri], t[_SU + k, tri], t[_SV + k, tri]
        g = f[k]
        np.subtract(np.repeat(du * (y2 - sv), width),
                    np.repeat(dv, width) * (x2 - np.repeat(su, width)), out=g)
        g *= sigma
        inside &= (g > 0.0) | ((g == 0.0) & np.repeat(on_edge[k, tri], width))
    hit = np.flatnonzero(inside)
    if not len(hit):
        return
    span = np.repeat(np.arange(len(tri)), width)[hit]
    _record((row[span] - r0) * n + col[hit], index[tri[span]], f[:, hit], owner, bary, multi)


def _record(texel: IntArray, source: IntArray, f: FloatArray, owner: IntArray,
            bary: FloatArray | None, multi: BoolArray) -> None:
    """Record hits: texel, triangle index, edge functions (3, k). The highest triangle index
    wins a texel whatever the order hits arrive in; a texel hit more than once (in one
    call or over several) is an overlap."""
    before = owner[texel]
    owner[texel] = source
    if (before < 0).all() and (owner[texel] == source).all():  # fresh, distinct texels
        win = None
    else:
        owner[texel] = before
        np.maximum.at(owner, texel, source)
        win = owner[texel] == source
        multi[texel[(before >= 0) | ~win]] = True
        texel, f = texel[win], f[:, win]
    if bary is not None:
        total = f[0] + f[1] + f[2]
        bary[texel] = np.stack([f[0] / total, f[1] / total, f[2] / total], axis=1)
