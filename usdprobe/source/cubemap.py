"""Cubemaps (SPEC §6): resolve ``reflectionProbe:cubemap`` through Ar, read it with OpenImageIO,
and say which layout, face size and colour space it has.

Resolution is Ar's: relative paths anchor to the layer that authors the strongest opinion, and
package-relative paths (``pkg.usdz[cubemaps/room.exr]``) are read through
``ArResolver.OpenAsset``, because OpenImageIO cannot look inside a usdz package. The layout is a
pure function of the image's shape (`classify_layout`), the colour space a pure function of the
three sources SPEC §6 ranks (`cubemap_colour_space`).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import OpenImageIO as oiio
from pxr import Ar, Sdf, Usd

from ..errors import UsdProbeError
from ..tokens import CUBEMAP

LAT_LONG = "lat-long"
HORIZONTAL_CROSS = "horizontal cross"
VERTICAL_CROSS = "vertical cross"
HORIZONTAL_STRIP = "horizontal strip"
VERTICAL_STRIP = "vertical strip"
CUBE_FILE = "cube environment"

# Width:height of each single-image layout, and the face size as a function of the width.
_RATIOS = (
    (LAT_LONG, 2, 1),
    (HORIZONTAL_CROSS, 4, 3),
    (VERTICAL_CROSS, 3, 4),
    (HORIZONTAL_STRIP, 6, 1),
    (VERTICAL_STRIP, 1, 6),
)
VALID_LAYOUTS = "lat-long 2:1, horizontal cross 4:3, vertical cross 3:4, strip 6:1 or 1:6, " \
                "or a six-face cube environment file"

# OIIO 3.2 speaks the colour interop IDs ("lin_rec709_scene", "srgb_rec709_scene") and
# normalises "lin_rec709" to "lin_rec709_scene" on write, and tags every PNG
# "srgb_rec709_scene"; SPEC §6 names the spaces "lin_rec709" and "srgb_rec709".
_COLOUR_ALIASES = {
    "lin_rec709_scene": "lin_rec709", "lin_rec709": "lin_rec709", "linear": "lin_rec709",
    "lin_srgb": "lin_rec709", "scene_linear": "lin_rec709",
    "srgb_rec709_scene": "srgb_rec709", "srgb_rec709": "srgb_rec709", "srgb": "srgb_rec709",
    "srgb_texture": "srgb_rec709",
}
_FLOAT_TYPES = (oiio.HALF, oiio.FLOAT, oiio.DOUBLE)


class CubemapError(UsdProbeError):
    """The file cannot be read (``kind`` "unreadable") or is not a cubemap ("layout")."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True, slots=True)
class CubemapAsset:
    """Where a probe's cubemap points: as authored, anchored, and as Ar resolved it."""

    authored: str  # the path as written, e.g. "./cubemaps/room.exr"
    identifier: str  # anchored to the authoring layer (what Ar looked for)
    resolved: str  # "" when Ar did not find it
    colour_metadata: str  # the attribute's colorSpace metadata, "" when none


@dataclass(frozen=True, slots=True)
class CubemapInfo:
    """What the image is: layout, face size in pixels, size, colour space and where that came from."""

    layout: str
    face_size: int
    width: int
    height: int
    subimages: int
    colour_space: str
    colour_source: str  # "metadata", "file" or "default"
    pixel_type: str

    def describe(self) -> str:
        kind = f"{self.subimages} faces" if self.subimages > 1 else f"{self.width}×{self.height}"
        faces = "cube faces" if self.layout == LAT_LONG else "faces"
        return (f"{self.layout}, {kind}, {faces} {self.face_size} px, {self.pixel_type}, "
                f"{self.colour_space} (from {self.colour_source})")


def cubemap_asset(prim: Usd.Prim, time: Usd.TimeCode | None = None) -> CubemapAsset | None:
    """The probe's cubemap as authored and resolved; None when no non-empty value is authored."""
    time = Usd.TimeCode.Default() if time is None else time
    attr = prim.GetAttribute(CUBEMAP)
    if not attr or not attr.HasAuthoredValue():
        return None
    value = attr.Get(time)
    if not isinstance(value, Sdf.AssetPath) or not value.path:
        return None
    identifier = value.path
    for spec in attr.GetPropertyStack(time):
        if spec.HasDefaultValue() or spec.layer.GetNumTimeSamplesForPath(spec.path):
            identifier = spec.layer.ComputeAbsolutePath(value.path)
            break
    colour = attr.GetMetadata("colorSpace") or ""
    return CubemapAsset(value.path, identifier, value.resolvedPath or "", str(colour))


