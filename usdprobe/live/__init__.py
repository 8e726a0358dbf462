"""The live engine (notice-driven re-bakes) and the session the usdview plugin drives."""

from .._exports import lazy

_NAMES = {
    "LiveBake": "engine", "ProbeSession": "session",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
