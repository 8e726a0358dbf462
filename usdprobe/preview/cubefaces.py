"""Where every texel of a cubemap image looks, and how much of the sphere it covers.

For each SPEC §6 layout, `texel_directions` gives the unit direction (in the probe's local
space, Y up) and the exact solid angle of every pixel of the image as stored; pixels outside
the faces of a cross get solid angle 0. Conventions are those of ``samples/make_samples.py``:
strips run +X −X +Y −Y +Z −Z; crosses put +Y on top, −Y below +Z, the middle row −X +Z +X
(−Z); the vertical cross stores −Z at the bottom rotated by 180°; within a face pixel (col,
row), row 0 at the top, has u = 2(col + 0.5)/N − 1, v = 2(row + 0.5)/N − 1 and looks along
the OpenGL cube-map direction (+X: (1, −v, −u), …); lat-long follows OpenEXR's LatLongMap.
A six-subimage cube file is taken as the six faces in strip order. The solid angles of a
whole image sum to 4π. `direction_texels` is the inverse: the stored pixel a direction falls
in (``usdprobe cubemaps --latlong`` samples through it).
"""

from __future__ import annotations

import numpy as np

from ..source.cubemap import (
    CUBE_FILE,
    HORIZONTAL_CROSS,
    HORIZONTAL_STRIP,
    LAT_LONG,
    VERTICAL_CROSS,
    VERTICAL_STRIP,
)

FACE_ORDER = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

# (col, row) of each face's cell in the crosses, in FACE_ORDER.
_HORIZONTAL_CROSS_CELLS = ((2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1))
_VERTICAL_CROSS_CELLS = ((2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (1, 3))


def face_direction(face: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unnormalised directions (…, 3) of face coordinates u, v ∈ [−1, 1] on face ``face``."""
    one = np.ones_like(u)
    x, y, z = {
        0: (one, -v, -u), 1: (-one, -v, u),
        2: (u, one, v), 3: (u, -one, -v),
        4: (u, -v, one), 5: (-u, -v, -one),
    }[face]
    return np.stack([x, y, z], axis=-1)


def _face_solid_angle(n: int) -> np.ndarray:
    """Exact solid angle (n, n) of each texel of a cube face of n × n texels."""
    edges = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(edges, edges, indexing="xy")
    f = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return f[1:, 1:] - f[1:, :-1] - f[:-1, 1:] + f[:-1, :-1]


def face_texels(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (6, n, n, 3) unit, solid angles (6, n, n)) of the six faces, as stored
    unrotated in a strip: [face, row, col]."""
    centres = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    u, v = np.meshgrid(centres, centres, indexing="xy")  # u along columns, v along rows
    dirs = np.stack([face_direction(f, u, v) for f in range(6)])
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    omega = np.broadcast_to(_face_solid_angle(n), (6, n, n)).copy()
    return dirs, omega


def latlong_directions(width: int, height: int, first: int = 0,
                       last: int | None = None) -> np.ndarray:
    """Unit directions (rows × width, 3) of the texel centres of rows ``first`` … ``last`` − 1
    (default: all) of a W × H lat-long image (OpenEXR LatLongMap: lon = π(1 − 2(col + ½)/W),
    lat = π(½ − (row + ½)/H), direction (sin lon cos lat, sin lat, cos lon cos lat))."""
    last = height if last is None else last
    lon = np.pi * (1.0 - 2.0 * (np.arange(width) + 0.5) / width)
    lat = np.pi * (0.5 - (np.arange(first, last) + 0.5) / height)
    lon_g, lat_g = np.meshgrid(lon, lat, indexing="xy")
    return np.stack([np.sin(lon_g) * np.cos(lat_g), np.sin(lat_g),
                     np.cos(lon_g) * np.cos(lat_g)], axis=-1).reshape(-1, 3)


def latlong_texels(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (h, w, 3), solid angles (h, w)) of a lat-long image (OpenEXR LatLongMap)."""
    lat_edges = np.pi * (0.5 - np.arange(height + 1) / height)
    dirs = latlong_directions(width, height).reshape(height, width, 3)
    band = (np.sin(lat_edges[:-1]) - np.sin(lat_edges[1:])) * (2.0 * np.pi / width)
    return dirs, np.broadcast_to(band[:, None], (height, width)).copy()


def texel_directions(layout: str, width: int, height: int, face: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (height, width, 3), solid angles (height, width)) of an image as stored.

    ``layout`` and ``face`` are what `usdprobe.source.cubemap.classify_layout` returns. For a cube
    file (six subimages) the arrays are (6·face, face, …): the faces stacked as a 1:6 strip.
    """
    if layout == LAT_LONG:
        return latlong_texels(width, height)
    dirs, omega = face_texels(face)
    if layout in (VERTICAL_STRIP, CUBE_FILE):
        return dirs.reshape(6 * face, face, 3), omega.reshape(6 * face, face)
    if layout == HORIZONTAL_STRIP:
        return (dirs.transpose(1, 0, 2, 3).reshape(face, 6 * face, 3),
                omega.transpose(1, 0, 2).reshape(face, 6 * face))
    if layout not in (HORIZONTAL_CROSS, VERTICAL_CROSS):
        raise ValueError(f"unknown cubemap layout {layout!r}")
    cells = _HORIZONTAL_CROSS_CELLS if layout == HORIZONTAL_CROSS else _VERTICAL_CROSS_CELLS
    out_dirs = np.zeros((height, width, 3))
    out_omega = np.zeros((height, width))
    for f, (col, row) in enumerate(cells):
        d, o = dirs[f], omega[f]
        if layout == VERTICAL_CROSS and f == 5:  # stored rotated by 180° (make_samples.py)
            d, o = d[::-1, ::-1], o[::-1, ::-1]
        out_dirs[row * face:(row + 1) * face, col * face:(col + 1) * face] = d
        out_omega[row * face:(row + 1) * face, col * face:(col + 1) * face] = o
    return out_dirs, out_omega


def direction_faces(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(face (n,) in `FACE_ORDER`, u (n,), v (n,) ∈ [−1, 1]) of directions (n, 3): the face
    of the major axis (ties: the first of x, y, z) and its coordinates, the inverse of
    `face_direction` (+X: (1, −v, −u) → u = −z/x, v = −y/x; …)."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    axis = np.abs(d).argmax(axis=1)
    n = np.arange(len(d))
    major = d[n, axis]
    face = 2 * axis + (major < 0)
    t = np.abs(major)
    t = np.where(t > 0, t, 1.0)  # a zero direction: face +X, centre
    x, y, z = d[:, 0] / t, d[:, 1] / t, d[:, 2] / t
    u = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-z, z, x, x, x], -x)
    v = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-y, -y, z, -z, -y], -y)
    return face, np.clip(u, -1.0, 1.0), np.clip(v, -1.0, 1.0)


