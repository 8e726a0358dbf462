#!/usr/bin/env python
"""Regenerate the shipped usdprobe sample room (``samples/``).

Run from anywhere::

    python samples/make_samples.py

Everything is written next to this script and is fully deterministic: running the script
twice produces byte-identical files (EXR ``DateTime`` is pinned, no random numbers).
Only numpy, pxr (usd-core) and OpenImageIO are used. Probes are authored *without* the
registered schema (``AddAppliedSchema`` + ``CreateAttribute`` with the SPEC §2 names and
types), so the script works whether or not the usdprobe plugin is registered.

Files written
-------------
* ``room.usda``   – the stage (Y-up, metersPerUnit 1, defaultPrim ``World``): room shell,
  props brought in by reference / payload / variant selection, and the probes.
* ``props.usda``  – the props layer (``/Props/Table`` with variant set ``size``,
  ``/Props/Cabinet``, ``/Props/Sofa``, ``/Props/Ball``).
* ``cubemaps/*``  – one small environment per probe (see ``CUBEMAPS`` below).

Cubemap conventions (what the files contain)
--------------------------------------------
Directions are in the probe's local space, Y up (same axes as the stage).

Face order for strips is ``+X, -X, +Y, -Y, +Z, -Z`` (left to right for a 6:1 strip, top
to bottom for a 1:6 strip).

Within a face, pixel (col, row) – row 0 at the top – has face coordinates
``u = 2 (col + 0.5) / N - 1`` and ``v = 2 (row + 0.5) / N - 1`` and looks along the
direction (the OpenGL / DirectX cube-map convention, as in the OpenGL spec's face table)::

    +X: ( 1, -v, -u)    -X: (-1, -v,  u)
    +Y: ( u,  1,  v)    -Y: ( u, -1, -v)
    +Z: ( u, -v,  1)    -Z: (-u, -v, -1)

Horizontal cross (4:3, faces in a 4 × 3 grid, empty cells black)::

    .   +Y  .   .
    -X  +Z  +X  -Z
    .   -Y  .   .

Vertical cross (3:4)::

    .   +Y  .
    -X  +Z  +X
    .   -Y  .
    .   -Z  .

In the vertical cross the -Z face is stored rotated by 180° (so that it joins the -Y face
above it seamlessly), i.e. stored pixel (col, row) holds face pixel (N-1-col, N-1-row).
All other faces, in every layout, are stored unrotated as given by the table above. With
these orientations both crosses are seamless when folded.

Lat-long (2:1, OpenEXR ``LatLongMap`` convention): pixel (col, row) of a W × H image has
longitude ``lon = pi * (1 - 2 (col + 0.5) / W)`` and latitude
``lat = pi * (0.5 - (row + 0.5) / H)``; the direction is
``(sin(lon) cos(lat), sin(lat), cos(lon) cos(lat))`` – the image centre looks along +Z,
a quarter from the left along +X, the left/right edges along -Z, the top row is +Y.

Colour: the EXR files are half float, linear Rec.709, tagged ``oiio:ColorSpace =
lin_rec709_scene`` (OIIO 3 canonical interop ID; OIIO 3.2 treats ``lin_rec709`` as the same
space and itself rewrites ``lin_rec709`` to ``lin_rec709_scene`` in the file's
``colorInteropID``). The PNG is 8-bit sRGB-encoded Rec.709 (OIIO always writes an sRGB
chunk, and reads it back as ``srgb_rec709_scene``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

HERE = Path(__file__).resolve().parent
CUBE_DIR = HERE / "cubemaps"
EXR_DATETIME = "2026:01:01 00:00:00"  # pinned so the EXR files are reproducible


# ---------------------------------------------------------------------------------------
# Geometry helpers (all return points, faceVertexCounts, faceVertexIndices[, st])
# ---------------------------------------------------------------------------------------


def grid(origin, du, dv, nu, nv, triangulate=False):
    """A (nu × nv)-point grid ``origin + i*du + j*dv``; normal along du × dv.

    Returns points, counts, indices and vertex st (u = i/(nu-1), v = j/(nv-1)).
    """
    o, du, dv = (np.asarray(x, dtype=np.float64) for x in (origin, du, dv))
    jj, ii = np.meshgrid(np.arange(nv), np.arange(nu), indexing="ij")
    ii = ii.ravel()
    jj = jj.ravel()
    pts = o + ii[:, None] * du + jj[:, None] * dv
    st = np.stack([ii / (nu - 1), jj / (nv - 1)], axis=1)
    counts, idx = [], []
    for j in range(nv - 1):
        for i in range(nu - 1):
            a = j * nu + i
            b, c, d = a + 1, a + 1 + nu, a + nu
            if triangulate:
                counts += [3, 3]
                idx += [a, b, c, a, c, d]
            else:
                counts.append(4)
                idx += [a, b, c, d]
    return pts, counts, idx, st


def box(center, size, step=None):
    """An outward-facing box (quads), each face a grid of about ``step`` spacing.

    Coincident points of neighbouring faces are welded. Returns points, counts, indices,
    faceVarying st (each face mapped to the unit square: the six faces overlap in UV until
    `atlas` lays them out) and, per face-vertex, its face's chart (0–5) and the face's
    world size (along st's u, v).
    """
    c = np.asarray(center, dtype=np.float64)
    h = np.asarray(size, dtype=np.float64) / 2.0
    if step is None:
        n = (1, 1, 1)
    else:
        n = tuple(max(1, int(round(2 * h[k] / step))) for k in range(3))
    X, Y, Z = np.eye(3)
    # (origin corner, du axis, dv axis) with du × dv pointing outward
    faces = [
        (c + h * (+1, -1, +1), -Z, Y, 2, 1),  # +X
        (c + h * (-1, -1, -1), +Z, Y, 2, 1),  # -X
        (c + h * (-1, +1, +1), +X, -Z, 0, 2),  # +Y
        (c + h * (-1, -1, -1), +X, Z, 0, 2),  # -Y
        (c + h * (-1, -1, +1), +X, Y, 0, 1),  # +Z
        (c + h * (+1, -1, -1), -X, Y, 0, 1),  # -Z
    ]
    all_pts, counts, idx, fv_st, chart, extent = [], [], [], [], [], []
    base = 0
    for face, (o, du, dv, ku, kv) in enumerate(faces):
        nu, nv = n[ku] + 1, n[kv] + 1
        p, cn, ix, st = grid(o, du * (2 * h[ku] / n[ku]), dv * (2 * h[kv] / n[kv]), nu, nv)
        all_pts.append(p)
        counts += cn
        idx += [base + k for k in ix]
        fv_st += [st[k] for k in ix]
        chart += [face] * len(ix)
        extent += [(2 * h[ku], 2 * h[kv])] * len(ix)
        base += len(p)
    pts = np.concatenate(all_pts)
    # weld coincident points (deterministic: np.unique sorts)
    key = np.round(pts, 6)
    uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    pts = pts[first]
    idx = [int(inverse[k]) for k in idx]
    return pts, counts, idx, np.asarray(fv_st), np.asarray(chart), np.asarray(extent)


def merge(*meshes):
    """Concatenate several `box` meshes into one (charts numbered on: mesh 1's six faces
    are charts 6–11, …)."""
    pts, counts, idx, st, charts, extents = [], [], [], [], [], []
    base = first_chart = 0
    for p, c, i, s, chart, extent in meshes:
        pts.append(p)
        counts += c
        idx += [base + k for k in i]
        st.append(s)
        charts.append(chart + first_chart)
        extents.append(extent)
        base += len(p)
        first_chart += int(chart.max()) + 1
    return (np.concatenate(pts), counts, idx, np.concatenate(st), np.concatenate(charts),
            np.concatenate(extents))


def _shelves(sizes, scale, gutter):
    """Origins of rectangles ``sizes`` × ``scale`` packed in rows (tallest first) of width 1,
    ``gutter`` around each; None when they do not fit in the unit square."""
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i][1], i))
    origins = [None] * len(sizes)
    x = y = row = 0.0
    for i in order:
        w, h = sizes[i][0] * scale + 2 * gutter, sizes[i][1] * scale + 2 * gutter
        if x + w > 1.0:
            x, y, row = 0.0, y + row, 0.0
        if x + w > 1.0 or y + h > 1.0:
            return None
        origins[i] = (x + gutter, y + gutter)
        x, row = x + w, max(row, h)
    return origins


def atlas(st, chart, extent, gutter=1 / 64):
    """A unique unwrap: the unit-square charts laid side by side in rows, each scaled to its
    world size (one scale for all: equal texel density), with ``gutter`` around each (a
    texel at 64², 8 at 512²: bilinear filtering and `--padding` stay in their own chart), so
    that no two overlap in UV (a texture bake needs that: RP020). The scale is the largest
    that fits (bisection)."""
    count = int(chart.max()) + 1
    sizes = [tuple(extent[chart == c][0]) for c in range(count)]
    lo, hi = 0.0, 1.0 / max(max(s) for s in sizes)
    for _ in range(50):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _shelves(sizes, mid, gutter) else (lo, mid)
    origins = np.asarray(_shelves(sizes, lo, gutter))
    scaled = np.asarray(sizes) * lo
    return origins[chart] + np.asarray(st) * scaled[chart]


def uv_sphere(radius, rings=13, segments=16):
    """UV sphere: triangles at the poles, quads elsewhere; faceVarying st with a seam.

    rings=13, segments=16 gives 12 latitude rows of 16 points + 2 poles = 194 points.
    """
    pts = [(0.0, radius, 0.0)]
    for r in range(1, rings):
        th = np.pi * r / rings
        for s in range(segments):
            ph = 2 * np.pi * s / segments
            pts.append((radius * np.sin(th) * np.sin(ph), radius * np.cos(th),
                        radius * np.sin(th) * np.cos(ph)))
    pts.append((0.0, -radius, 0.0))
    pts = np.asarray(pts)
    south = len(pts) - 1

    def ring_pt(r, s):  # r in 1..rings-1
        return 1 + (r - 1) * segments + (s % segments)

    def uv(r, s):
        return (s / segments, 1.0 - r / rings)

    counts, idx, st = [], [], []
    for s in range(segments):  # north cap, outward (counter-clockwise seen from outside)
        counts.append(3)
        idx += [0, ring_pt(1, s), ring_pt(1, s + 1)]
        st += [((s + 0.5) / segments, 1.0), uv(1, s), uv(1, s + 1)]
    for r in range(1, rings - 1):
        for s in range(segments):
            counts.append(4)
            idx += [ring_pt(r, s), ring_pt(r + 1, s), ring_pt(r + 1, s + 1), ring_pt(r, s + 1)]
            st += [uv(r, s), uv(r + 1, s), uv(r + 1, s + 1), uv(r, s + 1)]
    for s in range(segments):  # south cap
        counts.append(3)
        idx += [ring_pt(rings - 1, s), south, ring_pt(rings - 1, s + 1)]
        st += [uv(rings - 1, s), ((s + 0.5) / segments, 0.0), uv(rings - 1, s + 1)]
    return pts, counts, idx, np.asarray(st)


def define_mesh(stage_or_layer_stage, path, pts, counts, idx, st=None, st_interp=None):
    mesh = UsdGeom.Mesh.Define(stage_or_layer_stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(pts, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray(list(counts)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(list(idx)))
    lo = np.asarray(pts).min(axis=0)
    hi = np.asarray(pts).max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    if st is not None:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, st_interp)
        pv.Set(Vt.Vec2fArray.FromNumpy(np.asarray(st, dtype=np.float32)))
    return mesh


# ---------------------------------------------------------------------------------------
# props.usda
# ---------------------------------------------------------------------------------------


def table_geom(top_w, top_d, height=0.78, top_t=0.06, leg=0.06):
    """Table top slab (subdivided every 0.1) + four legs, one mesh, bottom at y = 0; its 30
    box faces (charts) overlap in st until `atlas` lays them out."""
    top = box((0, height - top_t / 2, 0), (top_w, top_t, top_d), step=0.1)
    legs = []
    lx, lz = top_w / 2 - leg, top_d / 2 - leg
    leg_h = height - top_t
    for sx in (-1, 1):
        for sz in (-1, 1):
            legs.append(box((sx * lx, leg_h / 2, sz * lz), (leg, leg_h, leg), step=None))
    return merge(top, *legs)


def write_props(path: Path):
    layer = Sdf.Layer.CreateNew(str(path)) if not path.exists() else Sdf.Layer.FindOrOpen(str(path))
    layer.Clear()
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Props")
    stage.SetDefaultPrim(root.GetPrim())
    layer.documentation = "usdprobe sample props (generated by make_samples.py)"

    # Table with a variant set: size = small | large; default selection here: small.
    table = UsdGeom.Xform.Define(stage, "/Props/Table").GetPrim()
    vset = table.GetVariantSets().AddVariantSet("size")
    for name, (w, d) in (("small", (1.2, 0.8)), ("large", (2.0, 1.0))):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            pts, counts, idx, st, chart, extent = table_geom(w, d)
            define_mesh(stage, "/Props/Table/Geom", pts, counts, idx, atlas(st, chart, extent),
                        UsdGeom.Tokens.faceVarying)
    vset.SetVariantSelection("small")

    # Cabinet: tall box subdivided every 0.15 (bottom at y = 0); faceVarying st, its six
    # faces side by side (no overlap).
    UsdGeom.Xform.Define(stage, "/Props/Cabinet")
    pts, counts, idx, st, chart, extent = box((0, 0.9, 0), (0.9, 1.8, 0.45), step=0.15)
    define_mesh(stage, "/Props/Cabinet/Geom", pts, counts, idx, atlas(st, chart, extent),
                UsdGeom.Tokens.faceVarying)

    # Sofa: seat + backrest (back on +Z), no st.
    UsdGeom.Xform.Define(stage, "/Props/Sofa")
    seat = box((0, 0.225, -0.1), (2.2, 0.45, 0.7), step=0.25)
    back = box((0, 0.475, 0.35), (2.2, 0.95, 0.2), step=0.25)
    pts, counts, idx, *_ = merge(seat, back)
    define_mesh(stage, "/Props/Sofa/Geom", pts, counts, idx)

    # Ball: UV sphere radius 0.4, centre 0.4 above the origin; faceVarying st (with seam).
    UsdGeom.Xform.Define(stage, "/Props/Ball")
    pts, counts, idx, st = uv_sphere(0.4)
    pts = pts + (0.0, 0.4, 0.0)
    define_mesh(stage, "/Props/Ball/Geom", pts, counts, idx, st, UsdGeom.Tokens.faceVarying)
    layer.Save()


# ---------------------------------------------------------------------------------------
# Probes
# ---------------------------------------------------------------------------------------

PROBE_ATTRS = (
    ("reflectionProbe:importance", Sdf.ValueTypeNames.Int),
    ("reflectionProbe:blendDistance", Sdf.ValueTypeNames.Float),
    ("reflectionProbe:boxSize", Sdf.ValueTypeNames.Float3),
    ("reflectionProbe:boxOffset", Sdf.ValueTypeNames.Float3),
    ("reflectionProbe:boxProjection", Sdf.ValueTypeNames.Bool),
    ("reflectionProbe:intensity", Sdf.ValueTypeNames.Float),
    ("reflectionProbe:cubemap", Sdf.ValueTypeNames.Asset),
)

# name: (parent, translate, importance, blend, boxSize, boxOffset, boxProjection, intensity, cubemap)
PROBES = {
    "Room": ("/World/Probes", (0, 1.5, 0), 1, 1.0, (10.4, 5.0, 8.4), (0, 0, 0), True, 1.0,
             "./cubemaps/room.exr"),
    "Left": ("/World/Probes", (-2.3, 1.5, 0), 1, 0.5, (5.8, 4.0, 8.4), (0, 0, 0), False, 1.0,
             "./cubemaps/left.exr"),
    "Right": ("/World/Probes", (2.3, 1.5, 0), 1, 0.5, (5.8, 4.0, 8.4), (0, 0, 0), False, 1.0,
              "./cubemaps/right.exr"),
    "Table": ("/World/Probes", (0.45, 0.6, 0.5), 2, 0.3, (2.4, 1.6, 1.4), (0, 0, 0), False, 1.0,
              "./cubemaps/table.exr"),
    "Cabinet": ("/World/Probes", (4.45, 1.6, -3.5), 3, 0.0, (1.4, 1.6, 1.2), (0, 0, 0), False, 0.8,
                "./cubemaps/cabinet.exr"),
    "Sofa": ("/World/Probes/SofaRig", (0, 0.4, 0), 2, 0.25, (1.3, 0.8, 0.6), (0, 0.1, 0.05), False,
             1.0, "./cubemaps/sofa.png"),
}
SOFA_RIG = {"translate": (-3.0, 0.0, 3.0), "scale": (2.0, 1.5, 2.0)}


def author_probe(stage, path, translate, importance, blend, size, offset, proj, intensity, cube):
    xf = UsdGeom.Xform.Define(stage, path)
    xf.AddTranslateOp().Set(Gf.Vec3d(*translate))
    prim = xf.GetPrim()
    prim.AddAppliedSchema("ReflectionProbeAPI")
    values = (importance, float(blend), Gf.Vec3f(*size), Gf.Vec3f(*offset), bool(proj),
              float(intensity), Sdf.AssetPath(cube))
    for (name, tname), value in zip(PROBE_ATTRS, values, strict=True):
        prim.CreateAttribute(name, tname, custom=False).Set(value)
    return prim


# ---------------------------------------------------------------------------------------
# room.usda
# ---------------------------------------------------------------------------------------


def write_room(path: Path):
    layer = Sdf.Layer.CreateNew(str(path)) if not path.exists() else Sdf.Layer.FindOrOpen(str(path))
    layer.Clear()
    layer.documentation = "usdprobe sample room (generated by make_samples.py)"
    stage = Usd.Stage.Open(layer, load=Usd.Stage.LoadNone)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())

    # Room shell: 10 × 3 × 8, x in [-5, 5], y in [0, 3], z in [-4, 4]; normals face inward.
    UsdGeom.Xform.Define(stage, "/World/Room")
    shell = {
        # name: (origin, du, dv, nu, nv, triangulate, st)
        "Floor": ((-5, 0, 4), (0.5, 0, 0), (0, 0, -0.5), 21, 17, False, True),
        "Ceiling": ((-5, 3, -4), (0.5, 0, 0), (0, 0, 0.5), 21, 17, True, False),
        "WallBack": ((-5, 0, -4), (0.5, 0, 0), (0, 0.5, 0), 21, 7, False, False),
        "WallFront": ((5, 0, 4), (-0.5, 0, 0), (0, 0.5, 0), 21, 7, False, False),
        "WallLeft": ((-5, 0, 4), (0, 0, -0.5), (0, 0.5, 0), 17, 7, False, False),
        "WallRight": ((5, 0, -4), (0, 0, 0.5), (0, 0.5, 0), 17, 7, False, False),
    }
    for name, (o, du, dv, nu, nv, tri, with_st) in shell.items():
        pts, counts, idx, st = grid(o, du, dv, nu, nv, triangulate=tri)
        define_mesh(stage, f"/World/Room/{name}", pts, counts, idx,
                    st if with_st else None, UsdGeom.Tokens.vertex if with_st else None)

    # Props through composition.
    UsdGeom.Xform.Define(stage, "/World/Props")
    placements = {
        "Table": ((0.45, 0.0, 0.5), "reference"),
        "Cabinet": ((4.45, 0.0, -3.65), "reference"),
        "Sofa": ((-3.0, 0.0, 3.2), "reference"),
        "Ball": ((-2.0, 0.0, -1.5), "payload"),
    }
    for name, (t, arc) in placements.items():
        prim = stage.DefinePrim(f"/World/Props/{name}", "Xform")
        if arc == "reference":
            prim.GetReferences().AddReference("./props.usda", f"/Props/{name}")
        else:
            prim.GetPayloads().AddPayload("./props.usda", f"/Props/{name}")
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(*t))
    # Variant selection authored in the room (props.usda's own default is "small").
    stage.GetPrimAtPath("/World/Props/Table").GetVariantSets().SetSelection("size", "large")

    # Probes.
    UsdGeom.Scope.Define(stage, "/World/Probes")
    for name, (parent, t, imp, blend, size, off, proj, inten, cube) in PROBES.items():
        if parent == "/World/Probes/SofaRig" and not stage.GetPrimAtPath(parent):
            # parent Xform that scales the probe: world box size = scale ⊙ boxSize
            rig = UsdGeom.Xform.Define(stage, parent)
            rig.AddTranslateOp().Set(Gf.Vec3d(*SOFA_RIG["translate"]))
            rig.AddScaleOp().Set(Gf.Vec3f(*SOFA_RIG["scale"]))
        author_probe(stage, f"{parent}/{name}", t, imp, blend, size, off, proj, inten, cube)
    # The cabinet probe's cubemap also carries colorSpace metadata (same as the file's tag),
    # to exercise the "asset metadata first" path of SPEC §6 without changing the result.
    stage.GetPrimAtPath("/World/Probes/Cabinet").GetAttribute(
        "reflectionProbe:cubemap").SetColorSpace("lin_rec709")
    layer.Save()


# ---------------------------------------------------------------------------------------
# Cubemaps
# ---------------------------------------------------------------------------------------


def _normalize(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def make_env(zenith, horizon, ground, patches):
    """Environment radiance function: sky/ground gradient plus soft square 'windows'.

    patches: list of (direction, half_angle_tan, rgb) – a soft-edged square window.
    """
    zenith, horizon, ground = (np.asarray(c, dtype=np.float64) for c in (zenith, horizon, ground))

    def env(d):
        y = d[..., 1:2]
        up = _smoothstep(0.0, 1.0, y)
        dn = _smoothstep(0.0, 1.0, -y)
        col = horizon * (1 - up - dn) + zenith * up + ground * dn
        for wdir, half, rgb in patches:
            w = _normalize(np.asarray(wdir, dtype=np.float64))
            ref = np.array([0.0, 1.0, 0.0]) if abs(w[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
            a = _normalize(np.cross(ref, w))
            b = np.cross(w, a)
            cosw = d @ w
            with np.errstate(divide="ignore", invalid="ignore"):
                pa = np.where(cosw > 1e-6, (d @ a) / cosw, 1e9)
                pb = np.where(cosw > 1e-6, (d @ b) / cosw, 1e9)
            m = np.maximum(np.abs(pa), np.abs(pb))
            mask = 1.0 - _smoothstep(half * 0.8, half * 1.2, m)
            col = col + mask[..., None] * np.asarray(rgb, dtype=np.float64)
        return col

    return env


def face_dirs(face, n):
    c = (np.arange(n) + 0.5) / n * 2 - 1
    v, u = np.meshgrid(c, c, indexing="ij")  # v = row, u = col
    one = np.ones_like(u)
    d = {
        "+X": (one, -v, -u), "-X": (-one, -v, u),
        "+Y": (u, one, v), "-Y": (u, -one, -v),
        "+Z": (u, -v, one), "-Z": (-u, -v, -one),
    }[face]
    return _normalize(np.stack(d, axis=-1))


FACES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


def render_layout(env, layout, n):
    faces = {f: env(face_dirs(f, n)) for f in FACES}
    if layout == "latlong":
        w, h = 4 * n, 2 * n
        lon = np.pi * (1 - 2 * (np.arange(w) + 0.5) / w)
        lat = np.pi * (0.5 - (np.arange(h) + 0.5) / h)
        LAT, LON = np.meshgrid(lat, lon, indexing="ij")
        d = np.stack([np.sin(LON) * np.cos(LAT), np.sin(LAT), np.cos(LON) * np.cos(LAT)], -1)
        return env(d)
    if layout == "hstrip":
        return np.concatenate([faces[f] for f in FACES], axis=1)
    if layout == "vstrip":
        return np.concatenate([faces[f] for f in FACES], axis=0)
    if layout == "hcross":
        img = np.zeros((3 * n, 4 * n, 3))
        cells = {"+Y": (0, 1), "-X": (1, 0), "+Z": (1, 1), "+X": (1, 2), "-Z": (1, 3), "-Y": (2, 1)}
    elif layout == "vcross":
        img = np.zeros((4 * n, 3 * n, 3))
        cells = {"+Y": (0, 1), "-X": (1, 0), "+Z": (1, 1), "+X": (1, 2), "-Y": (2, 1), "-Z": (3, 1)}
        faces["-Z"] = faces["-Z"][::-1, ::-1]  # stored rotated 180°
    else:
        raise ValueError(layout)
    for f, (r, c) in cells.items():
        img[r * n:(r + 1) * n, c * n:(c + 1) * n] = faces[f]
    return img


def write_exr(path: Path, img):
    h, w, _ = img.shape
    spec = oiio.ImageSpec(w, h, 3, oiio.HALF)
    spec.attribute("oiio:ColorSpace", "lin_rec709_scene")
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", EXR_DATETIME)
    out = oiio.ImageOutput.create(str(path))
    if not out or not out.open(str(path), spec):
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    out.write_image(np.ascontiguousarray(img, dtype=np.float32))
    out.close()


def write_png_srgb(path: Path, img):
    lin = np.clip(img, 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055)
    data = np.round(srgb * 255.0).astype(np.uint8)
    h, w, _ = data.shape
    spec = oiio.ImageSpec(w, h, 3, oiio.UINT8)
    spec.attribute("oiio:ColorSpace", "srgb_rec709_scene")
    out = oiio.ImageOutput.create(str(path))
    if not out or not out.open(str(path), spec):
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    out.write_image(np.ascontiguousarray(data))
    out.close()


# file: (layout, face size, environment)
CUBEMAPS = {
    # big room: cool sky ambient, warm window light from +X
    "room.exr": ("latlong", 32, make_env((0.30, 0.38, 0.55), (0.20, 0.20, 0.22), (0.10, 0.08, 0.06),
                                         [((1, 0.25, 0), 0.45, (8.0, 6.0, 3.5))])),
    # left half: cool daylight window on -X, dim
    "left.exr": ("hcross", 32, make_env((0.15, 0.20, 0.30), (0.10, 0.11, 0.14), (0.05, 0.05, 0.05),
                                        [((-1, 0.2, 0), 0.5, (3.0, 3.6, 4.5))])),
    # right half: strong warm window on +X, warm bounce
    "right.exr": ("vcross", 32, make_env((0.35, 0.30, 0.25), (0.25, 0.18, 0.12), (0.15, 0.10, 0.06),
                                         [((1, 0.1, 0.2), 0.5, (10.0, 7.0, 4.0))])),
    # table: overhead lamp (+Y) over a wooden floor
    "table.exr": ("hstrip", 32, make_env((0.20, 0.18, 0.16), (0.12, 0.10, 0.08), (0.18, 0.10, 0.05),
                                         [((0, 1, 0), 0.25, (6.0, 5.0, 4.0))])),
    # cabinet corner: dim greenish, small patch towards +Z (into the room)
    "cabinet.exr": ("vstrip", 32, make_env((0.05, 0.08, 0.06), (0.04, 0.06, 0.05), (0.02, 0.03, 0.02),
                                           [((0, 0, 1), 0.3, (1.0, 1.2, 1.0))])),
    # sofa: 8-bit LDR, sunset orange from -Z behind a soft blue sky
    "sofa.png": ("hcross", 32, make_env((0.35, 0.45, 0.70), (0.80, 0.55, 0.35), (0.20, 0.15, 0.12),
                                        [((0, 0.15, -1), 0.4, (0.9, 0.5, 0.1))])),
}


def write_cubemaps():
    CUBE_DIR.mkdir(exist_ok=True)
    for name, (layout, n, env) in CUBEMAPS.items():
        img = render_layout(env, layout, n)
        if name.endswith(".png"):
            write_png_srgb(CUBE_DIR / name, img)
        else:
            write_exr(CUBE_DIR / name, img)


def main():
    os.chdir(HERE)
    write_cubemaps()
    write_props(HERE / "props.usda")
    write_room(HERE / "room.usda")
    print(f"wrote samples to {HERE}")


if __name__ == "__main__":
    main()
