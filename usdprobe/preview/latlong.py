"""Each probe's cubemap as a lat-long image (``usdprobe cubemaps --latlong``): DCC
environment nodes (Blender's Environment Texture) read lat-long or mirror-ball images only,
and would silently mis-map a cross or a strip.

Every texel of the W × W/2 output (OpenEXR LatLongMap: the centre looks along +Z, a quarter
from the left along +X, the top row is +Y; `usdprobe.preview.cubefaces.latlong_texels`)
takes the value of the source texel its centre direction falls in (nearest: no filtering,
so the lat-long holds the source's own texels; `cubefaces.direction_texels`), any SPEC §6
layout. Colour as the readers take it (SPEC §6): the asset's ``colorSpace``, else the file's
tag, else by pixel type; encoded values (an sRGB PNG) are decoded to the linear space of the
same primaries, and the file is tagged with that space. Written by
`usdprobe.sink.cubemap_file`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd

from ..errors import UsageError
from ..source.cubemap import (
    DECODE_LIMIT_PIXELS,
    LAT_LONG,
    CubemapError,
    cubemap_asset,
    local_image,
    read_cubemap,
)
from ..source.probes import probe_prims
from .colourspaces import decode_to_linear, rgb_colourspace
from .cubefaces import direction_texels, latlong_directions
from .radiance import read_pixels

# The widest lat-long written by default: 8192 × 4096 (DECODE_LIMIT_PIXELS); the default
# width is four faces (the source's own width for a lat-long source), capped here.
MAX_DEFAULT_WIDTH = 8192
# Output rows sampled per pass: the per-texel directions stay a few MB.
_ROWS = 1 << 16


@dataclass(frozen=True, slots=True)
class LatLongFile:
    """One probe's lat-long file: where it came from and what it is."""

    probe: str
    cubemap: str  # as authored
    layout: str  # of the source
    source_size: tuple[int, int]
    file: str
    size: tuple[int, int]
    colour_space: str  # of the values written (linear)

    def to_json(self) -> dict:
        return {"probe": self.probe, "cubemap": self.cubemap, "layout": self.layout,
                "sourceSize": list(self.source_size), "file": self.file, "size": list(self.size),
                "colourSpace": self.colour_space}


@dataclass(slots=True)
class CubemapsReport:
    """What ``usdprobe cubemaps`` did: files written, probes skipped with the reason."""

    input: str
    output: str
    written: list[LatLongFile] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (probe, reason)

    def to_json(self) -> dict:
        return {"input": self.input, "output": self.output,
                "cubemaps": [f.to_json() for f in self.written],
                "skipped": [{"probe": p, "reason": r} for p, r in self.skipped]}

    def summary(self) -> str:
        probes = len(self.written) + len(self.skipped)
        return (f"wrote {len(self.written)} lat-long cubemap(s) of {probes} probe(s) to "
                f"{self.output}, {len(self.skipped)} skipped")


def latlong_from_pixels(pixels: np.ndarray, layout: str, face: int, width: int) -> np.ndarray:
    """(width/2, width, C) lat-long image of ``pixels`` (h, w, C) stored in ``layout`` with
    faces of ``face`` pixels (a cube file's faces stacked as a 1:6 strip), nearest texel;
    a band of rows at a time."""
    if width < 2 or width % 2:
        raise ValueError(f"lat-long width {width} must be even and at least 2")
    height = width // 2
    out = np.empty((height, width, pixels.shape[2]), dtype=pixels.dtype)
    rows = max(1, _ROWS // width)
    for first in range(0, height, rows):
        last = min(height, first + rows)
        directions = latlong_directions(width, height, first, last)
        r, c = direction_texels(layout, pixels.shape[1], pixels.shape[0], face, directions)
        out[first:last] = pixels[r, c].reshape(last - first, width, -1)
    return out


def latlong_cubemaps(stage: Usd.Stage, folder: str, width: int | None = None,
                     input_name: str = "") -> CubemapsReport:
    """Write every probe's cubemap of ``stage`` as a lat-long EXR in ``folder`` (``width`` ×
    width/2; default four of the source's faces, the source's width for a lat-long, at most
    `MAX_DEFAULT_WIDTH`). A probe without a readable cubemap is skipped with the reason."""
    from ..sink.cubemap_file import latlong_path, write_latlong_exr

    report = CubemapsReport(input_name or stage.GetRootLayer().identifier, str(folder))
    for prim in probe_prims(stage):
        path = str(prim.GetPath())
        asset = cubemap_asset(prim)
        if asset is None:
            report.skipped.append((path, "no reflectionProbe:cubemap authored"))
            continue
        if not asset.resolved:
            report.skipped.append((path, f"cubemap @{asset.authored}@ does not resolve "
                                         f"(looked for {asset.identifier})"))
            continue
        try:
            info = read_cubemap(asset, decode_limit=0)  # the header: read_pixels decodes
            with local_image(asset.resolved) as file:
                pixels, layout, face = read_pixels(file, DECODE_LIMIT_PIXELS, "usdprobe cubemaps")
            rgb_colourspace(info.colour_space)  # one this usdprobe can decode
        except (CubemapError, UsageError) as exc:
            report.skipped.append((path, f"cubemap @{asset.authored}@ {exc}"))
            continue
        rgb = pixels[..., :3] if pixels.shape[2] >= 3 else np.repeat(pixels[..., :1], 3, axis=2)
        size = width or (pixels.shape[1] if layout == LAT_LONG else
                         min(4 * face, MAX_DEFAULT_WIDTH))
        del pixels
        # Sampled first, decoded after: nearest sampling picks values, decoding maps each.
        sampled = latlong_from_pixels(rgb, layout, face, size)
        linear, space = decode_to_linear(sampled, info.colour_space)
        target = latlong_path(folder, path)
        # Half holds half and 8-bit sources exactly (8-bit sRGB decoded: within 2.4e-4).
        write_latlong_exr(target, np.asarray(linear, np.float32), _interop(space),
                          half=info.pixel_type in ("half", "uint8", "int8"))
        report.written.append(LatLongFile(path, asset.authored, info.layout,
                                          (info.width, info.height), str(target),
                                          (size, size // 2), _interop(space)))
    return report


def _interop(space: str) -> str:
    """A colour space as an interop ID (``lin_rec709`` → ``lin_rec709_scene``)."""
    return space if space.endswith("_scene") else f"{space}_scene"
