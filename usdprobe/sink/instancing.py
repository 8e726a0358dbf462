"""The one edit a bake makes to the stage it reads: turning native instancing off where the
bake must bind an instance's meshes per point (SPEC §5 ``--instancing uninstance``, and
instances whose prototype would show another binding than their root's)."""

from __future__ import annotations

from collections.abc import Iterable

from pxr import Sdf, Usd


def turn_off_instancing(prims: Iterable[Usd.Prim]) -> None:
    """Author ``instanceable = false`` on each of ``prims`` in the stage's edit target."""
    for prim in prims:
        prim.SetInstanceable(False)


def instancing_off_in(layer: Sdf.Layer, roots: Iterable[str]) -> None:
    """Author ``instanceable = false`` on the prims at ``roots`` in ``layer`` (before a stage
    is opened on it: a tile job's, and the stitched output's)."""
    for root in roots:
        Sdf.CreatePrimInLayer(layer, root).instanceable = False
