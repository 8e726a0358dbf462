"""The scene source for instanced geometry: native instances and PointInstancer instances.

A prototype's meshes are read once (points and fan triangles in the prototype root's
space, nested native instances and nested PointInstancers' instances flattened into it) and
placed per instance by matrices, so a thousand instances of a teapot cost one read of the
teapot plus a matrix product each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TypeAlias, overload

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from ..core.arrays import BoolArray, FloatArray, IndexArray, IntArray
from ..core.surface import Surface
from ..errors import UnreadablePrimError
from ..tokens import BINDING_API
from .composition import same_stack_sources
from .kinds import BakeItem, ItemKind
from .meshes import EmptyPoints, read_local_mesh
from .transforms import CheckedXformCache, usd_message
from .walk import MAX_NESTING, proxy_prims


@dataclass(frozen=True, slots=True)
class PrototypePart:
    """One mesh of a prototype: its points and triangles, and where it sits in the prototype."""

    points: FloatArray  # (n, 3) in the mesh's local space
    triangles: IndexArray  # (m, 3)
    to_root: FloatArray  # (4, 4) mesh local → prototype root local (root's own xform excluded)


# Purpose as USD computes it on an instance proxy: what a prototype's prims inherit from
# the instance root (or the prim above a prototype root). A prototype is shared by instances
# whose roots may inherit different purposes, so its parts are cached per context.
Purpose: TypeAlias = UsdGeom.Imageable.PurposeInfo
_RENDERED = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)
# A prototype's parts are cached per (prototype path, purpose, whether it is inheritable).
_Key: TypeAlias = tuple[str, str, bool]


class PrototypeCache:
    """Reads each prototype's meshes once per bake time (and purpose context)."""

    def __init__(self, time: Usd.TimeCode) -> None:
        self.time = time
        self._parts: dict[_Key, tuple[PrototypePart, ...]] = {}
        self._xforms = CheckedXformCache(time)
        # (mesh path, reason, whether it only has no points now) for every mesh left out
        self.unread: list[tuple[str, str, bool]] = []
        self._hollow: set[_Key] = set()  # keys that lack a mesh only because it is empty now
        self._depth = 0

    def empty_now(self, root: Usd.Prim, above: Purpose | None = None) -> bool:
        """Whether ``root``'s parts lack a mesh that merely has no points at this time (a
        cache that starts empty): under ``--frames`` the root is sky-only at this time."""
        self.parts(root, above)
        return self._key(root, above)[0] in self._hollow

    def parts(self, root: Usd.Prim, above: Purpose | None = None) -> tuple[PrototypePart, ...]:
        """The renderable meshes under ``root`` (an instance or any prim).

        For a native instance this is its prototype's content; for other prims the subtree,
        with nested instances flattened: a nested native instance contributes its prototype's
        meshes, a nested PointInstancer each shown instance of its prototypes (inner ×
        outer placement, SPEC §5 nesting; its prototypes are not also read as themselves).
        Transforms are relative to ``root``, excluding ``root``'s own transform
        (PointInstancer and instance matrices carry that). A mesh is renderable by the
        purpose USD computes on its instance proxy: ``above`` is the purpose of the prim
        above ``root`` on that path (None: ``root`` is a prim of the stage, asked directly).
        UnreadablePrimError when instances nest deeper than `MAX_NESTING`.
        """
        key, start, info = self._key(root, above)
        if key not in self._parts:
            if self._depth >= MAX_NESTING:
                raise UnreadablePrimError(f"native instances nest more than {MAX_NESTING} levels "
                                          f"deep (at {root.GetPath()}); usdprobe reads at most "
                                          f"{MAX_NESTING}")
            self._depth += 1
            try:
                self._parts[key] = tuple(self._collect(start, info, key))
            finally:
                self._depth -= 1
        return self._parts[key]

    def _key(self, root: Usd.Prim, above: Purpose | None) -> tuple[_Key, Usd.Prim, Purpose]:
        """(cache key, the prim whose subtree is read, the purpose its children inherit)."""
        imageable = UsdGeom.Imageable(root)
        info = imageable.ComputePurposeInfo() if above is None else imageable.ComputePurposeInfo(above)
        start = root.GetPrototype() if root.IsInstance() else root
        return (str(start.GetPath()), str(info.purpose), info.isInheritable), start, info

    def _shown(self, prim: Usd.Prim, info: Purpose) -> bool:
        """Purpose default or render (as computed on the proxy path), and visible now."""
        return info.purpose in _RENDERED and \
            UsdGeom.Imageable(prim).ComputeVisibility(self.time) != UsdGeom.Tokens.invisible

    def _collect(self, root: Usd.Prim, info: Purpose, key: _Key) -> Iterator[PrototypePart]:
        infos = {root.GetPath(): info}  # purpose per visited prim, parents before children

        def purpose(prim: Usd.Prim) -> Purpose:
            chain = []  # prims between the nearest known ancestor and ``prim`` (pruned ones)
            while prim.GetPath() not in infos and not prim.IsPseudoRoot():
                chain.append(prim)
                prim = prim.GetParent()
            found = infos.get(prim.GetPath(), Purpose())  # above the root prims: nothing
            for p in reversed(chain):
                found = infos[p.GetPath()] = UsdGeom.Imageable(p).ComputePurposeInfo(found)
            return found

        if root.IsA(UsdGeom.PointInstancer):  # a prototype that is itself an instancer
            if self._shown(root, info):
                yield from self._nested_instancer(root, root, key, purpose)
            return
        # Prototypes of PointInstancers in this subtree are placed through their instancer.
        instanced = [Sdf.Path(t) for prim in Usd.PrimRange(root, Usd.PrimDefaultPredicate)
                     if prim != root and prim.IsA(UsdGeom.PointInstancer)
                     for t in UsdGeom.PointInstancer(prim).GetPrototypesRel().GetForwardedTargets()]
        it = iter(Usd.PrimRange(root, Usd.PrimDefaultPredicate))
        for prim in it:  # (``root`` itself may be a mesh: a PointInstancer's prototype)
            if instanced and any(prim.GetPath().HasPrefix(t) for t in instanced):
                it.PruneChildren()
                continue
            if prim != root and prim.IsInstance():
                it.PruneChildren()
                # Its meshes' purposes are its prototype's, under what this prim inherits:
                # a render mesh below a guide instance root still draws.
                if UsdGeom.Imageable(prim).ComputeVisibility(self.time) == UsdGeom.Tokens.invisible:
                    continue
                above = purpose(prim.GetParent())
                try:
                    to_root = self._relative(prim, root)
                except UnreadablePrimError as exc:  # its xformOps: its meshes are left out
                    self.unread.append((str(prim.GetPath()), str(exc), False))
                    continue
                for part in self.parts(prim, above):
                    yield PrototypePart(part.points, part.triangles, part.to_root @ to_root)
                if self.empty_now(prim, above):
                    self._hollow.add(key)
                continue
            mine = purpose(prim)
            if prim.IsA(UsdGeom.PointInstancer):
                it.PruneChildren()
                if self._shown(prim, mine):
                    yield from self._nested_instancer(prim, root, key, purpose)
                continue
            if not prim.IsA(UsdGeom.Mesh) or not self._shown(prim, mine):
                continue
            try:
                points, triangles = read_local_mesh(prim, self.time)
                to_root = self._relative(prim, root)
            except UnreadablePrimError as exc:
                empty = isinstance(exc, EmptyPoints)
                self.unread.append((str(prim.GetPath()), str(exc), empty))
                if empty:
                    self._hollow.add(key)
                continue
            yield PrototypePart(points, triangles, to_root)

    def _nested_instancer(self, prim: Usd.Prim, root: Usd.Prim, key: _Key,
                          purpose: Callable[[Usd.Prim], Purpose]) -> Iterator[PrototypePart]:
        """The parts of every shown instance of a PointInstancer below ``root``, each placed
        by its instance matrix (prototype xform included) × the instancer's place in root;
        ``purpose(prim)`` is a prim's purpose on the proxy path."""
        try:
            matrices, proto_indices, shown, targets = checked_placements(
                prim, self.time, self._relative(prim, root))
        except UnreadablePrimError as exc:
            self.unread.append((str(prim.GetPath()), str(exc), False))
            return
        stage = prim.GetStage()
        protos = [stage.GetPrimAtPath(t) for t in targets]
        aboves = [purpose(p.GetParent()) for p in protos]
        parts = [self.parts(p, above) for p, above in zip(protos, aboves, strict=True)]
        if any(self.empty_now(p, above) for p, above in zip(protos, aboves, strict=True)):
            self._hollow.add(key)
        for i in np.flatnonzero(shown[:len(proto_indices)]):
            for part in parts[proto_indices[i]]:
                yield PrototypePart(part.points, part.triangles, part.to_root @ matrices[i])

    def _relative(self, prim: Usd.Prim, root: Usd.Prim) -> FloatArray:
        if prim == root:
            return np.eye(4)
        matrix, _ = self._xforms.ComputeRelativeTransform(prim, root)
        return np.array(matrix)


