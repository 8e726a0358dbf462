"""What a bake binds: one enumeration of item kinds, and the item record.

Every part of usdprobe that handles items (bake, fingerprints, inspect, preview, validation,
the live engine) dispatches on `ItemKind` with exhaustive matching, so a kind added here fails
loudly (mypy, and `assert_never` at run time) wherever it is not handled yet.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pxr import Usd

if TYPE_CHECKING:
    from .skinning import SkinTarget


class ItemKind(enum.StrEnum):
    """The kinds of bake item; the value is the report's ``kind`` (SPEC §5 report)."""

    MESH = "mesh"  # a UsdGeom.Mesh, weighed per point
    SKINNED_MESH = "skinnedMesh"  # a mesh posed by UsdSkel, weighed per posed point
    INSTANCE = "instance"  # a native instance root: one constant tuple (area-weighted mean)
    POINT_INSTANCER = "pointInstancer"  # a PointInstancer: one tuple per instance

    @property
    def per_point(self) -> bool:
        """Whether the binding has one tuple per point of the prim (else one per whole)."""
        return self in (ItemKind.MESH, ItemKind.SKINNED_MESH)

    @property
    def per_instance(self) -> bool:
        """Whether the binding has one tuple per instance (a PointInstancer's surfaces)."""
        return self is ItemKind.POINT_INSTANCER

    @property
    def label(self) -> str:
        """The kind in words (``inspect``): mesh, skinned mesh, instance, pointInstancer instance."""
        return _LABELS[self]


_LABELS = {ItemKind.MESH: "mesh", ItemKind.SKINNED_MESH: "skinned mesh",
           ItemKind.INSTANCE: "instance", ItemKind.POINT_INSTANCER: "pointInstancer instance"}


@dataclass(frozen=True, slots=True)
class BakeItem:
    """A prim the bake binds, of one `ItemKind`; ``skin`` poses a skinned mesh."""

    kind: ItemKind
    prim: Usd.Prim
    skin: SkinTarget | None = None
    path: str = field(init=False)  # the prim's path as text, made once (it is asked often)

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", str(self.prim.GetPath()))
