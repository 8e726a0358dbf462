"""The probe definition checks RP001–RP011 (SPEC §7).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from pxr import Usd, UsdGeom

from ..core.order import RELATIVE_TIE
from ..source.probes import has_probe_api
from ..tokens import BINDING_API, BLEND_DISTANCE, BOX_SIZE, CUBEMAP, PROBE_API
from .facts import Issue, StageFacts, has_binding_api
from .findings import ERROR, WARNING
from .registry import check
from .values import (
    _AXIS_TOLERANCE,
    authored_type_problem,
    format_values,
    property_types,
    schema_property_specs,
    self_and_ancestors,
    typed_value,
    vector_value,
    world_scale,
)


@check("RP001", "NonPositiveBoxSize", ERROR, "probe")
def box_size_positive(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Box size ≤ 0 on an axis.

    Every side of ``reflectionProbe:boxSize`` (and its world size, after the prim's scale)
    must be > 0; a probe with a flat or inverted box takes no part in a bake.
    Fix: ``float3 reflectionProbe:boxSize = (4, 3, 4)``.
    """
    size = vector_value(typed_value(prim, BOX_SIZE, facts.time))
    if size is None:
        return
    where = f"{prim.GetPath()}.reflectionProbe:boxSize"
    axes = [a for a, v in zip("xyz", size, strict=True) if not v > 0]
    if axes:
        yield where, (f"boxSize {format_values(size)} is not > 0 on {', '.join(axes)}: the probe takes no "
                      "part in a bake; every side must be > 0, e.g. "
                      f"{format_values(np.where(size > 0, size, np.abs(size) + (size == 0)))}")
        return
    scale = world_scale(facts, prim)
    if scale is None:
        return  # RP008: the transform is unusable
    world = scale * size
    flat = [a for a, v in zip("xyz", world, strict=True) if not v > 0]
    if flat:
        yield str(prim.GetPath()), (f"the prim's transform scales boxSize {format_values(size)} to a world "
                                    f"size of {format_values(world)}, which is 0 on {', '.join(flat)}: the "
                                    "probe takes no part; use a non-zero scale")


