"""Renders a `ViewScene` as one self-contained HTML page (``page.html`` + ``page.js``).

The page needs no network: three.js (``vendor/``, the npm package's minified build, MIT,
its licence beside it) is inlined as text and loaded from blob URLs. The scene goes in as a
small JSON record whose arrays are buffers: typed arrays (float32, uint32, uint16) laid end
to end in one blob, compressed with zlib and written in base64 in one script element; the
browser inflates it with its own DecompressionStream and views each array in place. Equal
arrays (a frame whose points did not move) are stored once. Positions are quantised to
16 bits per axis over each prim's bounds at each frame (glTF's KHR_mesh_quantization does
the same): the GPU scales them back; the weights stay float32, exactly as stored.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import zlib
from importlib import resources

import numpy as np
import xxhash

from .. import __version__
from ..core.rules import get_rule
from ..source.kinds import ItemKind
from .scene import PrimFrame, ShownPrim, ViewScene

THREE_VERSION = "0.185.0"  # npm `three`, pinned: the version of the files in vendor/
VENDOR = ("three.core.min.js", "three.module.min.js", "OrbitControls.js")
COMPRESSION = 6  # zlib level: 6 is ~1.5× the time of 1 for ~10 % smaller pages here
QUANTA = 0xFFFF  # positions: 16 bits per axis over the prim's bounds
_MARKER = re.compile(r"@@([A-Z_]+)@@")
_UNSAFE_IN_SCRIPT = re.compile(r"</script|<!--|<script", re.IGNORECASE)


class Buffers:
    """The page's typed arrays, each stored once (by content), laid end to end in one blob
    (each at a multiple of 8 bytes, so that the browser views them in place), compressed as
    one zlib stream."""

    def __init__(self) -> None:
        self.entries: list[dict] = []  # {"dtype", "offset" (bytes), "length" (values)}
        self._chunks: list[bytes] = []
        self._size = 0
        self._index: dict[tuple[str, bytes], int] = {}

    def add(self, array: np.ndarray | None, dtype: str) -> int | None:
        """The buffer id of ``array`` as ``dtype`` (None stays None)."""
        if array is None:
            return None
        data = np.ascontiguousarray(array, dtype=dtype).reshape(-1)
        key = (dtype, xxhash.xxh3_128_digest(data.view(np.uint8).data))
        if key not in self._index:
            self._index[key] = len(self.entries)
            self.entries.append({"dtype": dtype, "offset": self._size, "length": len(data)})
            raw = data.tobytes()
            pad = -len(raw) % 8
            self._chunks.append(raw + bytes(pad))
            self._size += len(raw) + pad
        return self._index[key]

    def indices(self, array: np.ndarray | None, bound: int) -> int | None:
        """Indices below ``bound`` as uint16 when they fit, else uint32."""
        return self.add(array, "uint16" if bound <= 0xFFFF else "uint32")

    @property
    def raw_bytes(self) -> int:
        return self._size

    def blob(self) -> str:
        """Every buffer, compressed and in base64."""
        return base64.b64encode(zlib.compress(b"".join(self._chunks), COMPRESSION)).decode("ascii")


def render_page(scene: ViewScene, title: str | None = None) -> str:
    """The whole page as text."""
    buffers = Buffers()
    meta = scene_record(scene, buffers)
    meta["buffers"] = buffers.entries
    meta["dataBytes"] = buffers.raw_bytes
    meta["title"] = title or f"usdprobe view: {scene.source}"
    template = _text("page.html")
    parts = {
        "TITLE": html.escape(meta["title"]),
        "META": _json_in_script(meta),
        "DATA": buffers.blob(),
        "THREE_CORE": _script_text(_text("vendor/three.core.min.js")),
        "THREE_MODULE": _script_text(_text("vendor/three.module.min.js")),
        "ORBIT_CONTROLS": _script_text(_text("vendor/OrbitControls.js")),
        "APP": _script_text(_text("page.js")),
    }
    # One pass: what is put in is never searched for markers again.
    return _MARKER.sub(lambda m: parts[m.group(1)], template)


def scene_record(scene: ViewScene, buffers: Buffers) -> dict:
    """The JSON record of the scene, arrays as buffer ids in ``buffers``."""
    o = scene.options
    return _finite({
        "version": 1,
        "generator": f"usdprobe {__version__}, three.js {THREE_VERSION}",
        "source": scene.source,
        "bakedOnTheFly": scene.baked_on_the_fly,
        "options": {"rule": o.rule, "rotation": o.rotation_for(get_rule(o.rule)), "scale": o.scale,
                    "mode": o.mode,
                    "time": "earliest" if o.time is None else o.time,
                    "maxProbes": o.max_probes, "frames": list(o.frames) if o.frames else None},
        "upAxis": scene.up_axis,
        "metersPerUnit": scene.meters_per_unit,
        "colourSpace": scene.colour_space,
        "times": scene.times,
        "sky": {"colour": [float(c) for c in scene.sky]},
        "probes": [{
            "path": p.path, "name": p.path.rsplit("/", 1)[-1], "colour": [float(c) for c in p.colour],
            "importance": p.importance, "blendDistance": p.blend_distance, "shape": p.shape,
            "volume": p.volume, "onStage": p.on_stage,
            "frames": [{"outer": buffers.add(f.outer, "float32"), "inner": buffers.add(f.inner, "float32"),
                        "reason": f.reason} for f in p.frames],
        } for p in scene.probes],
        "prims": [_prim_record(p, buffers) for p in scene.prims],
        "findings": scene.findings,
        "skipped": [{"path": path, "reason": reason} for path, reason in scene.skipped],
        "notes": scene.notes,
        "budget": scene.budget, "points": scene.points, "shown": scene.shown,
        "texels": scene.texels, "shownTexels": scene.shown_texels,
    })


def _prim_record(prim: ShownPrim, buffers: Buffers) -> dict:
    texture = None
    if prim.texture is not None:
        step = prim.texture_step
        values = prim.texture.values[step // 2::step, step // 2::step]
        # Row 0 of the buffer is the bottom of the image (v = 0), as WebGL textures are.
        texture = {"size": int(values.shape[0]), "channels": int(values.shape[2]),
                   "step": step, "fileSize": prim.texture.size,
                   "files": list(prim.texture.files),
                   "half": buffers.add(values[::-1].astype(np.float16).view(np.uint16), "uint16")}
    return {
        "path": prim.path, "name": prim.path.rsplit("/", 1)[-1], "kind": prim.kind.value,
        "kindLabel": prim.kind.label, "perInstance": prim.kind is ItemKind.POINT_INSTANCER,
        "rule": prim.rule, "targets": prim.targets, "elements": prim.elements,
        "points": prim.points, "shown": prim.shown, "doubleSided": prim.double_sided,
        "notes": prim.notes, "explainMissing": prim.explain_missing, "texture": texture,
        "frames": [None if f is None else _frame_record(f, buffers) for f in prim.frames],
    }


def quantise(points: np.ndarray) -> tuple[np.ndarray, list[float], list[float]]:
    """(points as uint16 per axis, origin, scale): point ≈ origin + q / 65535 · scale, within
    half a step (scale / 131070) on each axis."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(points):
        return np.zeros((0, 3), np.uint16), [0.0] * 3, [1.0] * 3
    origin = points.min(axis=0)
    scale = points.max(axis=0) - origin
    scale[scale <= 0] = 1.0
    q = np.rint((points - origin) / scale * QUANTA).astype(np.uint16)
    return q, origin.tolist(), scale.tolist()


