"""Skinned meshes (UsdSkel): which meshes a skeleton poses, and their posed world points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from ..core.arrays import FloatArray, FloatingArray
from ..errors import UnreadablePrimError


class Skinning:
    """The skinned meshes under some SkelRoots, and how to pose them (UsdSkel's own API)."""

    def __init__(self, skel_roots: list[Usd.Prim]) -> None:
        self.cache = UsdSkel.Cache()
        self.targets: dict[Sdf.Path, SkinTarget] = {}  # mesh path → SkinTarget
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

    def world_points(self, local: FloatingArray, time: Usd.TimeCode,
                     xform_cache: UsdGeom.XformCache) -> FloatArray:
        """Posed world points, in UsdSkel's order: blend shapes on the rest points, then
        skinning in skeleton space, then the skeleton's world transform (USD ignores the
        mesh's own transform once it is skinned). A mesh no joint influences (a Skeleton
        without joints that drives only blend shapes is valid UsdSkel, SPEC §5 v2) gets
        no skinning step and keeps its own transform, as UsdSkelBakeSkinning does.
        Non-finite joint weights, joint transforms or posed points are UnreadablePrimError
        (USD skins them into NaN points silently)."""
        points = Vt.Vec3fArray.FromNumpy(np.asarray(local, dtype=np.float32))
        if self.query.HasBlendShapes():
            self._apply_blend_shapes(points, time)
        if not self.query.HasJointInfluences():
            mesh = np.array(xform_cache.GetLocalToWorldTransform(self.query.GetPrim()))
            return _finite_posed(np.asarray(points, dtype=np.float64) @ mesh[:3, :3] + mesh[3, :3])
        self._check_weights(time)
        skel = np.array(xform_cache.GetLocalToWorldTransform(self.skeleton.GetPrim()))
        xforms = self.skeleton.ComputeSkinningTransforms(time)
        if not xforms:
            raise UnreadablePrimError("its skeleton has no valid skinning transforms at the bake time")
        self._check_joints(xforms)
        if self.query.IsRigidlyDeformed():
            matrix = self.query.ComputeSkinnedTransform(xforms, time)
            if matrix is None:
                raise UnreadablePrimError("rigid skinning failed at the bake time")
            m = np.array(matrix)
            posed = np.asarray(points, dtype=np.float64) @ m[:3, :3] + m[3, :3]
        else:
            if not self.query.ComputeSkinnedPoints(xforms, points, time):
                raise UnreadablePrimError("skinning failed at the bake time: the joint influences "
                                          "do not match the points or the joints")
            posed = np.asarray(points, dtype=np.float64)
        return _finite_posed(posed @ skel[:3, :3] + skel[3, :3])

    def _check_weights(self, time: Usd.TimeCode) -> None:
        primvar = self.query.GetJointWeightsPrimvar()
        weights = primvar.Get(time) if primvar else None
        if weights is None:
            return
        values = np.asarray(weights, dtype=np.float64)
        if not np.isfinite(values).all():
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise UnreadablePrimError(f"primvars:skel:jointWeights[{bad}] is {values[bad]:g}; joint "
                                      "weights must be finite")

    def _check_joints(self, xforms: Vt.Matrix4dArray) -> None:
        matrices = np.asarray(xforms, dtype=np.float64).reshape(-1, 16)
        finite = np.isfinite(matrices).all(axis=1)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            order = self.skeleton.GetJointOrder()
            name = f"joint {order[bad]!r}" if bad < len(order) else f"joint {bad}"
            raise UnreadablePrimError(f"the skinning transform of {name} is not finite at the bake "
                                      "time: its animation's translations, rotations or scales (or "
                                      "the skeleton's rest or bind transforms) hold inf or NaN")

    def _apply_blend_shapes(self, points: Vt.Vec3fArray, time: Usd.TimeCode) -> None:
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


def _finite_posed(points: FloatArray) -> FloatArray:
    """The posed points, or UnreadablePrimError when one is not finite (a blend shape offset,
    or an overflow, the checks before did not catch)."""
    if not np.isfinite(points.sum()):
        bad = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
        raise UnreadablePrimError(f"its posed point {bad} is not finite at the bake time "
                                  f"({points[bad].tolist()})")
    return points
