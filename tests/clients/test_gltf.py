"""usd2gltf converts the preview of the sample with COLOR_0 equal to displayColor (issue 11)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from client_runs import need, run
from conftest import SAMPLES
from pxr import Usd, UsdGeom

_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _accessor(gltf: dict, folder, index: int) -> np.ndarray:
    accessor = gltf["accessors"][index]
    assert accessor["componentType"] == 5126  # float
    view = gltf["bufferViews"][accessor["bufferView"]]
    data = (folder / gltf["buffers"][view["buffer"]]["uri"]).read_bytes()
    width = _COMPONENTS[accessor["type"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * width)
    raw = np.frombuffer(data, np.uint8, accessor["count"] * stride, start).reshape(-1, stride)
    return raw[:, :4 * width].copy().view(np.float32).reshape(-1, width)


def _mesh_nodes(gltf: dict):
    """(USD-style path, mesh index) of every node with a mesh, from the node names."""
    def walk(index, prefix):
        node = gltf["nodes"][index]
        path = f"{prefix}/{node.get('name', '')}"
        if "mesh" in node:
            yield path, node["mesh"]
        for child in node.get("children", ()):
            yield from walk(child, path)
    for root in gltf["scenes"][gltf.get("scene", 0)]["nodes"]:
        yield from walk(root, "")


def test_usd2gltf_colour_0_equals_display_colour(tmp_path):
    need("usd2gltf", "usd2gltf")
    baked, preview = tmp_path / "room.probes.usda", tmp_path / "room.preview.usda"
    run("bake", str(SAMPLES / "room.usda"), "-o", str(baked))
    report = run("preview", str(baked), "-o", str(preview))
    out = tmp_path / "room.gltf"
    # usd2gltf's console script (the package has no __main__), with this interpreter
    result = subprocess.run([sys.executable, "-c", "import sys; from usd2gltf.cli import main; "
                             "sys.argv[0] = 'usd2gltf'; sys.exit(main())", "-i", str(preview),
                             "-o", str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    gltf = json.loads(out.read_text())
    stage = Usd.Stage.Open(str(preview))
    checked = set()
    for path, index in _mesh_nodes(gltf):
        prim = stage.GetPrimAtPath(path)
        assert prim and prim.IsA(UsdGeom.Mesh), path
        (primitive,) = gltf["meshes"][index]["primitives"]
        positions = _accessor(gltf, tmp_path, primitive["attributes"]["POSITION"])
        colours = _accessor(gltf, tmp_path, primitive["attributes"]["COLOR_0"])[:, :3]
        points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), np.float64)
        display = np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor").ComputeFlattened(),
                           np.float64)
        if len(display) == 1:
            display = np.repeat(display, len(points), axis=0)
        # glTF repeats a point per triangle corner: find each corner's point by position.
        nearest = np.linalg.norm(positions[:, None, :] - points[None], axis=2).argmin(axis=1)
        assert np.abs(points[nearest] - positions).max() < 1e-5, path
        np.testing.assert_allclose(colours, display[nearest], atol=1e-6, err_msg=path)
        checked.add(path)
    assert checked == set(report["coloured"])
