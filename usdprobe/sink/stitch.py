"""Stitching layers: copy the opinions of baked prims from several layers (a tiled bake's
tiles) into one output layer."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from pxr import Sdf

from .instancing import instancing_off_in


def stitch(output: Sdf.Layer, baked: Mapping[str, str], uninstanced: Sequence[str] = ()) -> None:
    """Copy every baked prim's opinions from the tile layer that baked it (``baked``: prim
    path → tile layer file) into ``output`` (parents before children: a copy replaces a
    prim's whole spec), and turn instancing off on the ``uninstanced`` prims, as every tile
    job did. (A tile layer may also hold other prims' specs — blocks for the prims that
    compose its bindings: the stitched layer gets its own, `usdprobe.bake.write`.)"""
    layers = {path: Sdf.Layer.FindOrOpen(path) for path in set(baked.values())}
    with Sdf.ChangeBlock():
        for prim_path in sorted(baked, key=lambda p: Sdf.Path(p).pathElementCount):
            source = layers[baked[prim_path]]
            if source.GetPrimAtPath(prim_path) is None:
                continue
            Sdf.CreatePrimInLayer(output, prim_path)
            Sdf.CopySpec(source, prim_path, output, prim_path)
        instancing_off_in(output, uninstanced)

