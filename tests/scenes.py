"""Small real USD scenes for tests, written to disk with the Usd API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom


def new_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def add_probe(stage: Usd.Stage, path: str, lo, hi, importance: int = 1, blend: float = 1.0,
              translate=None, **extra) -> Usd.Prim:
    """An axis-aligned probe whose world box is [lo, hi] (the Xform sits at the centre)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    xform = UsdGeom.Xform.Define(stage, path)
    centre = (lo + hi) / 2 if translate is None else np.asarray(translate, float)
    xform.AddTranslateOp().Set(Gf.Vec3d(*centre))
    prim = xform.GetPrim()
    prim.ApplyAPI("ReflectionProbeAPI")
    prim.GetAttribute("reflectionProbe:boxSize").Set(Gf.Vec3f(*(hi - lo)))
    prim.GetAttribute("reflectionProbe:importance").Set(importance)
    prim.GetAttribute("reflectionProbe:blendDistance").Set(blend)
    if translate is not None:
        prim.GetAttribute("reflectionProbe:boxOffset").Set(Gf.Vec3f(*((lo + hi) / 2 - centre)))
    for name, value in extra.items():
        prim.GetAttribute(f"reflectionProbe:{name}").Set(value)
    return prim


def grid_points(x0: float, x1: float, nx: int, z0: float, z1: float, nz: int, y: float = 0.0):
    """Points of an nx × nz grid in the plane y = const, row-major in z."""
    xs, zs = np.linspace(x0, x1, nx), np.linspace(z0, z1, nz)
    gx, gz = np.meshgrid(xs, zs)
    return np.stack([gx.ravel(), np.full(gx.size, y), gz.ravel()], axis=1)


def grid_faces(nx: int, nz: int):
    """Quad faces of an nx × nz point grid."""
    faces = []
    for j in range(nz - 1):
        for i in range(nx - 1):
            a = j * nx + i
            faces.append([a, a + 1, a + nx + 1, a + nx])
    return [4] * len(faces), [v for f in faces for v in f]


def add_mesh(stage: Usd.Stage, path: str, points, counts, indices, **kw) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set([Gf.Vec3f(*map(float, p)) for p in points])
    mesh.GetFaceVertexCountsAttr().Set(list(counts))
    mesh.GetFaceVertexIndicesAttr().Set(list(indices))
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    for name, value in kw.items():
        mesh.GetPrim().GetAttribute(name).Set(value)
    return mesh


def add_grid(stage: Usd.Stage, path: str, x0=0.0, x1=10.0, nx=11, z0=0.0, z1=10.0, nz=11,
             y=0.0) -> UsdGeom.Mesh:
    counts, indices = grid_faces(nx, nz)
    return add_mesh(stage, path, grid_points(x0, x1, nx, z0, z1, nz, y), counts, indices)


EARLIEST = Usd.TimeCode.EarliestTime()


def elements(prim: Usd.Prim, time=EARLIEST) -> int:
    """How many weight tuples a binding on ``prim`` holds: points, instances, or 1."""
    if prim.IsA(UsdGeom.PointInstancer):
        return len(UsdGeom.PointInstancer(prim).GetProtoIndicesAttr().Get(time))
    if prim.IsA(UsdGeom.Mesh) and not prim.IsInstance():
        return len(UsdGeom.Mesh(prim).GetPointsAttr().Get(time))
    return 1


def weights_of(prim: Usd.Prim, time=EARLIEST):
    """(targets, weights (n, k), sky (n,)) read back from a baked prim at ``time``, constant
    primvars expanded to every element; unauthored weights read as zeros."""
    n = elements(prim, time)
    targets = [str(t) for t in prim.GetRelationship("reflectionProbe:probes").GetTargets()]
    api = UsdGeom.PrimvarsAPI(prim)

    def expand(name, k):
        pv = api.GetPrimvar(name)
        if not pv or not pv.HasAuthoredValue():
            return np.zeros((n, k))
        a = np.array(pv.ComputeFlattened(time), float)
        return (np.tile(a, n) if pv.GetInterpolation() == "constant" else a).reshape(n, k)

    return targets, expand("reflectionProbe:weights", len(targets)), \
        expand("reflectionProbe:skyWeight", 1)[:, 0]


