"""Nothing lost: a snapshot of every file an input composes or uses, to compare after a case.

The files are found independently of usdprobe's own walk (`usdprobe.sink.protected`): the
composed stage's used layers (payloads loaded) and everything `UsdUtils.ComputeAllDependencies`
names (every variant, payloads, clips, assets). Each is recorded by bytes, mode, inode and
link count, so a rewrite, a chmod, a replaced inode or a broken hard link all show.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from pxr import Tf, Usd, UsdUtils


@dataclass(frozen=True)
class FileState:
    data: bytes
    mode: int
    inode: int
    links: int


def used_files(path: str | os.PathLike) -> set[Path]:
    """The real paths of the layers and assets the input at ``path`` composes or uses."""
    held = UsdUtils.CoalescingDiagnosticDelegate()  # unresolved paths warn: not the test's business
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
        found = {layer.realPath for layer in stage.GetUsedLayers() if layer.realPath}
        try:
            layers, assets, _ = UsdUtils.ComputeAllDependencies(str(path))
        except Tf.ErrorException:  # a name USD cannot hold as an asset path: the stage's layers
            layers, assets = [], []
        found |= {layer.realPath for layer in layers if layer.realPath}
        found |= set(assets)
    finally:
        held.TakeUncoalescedDiagnostics()
    return {Path(os.path.realpath(p)) for p in found if os.path.isfile(p)}


class Snapshot:
    """The state of every file ``input`` uses now; `assert_unchanged` compares."""

    def __init__(self, input: str | os.PathLike, *extra: str | os.PathLike):
        self.files = used_files(input) | {Path(os.path.realpath(p)) for p in extra}
        assert self.files, f"{input} uses no file?"
        self.states = {path: _state(path) for path in self.files}

    def assert_unchanged(self, except_: tuple[str | os.PathLike, ...] = ()) -> None:
        """Every file as it was (bytes, mode, inode, links), but those of ``except_``."""
        spared = {Path(os.path.realpath(p)) for p in except_}
        for path, before in self.states.items():
            if path in spared:
                continue
            assert path.exists(), f"{path} is gone"
            after = _state(path)
            assert after.data == before.data, f"{path} was rewritten"
            assert after.mode == before.mode, f"{path}: mode {before.mode:o} became {after.mode:o}"
            assert after.inode == before.inode, f"{path} was replaced (a new inode)"
            assert after.links == before.links, f"{path}: {before.links} links became {after.links}"


def _state(path: Path) -> FileState:
    st = path.stat()
    return FileState(path.read_bytes(), st.st_mode, st.st_ino, st.st_nlink)
