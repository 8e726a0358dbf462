"""The scene source: the only module that reads a Usd.Stage into probe volumes and surfaces.

Everything downstream (selection, rules, weights) gets plain numpy arrays and frozen
records from here. Reading is per prim and per time; nothing here authors.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from ..core.selection import ProbeSet
from ..core.surface import Surface, transform_points
from ..core.topology import check_topology, fan_triangulate
from ..core.volumes import VolumeIssue, probe_volume
from ..errors import UnreadablePrimError
from ..tokens import BINDING_API, PROBE_API  # noqa: F401  (re-exported for readers)
from .kinds import BakeItem, ItemKind
from .probe_fields import read_probe_fields, sphere_problem, value_problems

# The schema's fallbacks (schema/schema.usda), used when an attribute has no value: the
# registry supplies them too, but only when usdprobe was registered in time. A test keeps
# these equal to the registry's.
PROBE_FALLBACKS = {
    "reflectionProbe:importance": 1,
    "reflectionProbe:blendDistance": 1.0,
    "reflectionProbe:boxSize": (10.0, 10.0, 10.0),
    "reflectionProbe:boxOffset": (0.0, 0.0, 0.0),
    "reflectionProbe:boxProjection": False,
    "reflectionProbe:intensity": 1.0,
}

_RENDERED_PURPOSES = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)


@dataclass(frozen=True, slots=True)
class SkippedPrim:
    """A prim the bake leaves alone, and why (shown in the report)."""

    path: str
    reason: str


def bake_time(time: float | None) -> Usd.TimeCode:
    """The time code a bake evaluates at: ``time`` or the stage's earliest time."""
    return Usd.TimeCode.EarliestTime() if time is None else Usd.TimeCode(time)


def has_probe_api(prim: Usd.Prim) -> bool:
    """Whether ReflectionProbeAPI is applied, registered or not (the type info always knows)."""
    return PROBE_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas()


def _value(prim: Usd.Prim, name: str, time: Usd.TimeCode):
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    return PROBE_FALLBACKS[name] if value is None else value


def _number(prim: Usd.Prim, name: str, time: Usd.TimeCode, shape: tuple[int, ...]):
    value = _value(prim, name, time)
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape:
        kind = "a number" if shape == () else f"{shape[0]} numbers"
        raise UnreadablePrimError(f"{name} is {value!r}; expected {kind}")
    return array


