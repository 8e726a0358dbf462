"""Run by the client tests as ``python blender_dump.py OUT.npz meshes FILE PATH...``,
``python blender_dump.py OUT.npz images EXR...`` or ``python blender_dump.py OUT.npz recipe
README FILE PATH SIZE PROBES EXR...``: what Blender (the ``bpy`` module) reads.

A separate process: bpy carries its own USD libraries, kept apart from the tests' pxr.
``meshes`` imports FILE once per prim path (``prim_path_mask``, so the one mesh object is
that prim's) and saves every per-point float and colour attribute as ``PATH|NAME``;
``images`` loads each EXR as non-colour data and saves its pixels top row first as ``EXR``.
``recipe`` imports the prim PATH of FILE, builds the README's own texture recipe
(``weight_sockets``, the Python block of the README's Blender section, run as written) over
the prim's texture files EXR... for PROBES probes, and renders each socket it returns with
Cycles through an emission shader seen by an orthographic camera over [0, 10]² of the
prim's xz plane, SIZE × SIZE pixels (pixel centres at the texel centres of
``scenes.add_texel_grid``); saves each channel name's rendered values, top row first.
"""

import math
import re
import sys

import bpy
import numpy as np


def _meshes(usd_file: str, paths: list[str]) -> dict:
    out = {}
    for path in paths:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.usd_import(filepath=usd_file, prim_path_mask=path)
        meshes = [o for o in bpy.data.objects if o.type == "MESH"]
        if len(meshes) != 1:
            raise SystemExit(f"{path}: Blender imported {len(meshes)} mesh objects, expected 1")
        mesh = meshes[0].data
        out[f"{path}|#points"] = np.array([len(mesh.vertices)])
        for attr in mesh.attributes:
            if attr.name.startswith(".") or attr.domain != "POINT":
                continue
            if attr.data_type == "FLOAT":
                values = np.empty(len(attr.data), np.float32)
                attr.data.foreach_get("value", values)
            elif attr.data_type in ("FLOAT_COLOR", "BYTE_COLOR"):
                values = np.empty(len(attr.data) * 4, np.float32)
                attr.data.foreach_get("color", values)
                values = values.reshape(-1, 4)
            else:
                continue
            out[f"{path}|{attr.name}"] = values
    return out


def _images(files: list[str]) -> dict:
    out = {}
    for name in files:
        image = bpy.data.images.load(name)
        image.colorspace_settings.name = "Non-Color"
        width, height = image.size
        pixels = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(pixels)
        out[name] = pixels.reshape(height, width, 4)[::-1]  # Blender stores the bottom row first
        out[f"{name}|#channels"] = np.array([image.channels])
    return out


def readme_recipe(readme: str) -> dict:
    """The README's Blender texture recipe: the ```python block that defines
    ``weight_sockets``, run as written."""
    blocks = re.findall(r"```python\n(.*?)```", open(readme, encoding="utf-8").read(), re.S)
    (code,) = [b for b in blocks if "def weight_sockets(" in b]
    namespace: dict = {}
    exec(compile(code, readme, "exec"), namespace)
    return namespace


def _recipe(readme: str, usd_file: str, path: str, size: str, probes: str, files: list[str],
            folder: str) -> dict:
    from mathutils import Matrix

    weight_sockets = readme_recipe(readme)["weight_sockets"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=usd_file, prim_path_mask=path)
    (mesh,) = [o for o in bpy.data.objects if o.type == "MESH"]
    mesh.parent = None
    mesh.matrix_world = Matrix.Identity(4)  # the prim's own points: no up-axis turn
    n = int(size)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01  # Cycles' narrowest: each pixel samples its centre
    scene.render.resolution_x = scene.render.resolution_y = n
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGB"
    camera = bpy.data.cameras.new("Top")
    camera.type, camera.ortho_scale = "ORTHO", 10.0
    eye = bpy.data.objects.new("Top", camera)
    scene.collection.objects.link(eye)
    eye.location, eye.rotation_euler = (5.0, -20.0, 5.0), (math.pi / 2, 0.0, 0.0)  # looks +y
    scene.camera = eye
    material = bpy.data.materials.new("ProbeWeights")
    material.node_tree.nodes.clear()
    sockets = weight_sockets(material, files, int(probes))
    emission = material.node_tree.nodes.new("ShaderNodeEmission")
    output = material.node_tree.nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    mesh.data.materials.clear()
    mesh.data.materials.append(material)
    out = {}
    for name, socket in sockets.items():
        material.node_tree.links.new(socket, emission.inputs["Color"])
        scene.render.filepath = f"{folder}/{name}.exr"
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(scene.render.filepath)
        image.colorspace_settings.name = "Non-Color"
        pixels = np.empty(n * n * 4, np.float32)
        image.pixels.foreach_get(pixels)
        out[name] = pixels.reshape(n, n, 4)[::-1, :, 0]  # grey: R; bottom row first in Blender
    return out


if __name__ == "__main__":
    target, mode, *rest = sys.argv[1:]
    if mode == "meshes":
        result = _meshes(rest[0], rest[1:])
    elif mode == "recipe":
        readme, usd_file, path, size, probes, *files = rest
        result = _recipe(readme, usd_file, path, size, probes, files, target + ".renders")
    else:
        result = _images(rest)
    np.savez(target, **result)
