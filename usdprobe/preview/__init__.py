"""For people: explanations (``usdprobe inspect``), the preview layer and its picture."""

from .._exports import lazy

_NAMES = {
    "explain_prim": "explain", "Explanation": "explain", "preview_stage": "layer",
    "PreviewOptions": "layer", "PreviewReport": "layer",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
