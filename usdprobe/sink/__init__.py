"""The writers: the only code that authors USD or writes files (bindings, texture
files, lat-long cubemaps, output layers, preview prims, instancing edits, carried and
stitched bindings, the view's HTML page)."""

from .._exports import lazy

_NAMES = {
    "BindingWriter": "binding", "BindingValues": "binding", "plan_binding": "binding",
    "open_layer": "layers", "open_stage": "layers", "output_layer": "layers", "commit": "layers",
    "save_output": "layers", "save_in_place": "layers", "write_layer_data": "layers",
    "write_weights_textures": "texture_file", "read_weights_texture": "texture_file",
    "write_latlong_exr": "cubemap_file", "turn_off_instancing": "instancing",
    "write_page": "page_file",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
