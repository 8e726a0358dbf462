"""Cubemaps (SPEC §6): resolve ``reflectionProbe:cubemap`` through Ar, read it with OpenImageIO,
and say which layout, face size and colour space it has.

Resolution is Ar's: relative paths anchor to the layer that authors the strongest opinion, and
package-relative paths (``pkg.usdz[cubemaps/room.exr]``) are read through
``ArResolver.OpenAsset``, because OpenImageIO cannot look inside a usdz package. The layout is a
pure function of the image's shape (`classify_layout`), the colour space a pure function of the
three sources SPEC §6 ranks (`cubemap_colour_space`).

Size and layout come from the header (`read_header`); pixels are decoded only up to
`DECODE_LIMIT_PIXELS`, so a header that claims 60000 × 30000 pixels in 140 bytes is judged
without allocating gigabytes (issue 25).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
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

# `read_cubemap` decodes every pixel (all subimages) of an image up to this many, so that a
# truncated file fails: an 8192 × 4096 lat-long at most (decoding holds the image once, in
# its own pixel type: 400 MB for float RGB). A larger image is judged from its header.
DECODE_LIMIT_PIXELS = 1 << 25
# Above the limit, a file of fewer bytes than its claimed pixels / this cannot hold them:
# OpenEXR stores at least 16 bytes (offset, chunk header) per block of at most 256 rows,
# deflate (PNG, TIFF, EXR zip) packs at most 1032 : 1, JPEG and RLE less; so no image a
# reader could use stores a megapixel in under a byte.
MAX_PIXELS_PER_BYTE = 1 << 20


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
    decoded: bool = True  # False: over DECODE_LIMIT_PIXELS, judged from the header only

    def describe(self) -> str:
        kind = f"{self.subimages} faces" if self.subimages > 1 else f"{self.width}×{self.height}"
        faces = "cube faces" if self.layout == LAT_LONG else "faces"
        unread = "" if self.decoded else (f"; pixels not decoded (over "
                                          f"{DECODE_LIMIT_PIXELS:,}): judged from the header")
        return (f"{self.layout}, {kind}, {faces} {self.face_size} px, {self.pixel_type}, "
                f"{self.colour_space} (from {self.colour_source}){unread}")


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


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """What an image file's header says, nothing decoded: the first subimage's size,
    channels and pixel type, every subimage's (width, height), OIIO's "textureformat" and
    colour tag, and the file's size in bytes."""

    width: int
    height: int
    channels: int
    pixel_type: oiio.TypeDesc
    subimage_sizes: tuple[tuple[int, int], ...]
    texture_format: str
    colour_tag: str
    file_bytes: int

    @property
    def pixels(self) -> int:
        """Pixels of every subimage together."""
        return sum(w * h for w, h in self.subimage_sizes)

    @property
    def shown(self) -> str:
        """The size as people read it: ``60000×30000`` or ``6 faces of 512×512``."""
        if len(self.subimage_sizes) > 1:
            w, h = self.subimage_sizes[0]
            return f"{len(self.subimage_sizes)} subimages of {w}×{h}"
        return f"{self.width}×{self.height}"

    def layout(self) -> tuple[str, int]:
        """(layout, face size) from the header (`classify_layout`); CubemapError("layout")."""
        sizes = self.subimage_sizes if len(self.subimage_sizes) > 1 else ()
        return classify_layout(self.width, self.height, sizes, self.texture_format)

    def check_size(self, limit: int, what: str) -> None:
        """CubemapError("size") when the image has more than ``limit`` pixels, ``what`` being
        the reader that refuses it (e.g. "the radiance preview")."""
        if self.pixels > limit:
            raise CubemapError("size", f"is {self.shown} ({self.pixels:,} pixels), more than "
                                       f"{what} reads ({limit:,} pixels, e.g. "
                                       f"{_example_size(limit)})")


def _example_size(limit: int) -> str:
    """A 2:1 image of ``limit`` pixels or fewer, as an example: 8192×4096 for 2^25."""
    height = 1
    while 2 * (2 * height) * (2 * height) <= limit:
        height *= 2
    return f"{2 * height}×{height}"