def interpolation(prim: Usd.Prim, name: str) -> str:
    return UsdGeom.PrimvarsAPI(prim).GetPrimvar(name).GetInterpolation()


def layer_text(path: Path) -> str:
    return Sdf.Layer.FindOrOpen(str(path)).ExportToString()


def wrap_with_probes(entry: Path, out: Path, time: Usd.TimeCode | None = None) -> Path:
    """A layer over ``entry`` that adds four probes placed from the stage's world bounds: one
    around everything, two overlapping halves along x, and a small, more important one in
    the middle (so selection meets importance, volume and area)."""
    stage = Usd.Stage.Open(str(entry), Usd.Stage.LoadAll)
    time = Usd.TimeCode.EarliestTime() if time is None else time
    cache = UsdGeom.BBoxCache(time, [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
    box = cache.ComputeWorldBound(stage.GetPseudoRoot()).ComputeAlignedRange()
    lo, hi = np.array(box.GetMin()), np.array(box.GetMax())
    size = np.maximum(hi - lo, 1e-3 * max(float(np.max(hi - lo)), 1.0))
    centre = (lo + hi) / 2
    layer = Sdf.Layer.CreateNew(str(out))
    layer.subLayerPaths.append(str(entry))
    for key in ("upAxis", "metersPerUnit", "startTimeCode", "endTimeCode", "timeCodesPerSecond",
                "defaultPrim"):
        if stage.GetRootLayer().pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, stage.GetRootLayer().pseudoRoot.GetInfo(key))
    wrapper = Usd.Stage.Open(layer, Usd.Stage.LoadAll)
    half = np.array([0.55, 1.1, 1.1])
    specs = [("All", centre, size * 1.1, 1), ("Left", centre - [size[0] / 4, 0, 0], size * half, 1),
             ("Right", centre + [size[0] / 4, 0, 0], size * half, 1),
             ("Middle", centre, size * [0.3, 1.1, 0.3], 2)]
    for name, c, s, importance in specs:
        add_probe(wrapper, f"/UsdProbeTestProbes/{name}", c - s / 2, c + s / 2,
                  importance=importance, blend=float(size.max() / 20))
    layer.Save()
    return out


def add_texel_grid(stage: Usd.Stage, path: str, n: int, size: float = 10.0) -> UsdGeom.Mesh:
    """A grid on y = 0 over [0, size]² with st = (x, z) / size whose inner n × n points sit
    at the texel centres of an n × n texture (SPEC §5: texel (col, row) ↔ st ((col + .5)/n,
    1 − (row + .5)/n)); a ring of points on the border (st 0 and 1) keeps those centres
    inside the UV triangles, never on an edge of the layout."""
    coords = np.concatenate([[0.0], (np.arange(n) + 0.5) * size / n, [size]])
    gx, gz = np.meshgrid(coords, coords)
    points = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1)
    counts, indices = grid_faces(n + 2, n + 2)
    mesh = add_mesh(stage, path, points, counts, indices)
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                   UsdGeom.Tokens.vertex)
    st.Set([Gf.Vec2f(float(x / size), float(z / size)) for x, _, z in points])
    return mesh


def texel_of_points(points, n: int, size: float = 10.0):
    """(mask of the points of `add_texel_grid` at texel centres, their rows, their cols)."""
    points = np.asarray(points, float)
    cols = points[:, 0] / size * n - 0.5
    rows = (1 - points[:, 2] / size) * n - 0.5
    inner = (cols > -0.25) & (cols < n - 0.75) & (rows > -0.25) & (rows < n - 0.75)
    return inner, np.rint(rows[inner]).astype(int), np.rint(cols[inner]).astype(int)
