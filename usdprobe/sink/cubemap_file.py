"""The cubemap sink: a probe's environment written as a lat-long OpenEXR (``usdprobe
cubemaps --latlong``), for DCCs whose environment nodes read lat-long images only (Blender's
Environment Texture).

One file per probe in the output folder, named after the probe's prim path as texture files
are (`usdprobe.sink.texture_file.texture_file_name`: ``/World/Probes/Room`` →
``World_Probes_Room.exr``); written to a temporary file beside it and renamed, so a failed
write leaves no partial file. Values are linear, tagged with their colour space.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core.arrays import Array
from .texture_file import ExrFile, exr_spec, oiio, texture_file_name


def latlong_path(folder: str | os.PathLike[str], probe_path: str) -> Path:
    """Where the lat-long file of the probe ``probe_path`` goes in ``folder``."""
    return Path(folder) / texture_file_name(probe_path)


def write_latlong_exr(path: str | os.PathLike[str], pixels: Array, colour_space: str,
                      half: bool) -> None:
    """Write (H, W, 3) linear RGB as a zip-compressed OpenEXR, atomically: half float when
    ``half`` (sources of half or 8-bit pixels lose nothing), else float. The file is tagged
    ``oiio:ColorSpace`` = ``colour_space`` (an interop ID, e.g. ``lin_rec709_scene``) and
    OpenEXR's ``envmap`` = latlong (OIIO's "LatLong Environment"); row 0 is the top (+Y).
    InputError names the file."""
    path = Path(path)
    values = np.ascontiguousarray(pixels, dtype=np.float32)
    if values.ndim != 3 or values.shape[2] != 3 or values.shape[1] != 2 * values.shape[0]:
        raise ValueError(f"a lat-long image is (H, 2H, 3), not {values.shape}")
    height, width, _ = values.shape
    spec = oiio.ImageSpec(width, height, 3, oiio.HALF if half else oiio.FLOAT)
    spec.attribute("textureformat", "LatLong Environment")  # OpenEXR envmap = latlong
    with ExrFile(path, exr_spec(spec, colour_space)) as output:
        output.write_rows(0, values)
        output.finish()