def _frame_record(frame: PrimFrame, buffers: Buffers) -> dict:
    vertices, rows = len(frame.positions), len(frame.sky)
    q, origin, scale = quantise(frame.positions)
    return {
        "vertices": vertices, "triangles": len(frame.triangles), "rows": rows,
        "positions": buffers.add(q, "uint16"), "origin": origin, "scale": scale,
        "index": buffers.indices(frame.triangles, vertices),
        "weights": buffers.add(frame.weights, "float32"),
        "sky": buffers.add(frame.sky, "float32"),
        "vertexRows": buffers.indices(frame.vertex_rows, rows),
        "rowElements": buffers.add(frame.row_elements, "uint32"),
        "uv": buffers.add(frame.uv, "float32"),
        "loose": buffers.indices(frame.loose, vertices),
        "explanations": {str(k): v for k, v in frame.explanations.items()},
    }


def _finite(value):
    """``value`` with every non-finite float as None (JSON has no NaN or infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        return _finite(value.item())
    return value


def _json_in_script(value) -> str:
    """JSON that a script element holds safely: every ``<`` escaped (``</script>``, ``<!--``)."""
    return json.dumps(value, ensure_ascii=False, separators=(",", ":"), allow_nan=False) \
        .replace("<", "\\u003c")


def _script_text(text: str) -> str:
    """JavaScript to put inside a script element as is: it must hold nothing that ends or
    re-opens one (the vendored files are checked here, and by a test)."""
    found = _UNSAFE_IN_SCRIPT.search(text)
    if found:
        raise ValueError(f"script text holds {found.group(0)!r} at {found.start()}: it cannot be inlined")
    return text


def _text(name: str) -> str:
    return resources.files("usdprobe.view").joinpath(name).read_text(encoding="utf-8")
