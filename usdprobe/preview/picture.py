"""A picture of a preview: orthographic top and front views side by side, with a legend.

Triangles are rasterised with their vertex colours by numpy in chunks (every triangle of a
chunk is expanded to the pixels of its screen bounding box at once, then a z-buffer keeps
the nearest), back faces culled so that a room shows its inside (a dollhouse cut-away: the
ceiling and the near wall face away from the camera). Probe boxes are outlined in their
colours on top; the legend names them. Colours come in the stage's rendering space and are
written as 8-bit sRGB with OpenImageIO. No USD here: the preview hands over plain arrays.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from ..errors import InputError
from .colourspaces import DEFAULT_RENDERING_SPACE, colour, convert_rgb

PANEL_WIDTH = 640  # pixels per view; the picture is two views wide
MIN_HEIGHT = 512
MARGIN = 36
_CHUNK_PIXELS = 1 << 22  # (triangle, pixel) pairs per rasterisation chunk: bounded memory
_CHUNK_TRIANGLES = 1 << 16  # triangles gathered, projected and culled at a time
BACKGROUND = np.array([0.85, 0.85, 0.85])  # linear: a light grey that neither palette nor sky is
INK = (0.1, 0.1, 0.1, 1.0)  # text, in display (sRGB) values

# (right, down, toward the viewer) of each view, per up axis.
_VIEWS = {
    "Y": (("top", (1, 0, 0), (0, 0, 1), (0, 1, 0)), ("front", (1, 0, 0), (0, -1, 0), (0, 0, 1))),
    "Z": (("top", (1, 0, 0), (0, -1, 0), (0, 0, 1)), ("front", (1, 0, 0), (0, 0, -1), (0, -1, 0))),
}


@dataclass(frozen=True, slots=True)
class PictureMesh:
    """World points (n, 3), triangles (m, 3) into them (counter-clockwise seen from the
    front) and a colour per point (n, 3: linear, in the rendering space). The corners are
    gathered a chunk of triangles at a time (`corner_chunks`): 144 bytes a triangle, 2.9 GB
    on ten million-point meshes, never exist whole."""

    points: np.ndarray
    triangles: np.ndarray
    colours: np.ndarray

    def corner_chunks(self, size: int):
        """(corners (k, 3, 3), corner colours (k, 3, 3)) of ``size`` triangles at a time."""
        for start in range(0, len(self.triangles), size):
            rows = self.triangles[start:start + size]
            yield self.points[rows], self.colours[rows]


@dataclass(frozen=True, slots=True)
class PictureBox:
    """A probe's outline: world line segments (m, 2, 3) — a box's 12 edges, a sphere's rings —
    its colour and its name."""

    segments: np.ndarray
    colour: np.ndarray  # (3,)
    label: str


def _view_basis(view) -> np.ndarray:
    _, right, down, toward = view
    return np.array([right, down, toward], dtype=np.float64)


def rasterise(triangles: np.ndarray, colours: np.ndarray, basis: np.ndarray, scale: float,
              origin: np.ndarray, image: np.ndarray, depth: np.ndarray) -> None:
    """Draw front-facing triangles into ``image`` (h, w, 3) with the z-buffer ``depth`` (h, w).

    ``basis`` rows are the view's right, down and toward-viewer axes; a world point p goes to
    pixel ((p·right − origin₀)·scale, (p·down − origin₁)·scale), nearer for larger p·toward.
    """
    if len(triangles) == 0:
        return
    view = triangles @ basis.T  # (m, 3, 3): screen right, screen down, toward viewer
    screen = np.empty_like(view)
    screen[..., 0] = (view[..., 0] - origin[0]) * scale
    screen[..., 1] = (view[..., 1] - origin[1]) * scale
    screen[..., 2] = view[..., 2]
    e1 = screen[:, 1, :2] - screen[:, 0, :2]
    e2 = screen[:, 2, :2] - screen[:, 0, :2]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # < 0: front-facing (screen y points down)
    keep = signed < -1e-12
    screen, colours, signed = screen[keep], colours[keep], signed[keep]
    h, w = depth.shape
    lo = np.ceil(screen[..., :2].min(axis=1) - 0.5).astype(np.int64)
    hi = np.floor(screen[..., :2].max(axis=1) - 0.5).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w - 1, h - 1])
    size = np.maximum(hi - lo + 1, 0)
    counts = size[:, 0] * size[:, 1]
    ends = np.cumsum(counts)
    first = 0
    while first < len(counts):
        # take triangles until the chunk holds _CHUNK_PIXELS pairs (at least one triangle)
        base = ends[first] - counts[first]
        last = max(first + 1, int(np.searchsorted(ends, base + _CHUNK_PIXELS, side="right")))
        _rasterise_chunk(screen[first:last], colours[first:last], signed[first:last],
                         lo[first:last], size[first:last], image, depth)
        first = last


def _rasterise_chunk(screen, colours, signed, lo, size, image, depth) -> None:
    counts = size[:, 0] * size[:, 1]
    total = int(counts.sum())
    if total == 0:
        return
    tri = np.repeat(np.arange(len(counts)), counts)
    offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = lo[tri, 0] + offset % size[tri, 0]
    iy = lo[tri, 1] + offset // size[tri, 0]
    px, py = ix + 0.5, iy + 0.5
    s = screen[tri]
    # barycentric weights from edge functions (the triangle's signed area is negative)
    w0 = ((s[:, 1, 0] - px) * (s[:, 2, 1] - py) - (s[:, 1, 1] - py) * (s[:, 2, 0] - px)) / signed[tri]
    w1 = ((s[:, 2, 0] - px) * (s[:, 0, 1] - py) - (s[:, 2, 1] - py) * (s[:, 0, 0] - px)) / signed[tri]
    w2 = 1.0 - w0 - w1
    inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
    bary = np.stack([w0, w1, w2], axis=1)[inside]
    tri, ix, iy = tri[inside], ix[inside], iy[inside]
    z = np.einsum("nk,nk->n", bary, s[inside][:, :, 2])
    flat = iy * depth.shape[1] + ix
    order = np.lexsort((-z, flat))  # per pixel, nearest first
    flat, z = flat[order], z[order]
    firsts = np.ones(len(flat), bool)
    firsts[1:] = flat[1:] != flat[:-1]
    flat, z, order = flat[firsts], z[firsts], order[firsts]
    nearer = z > depth.reshape(-1)[flat]
    flat, z, order = flat[nearer], z[nearer], order[nearer]
    rgb = np.einsum("nk,nkc->nc", bary[order], colours[tri[order]])
    depth.reshape(-1)[flat] = z
    image.reshape(-1, 3)[flat] = rgb


def draw_segments(image: np.ndarray, starts: np.ndarray, ends: np.ndarray, colour: np.ndarray,
                  thickness: int = 2) -> None:
    """Lines from pixel positions ``starts`` to ``ends`` (k, 2), ``thickness`` pixels wide."""
    h, w = image.shape[:2]
    lengths = np.ceil(np.linalg.norm(ends - starts, axis=1)).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(starts)), lengths)
    t = (np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)) / \
        np.maximum(lengths[seg] - 1, 1)
    points = starts[seg] + t[:, None] * (ends[seg] - starts[seg])
    for dx in range(thickness):
        for dy in range(thickness):
            x = np.floor(points[:, 0] - (thickness - 1) / 2 + dx).astype(np.int64)
            y = np.floor(points[:, 1] - (thickness - 1) / 2 + dy).astype(np.int64)
            ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
            image[y[ok], x[ok]] = colour


def _text(buf: oiio.ImageBuf, x: int, y: int, text: str, size: int = 15) -> bool:
    """Draw text with OIIO's bundled font; False when no font is available (then no text)."""
    return bool(oiio.ImageBufAlgo.render_text(buf, x, y, text, size, "", INK))


