"""The stage walk: which prims a bake binds (SPEC §5) and which it leaves out, with why."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ..errors import UnreadablePrimError
from .kinds import BakeItem, ItemKind
from .skinning import Skinning

_RENDERED_PURPOSES = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)


@dataclass(frozen=True, slots=True)
class SkippedPrim:
    """A prim the bake leaves alone, and why (shown in the report)."""

    path: str
    reason: str


# Native instances nested deeper than this are neither traversed nor read: USD's own
# traversal of instance proxies grows with the square of the nesting (a thousand levels take
# a minute), and reading them recurses (`usdprobe.source.instances.PrototypeCache.parts`).
MAX_NESTING = 100


def proxy_prims(root: Usd.Prim | Usd.Stage) -> Iterator[Usd.Prim]:
    """Active, loaded, defined prims of a stage or under a prim, instance proxies included,
    down to `MAX_NESTING` nested native instances (below that, nothing is yielded)."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    it = iter(Usd.PrimRange.Stage(root, predicate) if isinstance(root, Usd.Stage)
              else Usd.PrimRange(root, predicate))
    for prim in it:
        if prim.IsInstance() and prim.IsInstanceProxy() and _nesting(prim) > MAX_NESTING:
            it.PruneChildren()
            continue
        yield prim


def _nesting(prim: Usd.Prim) -> int:
    """How many native instances ``prim`` is, or is inside (itself included)."""
    count = 0
    while prim and not prim.IsPseudoRoot():
        count += prim.IsInstance()
        prim = prim.GetParent()
    return count


def bake_time(time: float | None) -> Usd.TimeCode:
    """The time code a bake evaluates at: ``time`` or the stage's earliest time."""
    return Usd.TimeCode.EarliestTime() if time is None else Usd.TimeCode(time)


def is_rendered(prim: Usd.Prim, time: Usd.TimeCode) -> bool:
    """Purpose default or render, and visible at ``time``."""
    imageable = UsdGeom.Imageable(prim)
    return (imageable.ComputePurpose() in _RENDERED_PURPOSES
            and imageable.ComputeVisibility(time) != UsdGeom.Tokens.invisible)


def _not_rendered_reason(prim: Usd.Prim, time: Usd.TimeCode,
                         later: Sequence[Usd.TimeCode] = ()) -> str | None:
    imageable = UsdGeom.Imageable(prim)
    purpose = imageable.ComputePurpose()
    if purpose not in _RENDERED_PURPOSES and not (prim.IsInstance() and _renders_inside(prim)):
        return f"purpose is {purpose}: only default and render geometry is baked"
    if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
        # Rare, so the other bake times are asked only here: a prim shown at any is baked.
        if any(imageable.ComputeVisibility(t) != UsdGeom.Tokens.invisible for t in later):
            return None
        return "invisible at the bake time" if not later else "invisible at every bake time"
    return None


def _renders_inside(instance: Usd.Prim) -> bool:
    """Whether a mesh or PointInstancer inside a native instance has purpose default or
    render, as USD computes it on the instance proxy: a descendant's own purpose beats the
    one it would inherit, so a guide (or proxy) instance root may hold render geometry."""
    return any((p.IsA(UsdGeom.Mesh) or p.IsA(UsdGeom.PointInstancer))
               and UsdGeom.Imageable(p).ComputePurpose() in _RENDERED_PURPOSES
               for p in proxy_prims(instance))


def renderable_prims(stage: Usd.Stage, time: Usd.TimeCode,
                     later: Sequence[Usd.TimeCode] = ()) -> tuple[list[BakeItem], list[SkippedPrim]]:
    """The prims a bake binds (SPEC §5) and the prims it deliberately leaves out.

    Walks the composed stage (references, loaded payloads, selected variants). Meshes are
    bound per point; native instance roots and PointInstancers as wholes (their prototypes
    are read through them, never authored). Guide and proxy purposes and invisible prims
    are skipped with their reason (a native instance root by its descendants' purposes on
    the proxy paths: a guide root with render meshes inside is baked); with ``later`` bake
    times, a prim invisible at ``time`` but shown at one of those is baked.
    """
    items: list[BakeItem] = []
    skipped: list[SkippedPrim] = []
    prototypes: dict[Sdf.Path, Sdf.Path] = {}  # PointInstancer prototype path → its instancer's path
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


def items_at(stage: Usd.Stage, entries: Iterable[tuple[str, str]]) -> list[BakeItem]:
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


def _ancestors(prim: Usd.Prim) -> Iterator[Usd.Prim]:
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()


def composition_problems(stage: Usd.Stage) -> list[SkippedPrim]:
    """Prims whose references or payloads could not be composed (their content is not baked).
    Problems of the layer stack itself, which no prim owns, are `layer_stack_problems`."""
    return [SkippedPrim(path, f"not composed, so not baked: {message}")
            for path, message in _composition_errors(stage) if path != "/"]


def layer_stack_problems(stage: Usd.Stage) -> list[tuple[str, str]]:
    """(layer, message) of what is wrong with the stage's layer stack (a sublayer cycle, a
    sublayer that cannot be opened), the layer being the input's (the first layer of the stack
    that is a file): USD composes the rest, so the bake goes on, and the user is told."""
    where = next((layer.identifier for layer in stage.GetLayerStack(includeSessionLayers=False)
                  if not layer.anonymous), stage.GetRootLayer().identifier)
    return [(where, f"{message} (USD composes each layer once and leaves out what it cannot "
                    "open; fix the subLayers)")
            for path, message in _composition_errors(stage) if path == "/"]


def _composition_errors(stage: Usd.Stage) -> list[tuple[str, str]]:
    """(prim path, "/" for the layer stack, USD's message) of each composition error."""
    found = []
    for error in stage.GetCompositionErrors():
        site = getattr(error, "rootSite", None)
        path = str(site.path) if site is not None else "/"
        found.append((path, " ".join(str(error).split())))
    return found
