"""The one edit a bake makes to the stage it reads: turning native instancing off where the
bake must bind an instance's meshes per point (SPEC §5 ``--instancing uninstance``, and
instances whose prototype would show another binding than their root's)."""

from __future__ import annotations

from collections.abc import Iterable

from pxr import Usd


def turn_off_instancing(prims: Iterable[Usd.Prim]) -> None:
    """Author ``instanceable = false`` on each of ``prims`` in the stage's edit target."""
    for prim in prims:
        prim.SetInstanceable(False)
