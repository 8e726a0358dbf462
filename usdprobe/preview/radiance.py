"""What a surface would reflect: the irradiance of an environment image in a normal direction.

An environment (a probe's cubemap or a DomeLight texture, in any SPEC §6 layout) is projected
once onto nine spherical-harmonic coefficients, each texel weighted by its exact solid angle
(`usdprobe.preview.cubefaces`); the irradiance in a normal direction n is then the Ramamoorthi &
Hanrahan (2001) cosine convolution E(n) = Σ Â_l L_lm Y_lm(n), with Â = (π, 2π/3, π/4). For
an environment of constant radiance L, E = π·L in every direction (exact with SH9).

The preview shows ``E / π``: the radiance a white Lambertian surface would send back, so a
constant cubemap of value L shows as L (times the probe's intensity). Values are linear;
images in an encoded space (an sRGB PNG) are decoded before they are integrated and the
primaries converted to the stage's rendering space afterwards (colour-science).

Images of more than `PREVIEW_LIMIT_PIXELS` are refused from their header, before a pixel is
decoded (the projection holds about 100 bytes a pixel).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from ..core.surface import BLOCK_POINTS
from ..source.cubemap import CUBE_FILE, CubemapError, read_header
from .colourspaces import convert_rgb, decode_to_linear
from .cubefaces import texel_directions

# Ramamoorthi & Hanrahan 2001, "An Efficient Representation for Irradiance Environment Maps".
_BAND_OF = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
_CONVOLUTION = np.array([np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0])[_BAND_OF]
_Y00 = 0.5 * np.sqrt(1.0 / np.pi)
_Y1 = np.sqrt(3.0 / (4.0 * np.pi))
_Y2 = 0.5 * np.sqrt(15.0 / np.pi)
_Y20 = 0.25 * np.sqrt(5.0 / np.pi)
_Y22 = 0.25 * np.sqrt(15.0 / np.pi)

# The largest environment image (pixels, all subimages) the radiance preview reads: 4096 ×
# 4096, e.g. a 4096 × 2048 lat-long or a cross of 1024-pixel faces. Bigger ones are refused
# with one line (the sky shows instead); the projection holds ~100 bytes a pixel (1.7 GB
# at the limit, of pixels, directions and solid angles), and SH9 needs far fewer texels.
PREVIEW_LIMIT_PIXELS = 1 << 24


def sh9_basis(directions: np.ndarray) -> np.ndarray:
    """The nine real SH basis functions (n, 9) at unit directions (n, 3)."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack([
        np.full_like(x, _Y00),
        _Y1 * y, _Y1 * z, _Y1 * x,
        _Y2 * x * y, _Y2 * y * z, _Y20 * (3.0 * z * z - 1.0),
        _Y2 * x * z, _Y22 * (x * x - y * y),
    ], axis=1)


@dataclass(frozen=True, slots=True)
class Environment:
    """An environment as SH9 radiance coefficients (9, 3), linear, in ``colour_space``."""

    coefficients: np.ndarray
    colour_space: str

    def irradiance(self, normals: np.ndarray) -> np.ndarray:
        """E(n) (n, 3) for unit normals (n, 3); a constant environment L gives π·L."""
        return (sh9_basis(normals) * _CONVOLUTION) @ self.coefficients

    def reflected(self, normals: np.ndarray) -> np.ndarray:
        """E(n) / π (n, 3): what a white diffuse surface facing n shows (≥ 0); per normal, so
        a big mesh goes `BLOCK_POINTS` normals at a time (its (n, 9) basis was 72 MB per
        million points, page-faulted anew for every probe)."""
        normals = np.asarray(normals)
        if len(normals) <= BLOCK_POINTS:
            return np.clip(self.irradiance(normals) / np.pi, 0.0, None)
        out = np.empty((len(normals), 3))
        for start in range(0, len(normals), BLOCK_POINTS):
            block = slice(start, start + BLOCK_POINTS)
            out[block] = np.clip(self.irradiance(normals[block]) / np.pi, 0.0, None)
        return out

    def scaled(self, factor: np.ndarray | float) -> Environment:
        return Environment(self.coefficients * np.asarray(factor, dtype=np.float64), self.colour_space)

    def rotated(self, rotation: np.ndarray) -> RotatedEnvironment:
        return RotatedEnvironment(self, np.asarray(rotation, dtype=np.float64))


