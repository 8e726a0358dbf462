"""UV rasterisation and padding (SPEC §5 texture mode), with hand-derived texels.

Texel (col, row) of an N × N texture has its centre at ((col + 0.5)/N, 1 − (row + 0.5)/N):
row 0 is the top. Every expected value below follows from that convention by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import usdprobe.core.padding as padding_module
import usdprobe.core.rasterise as rasterise_module
from usdprobe.core.padding import fill_in_place, nearest_covered, pad
from usdprobe.core.rasterise import RowBands, rasterise, texel_centres

UNIT_SQUARE = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], float)


def centres(n):
    u, v = texel_centres(n)
    return np.stack(np.broadcast_arrays(u[None, :], v[:, None]), axis=-1)  # (N, N, 2) [row, col]


def test_texel_centre_convention():
    u, v = texel_centres(4)
    np.testing.assert_allclose(u, [0.125, 0.375, 0.625, 0.875])
    np.testing.assert_allclose(v, [0.875, 0.625, 0.375, 0.125])  # row 0 is the top


def test_a_small_triangle_covers_exactly_its_texel():
    # Texel (col 2, row 1) of N = 4 has its centre at (0.625, 0.625); a triangle of side
    # 0.1 around it holds no other centre (they are 0.25 apart).
    tri = np.array([[[0.6, 0.6], [0.7, 0.6], [0.62, 0.7]]])
    r = rasterise(tri, 4)
    expected = np.full((4, 4), -1)
    expected[1, 2] = 0
    np.testing.assert_array_equal(r.triangle, expected)
    assert (r.texels, r.overlapping, r.outside, r.degenerate) == (1, 0, 0, 0)
    np.testing.assert_allclose(r.barycentric[1, 2] @ tri[0], [0.625, 0.625], atol=1e-12)


def test_unit_square_covers_every_texel_once_and_barycentrics_interpolate():
    # The diagonal u = v passes through the centres (col, N−1−col): the fill rule gives each
    # to exactly one of the two triangles, so nothing is counted as overlap.
    n = 16
    r = rasterise(UNIT_SQUARE, n)
    assert r.texels == n * n and r.overlapping == 0
    uv = np.einsum("rck,rckj->rcj", r.barycentric, UNIT_SQUARE[r.triangle])
    np.testing.assert_allclose(uv, centres(n), atol=1e-12)
    assert (r.barycentric >= 0).all()
    np.testing.assert_allclose(r.barycentric.sum(axis=-1), 1.0, atol=1e-12)
    # Centre strictly above the diagonal (v > u) is in triangle 1, below in triangle 0.
    c = centres(n)
    assert (r.triangle[c[..., 1] > c[..., 0]] == 1).all()
    assert (r.triangle[c[..., 1] < c[..., 0]] == 0).all()


@pytest.mark.parametrize("mirrored", [False, True])
def test_fan_around_a_texel_centre_covers_it_once(mirrored):
    # Four triangles meet at the centre of texel (col 1, row 1) of N = 4, (0.375, 0.625),
    # and share edges through other centres; each centre still belongs to one triangle.
    c = [0.375, 0.625]
    ring = [[0, 0], [1, 0], [1, 1], [0, 1]]
    tris = np.array([[c, ring[i], ring[(i + 1) % 4]] for i in range(4)], float)
    if mirrored:  # clockwise in UV (mirrored islands are common)
        tris = tris[:, ::-1]
    r = rasterise(tris, 4)
    assert r.texels == 16 and r.overlapping == 0
    uv = np.einsum("rck,rckj->rcj", r.barycentric, tris[r.triangle])
    np.testing.assert_allclose(uv, centres(4), atol=1e-12)


def test_shared_edges_of_a_fine_grid_never_overlap_or_leak():
    n, cells = 32, 7  # cell edges fall on and between centres irregularly
    g = np.linspace(0, 1, cells + 1)
    quads = [((g[i], g[j]), (g[i + 1], g[j]), (g[i + 1], g[j + 1]), (g[i], g[j + 1]))
             for j in range(cells) for i in range(cells)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], float)
    r = rasterise(tris, n)
    assert r.texels == n * n and r.overlapping == 0


def test_overlapping_islands_last_triangle_wins():
    # Squares [0, .5]² (triangles 0, 1) and [.25, .75]² (triangles 2, 3) at N = 8: centres
    # are k/8 + 1/16, so both cover u, v ∈ {0.3125, 0.4375}: 2 × 2 = 4 texels, rows 4–5
    # (v = 0.4375, 0.3125), cols 2–3.
    def square(lo, hi):
        return [[[lo, lo], [hi, lo], [hi, hi]], [[lo, lo], [hi, hi], [lo, hi]]]

    tris = np.array(square(0.0, 0.5) + square(0.25, 0.75), float)
    r = rasterise(tris, 8)
    assert r.overlapping == 4
    assert (r.triangle[4:6, 2:4] >= 2).all()  # the later square
    assert r.texels == 16 + 16 - 4
    # Identical triangles: every texel of the first is overlapped and the second owns it.
    twice = rasterise(np.concatenate([UNIT_SQUARE[:1], UNIT_SQUARE[:1]]), 8)
    once = rasterise(UNIT_SQUARE[:1], 8)
    assert twice.overlapping == once.texels
    np.testing.assert_array_equal(twice.triangle, np.where(once.covered, 1, -1))


def test_uvs_outside_the_unit_square_are_ignored_and_counted():
    outside = np.array([[[0.5, 0.5], [1.2, 0.5], [0.5, 0.9]],  # u > 1
                        [[0.1, 0.1], [0.2, -0.01], [0.2, 0.2]],  # v < 0
                        [[np.nan, 0.1], [0.2, 0.1], [0.2, 0.2]]])  # NaN
    r = rasterise(np.concatenate([outside, UNIT_SQUARE]), 4)
    assert r.outside == 3 and r.degenerate == 0
    assert r.texels == 16 and set(np.unique(r.triangle)) == {3, 4}


def test_degenerate_uv_triangles_are_ignored_and_counted():
    degenerate = np.array([[[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]],  # collinear through centres
                           [[0.3, 0.3], [0.3, 0.3], [0.8, 0.2]],  # repeated corner
                           [[0.4, 0.4], [0.4, 0.4], [0.4, 0.4]]])  # a point
    r = rasterise(degenerate, 8)
    assert (r.texels, r.degenerate, r.outside) == (0, 3, 0)
    assert (r.triangle == -1).all() and (r.barycentric == 0).all()


def test_no_triangles_and_bad_size():
    r = rasterise(np.zeros((0, 3, 2)), 3)
    assert r.texels == 0 and r.triangle.shape == (3, 3) and r.barycentric.shape == (3, 3, 3)
    with pytest.raises(ValueError, match="texture size 0"):
        rasterise(UNIT_SQUARE, 0)


def test_chunking_does_not_change_the_result(monkeypatch):
    rng = np.random.default_rng(3)
    tris = rng.uniform(0, 1, (200, 3, 2))  # random, overlapping
    whole = rasterise(tris, 64)
    monkeypatch.setattr(rasterise_module, "CHUNK_TEXELS", 37)
    chunked = rasterise(tris, 64)
    np.testing.assert_array_equal(chunked.triangle, whole.triangle)
    np.testing.assert_allclose(chunked.barycentric, whole.barycentric, atol=0)
    assert chunked.overlapping == whole.overlapping > 0


def test_random_triangles_agree_with_a_direct_barycentric_test():
    # Away from edges (|λ| > 1e-9) a centre is inside iff all barycentrics are > 0; the
    # winner is the highest index among the containing triangles.
    rng = np.random.default_rng(11)
    tris = rng.uniform(0, 1, (60, 3, 2))
    n = 48
    r = rasterise(tris, n)
    c = centres(n).reshape(-1, 2)
    a, b, cc = tris[:, 0], tris[:, 1], tris[:, 2]
    det = (b[:, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (cc[:, 0] - a[:, 0])
    l1 = ((c[:, None, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1])
          - (c[:, None, 1] - a[:, 1]) * (cc[:, 0] - a[:, 0])) / det
    l2 = ((b[:, 0] - a[:, 0]) * (c[:, None, 1] - a[:, 1])
          - (b[:, 1] - a[:, 1]) * (c[:, None, 0] - a[:, 0])) / det
    lam = np.stack([1 - l1 - l2, l1, l2], axis=-1)  # (texels, tris, 3)
    inside = (lam > 1e-9).all(axis=-1)
    clear = ~((np.abs(lam) <= 1e-9).any(axis=-1)).any(axis=1)
    expected = np.where(inside.any(axis=1), inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1), -1)
    got = r.triangle.reshape(-1)
    np.testing.assert_array_equal(got[clear], expected[clear])
    won = clear & (expected >= 0)
    np.testing.assert_allclose(r.barycentric.reshape(-1, 3)[won],
                               lam[won, expected[won]], atol=1e-9)
    assert clear.all()  # no random centre lies within 1e-9 of an edge: counts are exact
    assert r.overlapping == int((inside.sum(axis=1) > 1).sum()) > 0


# ---------------------------------------------------------------- small/span paths, brute force

def _grid_triangles(cells, flip=False):
    g = np.linspace(0, 1, cells + 1)
    quads = [((g[i], g[j]), (g[i + 1], g[j]), (g[i + 1], g[j + 1]), (g[i], g[j + 1]))
             for j in range(cells) for i in range(cells)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], float)
    return tris[:, ::-1] if flip else tris


def _brute_force(tris, n):
    """Every (texel, triangle) pair through the module's own edge functions: the owner per
    texel (highest index), the overlap count and the barycentrics, with no bounds at all."""
    t, on_edge, _, usable = rasterise_module._edge_terms(tris, n)
    cols, rows = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    x2, y2 = (cols.ravel() + 0.5) / n * 2.0, (1.0 - (rows.ravel() + 0.5) / n) * 2.0
    owner = np.full(n * n, -1)
    hits = np.zeros(n * n, int)
    bary = np.zeros((n * n, 3))
    for i in np.flatnonzero(usable):
        tt = np.repeat(t[:, i:i + 1], n * n, axis=1)
        edge = np.repeat(on_edge[:, i:i + 1], n * n, axis=1)
        inside, f = rasterise_module._inside(tt, edge, x2, y2)
        owner[inside] = i
        hits += inside
        bary[inside] = (f[:, inside] / f[:, inside].sum(axis=0)).T
    return owner.reshape(n, n), int((hits > 1).sum()), bary.reshape(n, n, 3)


@pytest.mark.parametrize("case", ["dense soup", "tiny soup", "mixed soup", "grid 16 on 16",
                                  "grid 23 on 16", "grid 32 on 16 flipped", "grid 11 on 16"])
def test_rasteriser_matches_a_brute_force_over_every_texel(case, monkeypatch):
    rng = np.random.default_rng(5)
    n = 16
    if case == "dense soup":  # triangles of about a texel: 0 to a few candidates each
        tris = rng.uniform(0, 1, (600, 1, 2)) + rng.uniform(-0.05, 0.05, (600, 3, 2))
    elif case == "tiny soup":
        tris = rng.uniform(0, 1, (3000, 1, 2)) + rng.uniform(-0.02, 0.02, (3000, 3, 2))
    elif case == "mixed soup":
        tris = np.concatenate([rng.uniform(0, 1, (20, 3, 2)),
                               rng.uniform(0, 1, (500, 1, 2)) + rng.uniform(-0.06, 0.06, (500, 3, 2))])
        tris = tris[rng.permutation(len(tris))]
    else:
        cells, flip = int(case.split()[1]), case.endswith("flipped")
        tris = _grid_triangles(cells, flip)
    tris = np.clip(tris, -0.01, 1.0)  # a few outside [0, 1]: ignored
    expected_owner, expected_overlap, expected_bary = _brute_force(tris, n)
    results = []
    for small, chunk in ((rasterise_module.SMALL_CANDIDATES, rasterise_module.CHUNK_TRIANGLES),
                         (0, 1 << 14), (10 ** 6, 7), (2, 33)):
        monkeypatch.setattr(rasterise_module, "SMALL_CANDIDATES", small)  # 0: all spans
        monkeypatch.setattr(rasterise_module, "CHUNK_TRIANGLES", chunk)
        r = rasterise(tris, n)
        np.testing.assert_array_equal(r.triangle, expected_owner)
        assert r.overlapping == expected_overlap
        np.testing.assert_allclose(r.barycentric, expected_bary, atol=1e-12)
        results.append(r)
    if case.startswith("grid"):  # a closed island: every centre exactly once
        assert results[0].texels == n * n and results[0].overlapping == 0
    # Which path a triangle takes never changes a bit.
    for r in results[1:]:
        np.testing.assert_array_equal(r.barycentric, results[0].barycentric)
        assert (r.outside, r.degenerate) == (results[0].outside, results[0].degenerate)
    # Without barycentrics the same triangles; `barycentrics` remakes the recorded ones bit
    # for bit (texture mode keeps only the triangles), from arrays and from indexed UVs.
    lean = rasterise(tris, n, barycentric=False)
    assert lean.barycentric is None
    np.testing.assert_array_equal(lean.triangle, results[0].triangle)
    texels = np.flatnonzero(lean.triangle.reshape(-1) >= 0)
    owner = lean.triangle.reshape(-1)[texels]
    remade = rasterise_module.barycentrics(tris, n, owner, texels)
    np.testing.assert_array_equal(remade, results[0].barycentric.reshape(-1, 3)[texels])
    pairs = np.ascontiguousarray(tris.reshape(-1, 2)).view(np.complex128).reshape(-1)
    indexed = rasterise_module.IndexedUVs(pairs, np.arange(len(pairs)).reshape(-1, 3))
    np.testing.assert_array_equal(rasterise_module.barycentrics(indexed, n, owner, texels), remade)


def test_texel_aligned_grid_puts_every_centre_on_a_shared_diagonal():
    # A 64 × 64 grid of quads on a 64² texture: every texel centre is the midpoint of a
    # quad's diagonal, exactly on the edge two triangles share; the fill rule gives each to
    # one of them (the same one for every quad), whichever way the triangles turn.
    n = 64
    for flip in (False, True):
        r = rasterise(_grid_triangles(n, flip), n)
        assert r.texels == n * n and r.overlapping == 0
        assert len(set(np.unique(r.triangle % 2))) == 1
        uv = np.einsum("rck,rckj->rcj", r.barycentric, _grid_triangles(n, flip)[r.triangle])
        np.testing.assert_allclose(uv, centres(n), atol=1e-12)


# ---------------------------------------------------------------- padding

def test_padding_grows_chessboard_rings_around_one_texel():
    covered = np.zeros((9, 9), bool)
    covered[4, 4] = True
    values = np.zeros((9, 9, 2))
    values[4, 4] = (0.7, 0.3)
    out, reached = pad(values, covered, 2, (0.0, 1.0))
    ring = np.zeros((9, 9), bool)
    ring[2:7, 2:7] = True  # chessboard distance ≤ 2
    np.testing.assert_array_equal(reached, ring)
    np.testing.assert_array_equal(out[ring], np.tile([0.7, 0.3], (25, 1)))
    np.testing.assert_array_equal(out[~ring], np.tile([0.0, 1.0], (81 - 25, 1)))


def test_padding_takes_the_nearest_covered_texel():
    # One row: covered at col 0 (value 1) and col 6 (value 2), 3 rings. Cols 1–2 are
    # nearer col 0, cols 4–5 nearer col 6; col 3 is 3 from both: the left neighbour
    # comes first in the tie order.
    covered = np.zeros((1, 7), bool)
    covered[0, [0, 6]] = True
    values = np.zeros((1, 7, 1))
    values[0, 0], values[0, 6] = 1.0, 2.0
    out, _ = pad(values, covered, 3, (9.0,))
    np.testing.assert_array_equal(out[0, :, 0], [1, 1, 1, 1, 2, 2, 2])


def test_padding_is_euclidean_nearest_not_first_reached():
    # Texel (2, 2) is at chessboard distance 2 from both (0, 0) and (0, 3), but its
    # Euclidean distance² is 8 to (0, 0) and 4 + 1 = 5 to (0, 3): it takes (0, 3).
    covered = np.zeros((5, 5), bool)
    covered[0, 0] = covered[0, 3] = True
    src = nearest_covered(covered, 2)
    assert src[2, 2] == 0 * 5 + 3
    assert src[2, 0] == 0  # (2, 0): distance² 4 to (0, 0), 13 to (0, 3)
    assert src[4, 4] == -1  # chessboard distance 4 > 2 rings


def test_padding_zero_and_nothing_covered():
    covered = np.zeros((3, 3), bool)
    covered[1, 1] = True
    values = np.full((3, 3, 1), 0.5)
    out, reached = pad(values, covered, 0, (1.0,))
    assert reached.sum() == 1 and out[1, 1, 0] == 0.5 and (out[reached == 0] == 1.0).all()
    out, reached = pad(values, np.zeros((3, 3), bool), 4, (1.0,))
    assert not reached.any() and (out == 1.0).all()
    with pytest.raises(ValueError, match="padding -1"):
        pad(values, covered, -1, (1.0,))


def test_padding_in_place_writes_only_uncovered_texels_and_leaves_the_input_of_pad_alone():
    # The texture bake pads its weights in place; `pad` copies. Same values either way, and
    # a covered texel whose value another texel takes is never overwritten first.
    rng = np.random.default_rng(3)
    covered = rng.random((12, 10)) < 0.2
    values = np.where(covered[..., None], rng.random((12, 10, 3)), 0.0)
    before = values.copy()
    out, reached = pad(values, covered, 2, (0.0, 0.0, 1.0))
    np.testing.assert_array_equal(values, before)
    in_place = values.copy()
    np.testing.assert_array_equal(fill_in_place(in_place, covered, 2, (0.0, 0.0, 1.0)), reached)
    np.testing.assert_array_equal(in_place, out)
    np.testing.assert_array_equal(in_place[covered], before[covered])
    with pytest.raises(ValueError, match="C-contiguous"):
        fill_in_place(values.transpose(1, 0, 2), covered.T, 2, (0.0, 0.0, 1.0))


def test_bands_of_rows_cover_bit_for_bit_as_the_whole_texture():
    """`RowBands` (texture mode beyond 1448²) gives every texel the owner `rasterise` gives,
    the same overlaps and the same ignored triangles, whatever the band height: triangles
    crossing bands, big and small ones, outside [0, 1] and of zero area."""
    rng = np.random.default_rng(1)
    for trial in range(60):
        n = int(rng.integers(1, 70))
        tris = rng.uniform(-0.05, 1.05, (int(rng.integers(0, 200)), 3, 2))
        if trial % 3 == 0:  # two big ones across every band, and one of zero area
            tris = np.concatenate([tris, UNIT_SQUARE, [[[0, 0], [0.5, 0.5], [1, 1]]]])
        whole = rasterise(tris, n, barycentric=False)
        bands = RowBands.of(tris, n, texels=int(rng.integers(1, 6000)))
        covers = [bands.cover(tris, b) for b in range(len(bands))]
        assert np.array_equal(np.concatenate([c.owner for c in covers]), whole.triangle), trial
        assert sum(c.overlapping for c in covers) == whole.overlapping
        assert sum(c.outside for c in covers) == whole.outside
        assert sum(c.degenerate for c in covers) == whole.degenerate


def test_padding_a_band_at_a_time_is_the_whole_texture_s(monkeypatch):
    """Each band finds its sources within ``texels`` rows of it: the same values and reach as
    one pass over the whole texture (`nearest_covered`), for any band height."""
    rng = np.random.default_rng(3)
    for trial in range(40):
        h, w = int(rng.integers(1, 60)), int(rng.integers(1, 60))
        covered = rng.random((h, w)) < rng.uniform(0, 0.2)
        values = rng.random((h, w, 3)).astype(np.float32)
        texels = int(rng.integers(0, 8))
        source = nearest_covered(covered, texels).reshape(-1)
        expected = values.copy().reshape(-1, 3)
        padded = np.flatnonzero((source >= 0) & ~covered.reshape(-1))
        expected[padded] = expected[source[padded]]
        expected[source < 0] = [0, 0, 1]
        monkeypatch.setattr(padding_module, "BAND_TEXELS", int(rng.integers(1, 200)))
        banded = values.copy()
        reached = fill_in_place(banded, covered, texels, [0, 0, 1])
        assert np.array_equal(banded.reshape(-1, 3), expected), trial
        assert np.array_equal(reached.reshape(-1), source >= 0)
