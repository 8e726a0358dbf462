"""The incremental sink: carries bindings over from a previous bake, and clears stale ones.

Like `usdprobe.sink.binding` it writes through the Sdf API only (safe inside a ChangeBlock); it
touches nothing but ReflectionProbeBindingAPI opinions.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from pxr import Sdf

from ..tokens import BINDING_API, WEIGHTS_TEXTURE, is_binding_property
from .texture_file import texture_asset_path, texture_path


def _binding_names(spec: Sdf.PrimSpec) -> list[str]:
    """The binding properties a prim spec holds, every layout's indexed names included (the
    "properties" field is the names list: 5× faster than the properties view's keys)."""
    return [name for name in spec.GetInfo("properties") if is_binding_property(name)]


_BINDING_ONLY = frozenset({"specifier", "apiSchemas", "properties"})  # a bake's over, fields
_BINDING_OPS = Sdf.TokenListOp.Create(prependedItems=[BINDING_API])  # and its apiSchemas


def copy_binding(source: Sdf.Layer, source_path: Sdf.Path, target: Sdf.Layer, target_path: Sdf.Path,
                 texture_layers: tuple[str, str, str | None] | None = None) -> bool:
    """Copy the binding opinions of ``source_path`` in ``source`` to ``target_path`` in
    ``target`` (the apiSchemas entry and the binding properties, time samples included).

    ``texture_layers`` (source layer file, target layer file, target texture folder or None)
    also copies a texture-mode
    weights file to the target's texture folder and re-points the asset at it. Returns
    False when ``source`` holds no binding there (nothing is written).
    """
    spec = source.GetPrimAtPath(source_path)
    properties = spec.GetInfo("properties") if spec is not None else []
    names = [name for name in properties if is_binding_property(name)]
    if not names:
        return False
    prim_spec = target.GetPrimAtPath(target_path)
    if prim_spec is None and len(names) == len(properties) and not spec.nameChildren and \
            set(spec.ListInfoKeys()) <= _BINDING_ONLY and spec.specifier == Sdf.SpecifierOver and \
            spec.GetInfo("apiSchemas") == _BINDING_OPS:
        # A spec that holds the binding alone (a bake's over): one copy in C++.
        parent = target_path.GetParentPath()
        if parent != Sdf.Path.absoluteRootPath:
            Sdf.CreatePrimInLayer(target, parent)
        Sdf.CopySpec(source, source_path, target, target_path)
        if texture_layers is not None:
            _carry_textures(target.GetPrimAtPath(target_path), target_path, *texture_layers)
        return True
    if prim_spec is None:
        prim_spec = Sdf.CreatePrimInLayer(target, target_path)
    else:
        _remove_binding_properties(prim_spec)
    ops = prim_spec.GetInfo("apiSchemas")
    if BINDING_API not in ops.GetAddedOrExplicitItems():
        if BINDING_API in ops.deletedItems:  # blocked there before (`binding.block_bindings`)
            ops.deletedItems = [i for i in ops.deletedItems if i != BINDING_API]
        if ops.isExplicit:
            ops.explicitItems = list(ops.explicitItems) + [BINDING_API]
        else:
            ops.prependedItems = list(ops.prependedItems) + [BINDING_API]
        prim_spec.SetInfo("apiSchemas", ops)
    for name in names:
        Sdf.CopySpec(source, source_path.AppendProperty(name), target,
                     target_path.AppendProperty(name))
    if texture_layers is not None:
        _carry_textures(prim_spec, target_path, *texture_layers)
    return True


def _carry_textures(prim_spec: Sdf.PrimSpec, target_path: Sdf.Path, source_layer: str,
                    target_layer: str, folder: str | None = None) -> None:
    """Copy every texture file the copied binding names (file 0 and ``weightsTexture{i}``) to
    the target layer's texture folder (or the bake's own ``folder``) and re-point the assets
    at the copies."""
    for name in _binding_names(prim_spec):
        texture = prim_spec.attributes.get(name)
        if not name.startswith(WEIGHTS_TEXTURE) or not isinstance(texture.default, Sdf.AssetPath):
            continue  # not a texture file, or a value block
        index = int(name.removeprefix(WEIGHTS_TEXTURE) or 0)
        old_file = Path(source_layer).parent / texture.default.path
        new_file = texture_path(target_layer, str(target_path), index, folder)
        if old_file.resolve() != new_file.resolve() and old_file.is_file():
            new_file.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(old_file, new_file)
        texture.default = Sdf.AssetPath(texture_asset_path(target_layer, str(target_path), index,
                                                           folder))


def clear_binding(layer: Sdf.Layer, path: Sdf.Path) -> bool:
    """Remove the binding opinions at ``path`` from ``layer`` (a prim that is no longer baked);
    overs left empty by that are removed too. Returns whether anything was removed."""
    spec = layer.GetPrimAtPath(path)
    if spec is None:
        return False
    removed = _remove_binding_properties(spec)
    ops = spec.GetInfo("apiSchemas")
    if BINDING_API in ops.GetAddedOrExplicitItems():
        for attr in ("explicitItems", "prependedItems", "appendedItems", "addedItems"):
            items = list(getattr(ops, attr))
            if BINDING_API in items:
                setattr(ops, attr, [i for i in items if i != BINDING_API])
        if ops.isExplicit or ops.GetAddedOrExplicitItems() or ops.deletedItems:
            spec.SetInfo("apiSchemas", ops)
        else:
            spec.ClearInfo("apiSchemas")
        removed = True
    while spec is not None and spec.path != Sdf.Path.absoluteRootPath and _is_empty_over(spec):
        parent = spec.nameParent
        del parent.nameChildren[spec.name]
        spec = parent
    return removed


def _remove_binding_properties(spec: Sdf.PrimSpec) -> bool:
    names = _binding_names(spec)
    for name in names:
        spec.RemoveProperty(spec.properties[name])
    return bool(names)


def _is_empty_over(spec: Sdf.PrimSpec) -> bool:
    return (spec.specifier == Sdf.SpecifierOver and not spec.properties and not spec.nameChildren
            and not [k for k in spec.ListInfoKeys() if k != "specifier"])
