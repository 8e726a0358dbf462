"""Texture mode's check RP020: UV sets that overlap themselves, where a texture bake is asked
for (the stage records one, or ``validate --uv NAME``).

The overlap is measured as the bake measures it (`usdprobe.core.texels.uv_overlap`: the same
rasterisation, nothing weighed); the docstring is the user-facing description.
"""

from __future__ import annotations

from collections.abc import Iterator

from pxr import Usd

from ..core.texels import OVERLAP_WARNING_SHARE, uv_overlap
from ..errors import UnreadablePrimError
from ..source.uv import read_uv_primvar
from .facts import Issue, StageFacts
from .findings import WARNING
from .registry import check


@check("RP020", "OverlappingUVs", WARNING, "mesh")
def uvs_do_not_overlap(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Texture mode: the mesh's UV set overlaps itself.

    More than 1 % of the texels its UVs cover lie under more than one UV triangle (a clean
    unwrap has none). A texel holds the weights of one surface point only, so where islands
    overlap the texture disagrees with the surface it is drawn on. Checked when the stage
    records a texture bake (``usdprobe:options`` mode ``texture``: its ``--uv`` and
    ``--texture-size``) or with ``validate --uv NAME`` (at the recorded size, else 512).
    Fix: give the mesh UVs that do not overlap (a unique unwrap: no stacked faces, no
    mirrored halves), or bake it in vertex mode.
    """
    wanted = facts.texture_uv()
    item = facts.meshes.get(str(prim.GetPath()))
    if wanted is None or item is None:
        return
    name, size = wanted
    geometry = facts.geometry(item)
    if isinstance(geometry, str) or geometry.arrays is None:
        return  # the bake skips it with the reason (RP015)
    arrays = geometry.arrays
    try:
        uv = read_uv_primvar(prim, facts.time, name, len(arrays.indices))
        found = uv_overlap(uv, arrays.corner_fans, arrays.fans(), len(arrays.points), size)
    except UnreadablePrimError:
        return  # no usable UV set: the bake binds it per point and notes why
    if found.overlaps:
        yield str(prim.GetPath()), (
            f"UV set '{name}' overlaps: {found.overlapping:,} of the {found.texels:,} texels it "
            f"covers at {size}×{size} ({found.share:.1%}, above {OVERLAP_WARNING_SHARE:.0%}) lie "
            "under more than one UV triangle, so a texture bake gives them the weights of one "
            "of those surface points only; give the mesh UVs that do not overlap, or bake it "
            "in vertex mode")
