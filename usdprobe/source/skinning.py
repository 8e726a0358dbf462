"""Skinned meshes (UsdSkel): which meshes a skeleton poses, and their posed world points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from ..errors import UnreadablePrimError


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
