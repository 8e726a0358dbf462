"""A bake's options, recorded readably in its output layer, so the output can be re-baked or
checked (``validate --check-bake``) exactly as it was made.

Stored in ``customLayerData["usdprobe:options"]`` as plain values (strings, numbers, a list of
time codes), keyed by the CLI's option names.
"""

from __future__ import annotations

from collections.abc import Iterable

from pxr import Sdf, Usd, Vt

from ..errors import UsageError
from .options import BakeOptions, recorded_fields

OPTIONS_KEY = "usdprobe:options"


def options_record(options: BakeOptions) -> dict:
    """The recorded form of ``options`` (None values as empty strings: USD dictionaries hold
    no None)."""
    record = {}
    for name, key in recorded_fields():
        value = getattr(options, name)
        if name == "frames":
            value = Vt.DoubleArray(list(value)) if value is not None else ""
        elif name == "time":
            value = "earliest" if value is None else float(value)
        elif value is None:
            value = ""
        record[key] = value
    return record


def options_from_record(record: dict) -> BakeOptions:
    """Inverse of `options_record` (unknown keys ignored, missing ones at their defaults)."""
    values = {}
    for name, key in recorded_fields():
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
    return BakeOptions(**values)


def recorded_options(layers: Iterable[Sdf.Layer]) -> BakeOptions | None:
    """The options recorded by the first of ``layers`` that holds any (a stage's layer stack,
    strongest first), or None."""
    for layer in layers:
        record = layer.customLayerData.get(OPTIONS_KEY)
        if record:
            try:
                return options_from_record(dict(record))
            except (TypeError, ValueError, UsageError):  # another usdprobe's record
                return None
    return None


def stage_recorded_options(stage: Usd.Stage) -> BakeOptions | None:
    """`recorded_options` of ``stage``'s root layer stack."""
    return recorded_options(stage.GetLayerStack(includeSessionLayers=False))
