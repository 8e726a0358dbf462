"""Which bake items an edit of the input's layers can change, from the layer prints of two
bakes (`usdprobe.source.layer_prints`) and USD's own dependency tracking.

A layer whose digest is unchanged changed nothing. In a changed layer, the prim specs whose
digest differs (added and removed ones included) are the edit; the stage's composition cache
(Pcp) says which composed prims compose them — through sublayers, references, payloads,
inherits, specializes or variants. An item can change when such a prim is the item, one of
its ancestors (transforms, visibility) or descendants (an instance's or a PointInstancer's
prototypes), or a prototype the item places (native instancing, nested included: a
prototype's source instance is only one of its instances). A changed layer whose spec
digests the previous bake did not take (a full bake takes file digests only) counts as
changed whole: every prim that uses it. Where that cannot be told precisely, every item is
read again (`changed_prims` returns None): a layer of the root layer stack changed whole, a
layer no longer used
(deleted, unresolved), the layer-level fields of a layer (stage metadata, sublayers, default
prim), a root prim spec removed from a referenced layer, a layer no prim index uses (value
clips). Skinned meshes are read again on any edit (skeletons, animations and bindings reach
them from anywhere in namespace).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import assert_never

from pxr import Pcp, Sdf, Usd, UsdGeom

from .kinds import BakeItem, ItemKind
from .layer_prints import LayerPrint, changed_specs, layer_key

_ROOT = "/"  # a layer print's entry for the layer's own fields (`layer_prints.spec_digests`)


def changed_prims(stage: Usd.Stage, old: Mapping[str, LayerPrint],
                  new: Mapping[str, LayerPrint]) -> set[Sdf.Path] | None:
    """The composed prims of ``stage`` whose opinions differ between the layer prints ``old``
    (the previous bake's) and ``new`` (the stage's now), or None when that cannot be told
    (see the module docstring): every item must be read again."""
    if set(old) - set(new):
        return None
    used = {layer_key(layer): layer for layer in stage.GetUsedLayers(includeClipLayers=True)}
    found: set[Sdf.Path] = set()
    for identifier, now in new.items():
        before = old.get(identifier)
        if before is not None and before.digest == now.digest != "unknown":
            continue
        if before is None:  # newly used: the arc that brought it in changed elsewhere
            before = LayerPrint(identifier, "", {_ROOT: (now.specs or {}).get(_ROOT, "")})
        layer = used.get(identifier)
        if before.specs is None or now.specs is None or layer is None:
            # Changed, but which of its specs is not known: whatever uses the layer at all.
            prims = _users(stage, layer) if layer is not None else None
            if prims is None:
                return None
            found |= prims
            continue
        specs = changed_specs(before, now)
        if Sdf.Path(_ROOT) in specs:
            return None
        removed = {Sdf.Path(p) for p in set(before.specs) - set(now.specs)}
        prims = dependent_prims(stage, layer, specs, removed)
        if prims is None:
            return None
        found |= prims
    return found


def _pcp_cache(stage: Usd.Stage) -> Pcp.Cache | None:
    """The stage's composition cache: `Usd.Stage._GetPcpCache` is the one USD API that says
    which composed prims a spec reaches (usdview's change processing asks it too); it is
    private to USD's Python bindings, so without it (None) an incremental bake reads every
    item, as it would without any record."""
    get = getattr(stage, "_GetPcpCache", None)
    return get() if get is not None else None


def _users(stage: Usd.Stage, layer: Sdf.Layer) -> set[Sdf.Path] | None:
    """Every composed prim with an opinion from ``layer``, or None when that is every prim (a
    layer of the root layer stack) or cannot be told (`dependent_prims`)."""
    cache = _pcp_cache(stage)
    if cache is None or any(s.identifier.rootLayer == stage.GetRootLayer()
                            for s in cache.FindAllLayerStacksUsingLayer(layer)):
        return None
    return dependent_prims(stage, layer, [spec.path for spec in layer.rootPrims])


def dependent_prims(stage: Usd.Stage, layer: Sdf.Layer, specs: Iterable[Sdf.Path],
                    removed: Iterable[Sdf.Path] = ()) -> set[Sdf.Path] | None:
    """The composed prims whose opinions come from ``specs`` of ``layer`` or their
    descendants, as the stage's composition cache records it; None when no layer stack of the
    stage uses ``layer`` (a value clip) or a root spec of a referenced layer was removed.

    A spec with no prim index (``removed`` ones, whose prims are gone) is found through its
    parent: the prims composing the parent, with the child's name (`_pcp_cache`).
    """
    cache = _pcp_cache(stage)
    stacks = cache.FindAllLayerStacksUsingLayer(layer) if cache is not None else ()
    if cache is None or not stacks:
        return None
    gone = set(removed)
    every = Pcp.DependencyTypeAnyIncludingVirtual
    found: set[Sdf.Path] = set()
    for spec in specs:
        site = spec.StripAllVariantSelections()
        parent = site.GetParentPath()
        if spec in gone and parent == Sdf.Path.absoluteRootPath and \
                any(s.identifier.rootLayer != stage.GetRootLayer() for s in stacks):
            return None  # a referenced root prim removed: the arcs naming it fail
        for stack in stacks:
            found.update(d.indexPath for d in cache.FindSiteDependencies(stack, site, every,
                                                                        True, True, True))
            if parent != Sdf.Path.absoluteRootPath:
                found.update(d.indexPath.AppendChild(site.name)
                             for d in cache.FindSiteDependencies(stack, parent, every,
                                                                 False, False, True))
            elif stack.identifier.rootLayer == stage.GetRootLayer():
                found.add(site)  # the root layer stack's namespace is the stage's
    return found


def affected_items(stage: Usd.Stage, items: Sequence[BakeItem], changed: set[Sdf.Path]) -> set[str]:
    """The paths of ``items`` that ``changed`` prims can change (see the module docstring)."""
    if not changed:
        return set()
    prototypes = _changed_prototypes(stage, changed)
    exact = {str(p) for p in changed}
    below = {str(a) for p in changed for a in p.GetPrefixes()}  # items with a changed descendant
    out = set()
    for item in items:
        path = item.prim.GetPath()
        if item.path in below or any(str(a) in exact for a in path.GetPrefixes()):
            out.add(item.path)
            continue
        match item.kind:
            case ItemKind.MESH:
                hit = False
            case ItemKind.SKINNED_MESH:
                hit = True
            case ItemKind.INSTANCE:
                hit = item.prim.GetPrototype() in prototypes
            case ItemKind.POINT_INSTANCER:
                targets = UsdGeom.PointInstancer(item.prim).GetPrototypesRel().GetForwardedTargets()
                hit = bool(prototypes) or any(
                    str(t) in below or any(str(a) in exact for a in t.GetPrefixes()) for t in targets)
            case _:
                assert_never(item.kind)
        if hit:
            out.add(item.path)
    return out


def _changed_prototypes(stage: Usd.Stage, changed: Iterable[Sdf.Path]) -> set[Usd.Prim]:
    """The native-instancing prototypes whose contents ``changed`` prims are part of, and
    every prototype that holds an instance of one of them (nesting)."""
    todo = []
    for path in changed:
        prim = _nearest_prim(stage, path)
        while prim and not prim.IsPseudoRoot():
            if prim.IsInstance() and prim.GetPath() != path:
                todo.append(prim.GetPrototype())
            if prim.IsPrototype():
                todo.append(prim)
            prim = prim.GetParent()
    found: set[Usd.Prim] = set()
    while todo:
        prototype = todo.pop()
        if prototype in found or not prototype:
            continue
        found.add(prototype)
        for instance in prototype.GetInstances():
            if instance.IsInPrototype():
                outer = instance
                while outer and not outer.IsPrototype():
                    outer = outer.GetParent()
                todo.append(outer)
    return found


def _nearest_prim(stage: Usd.Stage, path: Sdf.Path) -> Usd.Prim:
    """The prim at ``path``, or at its nearest ancestor that exists (instance proxies too)."""
    while path != Sdf.Path.absoluteRootPath:
        prim = stage.GetPrimAtPath(path)
        if prim:
            return prim
        path = path.GetParentPath()
    return stage.GetPseudoRoot()
