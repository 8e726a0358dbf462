"""Coverage: RP014, renderable meshes that no probe reaches; RP015, renderable meshes the
bake cannot read at all.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from pxr import Usd

from ..core.volumes import box_distance
from .facts import Issue, StageFacts
from .findings import ERROR, INFO
from .registry import check


@check("RP014", "MeshOutsideProbes", INFO, "mesh", stage_wide=True)
def mesh_covered_by_a_probe(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Renderable mesh outside every probe (sky only).

    No probe box reaches the mesh (or every point of it gets probe weight 0), so it reflects
    only the environment. Reported only on stages that have probes.
    Fix: enlarge or add a probe box around the mesh, e.g. raise ``reflectionProbe:boxSize``.
    """
    from ..core.weights import probe_weight

    probes = facts.probes
    item = facts.meshes.get(str(prim.GetPath()))
    if not len(probes) or item is None:
        return
    geometry = facts.geometry(item)  # the surface the bake weighs, from the same reader
    if isinstance(geometry, str):
        return  # the bake skips it with the reason (RP015)
    surface = geometry.surfaces[0]
    assert surface is not None
    for i in probes.overlapping(surface.lo, surface.hi):
        if probe_weight(surface.points, probes.volumes[i]).max(initial=0.0) > 0:
            return
    nearest, distance = _nearest_box(probes, surface)
    yield str(prim.GetPath()), (f"the mesh is outside every probe (nearest: {nearest}, "
                                f"{distance:.3g} away): it reflects only the sky; enlarge or add a "
                                "probe box to cover it if it should reflect the room")


def _nearest_box(probes, surface) -> tuple[str, float]:
    """(path, distance) of the probe box nearest to the surface's points — each box as the
    bake places it (oriented under ``--rotation honor``), the distance from its nearest
    point. Boxes are measured in order of the gap between AABBs (a lower bound, for every
    probe in one numpy pass: `usdprobe.core.volumes.aabb_gap`'s), until the next bound
    exceeds the best distance found."""
    volumes = probes.volumes
    lo, hi, path_rank = probes.derived("RP014 bounds", lambda ps: (
        np.array([v.world_lo for v in ps.volumes]).reshape(-1, 3),
        np.array([v.world_hi for v in ps.volumes]).reshape(-1, 3),
        np.argsort(np.argsort([v.path for v in ps.volumes], kind="stable"))))
    bounds = np.linalg.norm(np.maximum(0.0, np.maximum(lo - surface.hi, surface.lo - hi)), axis=1)
    best, best_path = np.inf, volumes[0].path
    for i in np.lexsort((path_rank, bounds)).tolist():
        if bounds[i] > best:
            break
        distance = box_distance(volumes[i], surface.points)
        if distance < best or (distance == best and volumes[i].path < best_path):
            best, best_path = distance, volumes[i].path
    return best_path, float(best)


@check("RP015", "UnreadableMesh", ERROR, "item", stage_wide=True)
def mesh_readable_by_the_bake(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Renderable mesh (or native instance, or PointInstancer) the bake cannot read and would
    skip.

    The bake reads each mesh's points and faces at the bake time and skips the mesh when
    points are missing, empty, not finite or not an array of 3-vectors, a face index is out
    of range, or the face counts do not add up to the indices; and any bake item whose
    transform (or a parent's) cannot be evaluated or is not finite, whose skinning holds inf
    or NaN, a PointInstancer with an index outside its prototypes, or instances nested too
    deep. It would never get a binding. The message is the bake report's reason.
    Fix: author finite ``points`` (point3f[]) and a ``faceVertexCounts`` /
    ``faceVertexIndices`` pair that match them, finite xformOps of their own type, finite
    joint weights and transforms, and protoIndices within the prototypes.
    """
    item = facts.items.get(str(prim.GetPath()))
    if item is None:
        return
    reason = facts.unreadable_reason(item)  # the bake's own reader: the bake report's text
    if reason is not None:
        yield str(prim.GetPath()), reason
