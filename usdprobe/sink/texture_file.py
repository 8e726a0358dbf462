"""The texture sink: writes a prim's weights texture as OpenEXR and names the file (SPEC §5).

Files go under ``OUTPUT-stem.textures/`` beside the output layer, one per prim, named
after the prim path; the layer references them with a path relative to itself. A CLI bake
writes into a fresh hidden folder there (`staging_name`) that becomes ``<digest>/`` when
its layer is saved (`usdprobe.sink.layers.commit`); what no layer points at is removed. Each file
is half float, with one channel per probe slot (``w0 … w{k-1}``) and one ``sky``, tagged
as non-colour data so that no reader applies a colour transform, and written atomically.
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

import numpy as np
import OpenImageIO as oiio

from ..errors import InputError

# OpenImageIO 3.x's colour-interop name for non-colour data ("Raw", "raw", "data" are all
# accepted and written as colorInteropID "data"); a reader honouring it does no transform.
RAW_COLOR_SPACE = "data"

_PLAIN_NAME = re.compile(r"^[A-Za-z0-9]+(/[A-Za-z0-9]+)*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
# Windows device names, which are not usable as file names with any extension.
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(10)),
             *(f"LPT{i}" for i in range(10))}
_MAX_STEM = 180  # bytes: leaves room under the usual 255-byte file-name limit


def texture_folder(output_layer: str | os.PathLike) -> Path:
    """``OUTPUT-stem.textures`` beside the output layer (room.probes.usda → room.probes.textures)."""
    out = Path(output_layer)
    return out.with_name(f"{out.stem}.textures")


def texture_file_name(prim_path: str) -> str:
    """A filesystem-safe file name, unique per prim path: ``/World/Room/Floor`` → ``World_Room_Floor.exr``.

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
        stem = f"{_UNSAFE.sub('_', stem)[:_MAX_STEM]}-{digest}"
    return f"{stem}.exr"


def texture_path(output_layer: str | os.PathLike, prim_path: str,
                 folder: str | os.PathLike | None = None) -> Path:
    """Where the weights texture of ``prim_path`` goes for the output layer ``output_layer``
    (in ``folder``, default `texture_folder`)."""
    return Path(folder or texture_folder(output_layer)) / texture_file_name(prim_path)


def texture_asset_path(output_layer: str | os.PathLike, prim_path: str,
                       folder: str | os.PathLike | None = None) -> str:
    """The asset path the output layer writes for it: ``./room.probes.textures/World_Room_Floor.exr``
    (``./room.probes.textures/<folder>/World_Room_Floor.exr`` with a bake's own ``folder``)."""
    where = texture_folder(output_layer).name
    if folder is not None:
        where = Path(os.path.relpath(folder, Path(output_layer).parent)).as_posix()
    return f"./{where}/{texture_file_name(prim_path)}"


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


def to_half(channels: np.ndarray) -> np.ndarray:
    """Weights (…, C) as float16, rounded to nearest, keeping Σ of the channels ≤ 1.

    Rounding each channel on its own can lift a texel's sum above 1 by up to C half-ulps
    (≈ 2.4e-4 each near 1), which the binding contract forbids (Σ wᵢ + sky ≤ 1 + 1e-4,
    SPEC §7 RP012). Where that happens, the channel rounded up the most is rounded down
    instead, until the sum holds: every value stays within one half-ulp (≤ 4.9e-4 below 1)
    of the float, and at most C channels per texel change.
    """
    values = np.asarray(channels, dtype=np.float32)
    half = values.astype(np.float16)
    # Sums that were ≤ 1 before the float32 rounding of the weights (≈ 1e-7 over at most).
    intended = values.astype(np.float64).sum(axis=-1) <= 1.0 + 1e-6
    for _ in range(values.shape[-1]):  # each pass turns one rounded-up channel down
        over = (half.astype(np.float64).sum(axis=-1) > 1.0) & intended
        if not over.any():
            break
        rows = half[over]
        up = rows.astype(np.float64) - values[over]
        pick = np.arange(len(rows)), up.argmax(axis=-1)
        rows[pick] = np.nextafter(rows[pick], np.float16(0))
        half[over] = rows
    return half


def write_weights_exr(path: str | os.PathLike, channels: np.ndarray,
                      names: Sequence[str]) -> None:
    """Write (N, M, C) weights as a half-float OpenEXR with channels ``names``, atomically.

    Row 0 of ``channels`` is the top scanline. The file is tagged ``oiio:ColorSpace`` =
    ``data`` (raw, no colour transform) and zip-compressed (lossless). It is written to a
    temporary file in the same folder (created if missing) and renamed over ``path``, so a
    failed write leaves no partial file. Raises InputError naming the file.
    """
    path = Path(path)
    values = np.asarray(channels)
    if values.ndim != 3 or values.shape[2] != len(names):
        raise ValueError(f"channels of shape {values.shape} do not match the {len(names)} "
                         f"names {list(names)}")
    height, width, count = values.shape
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path.parent}: cannot create the texture folder: {exc.strerror}") from None
    spec = oiio.ImageSpec(width, height, count, oiio.HALF)
    spec.channelnames = tuple(names)
    spec.attribute("oiio:ColorSpace", RAW_COLOR_SPACE)
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # no time stamp: equal weights, equal bytes (folder_digest)
    tmp = path.with_name(f".{os.getpid()}-{secrets.token_hex(3)}.tmp.exr")
    try:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise InputError(f"{path}: OpenImageIO cannot write EXR: {oiio.geterror()}")
        ok = out.open(str(tmp), spec) and out.write_image(to_half(values))
        error = out.geterror()
        ok = out.close() and ok
        if not ok:
            raise InputError(f"{path}: could not be written: {error or out.geterror()}")
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"{path}: could not be written: {exc.strerror}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