def probe_prims(stage: Usd.Stage) -> Iterator[Usd.Prim]:
    """Active, loaded, defined prims with ReflectionProbeAPI, inside instances too."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        if has_probe_api(prim):
            yield prim


def read_probes(stage: Usd.Stage, time: Usd.TimeCode, rotation: str,
                xform_cache: UsdGeom.XformCache | None = None,
                scale: str = "honor") -> tuple[ProbeSet, list[VolumeIssue]]:
    """The probes that take part at ``time``, and every probe left out or altered, with why.

    Invisible probes take no part (not reported: hiding is a deliberate choice); probes
    that are not Xformable, have unreadable values or degenerate boxes are reported.
    """
    cache = xform_cache or UsdGeom.XformCache(time)
    volumes, issues = [], []
    for prim in probe_prims(stage):
        path = str(prim.GetPath())
        xformable = UsdGeom.Xformable(prim)
        if not xformable:
            issues.append(VolumeIssue(path, f"ReflectionProbeAPI on a {prim.GetTypeName() or 'typeless'} "
                                            "prim, which is not Xformable", True))
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        try:
            size = _number(prim, "reflectionProbe:boxSize", time, (3,))
            offset = _number(prim, "reflectionProbe:boxOffset", time, (3,))
            importance = _number(prim, "reflectionProbe:importance", time, ())
            blend = _number(prim, "reflectionProbe:blendDistance", time, ())
        except UnreadablePrimError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if importance != np.round(importance):
            issues.append(VolumeIssue(path, f"reflectionProbe:importance is {importance:g}; "
                                            "expected an integer", True))
            continue
        matrix = np.array(cache.GetLocalToWorldTransform(prim))
        try:  # SPEC §9: a sphere is its bounding box for the box volume
            fields = read_probe_fields(prim, time, matrix, size, offset, float(blend))
        except ValueError as exc:
            issues.append(VolumeIssue(path, str(exc), True))
            continue
        if problem := sphere_problem(fields):
            issues.append(VolumeIssue(path, problem, True))
            continue
        issues.extend(VolumeIssue(path, why, False) for why in value_problems(prim, time))
        volume, issue = probe_volume(path, matrix, fields.urp_box_size(), offset,
                                     int(importance), float(blend), rotation, fields, scale)
        if issue:
            issues.append(issue)
        if volume:
            volumes.append(volume)
    return ProbeSet(tuple(volumes)), issues


def is_rendered(prim: Usd.Prim, time: Usd.TimeCode) -> bool:
    """Purpose default or render, and visible at ``time``."""
    imageable = UsdGeom.Imageable(prim)
    return (imageable.ComputePurpose() in _RENDERED_PURPOSES
            and imageable.ComputeVisibility(time) != UsdGeom.Tokens.invisible)


def _not_rendered_reason(prim: Usd.Prim, time: Usd.TimeCode,
                         later: Sequence[Usd.TimeCode] = ()) -> str | None:
    imageable = UsdGeom.Imageable(prim)
    purpose = imageable.ComputePurpose()
    if purpose not in _RENDERED_PURPOSES:
        return f"purpose is {purpose}: only default and render geometry is baked"
    if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
        # Rare, so the other bake times are asked only here: a prim shown at any is baked.
        if any(imageable.ComputeVisibility(t) != UsdGeom.Tokens.invisible for t in later):
            return None
        return "invisible at the bake time" if not later else "invisible at every bake time"
    return None


def renderable_prims(stage: Usd.Stage, time: Usd.TimeCode,
                     later: Sequence[Usd.TimeCode] = ()) -> tuple[list[BakeItem], list[SkippedPrim]]:
    """The prims a bake binds (SPEC §5) and the prims it deliberately leaves out.

    Walks the composed stage (references, loaded payloads, selected variants). Meshes are
    bound per point; native instance roots and PointInstancers as wholes (their prototypes
    are read through them, never authored). Guide and proxy purposes and invisible prims
    are skipped with their reason; with ``later`` bake times, a prim invisible at ``time``
    but shown at one of those is baked.
    """
    items: list[BakeItem] = []
    skipped: list[SkippedPrim] = []
    prototypes: dict = {}  # PointInstancer prototype path → its instancer's path
    skel_roots: list[Usd.Prim] = []
    it = iter(Usd.PrimRange.Stage(stage, Usd.PrimDefaultPredicate))
    for prim in it:
        if prim.IsA(UsdSkel.Root):
            skel_roots.append(prim)
        instancer = prim.IsA(UsdGeom.PointInstancer)
        if not (instancer or prim.IsInstance() or prim.IsA(UsdGeom.Mesh)):
            continue
        if instancer:
            for target in UsdGeom.PointInstancer(prim).GetPrototypesRel().GetForwardedTargets():
                prototypes[target] = prim.GetPath()
        if instancer or prim.IsInstance():
            it.PruneChildren()  # prototypes are read through their instancer or instances
        reason = _not_rendered_reason(prim, time, later)
        if reason:
            skipped.append(SkippedPrim(str(prim.GetPath()), reason))
            continue
        kind = (ItemKind.POINT_INSTANCER if instancer else ItemKind.INSTANCE if prim.IsInstance()
                else ItemKind.MESH)
        items.append(BakeItem(kind, prim))
    if prototypes:  # prototypes kept outside their instancer are not baked as themselves
        kept = []
        for item in items:
            owner = next((prototypes[p] for p in item.prim.GetPath().GetPrefixes()
                          if p in prototypes), None)
            if owner is None:
                kept.append(item)
            else:
                skipped.append(SkippedPrim(str(item.prim.GetPath()),
                                           f"prototype of the PointInstancer {owner}: baked through it"))
        items = kept
    if skel_roots:
        skinned = Skinning(skel_roots)
        items = [BakeItem(ItemKind.SKINNED_MESH, i.prim, skinned.targets[i.prim.GetPath()])
                 if i.kind is ItemKind.MESH and i.prim.GetPath() in skinned.targets else i
                 for i in items]
    return items, skipped


def items_at(stage: Usd.Stage, entries) -> list[BakeItem]:
    """Bake items from known (path, kind) pairs, without walking the stage (a parallel
    worker is handed its items by the process that walked it). Paths inside instances give
    instance proxies, which read like any prim."""
    items, skinnings = [], {}
    for path, name in entries:
        kind = ItemKind(name)
        prim = stage.GetPrimAtPath(path)
        if not prim:
            raise UnreadablePrimError(f"{path}: no such prim on this stage")
        skin = None
        if kind is ItemKind.SKINNED_MESH:
            root = next((p for p in _ancestors(prim) if p.IsA(UsdSkel.Root)), None)
            if root is not None:
                key = str(root.GetPath())
                if key not in skinnings:
                    skinnings[key] = Skinning([root])
                skin = skinnings[key].targets.get(prim.GetPath())
        items.append(BakeItem(kind, prim, skin))
    return items


def _ancestors(prim: Usd.Prim):
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()


class Skinning:
    """The skinned meshes under some SkelRoots, and how to pose them (UsdSkel's own API)."""

    def __init__(self, skel_roots: list[Usd.Prim]):
        self.cache = UsdSkel.Cache()
        self.targets: dict = {}  # mesh path → SkinTarget
        predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
        for root_prim in skel_roots:
            root = UsdSkel.Root(root_prim)
            self.cache.Populate(root, predicate)
            for binding in self.cache.ComputeSkelBindings(root, predicate):
                skeleton = self.cache.GetSkelQuery(binding.GetSkeleton())
                for query in binding.GetSkinningTargets():
                    if query.GetPrim().IsA(UsdGeom.Mesh):
                        self.targets[query.GetPrim().GetPath()] = SkinTarget(skeleton, query)


@dataclass(frozen=True, slots=True)
class SkinTarget:
    skeleton: UsdSkel.SkeletonQuery
    query: UsdSkel.SkinningQuery

    def world_points(self, local: np.ndarray, time: Usd.TimeCode) -> np.ndarray:
        """Posed world points, in UsdSkel's order: blend shapes on the rest points, then
        skinning in skeleton space, then the skeleton's world transform (USD ignores the
        mesh's own transform once it is skinned). A mesh no joint influences (a Skeleton
        without joints that drives only blend shapes is valid UsdSkel, SPEC §5 v2) gets
        no skinning step and keeps its own transform, as UsdSkelBakeSkinning does."""
        points = Vt.Vec3fArray.FromNumpy(np.asarray(local, dtype=np.float32))
        if self.query.HasBlendShapes():
            self._apply_blend_shapes(points, time)
        if not self.query.HasJointInfluences():
            mesh = np.array(UsdGeom.Xformable(self.query.GetPrim()).ComputeLocalToWorldTransform(time))
            return np.asarray(points, dtype=np.float64) @ mesh[:3, :3] + mesh[3, :3]
        xforms = self.skeleton.ComputeSkinningTransforms(time)
        if not xforms:
            raise UnreadablePrimError("its skeleton has no valid skinning transforms at the bake time")
        if self.query.IsRigidlyDeformed():
            matrix = self.query.ComputeSkinnedTransform(xforms, time)
            if matrix is None:
                raise UnreadablePrimError("rigid skinning failed at the bake time")
            m = np.array(matrix)
            posed = np.asarray(points, dtype=np.float64) @ m[:3, :3] + m[3, :3]
        else:
            if not self.query.ComputeSkinnedPoints(xforms, points, time):
                raise UnreadablePrimError("skinning failed at the bake time (joint influences do not match)")
            posed = np.asarray(points, dtype=np.float64)
        skel = np.array(UsdGeom.Xformable(self.skeleton.GetPrim()).ComputeLocalToWorldTransform(time))
        return posed @ skel[:3, :3] + skel[3, :3]

    def _apply_blend_shapes(self, points, time: Usd.TimeCode) -> None:
        """Offset ``points`` (a Vt array, in place) by the animation's blend-shape weights."""
        anim = self.skeleton.GetAnimQuery()
        if not anim:
            return
        weights = self.query.GetBlendShapeMapper().Remap(anim.ComputeBlendShapeWeights(time))
        shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(self.query.GetPrim()))
        sub_weights, shape_indices, sub_indices = shapes.ComputeSubShapeWeights(weights)
        if not shapes.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices,
                                            shapes.ComputeBlendShapePointIndices(),
                                            shapes.ComputeSubShapePointOffsets(), points):
            raise UnreadablePrimError("blend shapes could not be applied at the bake time")


