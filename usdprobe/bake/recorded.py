"""A bake's options, recorded readably in its output layer, so the output can be re-baked or
checked (``validate --check-bake``) exactly as it was made.

Stored in ``customLayerData["usdprobe:options"]`` as plain values (strings, numbers, a list of
time codes), keyed by the CLI's option names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from pxr import Sdf, Usd, Vt

from .options import BakeOptions

OPTIONS_KEY = "usdprobe:options"

# BakeOptions field -> recorded key: every option that shapes a binding (not how it runs).
_RECORDED = {"rule": "rule", "rotation": "rotation", "scale": "scale", "time": "time", "frames": "frames",
             "instancing": "instancing", "max_probes": "maxProbes", "mode": "mode",
             "texture_size": "textureSize", "uv": "uv", "padding": "padding",
             "primvars": "primvars"}


def options_record(options: BakeOptions) -> dict:
    """The recorded form of ``options`` (None values as empty strings: USD dictionaries hold
    no None)."""
    record = {}
    for name, key in _RECORDED.items():
        value = getattr(options, name)
        if name == "frames":
            value = Vt.DoubleArray(list(value)) if value is not None else ""
        elif name == "time":
            value = "earliest" if value is None else float(value)
        elif value is None:
            value = ""
        record[key] = value
    return record


def record_options(layer: Sdf.Layer, options: BakeOptions) -> None:
    """Store ``options`` in ``layer``'s customLayerData."""
    data = dict(layer.customLayerData)
    data[OPTIONS_KEY] = options_record(options)
    layer.customLayerData = data


def options_from_record(record: dict) -> BakeOptions:
    """Inverse of `options_record` (unknown keys ignored, missing ones at their defaults)."""
    values = {}
    for name, key in _RECORDED.items():
        if key not in record:
            continue
        value = record[key]
        if name == "frames":
            value = tuple(float(t) for t in value) if value not in ("", None) else None
        elif name == "time":
            value = None if value in ("earliest", "", None) else float(value)
        elif name in ("max_probes",):
            value = None if value in ("", None) else int(value)
        elif name in ("texture_size", "padding"):
            value = int(value)
        else:
            value = str(value)
        values[name] = value
    return dataclasses.replace(BakeOptions(), **values)


def recorded_options(layers: Iterable[Sdf.Layer]) -> BakeOptions | None:
    """The options recorded by the first of ``layers`` that holds any (a stage's layer stack,
    strongest first), or None."""
    for layer in layers:
        record = layer.customLayerData.get(OPTIONS_KEY)
        if record:
            try:
                return options_from_record(dict(record))
            except (TypeError, ValueError):
                return None
    return None


def stage_recorded_options(stage: Usd.Stage) -> BakeOptions | None:
    """`recorded_options` of ``stage``'s root layer stack."""
    return recorded_options(stage.GetLayerStack(includeSessionLayers=False))
