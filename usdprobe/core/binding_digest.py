"""One digest of a binding as written (SPEC §2), from plain values: the writer takes it from
what it authors, the reader from the specs it finds, so an incremental bake can prove that a
binding it reuses is the one it wrote (a hand edit or a flipped bit shows as another digest)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import xxhash

from .arrays import Float32Array

# A primvar as written: (name, interpolation, elementSize, [(time or None, values), …]).
Primvar = tuple[str, str, int, Sequence[tuple[float | None, Float32Array]]]


def binding_digest(targets: Sequence[str], rule: str, primvars: Iterable[Primvar],
                   assets: Iterable[tuple[str, str]], blocked: Iterable[str]) -> str:
    """The digest of a binding: its targets in order, its rule, each primvar's interpolation,
    element size and float32 values per time (the default first), each texture asset's file
    name (its folder is named for its files' digest, `usdprobe.sink.texture_file.intact`)
    and each blocked property — the properties in name order, whatever order they were authored."""
    h = xxhash.xxh3_128()
    h.update(("\0".join(targets) + "\1" + rule).encode())
    for name, interpolation, size, samples in sorted(primvars, key=lambda p: p[0]):
        h.update(f"\2{name}\0{interpolation}\0{size}".encode())
        for time, values in sorted(samples, key=lambda s: (s[0] is not None, s[0] or 0.0)):
            h.update(b"\3" + repr(None if time is None else float(time)).encode())
            h.update(np.ascontiguousarray(values, dtype=np.float32).reshape(-1).data)
    for name, path in sorted(assets):  # by file name: the folder is renamed when committed
        h.update(f"\4{name}\0{path.rsplit('/', 1)[-1]}".encode())
    for name in sorted(blocked):
        h.update(f"\5{name}".encode())
    return h.hexdigest()
