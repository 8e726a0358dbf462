#!/usr/bin/env python
"""Regenerate ``samples/engines.usda``: a small room for the SPEC §9 engine rules.

Run from the repo root: ``python samples/make_engines_sample.py`` (deterministic).

* ``/World/Floor``: a 9 × 9 grid over x, z ∈ [−4, 4] at y = 0, vertex UVs ``st``.
* ``/World/Ball``: a unit cube moving from x = 0.5 to x = 2.5 over time codes 1–3.
* ``/World/Crates/A``, ``B``: native instances of ``/CrateProto`` (a 0.5 cube).
* ``/World/Scatter``: a PointInstancer of three small cubes.
* Probes: ``Room`` (box 10 × 5 × 10, per-face blends), ``Lamp`` (sphere r = 2, weight 0.8,
  falloff 0.3, importance 2), ``Corner`` (a box rotated 30° about Y and scaled 1.5 on x,
  a −X/−Y/−Z blend, boxOffset (0.5, 0, 0)).
"""

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

OUT = Path(__file__).resolve().parent / "engines.usda"


def cube(stage, path, half):
    p = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p.astype(np.float32)))
    mesh.GetFaceVertexCountsAttr().Set([4] * 6)
    mesh.GetFaceVertexIndicesAttr().Set([i for f in faces for i in f])
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    mesh.GetExtentAttr().Set([Gf.Vec3f(-half, -half, -half), Gf.Vec3f(half, half, half)])
    return mesh


def probe(stage, path, translate, cubemap, **values):
    x = UsdGeom.Xform.Define(stage, path)
    x.AddTranslateOp().Set(Gf.Vec3d(*translate))
    if "rotate_y" in values:
        x.AddRotateYOp().Set(values.pop("rotate_y"))
    if "scale" in values:
        x.AddScaleOp().Set(Gf.Vec3f(*values.pop("scale")))
    prim = x.GetPrim()
    prim.AddAppliedSchema("ReflectionProbeAPI")
    types = {"importance": Sdf.ValueTypeNames.Int, "shape": Sdf.ValueTypeNames.Token}
    for name, value in values.items():
        type_name = types.get(name, Sdf.ValueTypeNames.Float3 if isinstance(value, tuple)
                              else Sdf.ValueTypeNames.Float)
        variability = Sdf.VariabilityUniform if name == "shape" else Sdf.VariabilityVarying
        attr = prim.CreateAttribute(f"reflectionProbe:{name}", type_name, False, variability)
        attr.Set(Gf.Vec3f(*value) if isinstance(value, tuple) else value)
    prim.CreateAttribute("reflectionProbe:cubemap", Sdf.ValueTypeNames.Asset).Set(
        Sdf.AssetPath(f"./cubemaps/{cubemap}"))


def main() -> None:
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(3)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())

    n = 9
    xs = np.linspace(-4, 4, n)
    gx, gz = np.meshgrid(xs, xs)
    points = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1).astype(np.float32)
    quads = [[j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i]
             for j in range(n - 1) for i in range(n - 1)]
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points))
    floor.GetFaceVertexCountsAttr().Set([4] * len(quads))
    floor.GetFaceVertexIndicesAttr().Set([i for q in quads for i in q])
    floor.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    floor.GetExtentAttr().Set([Gf.Vec3f(-4, 0, -4), Gf.Vec3f(4, 0, 4)])
    uv = (points[:, [0, 2]] + 4) / 8
    UsdGeom.PrimvarsAPI(floor).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(uv.astype(np.float32)))

    ball = cube(stage, "/World/Ball", 0.5)
    op = ball.AddTranslateOp()
    for t, x in ((1, 0.5), (2, 1.5), (3, 2.5)):
        op.Set(Gf.Vec3d(x, 1, 0), t)

    proto = stage.CreateClassPrim("/CrateProto")
    cube(stage, "/CrateProto/Geom", 0.25)
    for name, where in (("A", (-3, 0.25, -3)), ("B", (3, 0.25, 3))):
        crate = UsdGeom.Xform.Define(stage, f"/World/Crates/{name}")
        crate.AddTranslateOp().Set(Gf.Vec3d(*where))
        crate.GetPrim().GetReferences().AddInternalReference(proto.GetPath())
        crate.GetPrim().SetInstanceable(True)

    scatter = UsdGeom.PointInstancer.Define(stage, "/World/Scatter")
    cube(stage, "/World/Scatter/Protos/Cube", 0.2)
    scatter.CreatePrototypesRel().SetTargets([Sdf.Path("/World/Scatter/Protos/Cube")])
    scatter.CreateProtoIndicesAttr().Set([0, 0, 0])
    scatter.CreatePositionsAttr().Set([Gf.Vec3f(-1, 0.2, 2), Gf.Vec3f(1.5, 0.2, 1),
                                       Gf.Vec3f(3.5, 0.2, -3.5)])

    # The floor (y = 0) lies 0.5 inside the bottom faces of Room and Corner: in their blend bands.
    probe(stage, "/World/Probes/Room", (0, 2, 0), "room.exr", boxSize=(10, 5, 10),
          blendDistance=1.0, blendDistancePositive=(2, 1, 1), importance=1)
    probe(stage, "/World/Probes/Lamp", (2, 1, 0), "table.exr", shape="sphere", radius=2.0,
          blendDistance=0.5, weight=0.8, falloff=0.3, importance=2)
    probe(stage, "/World/Probes/Corner", (-2.5, 0.5, -2.5), "cabinet.exr", rotate_y=30.0,
          scale=(1.5, 1, 1), boxSize=(3, 2, 3), boxOffset=(0.5, 0, 0), blendDistance=0.5,
          blendDistanceNegative=(1, 0.5, 1), falloff=0.25, importance=1)
    stage.GetRootLayer().documentation = (
        "usdprobe sample for the SPEC §9 engine rules (hdrp, godot, eevee, bevy): a sphere "
        "probe, per-face blends, a rotated and scaled probe; regenerate with "
        "samples/make_engines_sample.py")
    stage.GetRootLayer().Export(str(OUT))


if __name__ == "__main__":
    main()
