"""Run by the client tests as ``python blender_dump.py OUT.npz meshes FILE PATH...`` or
``python blender_dump.py OUT.npz images EXR...``: what Blender (the ``bpy`` module) reads.

A separate process: bpy carries its own USD libraries, kept apart from the tests' pxr.
``meshes`` imports FILE once per prim path (``prim_path_mask``, so the one mesh object is
that prim's) and saves every per-point float and colour attribute as ``PATH|NAME``;
``images`` loads each EXR as non-colour data and saves its pixels top row first as ``EXR``.
"""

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


if __name__ == "__main__":
    target, mode, *rest = sys.argv[1:]
    result = _meshes(rest[0], rest[1:]) if mode == "meshes" else _images(rest)
    np.savez(target, **result)