def read_header(image: oiio.ImageInput, path: str, shown: str) -> ImageHeader:
    """The `ImageHeader` of an open OpenImageIO ``image`` (the file ``path``, named ``shown``
    in messages); walks the subimages' headers, decodes nothing."""
    spec = image.spec()
    sizes: list[tuple[int, int]] = []
    while image.seek_subimage(len(sizes), 0):
        sub = image.spec()
        sizes.append((sub.width, sub.height))
    image.seek_subimage(0, 0)
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise CubemapError("unreadable", f"{shown}: {exc.strerror}") from None
    return ImageHeader(spec.width, spec.height, spec.nchannels, spec.format, tuple(sizes),
                       spec.get_string_attribute("textureformat"),
                       spec.get_string_attribute("oiio:ColorSpace"), size)


def check_plausible(header: ImageHeader, shown: str) -> None:
    """CubemapError("unreadable") when the file is too small to hold the pixels its header
    claims (`MAX_PIXELS_PER_BYTE`): a truncated file, or a forged header."""
    if header.file_bytes * MAX_PIXELS_PER_BYTE < header.pixels:
        raise CubemapError(
            "unreadable", f"{shown}: the header claims {header.shown} pixels "
                          f"({header.pixels:,}) in a file of {header.file_bytes:,} bytes, which "
                          f"cannot hold them (at least {header.pixels // MAX_PIXELS_PER_BYTE:,} "
                          "bytes): the file is truncated or its header is wrong")


def read_cubemap(asset: CubemapAsset, decode_limit: int = DECODE_LIMIT_PIXELS) -> CubemapInfo:
    """Read the resolved cubemap with OpenImageIO: its header, and every pixel (so truncated
    files fail too) when the image has at most ``decode_limit`` pixels; a larger one is
    judged from its header (layout, face size, colour) and its file size (`check_plausible`)."""
    if Ar.IsPackageRelativePath(asset.resolved):
        return _read_packaged(asset, decode_limit)
    return _read_file(asset.resolved, asset, decode_limit)


def _read_packaged(asset: CubemapAsset, decode_limit: int) -> CubemapInfo:
    with local_image(asset.resolved) as tmp:
        return _read_file(tmp, asset, decode_limit)


@contextlib.contextmanager
def local_image(resolved: str) -> Iterator[str]:
    """A file OpenImageIO can open for an Ar-resolved image: the file itself, or for a
    package-relative asset (inside a usdz) a temporary copy, removed afterwards."""
    if not Ar.IsPackageRelativePath(resolved):
        yield resolved
        return
    ar_asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if ar_asset is None:
        raise CubemapError("unreadable", f"{resolved} cannot be opened inside its package")
    inner = Ar.SplitPackageRelativePathInner(resolved)[1]
    suffix = os.path.splitext(inner)[1]
    fd, tmp = tempfile.mkstemp(prefix="usdprobe-cubemap-", suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(bytes(ar_asset.GetBuffer()))
        yield tmp
    finally:
        os.unlink(tmp)


def _read_file(path: str, asset: CubemapAsset, decode_limit: int) -> CubemapInfo:
    shown = asset.resolved
    image = oiio.ImageInput.open(path)
    if image is None:
        reason = oiio.geterror() or "no image reader accepts it"
        raise CubemapError("unreadable", f"{shown}: {_short(reason, path, shown)}")
    try:
        header = read_header(image, path, shown)
        if header.pixels <= decode_limit:
            for index in range(len(header.subimage_sizes)):
                if not image.seek_subimage(index, 0) or image.read_image() is None:
                    reason = image.geterror() or "the pixels cannot be read"
                    raise CubemapError("unreadable", f"{shown}: {_short(reason, path, shown)}")
        else:  # too many pixels to decode here: the header and the file's size decide
            check_plausible(header, shown)
    finally:
        image.close()
    layout, face = header.layout()
    is_float = header.pixel_type.basetype in _FLOAT_TYPES
    colour, source = cubemap_colour_space(asset.colour_metadata, header.colour_tag, is_float)
    return CubemapInfo(layout, face, header.width, header.height,
                       max(1, len(header.subimage_sizes)), colour, source, str(header.pixel_type),
                       decoded=header.pixels <= decode_limit)


def _short(reason: str, path: str, shown: str) -> str:
    """OIIO's error in one line, naming the asset rather than a temporary copy."""
    line = next((ln.strip() for ln in reason.splitlines() if ln.strip()), reason)
    return line.replace(path, shown)
