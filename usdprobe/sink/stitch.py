"""Stitching layers: copy the opinions of baked prims from several layers (a tiled bake's
tiles) into one output layer."""

from __future__ import annotations

from collections.abc import Sequence

from pxr import Sdf


def stitch(output: Sdf.Layer, tile_layers: list[str], baked: list[str],
           uninstanced: Sequence[str] = ()) -> None:
    """Copy every baked prim's opinions from the tile layers into ``output`` (parents before
    children: a copy replaces a prim's whole spec, and the tiles hold disjoint prims), and
    turn instancing off on the ``uninstanced`` prims, as every tile job did."""
    where: dict[str, Sdf.Layer] = {}
    for path in tile_layers:
        layer = Sdf.Layer.FindOrOpen(path)
        for prim_path in layer_prims(layer):
            where.setdefault(prim_path, layer)
    with Sdf.ChangeBlock():
        for prim_path in sorted(set(baked) & set(where), key=lambda p: Sdf.Path(p).pathElementCount):
            source = where[prim_path]
            Sdf.CreatePrimInLayer(output, prim_path)
            Sdf.CopySpec(source, prim_path, output, prim_path)
        for prim_path in uninstanced:
            Sdf.CreatePrimInLayer(output, prim_path).instanceable = False


def layer_prims(layer: Sdf.Layer) -> list[str]:
    """Paths of every prim spec in ``layer``."""
    found: list[str] = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: found.append(str(p)) if p.IsPrimPath() else None)
    return found