@check("RP002", "NegativeBlendDistance", ERROR, "probe")
def blend_distance_not_negative(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Blend distance < 0.

    ``reflectionProbe:blendDistance`` is measured inward from each box face in world units;
    0 is a hard edge and anything negative excludes the probe from a bake.
    Fix: ``float reflectionProbe:blendDistance = 0.5`` (or 0 for a hard edge).
    """
    blend = typed_value(prim, BLEND_DISTANCE, facts.time)
    if blend is None:
        return
    blend = float(blend)
    if not np.isfinite(blend):
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is not a finite number: the probe takes no part in a "
               "bake; use 0 for a hard edge or a positive distance of at most half the smallest "
               "box side")
    elif blend < 0:
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is negative: the probe takes no part in a bake; use 0 "
               "for a hard edge or a positive distance of at most half the smallest box side")


@check("RP003", "BlendDistanceTooLarge", WARNING, "probe")
def blend_distance_reaches_full_weight(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Blend distance more than half the smallest box side: the probe never reaches 100 %.

    The weight ramps from 0 at a face to 1 at ``blendDistance`` inside; the centre of the box
    is only half the smallest (world) side away from a face, so a larger blend distance caps
    the weight below 1 everywhere.
    Fix: ``float reflectionProbe:blendDistance`` ≤ half the smallest world box side.
    """
    size = vector_value(typed_value(prim, BOX_SIZE, facts.time))
    blend = typed_value(prim, BLEND_DISTANCE, facts.time)
    if size is None or blend is None or not 0 <= float(blend) < np.inf or not np.all(size > 0):
        return  # RP001 / RP002 / RP009 report these
    # --scale ignore: boxSize is in world units already (as Unity takes it).
    scale = np.ones(3) if facts.options.scale == "ignore" else world_scale(facts, prim)
    if scale is None:
        return  # RP008
    world = scale * size
    if not np.all(world > 0):
        return
    half = float(world.min()) / 2
    blend = float(blend)
    if blend > half * (1 + 1e-6):
        peak = half / blend
        yield (f"{prim.GetPath()}.reflectionProbe:blendDistance",
               f"blendDistance {blend:g} is more than half the smallest box side "
               f"({2 * half:g}): the probe never reaches full weight (at most {peak:.2f} at the "
               f"centre); use ≤ {half:g}")


@check("RP004", "NoCubemap", WARNING, "probe")
def cubemap_authored(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """No cubemap authored.

    ``reflectionProbe:cubemap`` has no fallback. usdprobe's bake keeps such a probe (it takes
    its share of the weights), but Unity 6's Forward+ skips a probe that has no cubemap, and
    any renderer has nothing to show for it.
    Fix: ``asset reflectionProbe:cubemap = @./cubemaps/room.exr@``.
    """
    attr = prim.GetAttribute(CUBEMAP)
    expected = schema_property_specs(PROBE_API).get(CUBEMAP)
    if attr and expected is not None and authored_type_problem(attr, expected):
        return
    asset, _ = facts.cubemap(prim)
    if asset is None:
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               "no cubemap is authored: the probe has no environment image; usdprobe still "
               "bakes it (it takes its share of the weights), but Unity 6's Forward+ skips a "
               "probe without a cubemap, so the weights would differ there; author "
               "reflectionProbe:cubemap as a lat-long, cross, strip or cube file (SPEC §6)")


@check("RP005", "UnresolvedCubemap", ERROR, "probe")
def cubemap_resolves(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap authored but does not resolve.

    The path is resolved through Ar relative to the layer that authors it (inside a usdz
    package: relative to the package).
    Fix: correct the path, e.g. ``@./cubemaps/room.exr@`` next to the layer, or add the file.
    """
    asset, _ = facts.cubemap(prim)
    if asset is not None and not asset.resolved:
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               f"cubemap @{asset.authored}@ does not resolve: Ar looked for {asset.identifier} "
               "(relative paths are anchored to the layer that authors them); fix the path or "
               "add the file")


@check("RP006", "UnreadableCubemap", ERROR, "probe")
def cubemap_readable(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap cannot be read by OpenImageIO.

    The file resolves but is not an image OpenImageIO can read (wrong format, truncated,
    or a different file type with an image extension). An image of more than 33,554,432
    pixels is not decoded: it is judged from its header, and is unreadable when the file is
    too small to hold the pixels the header claims.
    Fix: re-export the cubemap as OpenEXR (float) or PNG (8-bit).
    """
    from ..source.cubemap import CubemapError

    asset, info = facts.cubemap(prim)
    if isinstance(info, CubemapError) and info.kind == "unreadable":
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap",
               f"cubemap @{asset.authored}@ cannot be read by OpenImageIO: {info}; "
               "write it as an image OpenImageIO reads (OpenEXR, PNG, TIFF, HDR, ...)")


@check("RP007", "BadCubemapLayout", ERROR, "probe")
def cubemap_layout(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Cubemap layout not recognised (SPEC §6) or faces not square.

    Recognised: lat-long (2:1), horizontal or vertical cross (4:3 / 3:4), strip (6:1 / 1:6),
    or a six-face cube environment file (six square subimages, or OpenImageIO's cube-face
    environment).
    Fix: a 4:3 cross of square faces, e.g. 512×384 for 128-pixel faces.
    """
    from ..source.cubemap import CubemapError

    asset, info = facts.cubemap(prim)
    if isinstance(info, CubemapError) and info.kind == "layout":
        yield (f"{prim.GetPath()}.reflectionProbe:cubemap", f"cubemap @{asset.authored}@ {info}")


@check("RP008", "ProbeNotXformable", ERROR, "probe")
def probe_is_xformable(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """``ReflectionProbeAPI`` on a prim that is not Xformable, or whose transform the bake
    cannot use.

    A probe is placed by its transform; ``ApplyAPI`` does not enforce the schema's
    ``apiSchemaCanOnlyApplyTo = ["Xformable"]``, so this check does. An xformOp of the probe
    or a parent that USD cannot evaluate (an unknown op, a value of the wrong type) or that
    holds inf or NaN leaves it without a usable transform too: the bake excludes it.
    Fix: apply the API to an ``Xform`` (``def Xform "Probe" (prepend apiSchemas = ["ReflectionProbeAPI"])``);
    author finite ``xformOp:translate`` / ``rotateXYZ`` / ``scale`` values of the op's type.
    """
    if not prim.IsA(UsdGeom.Xformable):
        kind = prim.GetTypeName() or "typeless"
        yield str(prim.GetPath()), (f"ReflectionProbeAPI is applied to a {kind} prim, which is not "
                                    "Xformable: the probe has no transform and takes no part in a "
                                    "bake; apply it to an Xform (or another Xformable prim)")
        return
    problem = facts.transform_problem(prim)
    if problem is not None:  # the bake's reason (the report's "probes excluded")
        yield str(prim.GetPath()), (f"{problem}: the probe takes no part in a bake; fix the "
                                    "xformOps of the probe and its parents")


@check("RP009", "WrongPropertyType", ERROR, "schema")
def probe_property_types(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """A schema property authored with the wrong type.

    USD keeps the schema's type for the attribute but returns the authored value, so a
    ``double`` blend distance or a ``float`` box size reads as garbage or not at all.
    Checked on probes and on bindings (``float[] primvars:reflectionProbe:weights``, ...).
    Fix: author the exact type, e.g. ``float reflectionProbe:blendDistance = 0.5`` and
    ``float3 reflectionProbe:boxSize = (4, 3, 4)``.
    """
    if has_probe_api(prim):
        yield from property_types(prim, PROBE_API)
    if has_binding_api(prim):
        yield from property_types(prim, BINDING_API)




@check("RP010", "AmbiguousProbeOrder", WARNING, "probe", stage_wide=True)
def probe_order_decided(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Two overlapping probes with equal importance and equal volume (order decided only by
    area/path), or, under a rule with a stage-wide order, equal on every key of it.

    Where both boxes cover a prim, which probe a prim binds first depends on how much of
    its surface lies in each box, and on the prim path when those tie too (``urp``); under
    Forward+ and the SPEC §9 rules, only on the path. One finding per probe names the probes
    it ties with.
    Fix: give one probe a higher ``reflectionProbe:importance`` (or make the boxes differ in size).
    """
    rule = facts.rule
    if not rule.order.names:  # no order keys: the order only names slots (bevy's sum)
        return
    path = str(prim.GetPath())
    volumes = facts.probes.volumes
    mine = next((i for i, v in enumerate(volumes) if v.path == path), None)
    if mine is None:
        return
    partners = _tie_partners(facts)[mine]
    if not partners:
        return
    others = _listed([volumes[j].path for j in partners])
    if not rule.stage_order:  # URP's CPU ranking: the area inside decides next
        v = volumes[mine]
        yield path, (f"overlaps {others} with equal importance ({v.importance}) and equal "
                     f"volume ({v.volume:g}): which one a prim in both binds first is decided "
                     "only by the area inside and the prim path; give one a higher importance "
                     "or a different box size")
    else:
        hint = " or give it a higher importance" if "importance" in rule.order.names else ""
        yield path, (f"overlaps {others} and ties with {'it' if len(partners) == 1 else 'them'} "
                     f"on rule {rule.name}'s order ({rule.order.text}): which one comes first "
                     f"where both reach is decided only by the prim path; make one smaller{hint}")


def _listed(paths: list[str], shown: int = 3) -> str:
    """``a``, ``a and b``, ``a, b, c and 4 more``."""
    if len(paths) <= shown:
        return " and ".join([", ".join(paths[:-1]), paths[-1]] if len(paths) > 1 else paths)
    return f"{', '.join(paths[:shown])} and {len(paths) - shown} more"


def _tie_partners(facts: StageFacts) -> dict[int, list[int]]:
    """Per probe (index into the ProbeSet), the probes it ties with on every key of the
    rule's order and whose volumes meet (RP010), found once for the stage: keys compared
    with numpy against all probes at once, the rule's exact `meet` only for pairs whose
    reach boxes overlap (each pair once)."""
    rule = facts.rule
    view = rule.probes(facts.probes)

    def build(_probes) -> dict[int, list[int]]:
        order = rule.order
        valid = [i for i, k in enumerate(view.keys) if k is not None]
        partners: dict[int, list[int]] = {i: [] for i in range(len(view.keys))}
        if len(valid) < 2:
            return partners
        keys = np.array([view.keys[i] for i in valid], dtype=np.float64).reshape(len(valid), -1)
        lo, hi = view.reach_lo[valid], view.reach_hi[valid]
        with np.errstate(invalid="ignore"):
            for a in range(len(valid) - 1):
                rest = slice(a + 1, None)
                tie = np.ones(len(valid) - a - 1, dtype=bool)
                for level in range(keys.shape[1]):
                    x, column = keys[a, level], keys[rest, level]
                    tie &= (np.abs(column - x) <= RELATIVE_TIE * np.maximum(abs(x), np.abs(column))
                            if order.tolerant[level] else column == x)
                tie &= (lo[rest] <= hi[a]).all(axis=1) & (hi[rest] >= lo[a]).all(axis=1)
                for b in (a + 1 + np.flatnonzero(tie)).tolist():
                    i, j = valid[a], valid[b]
                    if view.meet(i, j):
                        partners[i].append(j)
                        partners[j].append(i)
        return {i: sorted(found) for i, found in partners.items()}

    return facts.probes.derived(f"RP010 tie partners, {rule.name}", build)


@check("RP011", "RotationIgnored", WARNING, "probe")
def probe_rotation_honoured(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """Probe rotated or sheared while the rule ignores rotation, or scaled (Unity ignores that).

    With ``--rotation ignore`` (the default, Unity ≤ 6.2) the volume is the world axis-aligned
    box of the scaled size, so a rotation of the probe or a parent is silently dropped; with
    ``--rotation honor`` a sheared transform still falls back to that. With ``--scale honor``
    (the default, USD's convention) a scale on the probe or a parent scales its box, which
    Unity never does (its box size and offset are world units): such a scene bakes differently
    in Unity.
    Fix: remove the rotation (keep translate and scale), or bake and validate with
    ``--rotation honor``; remove the scale (put it into boxSize), or bake with ``--scale ignore``
    to reproduce Unity.
    """
    if not prim.IsA(UsdGeom.Xformable):
        return
    if facts.rule.honours_rotation:  # SPEC §9: the rule fixes the frame; some drop the scale
        yield from _scale_ignored(prim, facts)
        return
    matrix = facts.matrix(prim)
    if matrix is None:
        return  # RP008
    rows = matrix[:3, :3]
    scale = np.linalg.norm(rows, axis=1)
    if not np.all(scale > 0):
        return
    axes = rows / scale[:, None]
    sheared = np.abs(axes @ axes.T - np.eye(3)).max() > _AXIS_TOLERANCE
    # A shear lengthens rows too; its own message below says to remove it.
    if not sheared and facts.options.scale == "honor" and np.abs(scale - 1).max() > _AXIS_TOLERANCE:
        yield str(prim.GetPath()), _scale_message(prim, facts, scale)
    off_diagonal = np.abs(axes - np.diag(np.diag(axes))).max() > _AXIS_TOLERANCE
    path = str(prim.GetPath())
    if sheared:
        yield path, ("the probe's world transform is sheared (its axes are not perpendicular): "
                     "the bake ignores its rotation and uses the world axis-aligned box; remove the "
                     "shear from the probe and its parents")
    elif off_diagonal and facts.options.rotation == "ignore":
        cos = float(np.clip((np.trace(axes * np.sign(np.diag(axes))[:, None]) - 1) / 2, -1, 1))
        angle = math.degrees(math.acos(cos))
        yield path, (f"the probe's world transform is rotated (by {angle:.3g}°) but rotation mode is "
                     "ignore: the bake uses the world axis-aligned box, not the rotated one; remove "
                     "the rotation or validate and bake with --rotation honor")


def _scale_message(prim: Usd.Prim, facts: StageFacts, scale: np.ndarray) -> str:
    """What a scaled probe bakes to here (--scale honor) and in Unity (scale ignored)."""
    scaled_by = [str(p.GetPath()) for p in self_and_ancestors(prim)
                 if np.abs(np.linalg.norm(np.array(UsdGeom.Xformable(p).GetLocalTransformation(
                     facts.time))[:3, :3], axis=1) - 1).max() > _AXIS_TOLERANCE]
    size = np.array(prim.GetAttribute(BOX_SIZE).Get(facts.time) or (10, 10, 10),
                    dtype=np.float64)

    def vec(v: np.ndarray) -> str:
        return " × ".join(f"{x:.4g}" for x in v)

    return (f"the probe's world transform is scaled by ({', '.join(f'{s:.4g}' for s in scale)}), "
            f"from {', '.join(reversed(scaled_by)) or 'its parents'}: this bake (--scale honor) "
            f"scales its box to {vec(scale * size)} world units, but Unity ignores a probe's scale "
            f"and would use boxSize {vec(size)} as world units (and boxOffset unscaled); move the "
            "scale into boxSize, or bake with --scale ignore to reproduce Unity")


def _scale_ignored(prim: Usd.Prim, facts: StageFacts) -> Iterator[Issue]:
    """RP011 under a rule that fixes the frame: never for rotation; a scaled probe under a rule
    that ignores the scale (SPEC §3's scale warning, as ``hdrp``)."""
    if not facts.rule.ignores_scale:
        return
    matrix = facts.matrix(prim)
    if matrix is None:
        return  # RP008
    scale = np.linalg.norm(matrix[:3, :3], axis=1)
    if np.abs(scale - 1).max() > _AXIS_TOLERANCE:
        yield str(prim.GetPath()), (f"the probe's world transform is scaled by "
                                    f"{format_values(scale)} but {facts.rule.name} ignores scale "
                                    "(boxSize and radius are world sizes): the bake uses the "
                                    "unscaled sizes; put the scale into boxSize/radius")
