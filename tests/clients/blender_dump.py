"""Run by the client tests as ``python blender_dump.py OUT.npz meshes FILE PATH...``,
``python blender_dump.py OUT.npz images EXR...`` or ``python blender_dump.py OUT.npz recipe
PAGE FILE PATH SIZE PROBES EXR...``, ``… environment PAGE Y_UP EXR X,Y,Z...``, ``…
points FILE PATH`` or ``… instancer PAGE FILE OBJECT [ATTRIBUTE...]``: what Blender (the
``bpy`` module) reads.

A separate process: bpy carries its own USD libraries, kept apart from the tests' pxr.
``meshes`` imports FILE once per prim path (``prim_path_mask``, so the one mesh object is
that prim's) and saves every per-point float and colour attribute as ``PATH|NAME``;
``images`` loads each EXR as non-colour data and saves its pixels top row first as ``EXR``.
``environment`` builds the DCC page's lat-long recipe (``probe_environment``) in the world
with Texture Coordinate ▸ Generated (the view direction) as its vector, and renders with
Cycles one 4 × 4 image through a camera of 0.001 rad looking along each Blender direction
X,Y,Z; saves the mean colour per direction and what the image loaded as. ``points`` saves
the world positions of PATH's mesh vertices as Blender imports FILE (its axis conversion).
``instancer`` imports FILE and saves the attributes of the point cloud object OBJECT (a
PointInstancer) as Blender made them (``#attributes``); when it has a ``ProbeWeights`` child
it runs the DCC page's ``copy_instance_weights`` on it, then renders each ATTRIBUTE read by an
Attribute node of type Instancer as emission on every mesh, seen from above (an
orthographic camera over Blender's x, y ∈ [−5, 5], 100 × 100 pixels, top row first).
``recipe`` imports the prim PATH of FILE, builds the DCC page's own texture recipe
(``weight_sockets``, the Python block of the DCC page's Blender section, run as written) over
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


def page_recipe(page: str, name: str):
    """The DCC page's Blender recipe ``name``: the ```python block that defines it, run as
    written; the function."""
    blocks = re.findall(r"```python\n(.*?)```", open(page, encoding="utf-8").read(), re.S)
    (code,) = [b for b in blocks if f"def {name}(" in b]
    namespace: dict = {}
    exec(compile(code, page, "exec"), namespace)
    return namespace[name]


def _recipe(page: str, usd_file: str, path: str, size: str, probes: str, files: list[str],
            folder: str) -> dict:
    from mathutils import Matrix

    weight_sockets = page_recipe(page, "weight_sockets")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=usd_file, prim_path_mask=path)
    (mesh,) = [o for o in bpy.data.objects if o.type == "MESH"]
    mesh.parent = None
    mesh.matrix_world = Matrix.Identity(4)  # the prim's own points: no up-axis turn
    n = int(size)
    scene = _cycles_scene(n)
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
        out[name] = _render(scene, f"{folder}/{name}.exr", n)[:, :, 0]  # grey: R
    return out


def _cycles_scene(size: int):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01  # Cycles' narrowest: each pixel samples its centre
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGB"
    return scene


def _render(scene, file: str, size: int) -> np.ndarray:
    """Render to ``file``; its pixels (size, size, 4), top row first."""
    scene.render.filepath = file
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(file)
    image.colorspace_settings.name = "Non-Color"
    pixels = np.empty(size * size * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(size, size, 4)[::-1]


def _environment(page: str, y_up: str, exr: str, directions: list[str], folder: str) -> dict:
    from mathutils import Vector

    probe_environment = page_recipe(page, "probe_environment")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = _cycles_scene(4)
    world = bpy.data.worlds.new("Probe")
    world.cycles.sampling_method = "NONE"  # no importance map: 3 s a render less, same colour
    scene.world = world
    tree = world.node_tree
    tree.nodes.clear()
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    colour = probe_environment(tree, exr, coordinates.outputs["Generated"], y_up=y_up == "1")
    background = tree.nodes.new("ShaderNodeBackground")
    output = tree.nodes.new("ShaderNodeOutputWorld")
    tree.links.new(colour, background.inputs["Color"])
    tree.links.new(background.outputs["Background"], output.inputs["Surface"])
    camera = bpy.data.cameras.new("Probe")
    camera.angle = 0.001
    eye = bpy.data.objects.new("Probe", camera)
    scene.collection.objects.link(eye)
    scene.camera = eye
    eye.rotation_mode = "QUATERNION"
    seen = []
    for i, text in enumerate(directions):
        b = Vector(tuple(map(float, text.split(","))))
        eye.rotation_quaternion = b.to_track_quat("-Z", "Y" if abs(b.z) < 0.9 * b.length else "X")
        seen.append(_render(scene, f"{folder}/{i}.exr", 4)[..., :3].reshape(-1, 3).mean(axis=0))
    (image,) = [i for i in bpy.data.images if i.filepath == exr]
    return {"colours": np.array(seen), "size": np.array(image.size[:]),
            "colorspace": np.array(image.colorspace_settings.name)}


def _instancer(page: str, usd_file: str, name: str, attributes: list[str], folder: str) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=usd_file)
    instancer = bpy.data.objects[name]
    out = {"#attributes": np.array([a.name for a in instancer.data.attributes])}
    if not any(c.name.startswith("ProbeWeights") for c in instancer.children):
        return out
    page_recipe(page, "copy_instance_weights")(instancer)
    scene = _cycles_scene(100)
    camera = bpy.data.cameras.new("Top")
    camera.type, camera.ortho_scale = "ORTHO", 10.0
    eye = bpy.data.objects.new("Top", camera)
    scene.collection.objects.link(eye)
    eye.location = (0.0, 0.0, 20.0)  # looks down −z
    scene.camera = eye
    material = bpy.data.materials.new("Instancer")
    tree = material.node_tree
    tree.nodes.clear()
    attribute = tree.nodes.new("ShaderNodeAttribute")
    attribute.attribute_type = "INSTANCER"
    emission = tree.nodes.new("ShaderNodeEmission")
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    for mesh in [o for o in bpy.data.objects if o.type == "MESH"]:
        mesh.data.materials.clear()
        mesh.data.materials.append(material)
    for i, wanted in enumerate(attributes):
        attribute.attribute_name = wanted
        colour = instancer.data.attributes[wanted].data_type == "FLOAT_COLOR"
        tree.links.new(attribute.outputs["Color" if colour else "Factor"], emission.inputs["Color"])
        out[wanted] = _render(scene, f"{folder}/{i}.exr", 100)[..., :3]
    return out


def _points(usd_file: str, path: str) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=usd_file, prim_path_mask=path)
    (mesh,) = [o for o in bpy.data.objects if o.type == "MESH"]
    return {"points": np.array([tuple(mesh.matrix_world @ v.co) for v in mesh.data.vertices])}


if __name__ == "__main__":
    target, mode, *rest = sys.argv[1:]
    if mode == "meshes":
        result = _meshes(rest[0], rest[1:])
    elif mode == "recipe":
        page, usd_file, path, size, probes, *files = rest
        result = _recipe(page, usd_file, path, size, probes, files, target + ".renders")
    elif mode == "environment":
        page, y_up, exr, *directions = rest
        result = _environment(page, y_up, exr, directions, target + ".renders")
    elif mode == "points":
        result = _points(*rest)
    elif mode == "instancer":
        page, usd_file, name, *attributes = rest
        result = _instancer(page, usd_file, name, attributes, target + ".renders")
    else:
        result = _images(rest)
    np.savez(target, **result)
