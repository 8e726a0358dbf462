"""For people: explanations (``usdprobe inspect``), the preview layer and its picture, and
the probes' cubemaps as lat-long images (``usdprobe cubemaps``)."""

from .._exports import lazy

_NAMES = {
    "explain_prim": "explain", "Explanation": "explain", "preview_stage": "layer",
    "PreviewOptions": "layer", "PreviewReport": "layer",
    "latlong_cubemaps": "latlong", "CubemapsReport": "latlong",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