@dataclass(frozen=True, slots=True)
class RotatedEnvironment:
    """An environment whose directions are in a local frame: world n → local n @ rotation.T."""

    environment: Environment
    rotation: np.ndarray  # (3, 3) rows: the local axes in world space

    def reflected(self, normals: np.ndarray) -> np.ndarray:
        return self.environment.reflected(np.asarray(normals) @ self.rotation.T)


def constant_environment(rgb, colour_space: str) -> Environment:
    """An environment of constant radiance ``rgb`` (linear)."""
    coefficients = np.zeros((9, 3))
    coefficients[0] = np.asarray(rgb, dtype=np.float64) * _Y00 * 4.0 * np.pi
    return Environment(coefficients, colour_space)


def project_environment(pixels: np.ndarray, directions: np.ndarray, solid_angles: np.ndarray,
                        colour_space: str, target_space: str) -> Environment:
    """SH9 projection of an image's linear (or encoded) RGB texels, converted to ``target_space``."""
    rgb = np.asarray(pixels, dtype=np.float64)[..., :3].reshape(-1, 3)
    if rgb.shape[1] < 3:  # a grey image: one channel for all three
        rgb = np.repeat(rgb[:, :1], 3, axis=1)
    rgb, linear_space = decode_to_linear(rgb, colour_space)
    weights = solid_angles.reshape(-1)
    directions = directions.reshape(-1, 3)
    coefficients = np.zeros((9, 3))
    for start in range(0, len(weights), BLOCK_POINTS):  # the (n, 9) basis a block at a time
        block = slice(start, start + BLOCK_POINTS)
        used = weights[block] > 0
        basis = sh9_basis(directions[block][used])
        coefficients += basis.T @ (rgb[block][used] * weights[block][used, None])
    return Environment(convert_rgb(coefficients, linear_space, target_space), target_space)


def read_pixels(path: str, limit: int = PREVIEW_LIMIT_PIXELS,
                reader: str = "the radiance preview") -> tuple[np.ndarray, str, int]:
    """(float32 pixels (h, w, c) — six faces stacked as a 1:6 strip for a cube file —,
    layout, face size) of an image file, read with OpenImageIO. The header is judged first
    (layout; size: CubemapError("size") above ``limit`` pixels, naming ``reader``), so no
    pixel of a refused image is decoded."""
    image = oiio.ImageInput.open(path)
    if image is None:
        raise CubemapError("unreadable", f"{path}: {oiio.geterror() or 'no image reader accepts it'}")
    try:
        header = read_header(image, path, path)
        header.check_size(limit, reader)
        layout, face = header.layout()
        subimages: list = []
        for index in range(len(header.subimage_sizes) if layout == CUBE_FILE else 1):
            pixels = image.read_image(index, 0, 0, header.channels, oiio.FLOAT) \
                if image.seek_subimage(index, 0) else None
            if pixels is None:
                raise CubemapError("unreadable", f"{path}: {image.geterror()}")
            width, height = header.subimage_sizes[index]
            subimages.append(np.asarray(pixels, dtype=np.float32).reshape(height, width, -1))
    finally:
        image.close()
    pixels = np.concatenate(subimages, axis=0) if len(subimages) > 1 else subimages[0]
    return pixels, layout, face


def environment_from_file(path: str, colour_space: str, target_space: str) -> Environment:
    """The environment of an image file in any SPEC §6 layout, in ``target_space``."""
    if not os.path.isfile(path):
        raise CubemapError("unreadable", f"{path}: no such file")
    pixels, layout, face = read_pixels(path)
    directions, solid_angles = texel_directions(layout, pixels.shape[1], pixels.shape[0], face)
    return project_environment(pixels, directions, solid_angles, colour_space, target_space)
