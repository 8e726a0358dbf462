"""The texture sink: writes a prim's weights texture as OpenEXR and names the file (SPEC §5).

Files go under ``OUTPUT-stem.textures/`` beside the output layer, named after the prim
path; the layer references them with a path relative to itself. A CLI bake writes into a
fresh hidden folder there (`staging_name`) that becomes ``<digest>/`` when its layer is saved
(`usdprobe.sink.layers.commit`); what no layer points at is removed. A prim's channel list
``[w0 … w{k-1}, sky]`` is packed four to a file, in order, into channels named ``R``, ``G``,
``B``, ``A`` (the only names Blender and OpenUSD's Hio read by position); a file with one or
two used channels is padded with zero channels to RGB (SPEC §5 v3: Cycles reads a
two-channel EXR as R, R, R and EEVEE puts garbage in B), named ``-``. Each file's header
string ``usdprobe:channels`` says what its channels hold (``"w0,sky,-"``). Files are half
float, tagged as non-colour data so that no reader applies a colour transform, and written
atomically.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import secrets
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.arrays import Array, Float16Array, Float32Array, FloatArray
from ..errors import InputError
from ..tokens import TEXTURE_CHANNELS_ATTRIBUTE, TEXTURE_PADDING

if TYPE_CHECKING:  # for the hints only: `oiio` below imports it on first use
    import OpenImageIO


class _OpenImageIO:
    """OpenImageIO, imported on first use: a vertex bake imports this module (for texture
    paths) but never writes an image, and the import costs ~40 ms."""

    def __getattr__(self, name: str) -> Any:
        import OpenImageIO

        globals()["oiio"] = OpenImageIO
        return getattr(OpenImageIO, name)


oiio = _OpenImageIO()

# OpenImageIO 3.x's colour-interop name for non-colour data ("Raw", "raw", "data" are all
# accepted and written as colorInteropID "data"); a reader honouring it does no transform.
RAW_COLOR_SPACE = "data"

_PLAIN_NAME = re.compile(r"^[A-Za-z0-9]+(/[A-Za-z0-9]+)*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
# Windows device names, which are not usable as file names with any extension.
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(10)),
             *(f"LPT{i}" for i in range(10))}
_MAX_STEM = 180  # bytes: leaves room under the usual 255-byte file-name limit
FILE_CHANNELS = ("R", "G", "B", "A")  # SPEC §5 v2: a file's channels, in this order
# SPEC §5's texture file format: a bake never reuses (--incremental) files of another one.
TEXTURE_FORMAT = 3
MIN_FILE_CHANNELS = 3  # SPEC §5 v3: no file has fewer (RGB), padded with TEXTURE_PADDING


def texture_folder(output_layer: str | os.PathLike[str]) -> Path:
    """``OUTPUT-stem.textures`` beside the output layer (room.probes.usda → room.probes.textures)."""
    out = Path(output_layer)
    return out.with_name(f"{out.stem}.textures")


def texture_file_name(prim_path: str, index: int = 0) -> str:
    """A filesystem-safe file name, unique per prim path: ``/World/Room/Floor`` → ``World_Room_Floor.exr``
    (file ``index`` > 0 of the prim: ``World_Room_Floor.{index}.exr``; no stem holds ``.``).

    Paths whose names are plain letters and digits map to their names joined by ``_``, which
    is unambiguous among such paths. Any other path (names with ``_`` or other characters,
    very long paths, Windows device names) gets the sanitised name plus ``-`` and 10 hex
    digits of the path's SHA-1, so no two prim paths share a file (``-`` never occurs in the
    plain form). Names differing only in letter case do collide on case-insensitive file
    systems; USD paths rarely do that.
    """
    path = str(prim_path).strip("/")
    if not path:
        raise ValueError(f"prim path {prim_path!r} names no prim")
    stem = path.replace("/", "_")
    if not _PLAIN_NAME.match(path) or len(stem) > _MAX_STEM or stem.upper() in _RESERVED:
        digest = hashlib.sha1(str(prim_path).encode()).hexdigest()[:10]
        stem = f"{_UNSAFE.sub('_', stem).replace('.', '_')[:_MAX_STEM]}-{digest}"
    return f"{stem}.{index}.exr" if index else f"{stem}.exr"


def texture_path(output_layer: str | os.PathLike[str], prim_path: str, index: int = 0,
                 folder: str | os.PathLike[str] | None = None) -> Path:
    """Where weights texture file ``index`` of ``prim_path`` goes for the output layer
    ``output_layer`` (in ``folder``, default `texture_folder`)."""
    return Path(folder or texture_folder(output_layer)) / texture_file_name(prim_path, index)


def texture_asset_path(output_layer: str | os.PathLike[str], prim_path: str, index: int = 0,
                       folder: str | os.PathLike[str] | None = None) -> str:
    """The asset path the output layer writes for it: ``./room.probes.textures/World_Room_Floor.exr``
    (``./room.probes.textures/<folder>/World_Room_Floor.exr`` with a bake's own ``folder``)."""
    where = texture_folder(output_layer).name
    if folder is not None:
        where = Path(os.path.relpath(folder, Path(output_layer).parent)).as_posix()
    return f"./{where}/{texture_file_name(prim_path, index)}"


_STAGING = re.compile(r"^\.(\d+)-[0-9a-f]+\.tmp$")


def staging_name() -> str:
    """A hidden folder name unique to this bake, which tells the process that writes it."""
    return f".{os.getpid()}-{secrets.token_hex(4)}.tmp"


def folder_digest(folder: Path) -> str:
    """12 hex digits of the SHA-1 of the folder's file names and bytes: the committed name."""
    digest = hashlib.sha1()
    for file in sorted(folder.iterdir()):
        digest.update(file.name.encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:12]


_COMMITTED = re.compile(r"^[0-9a-f]{12}$")  # `folder_digest`'s names


def intact(folder: Path) -> bool:
    """Whether a texture folder still holds what its bake wrote: a committed one
    (`usdprobe.sink.layers.commit` names it for the digest of its files) must match its
    name, byte for byte; another (a library bake's, written in place) only has to exist."""
    if not folder.is_dir():
        return False
    return not _COMMITTED.match(folder.name) or folder_digest(folder) == folder.name


def remove_unreferenced(folder: Path, referenced: set[Path]) -> None:
    """Remove from a texture folder what no file of ``referenced`` lies in or is, except the
    folders of bakes still running; the folder itself goes once empty."""
    keep = {p for r in referenced for p in (r, *r.parents)}
    for entry in folder.iterdir():
        staging = _STAGING.match(entry.name)
        if staging and _alive(int(staging.group(1))):
            continue
        if Path(os.path.normpath(entry)) in keep:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        folder.rmdir()


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def pack_channels(names: Sequence[str]) -> list[tuple[int, tuple[str, ...]]]:
    """The files of a channel list: (first channel, what its channels hold) per file, four a
    file, a file of one or two padded to three with ``-`` (SPEC §5 v3: ``w0, w1, sky`` → one
    file; ``w0, sky`` → ``w0, sky, -``; ``w0 … w4, sky`` → ``w0–w3`` and ``w4, sky, -``)."""
    step = len(FILE_CHANNELS)
    files = []
    for first in range(0, len(names), step):
        held = tuple(names[first:first + step])
        files.append((first, held + (TEXTURE_PADDING,) * (MIN_FILE_CHANNELS - len(held))))
    return files


def used_channels(held: Sequence[str]) -> int:
    """How many of a file's channels hold values: those before its padding."""
    return sum(1 for name in held if name != TEXTURE_PADDING)


def write_weights_textures(output_layer: str | os.PathLike[str], prim_path: str, channels: Float32Array,
                           names: Sequence[str],
                           folder: str | os.PathLike[str] | None = None) -> list[str]:
    """Write one prim's (N, M, C) weights, named ``names``, as its texture files (`pack_channels`)
    in ``folder`` (default `texture_folder`); returns their layer-relative asset paths, file 0
    first. Files a previous bake wrote beyond these are removed, so the folder holds exactly
    what the layer references.

    The files are written together, a band of scanlines at a time, each band rounded to half
    over the whole channel list (Σ weights + sky ≤ 1 across the files, `to_half`): no
    half-float copy of the whole texture exists beside ``channels``."""
    files = pack_channels(names)
    paths = [texture_path(output_layer, prim_path, index, folder) for index in range(len(files))]
    values = np.asarray(channels)
    height = values.shape[0]
    with contextlib.ExitStack() as stack:
        outputs = [stack.enter_context(ExrFile(path, _weights_spec(values.shape[1], height, held)))
                   for path, (_, held) in zip(paths, files, strict=True)]
        for y0 in range(0, height, _SCANLINE_ROWS):
            half = to_half(values[y0:y0 + _SCANLINE_ROWS])
            for output, (first, held) in zip(outputs, files, strict=True):
                used = used_channels(held)
                band = half[:, :, first:first + used]
                if used < len(held):  # zeros beside the used channels: padding to RGB
                    band = np.concatenate(
                        [band, np.zeros((*band.shape[:2], len(held) - used), np.float16)], axis=2)
                output.write_rows(y0, band)
        for output in outputs:
            output.finish()
    index = len(files)
    while (extra := texture_path(output_layer, prim_path, index, folder)).exists():
        extra.unlink()
        index += 1
    return [texture_asset_path(output_layer, prim_path, index, folder) for index in range(len(files))]


def read_channel_map(path: str | os.PathLike[str]) -> tuple[str, ...]:
    """What each channel of a weights texture holds (its ``usdprobe:channels`` header), in
    channel order, padding channels as ``-`` (position matters: skip them, never drop them
    before indexing); InputError when the file or the attribute cannot be read."""
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise InputError(f"{path}: OpenImageIO cannot read it: {oiio.geterror()}")
    try:
        text = image.spec().get_string_attribute(TEXTURE_CHANNELS_ATTRIBUTE)
    finally:
        image.close()
    if not text:
        raise InputError(f"{path}: no '{TEXTURE_CHANNELS_ATTRIBUTE}' header attribute (a usdprobe "
                         "v1 texture, or not a usdprobe weights texture)")
    return tuple(text.split(","))


def read_weights_texture(path: str | os.PathLike[str]) -> dict[str, Float32Array]:
    """{what a channel holds (``w0``, …, ``sky``): its (N, M) float32 texels, row 0 the top} of
    one weights texture, by its ``usdprobe:channels`` map, padding skipped; InputError when
    the file, its map, or its pixels cannot be read or do not agree."""
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise InputError(f"{path}: OpenImageIO cannot read it: {oiio.geterror()}")
    try:
        spec = image.spec()
        text = spec.get_string_attribute(TEXTURE_CHANNELS_ATTRIBUTE)
        pixels = image.read_image(oiio.FLOAT)
        error = image.geterror()
    finally:
        image.close()
    held = tuple(text.split(",")) if text else ()
    if pixels is None:
        raise InputError(f"{path}: the pixels cannot be read: {error}")
    if len(held) != spec.nchannels:
        raise InputError(f"{path}: '{TEXTURE_CHANNELS_ATTRIBUTE}' names {len(held)} channels "
                         f"({text!r}) but the file has {spec.nchannels}")
    pixels = np.asarray(pixels, np.float32).reshape(spec.height, spec.width, spec.nchannels)
    return {name: pixels[:, :, i] for i, name in enumerate(held) if name != TEXTURE_PADDING}


def _channel_sums(values: Array) -> FloatArray:
    """Σ over the last axis in float64, channel after channel: the order numpy's reduction
    adds a short axis in (the same sums), several times faster than ``.sum(axis=-1)``."""
    total = values[..., 0].astype(np.float64)
    for channel in range(1, values.shape[-1]):
        total += values[..., channel]
    return total


# Rows of a texture rounded per `to_half` pass: its float64 sums stay small (1 MB on 1024²).
_HALF_ROWS = 128


def to_half(channels: Array) -> Float16Array:
    """Weights (…, C) as float16, rounded to nearest, keeping Σ of the channels ≤ 1.

    Rounding each channel on its own can lift a texel's sum above 1 by up to C half-ulps
    (≈ 2.4e-4 each near 1), which the binding contract forbids (Σ wᵢ + sky ≤ 1 + 1e-4,
    SPEC §7 RP012). Where that happens, the channel rounded up the most is rounded down
    instead, until the sum holds: every value stays within one half-ulp (≤ 4.9e-4 below 1)
    of the float, and at most C channels per texel change.
    """
    values = np.asarray(channels, dtype=np.float32)
    if values.ndim > 1 and len(values) > _HALF_ROWS:  # per texel: row blocks give the same values
        half = np.empty(values.shape, dtype=np.float16)
        for first in range(0, len(values), _HALF_ROWS):
            half[first:first + _HALF_ROWS] = to_half(values[first:first + _HALF_ROWS])
        return half
    half = values.astype(np.float16)
    # Sums that were ≤ 1 before the float32 rounding of the weights (≈ 1e-7 over at most).
    intended = _channel_sums(values) <= 1.0 + 1e-6
    for _ in range(values.shape[-1]):  # each pass turns one rounded-up channel down
        over = (_channel_sums(half) > 1.0) & intended
        if not over.any():
            break
        rows = half[over]
        up = rows.astype(np.float64) - values[over]
        pick = np.arange(len(rows)), up.argmax(axis=-1)
        rows[pick] = np.nextafter(rows[pick], np.float16(0))
        half[over] = rows
    return half


# Scanlines rounded and written per pass: a multiple of the 16 a zip-compressed EXR block
# holds; 256 rows of 16384 texels, 4 channels, is 16 MB of float32.
_SCANLINE_ROWS = 256


def write_weights_exr(path: str | os.PathLike[str], channels: Array,
                      names: Sequence[str]) -> None:
    """Write (N, M, C ≤ 4) weights as a half-float OpenEXR, atomically: channels ``R, G, B, A``
    (as many as needed) holding ``names``, recorded in the header string ``usdprobe:channels``.

    Row 0 of ``channels`` is the top scanline; float16 channels are written as they are,
    others are rounded with `to_half`. The file is tagged ``oiio:ColorSpace`` =
    ``data`` (raw, no colour transform) and zip-compressed (lossless). It is written to a
    temporary file in the same folder (created if missing) and renamed over ``path``, so a
    failed write leaves no partial file. Raises InputError naming the file.
    """
    values = np.asarray(channels)
    if values.ndim != 3 or values.shape[2] != len(names) or len(names) > len(FILE_CHANNELS):
        raise ValueError(f"channels of shape {values.shape} do not match the {len(names)} "
                         f"names {list(names)} (at most {len(FILE_CHANNELS)} a file)")
    with ExrFile(Path(path), _weights_spec(values.shape[1], values.shape[0], names)) as output:
        for y0 in range(0, len(values), _SCANLINE_ROWS):
            band = values[y0:y0 + _SCANLINE_ROWS]
            output.write_rows(y0, band if band.dtype == np.float16 else to_half(band))
        output.finish()


def _weights_spec(width: int, height: int, names: Sequence[str]) -> OpenImageIO.ImageSpec:
    """The header of a weights EXR holding ``names``: half float, raw data, zip."""
    spec = oiio.ImageSpec(width, height, len(names), oiio.HALF)
    spec.channelnames = FILE_CHANNELS[:len(names)]
    spec.attribute(TEXTURE_CHANNELS_ATTRIBUTE, ",".join(names))
    return exr_spec(spec, RAW_COLOR_SPACE)


def exr_spec(spec: OpenImageIO.ImageSpec, colour_space: str) -> OpenImageIO.ImageSpec:
    """``spec`` tagged as every EXR usdprobe writes is: its colour space (an interop ID;
    ``data`` for weights), zip (lossless), no time stamp (equal pixels, equal bytes:
    `folder_digest`)."""
    spec.attribute("oiio:ColorSpace", colour_space)
    # The EXR header field itself: OpenImageIO 3.0 (the one numpy < 2 gets, e.g. beside
    # bpy) writes no colour tag for "data" on its own; 3.1+ write it from the line above.
    spec.attribute("colorInteropID", colour_space)
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")
    return spec


class ExrFile:
    """One EXR of header ``spec`` being written, scanlines in order (`write_rows`), into a
    temporary file beside ``path`` that `finish` renames over it; leaving the block without
    `finish` (an error) removes the temporary. Errors are InputErrors naming the file."""

    def __init__(self, path: Path, spec: OpenImageIO.ImageSpec) -> None:
        self.path, self.spec = path, spec
        self.tmp = path.with_name(f".{os.getpid()}-{secrets.token_hex(3)}.tmp.exr")
        self.out: OpenImageIO.ImageOutput | None = None

    def __enter__(self) -> ExrFile:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.path.parent}: cannot create the folder: "
                             f"{exc.strerror}") from None
        self.out = oiio.ImageOutput.create(str(self.tmp))
        if self.out is None:
            raise InputError(f"{self.path}: OpenImageIO cannot write EXR: {oiio.geterror()}")
        if not self.out.open(str(self.tmp), self.spec):
            self._fail()
        return self

    def write_rows(self, y0: int, rows: Array) -> None:
        """Scanlines ``y0`` … of (rows, M, C) values (float16 as they are, float32 converted
        to the file's format by OpenImageIO)."""
        assert self.out is not None
        if not self.out.write_scanlines(y0, y0 + len(rows), 0, np.ascontiguousarray(rows)):
            self._fail()

    def finish(self) -> None:
        """Close the file and rename it over ``path``."""
        out, self.out = self.out, None
        assert out is not None
        error = out.geterror()
        if not out.close() or error:
            raise InputError(f"{self.path}: could not be written: {error or out.geterror()}")
        try:
            os.replace(self.tmp, self.path)
        except OSError as exc:
            raise InputError(f"{self.path}: could not be written: {exc.strerror}") from None

    def _fail(self) -> None:
        assert self.out is not None
        raise InputError(f"{self.path}: could not be written: {self.out.geterror() or oiio.geterror()}")

    def __exit__(self, *exc: object) -> None:
        if self.out is not None:
            with contextlib.suppress(Exception):
                self.out.close()
            self.out = None
        with contextlib.suppress(OSError):
            self.tmp.unlink()
