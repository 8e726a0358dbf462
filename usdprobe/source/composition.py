"""Where a bake's opinions reach besides the prims it writes (SPEC §2).

The bake's layer sits in the stage's root layer stack. An opinion it authors at a path P
composes into every prim whose prim index has a node at P in that layer stack — a prim that
references P internally, inherits or specializes it, or sits below such a prim — whatever
that prim's type. These readers find such prims from composition (the prim index), not by
name; `usdprobe.sink.binding.block_binding` then gives each a block of its own.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Iterator

from pxr import Pcp, Sdf, Usd

from ..tokens import BINDING_API


def same_stack_sources(prim: Usd.Prim) -> Iterator[Sdf.Path]:
    """The paths (variant selections stripped) of the nodes of ``prim``'s index, other than
    its own, that sit in the layer stack of its root node: where opinions authored at
    another path in that layer stack (the stage's root layer stack, for a stage prim)
    compose into ``prim``."""
    index = prim.GetPrimIndex()
    if index.IsValid():
        root = index.rootNode
        yield from _sources(root, root.children)


def _sources(root: Pcp.NodeRef, children: Iterable[Pcp.NodeRef]) -> Iterator[Sdf.Path]:
    stack = list(children)
    own = root.path.StripAllVariantSelections()
    while stack:
        node = stack.pop()
        stack.extend(node.children)
        if node.layerStack == root.layerStack:
            source = node.path.StripAllVariantSelections()
            if source != own:
                yield source


def bound_in_layer(layer: Sdf.Layer) -> set[Sdf.Path]:
    """Paths of the prim specs of ``layer`` that apply ReflectionProbeBindingAPI (a bake's
    bindings, fresh or carried over), outside variants."""
    found: set[Sdf.Path] = set()
    specs = list(layer.rootPrims)
    while specs:  # a loop, not a recursion: prims nest deeper than Python's stack
        spec = specs.pop()
        specs.extend(spec.nameChildren)
        ops = spec.GetInfo("apiSchemas")
        if BINDING_API in ops.GetAddedOrExplicitItems() and BINDING_API not in ops.deletedItems:
            found.add(spec.path)
    return found


def composers(stage: Usd.Stage, bound: Collection[Sdf.Path]) -> list[tuple[Usd.Prim, Sdf.Path]]:
    """Prims of ``stage`` (instance proxies excluded: nothing can be authored there) that are
    not in ``bound`` but compose the opinions of a prim in ``bound`` through their root layer
    stack, each with the first such path found."""
    if not bound:
        return []
    found = []
    for prim in Usd.PrimRange.Stage(stage, Usd.PrimDefaultPredicate):
        root = prim.GetPrimIndex().rootNode
        children = root.children
        if not children or prim.GetPath() in bound:  # most prims: no arcs at all (~2 µs)
            continue
        source = next((s for s in _sources(root, children) if s in bound), None)
        if source is not None:
            found.append((prim, source))
    return found
