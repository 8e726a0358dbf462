"""The item reader: a bake item at one frame as the surfaces the rules weigh.

Every consumer of items — the bake, fingerprints, inspect, preview, validation and the live
engine — reads them through `read_item`, so what is weighed, what is hashed and what is
shown cannot drift apart, and a new `ItemKind` is handled here once (exhaustive ``match``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import assert_never

import numpy as np
from pxr import Usd, UsdGeom, UsdUtils

from ..core.arrays import Array, FloatingArray
from ..core.selection import ProbeSet
from ..core.surface import Surface
from ..core.volumes import VolumeIssue
from ..errors import UnreadablePrimError
from .instances import PlacedInstances, PrototypeCache, PrototypePart, instancer_placements, place
from .kinds import BakeItem, ItemKind
from .meshes import EmptyPoints, MeshArrays, point_count, read_mesh_surface
from .probes import read_probes
from .transforms import CheckedXformCache, one_line


@dataclass
class Frame:
    """Everything read once per bake time: transforms, probes and prototypes (fresh caches:
    USD's caches never invalidate, so a frame is read anew for each bake)."""

    code: Usd.TimeCode
    xforms: UsdGeom.XformCache
    probes: ProbeSet
    prototypes: PrototypeCache
    issues: tuple[VolumeIssue, ...] = ()


def read_frame(stage: Usd.Stage, code: Usd.TimeCode, rotation: str,
               scale: str = "honor", probes: ProbeSet | None = None) -> Frame:
    """The probes and caches of ``stage`` at ``code`` (probe issues kept for the report);
    ``probes`` read elsewhere are taken as they are (a tile job's stage holds only its items;
    the parent read the probes once, and reports their issues)."""
    xforms = CheckedXformCache(code)
    if probes is not None:
        return Frame(code, xforms, ProbeSet(probes.volumes), PrototypeCache(code))
    read, issues = read_probes(stage, code, rotation, xforms, scale)
    return Frame(code, xforms, read, PrototypeCache(code), tuple(issues))


def read_frames(stage: Usd.Stage, codes: Sequence[Usd.TimeCode], rotation: str,
                scale: str = "honor", probes: Sequence[ProbeSet] | None = None) -> list[Frame]:
    """`read_frame` at each of ``codes``, in order (``probes``: one ProbeSet per time, read
    elsewhere)."""
    if probes is not None and len(probes) != len(codes):
        raise ValueError(f"{len(probes)} probe sets for {len(codes)} bake times")
    return [read_frame(stage, code, rotation, scale, None if probes is None else probes[i])
            for i, code in enumerate(codes)]


@dataclass(frozen=True, slots=True)
class ItemGeometry:
    """One item at one frame, as the rules see it.

    ``surfaces``: for a per-point kind (mesh, skinned mesh) one surface, weighed per point;
    for an instance root one surface (all its meshes placed), weighed by its area mean; for
    a PointInstancer one per instance, None for an instance that is not drawn (hidden by
    invisibleIds/inactiveIds, or an empty prototype: sky only). ``arrays``: a mesh's stored
    arrays (texture mode reads its corners and UVs through them). ``inputs``: the arrays
    that, with the kind, determine the surfaces exactly — what a fingerprint hashes.
    """

    item: BakeItem
    surfaces: Sequence[Surface | None]  # a PointInstancer's: `PlacedInstances`, placed on use
    arrays: MeshArrays | None
    inputs: tuple[Array, ...]

    @property
    def bounds(self) -> tuple[FloatingArray, FloatingArray]:
        """World AABB of every surface together (empty bounds: lo = +inf, hi = -inf)."""
        if isinstance(self.surfaces, PlacedInstances):  # without placing them one by one
            return self.surfaces.bounds()
        if len(self.surfaces) == 1 and self.surfaces[0] is not None:  # a mesh
            return self.surfaces[0].lo, self.surfaces[0].hi
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for s in self.surfaces:
            if s is not None and len(s.points):
                lo, hi = np.minimum(lo, s.lo), np.maximum(hi, s.hi)
        return lo, hi


def _part_inputs(parts: Sequence[PrototypePart]) -> list[Array]:
    return [a for p in parts for a in (p.points, p.triangles, p.to_root)]


def read_item(item: BakeItem, frame: Frame, uv: str | None = None) -> ItemGeometry:
    """``item`` at ``frame``; UnreadablePrimError says why it cannot be read. ``uv`` (texture
    mode) adds that UV primvar to a mesh's inputs, since the texels depend on it.

    USD's own warnings while reading (UsdSkel's about joint influences, say: several lines
    each on stderr) are held; when the item cannot be read they end its reason, on one line.
    """
    held = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        return _read_item(item, frame, uv)
    except UnreadablePrimError as exc:
        said = "; ".join(dict.fromkeys(one_line(d.commentary)
                                       for d in held.TakeUncoalescedDiagnostics()))
        if said:
            raise type(exc)(f"{exc} (USD: {said})") from None
        raise
    finally:
        held.TakeUncoalescedDiagnostics()
        del held


def _read_item(item: BakeItem, frame: Frame, uv: str | None) -> ItemGeometry:
    prim, path = item.prim, item.path
    match item.kind:
        case ItemKind.MESH | ItemKind.SKINNED_MESH:
            surface, arrays, matrix = read_mesh_surface(prim, frame.code, frame.xforms, item.skin,
                                                        path)
            topology = [arrays.counts, arrays.indices, arrays.holes]
            if matrix is not None:
                # The stored points and the matrix determine the world points: hashing
                # those skips the transform's rounding.
                inputs = [arrays.points, matrix, *topology]
            else:
                inputs = [surface.points, *topology]
            if uv:
                inputs.extend(uv_inputs(prim, uv, frame.code))
            return ItemGeometry(item, (surface,), arrays, tuple(inputs))
        case ItemKind.INSTANCE:
            parts = frame.prototypes.parts(prim)
            if not parts:
                # Empty only now (a cache that starts empty): --frames bakes it sky-only then.
                error = EmptyPoints if frame.prototypes.empty_now(prim) else UnreadablePrimError
                raise error("native instance whose prototype has no renderable mesh")
            matrix = np.array(frame.xforms.GetLocalToWorldTransform(prim))
            return ItemGeometry(item, (place(parts, path, matrix),), None,
                                (matrix, *_part_inputs(parts)))
        case ItemKind.POINT_INSTANCER:
            matrices, proto_indices, shown, per_proto = instancer_placements(
                prim, frame.code, frame.xforms, frame.prototypes)
            inputs = [matrices, proto_indices, shown, np.array([len(per_proto)])]
            for proto in per_proto:
                inputs.extend(_part_inputs(proto))
            # Placed one at a time as they are weighed: none held (a million would be ~1 GB).
            return ItemGeometry(item, PlacedInstances(path, matrices, proto_indices, shown, per_proto),
                                None, tuple(inputs))
        case _:
            assert_never(item.kind)


def element_count(item: BakeItem, code: Usd.TimeCode) -> int:
    """How many tuples the item's binding has, read without reading its geometry: its points
    (a mesh), 1 (an instance root) or its instances (a PointInstancer)."""
    prim = item.prim
    match item.kind:
        case ItemKind.INSTANCE:
            return 1
        case ItemKind.POINT_INSTANCER:
            return len(UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get(code) or [])
        case ItemKind.MESH | ItemKind.SKINNED_MESH:
            return point_count(prim, code) or 0
        case _:
            assert_never(item.kind)


def surface_point_count(item: BakeItem, frame: Frame) -> int:
    """How many points the item's surfaces hold together at ``frame`` (a mesh's points, an
    instance's prototype meshes, every shown instance's of a PointInstancer), counted
    without placing them; 0 when it cannot be read."""
    prim = item.prim
    try:
        match item.kind:
            case ItemKind.MESH | ItemKind.SKINNED_MESH:
                return len(UsdGeom.Mesh(prim).GetPointsAttr().Get(frame.code) or [])
            case ItemKind.INSTANCE:
                return sum(len(p.points) for p in frame.prototypes.parts(prim))
            case ItemKind.POINT_INSTANCER:
                _, proto_indices, shown, parts = instancer_placements(
                    prim, frame.code, frame.xforms, frame.prototypes)
                sizes = np.array([sum(len(p.points) for p in proto) for proto in parts], dtype=np.int64)
                shown = np.asarray(shown[:len(proto_indices)], dtype=bool)
                return int(sizes[proto_indices[shown]].sum()) if len(sizes) else 0
            case _:
                assert_never(item.kind)
    except UnreadablePrimError:
        return 0


def uv_inputs(prim: Usd.Prim, uv: str, code: Usd.TimeCode) -> list[Array]:
    """A UV primvar's values, indices and interpolation as arrays (for fingerprints)."""
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(uv)
    if not primvar:
        return [np.array([0])]
    values = primvar.Get(code)
    indices = primvar.GetIndices(code)
    return [np.asarray(values if values is not None else [], dtype=np.float64),
            np.asarray(indices if indices is not None else [], dtype=np.int64),
            np.frombuffer(str(primvar.GetInterpolation()).encode(), dtype=np.uint8)]
