"""Files around a bake: open the input, build the output layer over it, save atomically.

The output layer sublayers the input by a path relative to itself and copies the input
root layer's stage metadata, so the baked stage reads as the input plus the bake. Saving
writes a temporary file beside the target and renames it over, so a failed bake leaves
no partial file and the input is never touched unless baking in place.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from pxr import Sdf, Tf, Usd

from ..errors import InputError, UsageError

# Root-layer metadata that shapes how the stage reads (SPEC §5). timeCodesPerSecond must
# match, or USD would rescale the sublayer's time samples.
STAGE_METADATA = ("defaultPrim", "upAxis", "metersPerUnit", "kilogramsPerUnit",
                  "startTimeCode", "endTimeCode", "startFrame", "endFrame",
                  "timeCodesPerSecond", "framesPerSecond")

_WRITABLE = (".usda", ".usdc", ".usd")


def open_layer(path: str, anonymous: bool = False) -> Sdf.Layer:
    """The layer at ``path``, or an InputError that names the file and what went wrong.

    ``anonymous``: a private copy read from disk now, even when a layer of that path is
    already open (and perhaps stale) in this process.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{path}: no such file")
    if p.is_dir():
        raise InputError(f"{path}: is a folder, not a USD file")
    if not Sdf.FileFormat.FindByExtension(p.suffix.lstrip(".") or "-"):
        raise InputError(f"{path}: not a USD file (expected .usda, .usdc, .usd or .usdz)")
    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(p)) if anonymous else Sdf.Layer.FindOrOpen(str(p))
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot be read as USD: {_first_line(exc)}") from None
    if layer is None:
        raise InputError(f"{path}: cannot be read as USD")
    return layer


def _first_line(exc: Exception) -> str:
    """The human part of a Tf error ("Error in 'f' at line n in file x : 'message'")."""
    text = " ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip())
    match = re.search(r" : '(.*)'\s*$", text, re.DOTALL)
    message = match.group(1) if match else text
    return message.removeprefix("Error: ").strip() or type(exc).__name__


def open_stage(layer: Sdf.Layer) -> Usd.Stage:
    """A stage on ``layer`` with every payload loaded."""
    try:
        return Usd.Stage.Open(layer, Usd.Stage.LoadAll)
    except Tf.ErrorException as exc:
        raise InputError(f"{layer.identifier}: cannot open the stage: {_first_line(exc)}") from None


def check_output_path(output: str, input_path: str) -> None:
    """Reject outputs the bake cannot write, before any work is done."""
    out = Path(output)
    if out.suffix not in _WRITABLE:
        raise UsageError(f"output {output}: extension must be one of {', '.join(_WRITABLE)}")
    if out.resolve() == Path(input_path).resolve():
        raise UsageError(f"output {output} is the input; use --in-place to bake into the input")
    if not out.resolve().parent.is_dir():
        raise InputError(f"output {output}: folder {out.resolve().parent} does not exist")


def output_layer(input_layer: Sdf.Layer, output: str) -> Sdf.Layer:
    """An anonymous layer over the input, with the input's stage metadata, for baking into."""
    layer = Sdf.Layer.CreateAnonymous(Path(output).name)
    src, dst = input_layer.pseudoRoot, layer.pseudoRoot
    for key in STAGE_METADATA:
        if src.HasInfo(key):
            dst.SetInfo(key, src.GetInfo(key))
    layer.subLayerPaths.append(input_layer.realPath or input_layer.identifier)
    return layer


def save_output(layer: Sdf.Layer, input_layer: Sdf.Layer, output: str) -> None:
    """Point the sublayer at the input relative to ``output`` and write it atomically."""
    out = Path(output).resolve()
    source = input_layer.realPath or input_layer.identifier
    relative = os.path.relpath(source, out.parent)
    if not relative.startswith(".."):
        relative = "./" + relative
    layer.subLayerPaths[0] = relative.replace(os.sep, "/")
    _export_atomically(layer, out)


def save_in_place(layer: Sdf.Layer) -> None:
    """Write the (edited) input layer back over its file atomically."""
    path = Path(layer.realPath)
    if path.suffix not in _WRITABLE:
        raise UsageError(f"{path}: {path.suffix} files cannot be baked in place; "
                         "bake to a new layer with -o")
    args = {}
    if path.suffix == ".usd":  # keep what the .usd file holds: text stays text, crate stays crate
        args["format"] = "usda" if Sdf.FileFormat.FindById("usda").CanRead(str(path)) else "usdc"
    _export_atomically(layer, path, args)


def _export_atomically(layer: Sdf.Layer, path: Path, args: dict | None = None) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        if not layer.Export(str(tmp), comment="", args=args or {}):
            raise InputError(f"{path}: could not be written")
        os.replace(tmp, path)
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: could not be written: {_first_line(exc)}") from None
    except OSError as exc:
        raise InputError(f"{path}: could not be written: {exc.strerror}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