def composition_problems(stage: Usd.Stage) -> list[SkippedPrim]:
    """Prims whose references or payloads could not be composed (their content is not baked)."""
    problems = []
    for error in stage.GetCompositionErrors():
        site = getattr(error, "rootSite", None)
        path = str(site.path) if site is not None else "/"
        problems.append(SkippedPrim(path, f"not composed, so not baked: {str(error).strip()}"))
    return problems


class EmptyPoints(UnreadablePrimError):
    """A mesh with no points at a time (caches often start empty): nothing to read then."""


@dataclass(frozen=True, slots=True)
class MeshArrays:
    """A mesh's arrays at one time, checked: local points (n, 3) float32 and its faces."""

    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    holes: np.ndarray

    def corners(self) -> np.ndarray:
        """Fan triangles (m, 3) as face-vertex (corner) indices, holes removed."""
        return fan_triangulate(self.counts, self.indices, len(self.points), self.holes)

    def triangles(self) -> np.ndarray:
        """Fan triangles (m, 3) as point indices, holes removed."""
        corners = self.corners()
        return self.indices[corners] if len(corners) else np.zeros((0, 3), np.int64)


def read_mesh_arrays(prim: Usd.Prim, time: Usd.TimeCode) -> MeshArrays:
    """A mesh's points and faces at ``time``; UnreadablePrimError says what is wrong with them."""
    mesh = UsdGeom.Mesh(prim)
    points = mesh.GetPointsAttr().Get(time)
    if points is None:
        raise UnreadablePrimError("points has no value at the bake time")
    local = np.asarray(points).reshape(-1, 3)  # a read-only view of the float32 values
    if len(local) == 0:
        raise EmptyPoints("points is empty")
    if not np.isfinite(local.sum(dtype=np.float64)):  # one pass (float64: 3e38 + 3e38 is finite)
        bad = int(np.flatnonzero(~np.isfinite(local).all(axis=1))[0])
        raise UnreadablePrimError(f"points[{bad}] is not finite ({local[bad].tolist()})")

    def ints(value) -> np.ndarray:  # a view of USD's int32 arrays, no copy
        return np.asarray(value if value is not None else np.zeros(0, np.int32)).reshape(-1)

    arrays = MeshArrays(local, ints(mesh.GetFaceVertexCountsAttr().Get(time)),
                        ints(mesh.GetFaceVertexIndicesAttr().Get(time)),
                        ints(mesh.GetHoleIndicesAttr().Get(time)))
    check_topology(arrays.counts, arrays.indices, len(local))  # TopologyError: unreadable
    return arrays


def read_local_mesh(prim: Usd.Prim, time: Usd.TimeCode) -> tuple[np.ndarray, np.ndarray]:
    """A mesh's local points (n, 3) float64 and fan triangles (m, 3); UnreadablePrimError
    says what is wrong."""
    arrays = read_mesh_arrays(prim, time)
    return np.asarray(arrays.points, dtype=np.float64), arrays.triangles()


def read_mesh_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                      skin: SkinTarget | None = None) -> tuple[Surface, MeshArrays]:
    """A mesh's surface (see `read_surface`) and its own arrays (for UVs and corners)."""
    arrays = read_mesh_arrays(prim, time)
    if skin is not None:
        world = skin.world_points(np.asarray(arrays.points, dtype=np.float64), time)
    else:
        world = transform_points(arrays.points, xform_cache.GetLocalToWorldTransform(prim))
    return Surface(str(prim.GetPath()), world, make_triangles=arrays.triangles), arrays


def read_surface(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                 skin: SkinTarget | None = None) -> Surface:
    """World-space points (skinned when ``skin`` is given) of a mesh, its fan triangles made
    on first use; UnreadablePrimError says what is wrong."""
    return read_mesh_surface(prim, time, xform_cache, skin)[0]
