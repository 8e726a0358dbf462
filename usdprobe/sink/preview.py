"""The preview sink: what ``usdprobe preview`` and the usdview plugin author — display colours
on bound prims and a guide prim drawing each probe's volume (SPEC §8)."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from ..core.arrays import Array, FloatArray

GUIDE_NAME = "ProbeVolumeGuide"
DISPLAY_COLOR = "primvars:displayColor"
GUIDE_WIDTH = 0.02  # world-ish units: the outline's curve width in the probe's local space


def author_display_color(prim: Usd.Prim, colours: Array, interpolation: str, space: str) -> None:
    """``primvars:displayColor`` of ``prim`` in the edit target: the colours (n, 3) with their
    colour space; a weaker layer's indices are blocked so that they cannot re-index them."""
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                      interpolation)
    primvar.SetInterpolation(interpolation)
    primvar.Set(Vt.Vec3fArray.FromNumpy(np.asarray(colours, dtype=np.float32).reshape(-1, 3)))
    if primvar.GetIndicesAttr().HasAuthoredValue():
        primvar.BlockIndices()
    primvar.GetAttr().SetColorSpace(space)


def author_guide(stage: Usd.Stage, probe_path: str, segments: FloatArray, colour: Array,
                 space: str, xforms: UsdGeom.XformCache) -> str | None:
    """A guide BasisCurves child of the probe drawing the world ``segments`` (m, 2, 3) in the
    probe's local space, in ``colour``; None for a probe inside a native instance (its
    prototype cannot be authored from here)."""
    probe = stage.GetPrimAtPath(probe_path)
    if not probe or probe.IsInstanceProxy():
        return None
    matrix = np.array(xforms.GetLocalToWorldTransform(probe))
    world = segments.reshape(-1, 3)
    points = (np.c_[world, np.ones(len(world))] @ np.linalg.inv(matrix))[:, :3]
    curves = UsdGeom.BasisCurves.Define(stage, Sdf.Path(probe_path).AppendChild(GUIDE_NAME))
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray([2] * len(segments)))
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    curves.CreateWidthsAttr(Vt.FloatArray([GUIDE_WIDTH]))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    # The extent validators compute (UsdGeom's own plugin, widths included), to the last ulp.
    curves.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default()))
    curves.CreatePurposeAttr(UsdGeom.Tokens.guide)
    author_display_color(curves.GetPrim(), colour[None], UsdGeom.Tokens.constant, space)
    return str(curves.GetPath())


def remove_display_color(prim: Usd.Prim) -> None:
    """Remove ``prim``'s displayColor (and its indices) from the edit target."""
    prim.RemoveProperty(DISPLAY_COLOR)
    prim.RemoveProperty(DISPLAY_COLOR + ":indices")


def remove_guide(stage: Usd.Stage, probe_path: str) -> str | None:
    """Remove the probe's guide from the edit target's layer; its path, or None if it has none."""
    path = Sdf.Path(probe_path).AppendChild(GUIDE_NAME)
    if not stage.GetEditTarget().GetLayer().GetPrimAtPath(path):
        return None
    stage.RemovePrim(path)
    return str(path)