def render_picture(meshes: list[PictureMesh], boxes: list[PictureBox], path: str,
                   up_axis: str = "Y", colour_space: str = DEFAULT_RENDERING_SPACE,
                   legend_extra: tuple[tuple[str, np.ndarray], ...] = (),
                   title: str = "") -> tuple[int, int]:
    """Write the picture to ``path`` (any format OIIO writes; PNG is 8-bit sRGB). Returns (w, h)."""
    views = _VIEWS["Z" if up_axis == "Z" else "Y"]
    bases = [_view_basis(v) for v in views]

    def chunks():  # every mesh's triangles, in order, a chunk at a time
        for mesh in meshes:
            yield from mesh.corner_chunks(_CHUNK_TRIANGLES)

    # The views' extents over every corner and outline point (a point at the origin when
    # there is nothing to draw).
    lows = [np.full(3, np.inf) for _ in bases]
    highs = [np.full(3, -np.inf) for _ in bases]
    outlines = [b.segments.reshape(-1, 3) for b in boxes]
    drawn = False
    for points in itertools.chain((corners.reshape(-1, 3) for corners, _ in chunks()), outlines):
        if len(points):
            drawn = True
            for k, basis in enumerate(bases):
                seen = points @ basis.T
                lows[k] = np.minimum(lows[k], seen.min(axis=0))
                highs[k] = np.maximum(highs[k], seen.max(axis=0))
    if not drawn:
        lows, highs = [np.zeros(3) for _ in bases], [np.zeros(3) for _ in bases]
    extent_x = max(max(h[0] - lo[0] for lo, h in zip(lows, highs, strict=True)), 1e-9)
    extent_y = max(max(h[1] - lo[1] for lo, h in zip(lows, highs, strict=True)), 1e-9)
    scale = (PANEL_WIDTH - 2 * MARGIN) / extent_x
    panel_height = int(np.ceil(extent_y * scale)) + 2 * MARGIN
    if panel_height > 1.5 * PANEL_WIDTH:
        scale *= 1.5 * PANEL_WIDTH / panel_height
        panel_height = int(1.5 * PANEL_WIDTH)
    legend = [(b.label, b.colour) for b in boxes] + list(legend_extra)
    columns = 3
    legend_rows = -(-len(legend) // columns)
    legend_height = 24 * legend_rows + 16
    height = max(MIN_HEIGHT, panel_height + legend_height)
    width = 2 * PANEL_WIDTH
    image = np.empty((height, width, 3))
    image[:] = BACKGROUND
    for k, (basis, low, high) in enumerate(zip(bases, lows, highs, strict=True)):
        panel = np.empty((panel_height, PANEL_WIDTH, 3))
        panel[:] = BACKGROUND
        depth = np.full((panel_height, PANEL_WIDTH), -np.inf)
        centre = (low[:2] + high[:2]) / 2
        origin = centre - np.array([PANEL_WIDTH, panel_height]) / (2 * scale)
        for corners, corner_colours in chunks():
            rasterise(corners, corner_colours, basis, scale, origin, panel, depth)
        for box in boxes:
            screen = ((box.segments.reshape(-1, 3) @ basis.T)[:, :2] - origin) * scale
            draw_segments(panel, screen[0::2], screen[1::2], box.colour)
        image[:panel_height, k * PANEL_WIDTH:(k + 1) * PANEL_WIDTH] = panel
    # frame line between the views
    image[:panel_height, PANEL_WIDTH - 1:PANEL_WIDTH + 1] = 0.3
    display = np.clip(convert_rgb(image.reshape(-1, 3), colour_space, "lin_rec709_scene"), 0, 1)
    display = np.asarray(colour.cctf_encoding(display, function="sRGB")).reshape(height, width, 3)
    # legend swatches (display values), then the text
    cells = []
    for n, (label, rgb) in enumerate(legend):
        x = 16 + (n % columns) * (width - 32) // columns
        y = panel_height + 8 + 24 * (n // columns)
        swatch = np.clip(convert_rgb(np.asarray(rgb)[None], colour_space, "lin_rec709_scene"), 0, 1)
        display[y:y + 16, x:x + 28] = np.asarray(colour.cctf_encoding(swatch, function="sRGB"))[0]
        cells.append((x + 36, y + 13, label))
    buf = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, width, 0, height, 0, 1, 0, 3), display.astype(np.float32))
    for k, view in enumerate(views):
        _text(buf, k * PANEL_WIDTH + 10, 22, f"{view[0]} view" + (f" — {title}" if title and not k else ""))
    for x, y, label in cells:
        _text(buf, x, y, label, 14)
    out = oiio.ImageBuf(buf.spec())
    out.copy(buf, oiio.UINT8)
    if not out.write(path, oiio.UINT8):
        raise InputError(f"{path}: could not be written: {out.geterror() or oiio.geterror()}")
    return width, height
