"""The stage readers: the only code that turns a Usd.Stage into data (items, probes,
meshes, instances, skinning, UV sets, cubemaps, stored bindings and their textures)."""

from .._exports import lazy

_NAMES = {
    "ItemKind": "kinds", "BakeItem": "kinds", "renderable_prims": "walk", "read_item": "items",
    "read_frame": "items", "read_frames": "items", "Frame": "items", "read_probes": "probes",
    "read_binding": "binding_reader", "read_uv_primvar": "uv", "read_cubemap": "cubemap",
    "read_prim_texture": "weights_texture",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
