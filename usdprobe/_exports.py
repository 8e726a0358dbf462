"""Lazy public names for a package's ``__init__``: ``from usdprobe.bake import bake_stage``
imports `usdprobe.bake.run` only then, so a subpackage's ``__init__`` lists what it offers
without importing (or cycling through) its modules."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy(package: str, names: dict[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that finds each of ``names`` (name → module below
    ``package``) on first use."""
    def attribute(name: str) -> object:
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
    return attribute
