"""The page sink: writes a text file (``usdprobe view``'s HTML page) atomically.

The text goes to a temporary file beside the target, which is then renamed over it: a page
that fails or is interrupted half-way leaves the old file (or none), never a partial one.
The temporary is registered with `usdprobe.runtime.cleanup`, so a signal removes it.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from ..errors import InputError
from ..runtime import cleanup


def check_page_path(output: str | os.PathLike[str]) -> Path:
    """The page's path, or an InputError when its folder does not exist or it is a folder."""
    path = Path(output)
    folder = path.resolve().parent
    if not folder.is_dir():
        raise InputError(f"output {output}: folder {folder} does not exist")
    if path.is_dir():
        raise InputError(f"output {output}: is a folder; name the page file (e.g. {path / 'view.html'})")
    return path


def write_page(output: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``output`` atomically; returns the path written."""
    path = check_page_path(output)
    cleanup.begin()
    tmp = path.with_name(f".usdprobe-{os.getpid()}-{secrets.token_hex(3)}.tmp{path.suffix}")
    cleanup.remove_unless_finished(tmp)
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as out:
            out.write(text)
        with cleanup.signals_held():
            os.replace(tmp, path)
            cleanup.mark_committed()
    except OSError as exc:
        raise InputError(f"{output}: could not be written: {exc.strerror}") from None
    finally:
        if not cleanup.committed():
            cleanup.discard()
    return path
