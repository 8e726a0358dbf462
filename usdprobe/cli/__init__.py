"""The ``usdprobe`` command: one module per command, argument parsing and printing only."""

from .app import main

__all__ = ["main"]