def classify_layout(width: int, height: int, subimage_sizes: tuple[tuple[int, int], ...] = (),
                    texture_format: str = "") -> tuple[str, int]:
    """(layout, face size) of an image, or CubemapError("layout") saying what would be valid.

    ``subimage_sizes`` lists (width, height) of every subimage when there are several; six
    square subimages of one size are a cube file. ``texture_format`` is OIIO's
    "textureformat": a "CubeFace Environment" image is OIIO's 3 × 2 face layout or OpenEXR's
    1 × 6 ``envmap = cube``.
    """
    if len(subimage_sizes) == 6:
        sizes = set(subimage_sizes)
        if len(sizes) == 1 and subimage_sizes[0][0] == subimage_sizes[0][1] > 0:
            return CUBE_FILE, subimage_sizes[0][0]
        shown = ", ".join(f"{w}×{h}" for w, h in subimage_sizes)
        raise CubemapError("layout", f"has six subimages ({shown}) but the faces are not square "
                                     "and of one size")
    if width <= 0 or height <= 0:
        raise CubemapError("layout", f"has no pixels ({width}×{height})")
    if "cubeface" in texture_format.lower().replace(" ", ""):
        if width * 2 == height * 3:
            return CUBE_FILE, width // 3
        if width * 6 == height:
            return CUBE_FILE, width
    for layout, w, h in _RATIOS:
        if width * h == height * w:
            return layout, (width // 4 if layout == LAT_LONG else
                            height if layout == HORIZONTAL_STRIP else
                            width if layout == VERTICAL_STRIP else width // w)
    # Near a cross or strip ratio: the faces would not be square; say which and how.
    ratio = width / height
    layout, w, h = min(_RATIOS, key=lambda r: abs(ratio - r[1] / r[2]))
    grid_w, grid_h = {HORIZONTAL_CROSS: (4, 3), VERTICAL_CROSS: (3, 4), HORIZONTAL_STRIP: (6, 1),
                      VERTICAL_STRIP: (1, 6), LAT_LONG: (2, 1)}[layout]
    face = f"{width / grid_w:g}×{height / grid_h:g}"
    raise CubemapError("layout", f"is {width}×{height} (ratio {ratio:.3g}), which is no cubemap "
                                 f"layout; the nearest, {layout} {w}:{h}, would have faces of "
                                 f"{face} px, not square (valid: {VALID_LAYOUTS})")


def cubemap_colour_space(metadata: str, file_tag: str, is_float: bool) -> tuple[str, str]:
    """(colour space, source) by SPEC §6: asset metadata, else the file's tag, else by pixel type.

    Names are given in SPEC form (``lin_rec709``, ``srgb_rec709``); other names pass through.
    """
    for name, source in ((metadata, "metadata"), (file_tag, "file")):
        if name:
            return _COLOUR_ALIASES.get(name.lower(), name), source
    return ("lin_rec709" if is_float else "srgb_rec709"), "default"


def read_cubemap(asset: CubemapAsset) -> CubemapInfo:
    """Read the resolved cubemap with OpenImageIO (every pixel, so truncated files fail too)."""
    if Ar.IsPackageRelativePath(asset.resolved):
        return _read_packaged(asset)
    return _read_file(asset.resolved, asset)


def _read_packaged(asset: CubemapAsset) -> CubemapInfo:
    ar_asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(asset.resolved))
    if ar_asset is None:
        raise CubemapError("unreadable", f"{asset.resolved} cannot be opened inside its package")
    inner = Ar.SplitPackageRelativePathInner(asset.resolved)[1]
    suffix = os.path.splitext(inner)[1]
    fd, tmp = tempfile.mkstemp(prefix="usdprobe-cubemap-", suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(bytes(ar_asset.GetBuffer()))
        return _read_file(tmp, asset)
    finally:
        os.unlink(tmp)


def _read_file(path: str, asset: CubemapAsset) -> CubemapInfo:
    image = oiio.ImageInput.open(path)
    if image is None:
        reason = oiio.geterror() or "no image reader accepts it"
        raise CubemapError("unreadable", f"{asset.resolved}: {_short(reason, path, asset.resolved)}")
    try:
        spec = image.spec()
        sizes = []
        index = 0
        while image.seek_subimage(index, 0):
            sub = image.spec()
            if image.read_image() is None:
                reason = image.geterror() or "the pixels cannot be read"
                raise CubemapError("unreadable", f"{asset.resolved}: {_short(reason, path, asset.resolved)}")
            sizes.append((sub.width, sub.height))
            index += 1
    finally:
        image.close()
    layout, face = classify_layout(spec.width, spec.height, tuple(sizes) if len(sizes) > 1 else (),
                                   spec.get_string_attribute("textureformat"))
    is_float = spec.format.basetype in _FLOAT_TYPES
    colour, source = cubemap_colour_space(asset.colour_metadata,
                                          spec.get_string_attribute("oiio:ColorSpace"), is_float)
    return CubemapInfo(layout, face, spec.width, spec.height, max(1, len(sizes)), colour, source,
                       str(spec.format))


def _short(reason: str, path: str, shown: str) -> str:
    """OIIO's error in one line, naming the asset rather than a temporary copy."""
    line = next((ln.strip() for ln in reason.splitlines() if ln.strip()), reason)
    return line.replace(path, shown)