def direction_texels(layout: str, width: int, height: int, face: int,
                     directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows (n,), cols (n,)) of the stored pixel each direction (n, 3) falls in: the
    inverse of `texel_directions`, nearest texel (a direction exactly on a texel edge takes
    the texel after it, clamped to the face). A cube file's pixels are the faces stacked as
    a 1:6 strip, as `texel_directions` gives them."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if layout == LAT_LONG:
        norm = np.linalg.norm(d, axis=1)
        norm = np.where(norm > 0, norm, 1.0)
        lon = np.arctan2(d[:, 0], d[:, 2])  # OpenEXR LatLongMap: +Z at lon 0, +X at π/2
        lat = np.arcsin(np.clip(d[:, 1] / norm, -1.0, 1.0))
        cols = np.floor((1.0 - lon / np.pi) / 2.0 * width).astype(np.int64)
        rows = np.floor((0.5 - lat / np.pi) * height).astype(np.int64)
        return np.clip(rows, 0, height - 1), np.clip(cols, 0, width - 1)
    faces, u, v = direction_faces(d)
    col = np.clip(np.floor((u + 1.0) / 2.0 * face).astype(np.int64), 0, face - 1)
    row = np.clip(np.floor((v + 1.0) / 2.0 * face).astype(np.int64), 0, face - 1)
    if layout in (VERTICAL_STRIP, CUBE_FILE):
        return faces * face + row, col
    if layout == HORIZONTAL_STRIP:
        return row, faces * face + col
    if layout not in (HORIZONTAL_CROSS, VERTICAL_CROSS):
        raise ValueError(f"unknown cubemap layout {layout!r}")
    cells = np.array(_HORIZONTAL_CROSS_CELLS if layout == HORIZONTAL_CROSS else _VERTICAL_CROSS_CELLS)
    if layout == VERTICAL_CROSS:  # −Z is stored rotated by 180° (make_samples.py)
        flipped = faces == 5
        col = np.where(flipped, face - 1 - col, col)
        row = np.where(flipped, face - 1 - row, row)
    return cells[faces, 1] * face + row, cells[faces, 0] * face + col
