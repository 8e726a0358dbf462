"""Reads a texture-mode binding's weights files back (SPEC §5): the EXRs a prim's
``weightsTexture`` primvars point at, as one (N, N, k + 1) array ``[w0 … w{k-1}, sky]``
(`usdprobe.sink.texture_file.read_weights_texture` reads one file for the texture sink's own
checks; this reader starts from the prim and its asset paths, as a consumer of a bake does).

Each file says what its channels hold in its ``usdprobe:channels`` header (``w0,w1,sky``;
``-`` for padding); a v1 file named the channels themselves. Files are read whole with
OpenImageIO, as float32 (the half values exactly).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pxr import Sdf, Usd

from ..core.arrays import Float32Array
from ..errors import UnreadablePrimError
from ..tokens import TEXTURE_CHANNELS_ATTRIBUTE, weights_texture

if TYPE_CHECKING:  # for the hints only: loaded where textures are (`read_prim_texture`)
    import OpenImageIO as oiio

_SLOT = re.compile(r"^w(\d+)$")


@dataclass(frozen=True, slots=True)
class WeightsTexture:
    """A prim's weights texture: ``values`` (N, N, k + 1) float32, row 0 the top of the image
    (the texel of UV (u, v) is column ⌊u·N⌋, row ⌊(1 − v)·N⌋), the last channel the sky;
    ``files`` the resolved paths, file 0 first."""

    values: Float32Array
    files: tuple[str, ...]

    @property
    def size(self) -> int:
        return int(self.values.shape[0])


def texture_assets(prim: Usd.Prim, time: Usd.TimeCode) -> list[Sdf.AssetPath]:
    """The weights-texture asset values of ``prim`` (file 0, 1, …), empty when it has none."""
    found: list[Sdf.AssetPath] = []
    index = 0
    while True:
        attr = prim.GetAttribute(weights_texture(index))
        value = attr.Get(time) if attr and attr.HasAuthoredValue() else None
        if not isinstance(value, Sdf.AssetPath) or not value.path:
            return found
        found.append(value)
        index += 1


def channel_names(spec: oiio.ImageSpec) -> list[str]:
    """What each channel of a weights file holds: its header, else (v1) its channel names."""
    text = spec.get_string_attribute(TEXTURE_CHANNELS_ATTRIBUTE)
    return text.split(",") if text else list(spec.channelnames)


def read_prim_texture(prim: Usd.Prim, time: Usd.TimeCode, slots: int) -> WeightsTexture | None:
    """The weights texture of a prim bound to ``slots`` probes, or None when it has none;
    UnreadablePrimError says why a file cannot be used (unresolved, unreadable, not square,
    files of different sizes, a slot or the sky missing)."""
    import OpenImageIO as oiio  # loaded only where textures are

    assets = texture_assets(prim, time)
    if not assets:
        return None
    values: dict[str, Float32Array] = {}
    files, size = [], None
    for asset in assets:
        path = asset.resolvedPath
        if not path:
            raise UnreadablePrimError(f"weights texture {asset.path} does not resolve")
        image = oiio.ImageInput.open(path)
        if image is None:
            raise UnreadablePrimError(f"weights texture {path}: {oiio.geterror()}")
        try:
            spec = image.spec()
            pixels = image.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
            names = channel_names(spec)
        finally:
            image.close()
        if pixels is None or spec.width != spec.height or (size is not None and spec.width != size):
            raise UnreadablePrimError(f"weights texture {path}: {spec.width}×{spec.height}; "
                                      "expected square files of one size")
        size = spec.width
        pixels = np.asarray(pixels, dtype=np.float32).reshape(size, size, spec.nchannels)
        for channel, name in enumerate(names[:spec.nchannels]):
            if name == "sky" or _SLOT.match(name):
                values[name] = pixels[:, :, channel]
        files.append(path)
    wanted = [f"w{i}" for i in range(slots)] + ["sky"]
    missing = [name for name in wanted if name not in values]
    if missing:
        raise UnreadablePrimError(f"weights texture {files[0]}: no channel for {', '.join(missing)}")
    return WeightsTexture(np.stack([values[name] for name in wanted], axis=-1), tuple(files))