def prototype_problems(caches: Sequence[PrototypeCache]) -> list[tuple[str, str]]:
    """(mesh path, reason) of the prototype meshes a bake at these times reports skipped: those
    unreadable at any time, and those with no points at every time. One empty at some times
    only is left out just then, as a mesh is (SPEC §5 v2 frames)."""
    empty_at = [{path for path, _, empty in c.unread if empty} for c in caches]
    return list(dict.fromkeys(
        (path, reason) for c in caches for path, reason, empty in c.unread
        if not empty or all(path in paths for paths in empty_at)))


def place(parts: tuple[PrototypePart, ...], path: str, matrix: FloatArray) -> Surface:
    """The surface of one instance: every part moved by ``to_root`` then ``matrix``."""
    points, triangles, offset = [], [], 0
    for part in parts:
        m = part.to_root @ matrix
        points.append(part.points @ m[:3, :3] + m[3, :3])
        triangles.append(part.triangles + offset)
        offset += len(part.points)
    if not points:
        return Surface(path, np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    return Surface(path, np.concatenate(points), np.concatenate(triangles))


# Instances placed a block at a time for `PlacedInstances.bounds`: a block's (B, n, 3)
# points stay a few MB.
_BOUNDS_BLOCK = 4096


class PlacedInstances(Sequence[Surface | None]):
    """A PointInstancer's instances as surfaces (None: not drawn: hidden, or an empty
    prototype), each placed by `place` when it is asked for and not held: held placed, a
    million instances of a small prototype cost ~1.3 KB each (points, triangles, bounds and
    the Surface), most of what a bake of them held beyond its output.

    ``parts`` per prototype, ``proto_indices`` and ``shown`` per instance, ``matrices``
    (I, 4, 4) their world placements (`instancer_placements`)."""

    def __init__(self, path: str, matrices: FloatArray, proto_indices: IndexArray,
                 shown: BoolArray, parts: Sequence[tuple[PrototypePart, ...]]):
        self.path = path
        self.matrices = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        self.proto_indices = np.asarray(proto_indices)
        self.shown = np.asarray(shown[:len(self.proto_indices)], dtype=bool)
        self.parts = list(parts)
        # Python lists for the per-instance look-ups (numpy scalars cost ~3 % of a bake here).
        self._protos, self._shown = self.proto_indices.tolist(), self.shown.tolist()

    def __len__(self) -> int:
        return len(self._protos)

    def _one(self, i: int) -> Surface | None:
        parts = self.parts[self._protos[i]]
        return place(parts, f"{self.path}[{i}]", self.matrices[i]) if self._shown[i] and parts else None

    @overload
    def __getitem__(self, index: int) -> Surface | None: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Surface | None, ...]: ...

    def __getitem__(self, index: int | slice) -> Surface | None | tuple[Surface | None, ...]:
        if isinstance(index, slice):
            return tuple(self._one(i) for i in range(*index.indices(len(self))))
        i = range(len(self))[index]  # negative indices, and IndexError past the end
        return self._one(i)

    def __iter__(self) -> Iterator[Surface | None]:
        return (self._one(i) for i in range(len(self)))

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """The world AABB of every drawn instance's points together (empty: +inf, −inf): the
        union of the surfaces' bounds, with `place`'s arithmetic (its matrix products, a
        block of instances per numpy call, give the same values bit for bit), none held."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for k, parts in enumerate(self.parts):
            drawn = np.flatnonzero(self.shown & (self.proto_indices == k))
            for start in range(0, len(drawn) if parts else 0, _BOUNDS_BLOCK):
                block = self.matrices[drawn[start:start + _BOUNDS_BLOCK]]
                for part in parts:
                    if not len(part.points):
                        continue
                    m = part.to_root @ block
                    points = np.matmul(part.points, m[:, :3, :3]) + m[:, None, 3, :3]
                    lo = np.minimum(lo, points.min(axis=(0, 1)))
                    hi = np.maximum(hi, points.max(axis=(0, 1)))
        return lo, hi


def place_all(parts: Sequence[PrototypePart], matrices: FloatArray) -> tuple[FloatArray, IntArray]:
    """The points and triangles of many instances of one prototype at once, as `place` gives
    each: points (I·n, 3) instance after instance (n: the parts' points together), triangles
    (I·m, 3) into them. ``matrices`` (I, 4, 4) are the instances' placements."""
    matrices = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
    count = len(matrices)
    if not parts or not count:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    per_part = []
    for part in parts:
        m = part.to_root @ matrices  # (I, 4, 4)
        per_part.append(np.einsum("nj,ijk->ink", np.asarray(part.points, dtype=np.float64),
                                  m[:, :3, :3]) + m[:, None, 3, :3])
    points = np.concatenate(per_part, axis=1)  # (I, n, 3): each instance's parts in order
    n = points.shape[1]
    offsets = np.cumsum([0] + [len(p.points) for p in parts[:-1]])
    triangles = np.concatenate([np.asarray(p.triangles, dtype=np.int64) + o
                                for p, o in zip(parts, offsets, strict=True)])
    every = (triangles[None] + (np.arange(count) * n)[:, None, None]).reshape(-1, 3)
    return points.reshape(-1, 3), every


def instance_matrices(instancer: UsdGeom.PointInstancer, time: Usd.TimeCode,
                      world: FloatArray) -> tuple[FloatArray, IntArray, BoolArray]:
    """(world matrices (i, 4, 4), prototype index per instance, shown mask) at ``time``.

    Matrices include each prototype root's own transform (USD's IncludeProtoXform) and the
    instancer's world transform; instances hidden by invisibleIds or inactiveIds are False
    in the mask.
    """
    if time.IsEarliestTime():
        # Velocities extrapolate from a numeric time: "earliest" means the first sample.
        samples = instancer.GetPositionsAttr().GetTimeSamples()
        time = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
    # IgnoreMask keeps one matrix per instance, so rows line up with protoIndices.
    try:
        local = instancer.ComputeInstanceTransformsAtTime(
            time, time, UsdGeom.PointInstancer.IncludeProtoXform, UsdGeom.PointInstancer.IgnoreMask)
    except Tf.ErrorException as exc:  # a prototype root's xformOps, say: one line
        raise UnreadablePrimError(f"its instance transforms cannot be computed "
                                  f"({usd_message(exc)})") from None
    matrices = np.array(local, dtype=np.float64).reshape(-1, 4, 4) @ world
    proto_indices = np.asarray(instancer.GetProtoIndicesAttr().Get(time) or [], dtype=np.int64)
    mask = np.asarray(instancer.ComputeMaskAtTime(time), dtype=bool)
    if mask.size == 0:
        mask = np.ones(len(matrices), dtype=bool)
    if not np.isfinite(matrices).all():
        bad = int(np.flatnonzero(~np.isfinite(matrices).all(axis=(1, 2)))[0])
        raise UnreadablePrimError(f"the transform of instance {bad} is not finite at the bake time")
    return matrices, proto_indices[:len(matrices)], mask


def checked_placements(prim: Usd.Prim, time: Usd.TimeCode,
                       to_parent: FloatArray) -> tuple[FloatArray, IntArray, BoolArray, list[Sdf.Path]]:
    """(matrices, prototype index per instance, shown mask, prototype paths) of a
    PointInstancer at ``time``, its instances placed by ``to_parent`` (the instancer's world
    transform, or its place in an outer prototype); UnreadablePrimError when the instancer
    cannot be drawn as authored (checked before USD warns about it)."""
    instancer = UsdGeom.PointInstancer(prim)
    targets = checked_instancer(instancer, time)
    matrices, proto_indices, shown = instance_matrices(instancer, time, to_parent)
    return matrices, proto_indices, shown, targets


def checked_instancer(instancer: UsdGeom.PointInstancer, time: Usd.TimeCode) -> list[Sdf.Path]:
    """The prototypes of a PointInstancer that can be drawn as authored at ``time``, else
    UnreadablePrimError: what `checked_placements` checks before any matrix (and before USD
    warns, in ComputeInstanceTransformsAtTime or a BBoxCache, about each bad index)."""
    targets: list[Sdf.Path] = instancer.GetPrototypesRel().GetForwardedTargets()
    missing = [a.GetBaseName() for a in (instancer.GetPositionsAttr(), instancer.GetProtoIndicesAttr())
               if a.Get(time) is None]
    if not targets:
        missing.append("prototypes")
    if missing:  # as Hydra does, such an instancer draws nothing
        raise UnreadablePrimError(f"{' and '.join(missing)} not authored: a PointInstancer needs "
                                  "positions, protoIndices and prototypes")
    positions = len(instancer.GetPositionsAttr().Get(time))
    authored = np.asarray(instancer.GetProtoIndicesAttr().Get(time), dtype=np.int64)
    if positions != len(authored):
        raise UnreadablePrimError(f"positions has {positions} entries and protoIndices "
                                  f"{len(authored)}; a PointInstancer needs one of each per instance")
    # Before USD computes the matrices (it warns about each bad index, over several lines).
    outside = np.flatnonzero((authored < 0) | (authored >= len(targets)))
    if len(outside):
        i = int(outside[0])
        more = f" (and {len(outside) - 1} more)" if len(outside) > 1 else ""
        raise UnreadablePrimError(f"protoIndices[{i}] is {int(authored[i])}{more}, but the instancer "
                                  f"has {len(targets)} prototype(s): every index must be in "
                                  f"0 … {len(targets) - 1}")
    return targets


def instancer_placements(prim: Usd.Prim, time: Usd.TimeCode, xforms: UsdGeom.XformCache,
                         prototypes: PrototypeCache,
                         ) -> tuple[FloatArray, IntArray, BoolArray, list[tuple[PrototypePart, ...]]]:
    """(world matrices, prototype index per instance, shown mask, parts per prototype) of a
    PointInstancer at ``time`` (`checked_placements` in world space)."""
    world = np.array(xforms.GetLocalToWorldTransform(prim))
    matrices, proto_indices, shown, targets = checked_placements(prim, time, world)
    stage = prim.GetStage()
    return matrices, proto_indices, shown, [prototypes.parts(stage.GetPrimAtPath(t)) for t in targets]


def shadowed_instances(items: Sequence[BakeItem]) -> list[tuple[Usd.Prim, str]]:
    """Native instance roots whose prototype would show another binding than the instance
    root's, each with why: ``[(instance root, reason), ...]``.

    The bake's layer sits in the root layer stack, so what it writes on a prim that another
    prim references in the same layer stack (an internal reference, an inherit) composes into
    the referencing prim too; inside a prototype those opinions sit on the meshes and beat
    the instance root's constant primvars. A prototype prim that already holds a binding (a
    referenced asset baked on its own) shadows the root the same way. ``items`` are the bake
    items (`BakeItem`s); a prototype is examined once however many instances share it.
    """
    baked = {item.prim.GetPath() for item in items}
    verdicts: dict[Sdf.Path, str | None] = {}
    found = []
    for item in items:
        if item.kind != ItemKind.INSTANCE:
            continue
        prototype = item.prim.GetPrototype()
        key = prototype.GetPath()
        if key not in verdicts:
            verdicts[key] = _composed_bake_item(prototype, baked)
        verdict = verdicts[key]
        if verdict is not None:
            found.append((item.prim, verdict))
    return found


def _composed_bake_item(prototype: Usd.Prim, baked: set[Sdf.Path]) -> str | None:
    """Why a prim below ``prototype`` (nested instances' prototypes included) would carry a
    binding of its own: a bake item whose opinions (same layer stack as the stage's root)
    compose into it, or a binding it already holds; else None."""
    # (Not below MAX_NESTING nested instances, which are not read: a prim's index also grows
    # with its depth, to a million nodes for a chain of internal references a thousand deep.)
    for prim in proxy_prims(prototype):
        if prim == prototype:
            continue  # the instance root's own binding is authored on the instance
        if BINDING_API in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
            name = prim.GetPath().MakeRelativePath(prototype.GetPath())
            return f"holds a binding already (on {name}, e.g. from a baked asset it references)"
        source = next((s for s in same_stack_sources(prim) if s in baked), None)
        if source is not None:
            return (f"composes the binding baked on {source} (an internal reference or "
                    "inherit in the same layer stack)")
    return None
