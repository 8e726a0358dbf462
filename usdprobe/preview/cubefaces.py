"""Where every texel of a cubemap image looks, and how much of the sphere it covers.

For each SPEC §6 layout, `texel_directions` gives the unit direction (in the probe's local
space, Y up) and the exact solid angle of every pixel of the image as stored; pixels outside
the faces of a cross get solid angle 0. Conventions are those of ``samples/make_samples.py``:
strips run +X −X +Y −Y +Z −Z; crosses put +Y on top, −Y below +Z, the middle row −X +Z +X
(−Z); the vertical cross stores −Z at the bottom rotated by 180°; within a face pixel (col,
row), row 0 at the top, has u = 2(col + 0.5)/N − 1, v = 2(row + 0.5)/N − 1 and looks along
the OpenGL cube-map direction (+X: (1, −v, −u), …); lat-long follows OpenEXR's LatLongMap.
A six-subimage cube file is taken as the six faces in strip order. The solid angles of a
whole image sum to 4π.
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


def latlong_texels(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(directions (h, w, 3), solid angles (h, w)) of a lat-long image (OpenEXR LatLongMap)."""
    lon = np.pi * (1.0 - 2.0 * (np.arange(width) + 0.5) / width)
    lat_edges = np.pi * (0.5 - np.arange(height + 1) / height)
    lat = np.pi * (0.5 - (np.arange(height) + 0.5) / height)
    lon_g, lat_g = np.meshgrid(lon, lat, indexing="xy")
    dirs = np.stack([np.sin(lon_g) * np.cos(lat_g), np.sin(lat_g), np.cos(lon_g) * np.cos(lat_g)],
                    axis=-1)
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
