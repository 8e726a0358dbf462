"""A bake input of many small UV-mapped grids under two probes, big enough to interrupt."""

from __future__ import annotations

from pathlib import Path

from pxr import Sdf, UsdGeom, Vt
from scenes import add_grid, add_probe, grid_points, new_stage


def grids_scene(path: Path, meshes: int = 24, side: int = 40) -> Path:
    """``meshes`` grids of side × side points over [0, 10]² with planar ``st`` UVs."""
    stage = new_stage(path)
    add_probe(stage, "/World/Left", (-1, -1, -1), (6, 3, 11), blend=1.0)
    add_probe(stage, "/World/Right", (4, -1, -1), (11, 3, 11), blend=1.0)
    uv = grid_points(0, 1, side, 0, 1, side)[:, [0, 2]]
    for i in range(meshes):
        mesh = add_grid(stage, f"/World/G{i}", nx=side, nz=side, y=i * 0.01)
        UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                UsdGeom.Tokens.vertex).Set(Vt.Vec2fArray.FromNumpy(uv.astype("f4")))
    stage.Save()
    return path

