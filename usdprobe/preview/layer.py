"""The preview: show a bake's weights as display colours and every probe box as a guide.

`preview_stage` reads the bindings on a stage (baking on the fly into the session layer when
there are none) and authors, in the stage's edit target: ``primvars:displayColor`` on every
bound prim, Σ wᵢ·colourᵢ + sky·grey per point (or, with ``radiance``, Σ wᵢ·Eᵢ(n)/π + sky ·
environment, see `usdprobe.preview.radiance`), and one guide prim per probe drawing its volume. It
also gathers the world triangles and colours for the picture (`usdprobe.preview.picture`).

How each kind of bound prim shows (what usdview / Storm display):

* a mesh gets ``vertex`` displayColor (``constant`` when the binding is constant); a weaker
  layer's ``displayColor:indices`` are blocked so that they cannot re-index our values;
* a native instance root gets a ``constant`` displayColor, which the prototype's meshes
  inherit (constant primvars inherit down namespace) unless they author their own;
* a PointInstancer gets a ``vertex`` displayColor with one colour per instance: UsdImaging
  reads vertex/varying primvars on an instancer as per-instance values, again unless the
  prototype meshes author their own.

The colour space is recorded on every authored displayColor (``colorSpace`` metadata): the
prim's UsdColorSpaceAPI space when it has one, else ``lin_rec709_scene``.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Ar, Sdf, Usd, UsdGeom, UsdLux

from ..bake.options import BakeOptions
from ..bake.run import bake_stage
from ..core.area import area_weighted_mean
from ..core.engines.mapping import CORNER_BITS, box_edges
from ..core.rules import Rule, get_rule
from ..core.selection import ProbeSet
from ..core.volumes import ProbeVolume
from ..errors import UnreadablePrimError
from ..sink.preview import GUIDE_NAME, author_display_color, author_guide  # noqa: F401  (GUIDE_NAME: re-exported)
from ..source.binding_reader import binding_targets, read_binding
from ..source.cubemap import CubemapError, cubemap_asset, read_cubemap
from ..source.items import Frame, ItemGeometry, read_frame, read_item
from ..source.kinds import ItemKind
from ..source.meshes import is_left_handed, read_point_normals
from ..source.walk import bake_time, proxy_prims, renderable_prims
from ..tokens import BINDING_API, INTENSITY
from .colourspaces import DEFAULT_RENDERING_SPACE, convert_rgb, is_known_space
from .palette import probe_palette, sky_grey
from .picture import PictureBox, PictureMesh, render_picture
from .radiance import constant_environment, environment_from_file


@dataclass(frozen=True, slots=True)
class PreviewOptions:
    """How to preview: the bake used when the stage has no binding, radiance or probe colours."""

    bake: BakeOptions = BakeOptions()
    radiance: bool = False
    png: str | None = None
    colours: bool = True  # author displayColor on the bound prims
    guides: bool = True  # author the probe volume guides
    paths: frozenset[str] | None = None  # colour only these bake items (the palette stays the stage's)


@dataclass
class PreviewReport:
    """What the preview authored."""

    coloured: list[str] = field(default_factory=list)
    guides: list[str] = field(default_factory=list)
    palette: dict[str, tuple[float, ...]] = field(default_factory=dict)  # probe -> RGB
    baked_on_the_fly: bool = False
    mode: str = "weights"
    colour_space: str = DEFAULT_RENDERING_SPACE
    notes: list[str] = field(default_factory=list)
    picture: tuple[int, int] | None = None

    def summary(self) -> str:
        baked = "baked on the fly" if self.baked_on_the_fly else "from the stage's bindings"
        return (f"preview ({self.mode}, {baked}): {len(self.coloured)} prims coloured, "
                f"{len(self.guides)} probe guides, colours in {self.colour_space}")

    def to_json(self) -> dict:
        return {"mode": self.mode, "bakedOnTheFly": self.baked_on_the_fly,
                "colourSpace": self.colour_space, "coloured": self.coloured, "guides": self.guides,
                "palette": {k: list(v) for k, v in self.palette.items()}, "notes": self.notes,
                "picture": list(self.picture) if self.picture else None}


def open_preview_stage(layer: Sdf.Layer) -> Usd.Stage:
    """A stage on ``layer`` with its own anonymous session layer (for a bake on the fly)."""
    return Usd.Stage.Open(layer, Sdf.Layer.CreateAnonymous("usdprobe-preview-session"),
                          Usd.Stage.LoadAll)


def has_bindings(stage: Usd.Stage) -> bool:
    return any(BINDING_API in p.GetPrimTypeInfo().GetAppliedAPISchemas()
               for p in proxy_prims(stage))


def bake_on_the_fly(stage: Usd.Stage, options: BakeOptions) -> bool:
    """Bake ``stage`` into its session layer (in memory, never saved) when it holds no
    binding; returns whether it did."""
    if has_bindings(stage):
        return False
    target = stage.GetEditTarget()
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    try:
        bake_stage(stage, options)
    finally:
        stage.SetEditTarget(target)
    return True


def rendering_space(prim: Usd.Prim) -> str:
    """The prim's colour space by UsdColorSpaceAPI (inherited), else lin_rec709_scene."""
    name = str(Usd.ColorSpaceAPI.ComputeColorSpaceName(prim, None) or "")
    return name if name and is_known_space(name) else DEFAULT_RENDERING_SPACE


def box_corners(volume: ProbeVolume) -> np.ndarray:
    """World corners (8, 3) of the volume the bake used, indexed by (x, y, z) bits."""
    frame = volume.lo + CORNER_BITS * (volume.hi - volume.lo)
    return volume.origin + frame @ volume.axes


def volume_segments(probes: ProbeSet, index: int, rule: Rule) -> np.ndarray:
    """World line segments (m, 2, 3) outlining the volume ``rule`` weighs for probe ``index``:
    the bake's box (its 12 edges), or an engine rule's own volume, spheres as rings (SPEC §9)."""
    segments = rule.probes(probes).guide(index)
    return box_edges(box_corners(probes.volumes[index])) if segments is None else segments


def inner_segments(probes: ProbeSet, index: int, rule: Rule) -> np.ndarray | None:
    """World line segments (m, 2, 3) outlining where probe ``index``'s own blend is full under
    ``rule`` (its volume less the blend band); None where it is full nowhere."""
    return rule.probes(probes).inner(index)


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (n, 3) from counter-clockwise triangles; 0-length → +Y."""
    corners = points[triangles]
    face = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # |face| = 2·area
    normals = np.zeros_like(points)
    for k in range(3):
        np.add.at(normals, triangles[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(length > 0, normals / np.where(length > 0, length, 1), [0.0, 1.0, 0.0])


def _binding(prim: Usd.Prim) -> tuple[list[str], np.ndarray | None, np.ndarray]:
    """(probe paths, weights (rows, k) or None, sky (rows,)) as authored on ``prim``, in any
    primvar layout (a binding that cannot be read shows as sky)."""
    stored = read_binding(prim)
    if stored is None:
        return list(binding_targets(prim)), None, np.ones(1)
    return list(stored.targets), stored.weights if stored.targets else None, stored.sky


class _Colourer:
    """Colours per point (weights mode) or per point and normal (radiance mode)."""

    def __init__(self, stage: Usd.Stage, probes, options: PreviewOptions, report: PreviewReport):
        self.stage, self.options, self.report = stage, options, report
        self.volumes = {v.path: v for v in probes.volumes}
        self.order = [v.path for v in probes.volumes]
        self._palettes: dict[str, np.ndarray] = {}
        self._environments: dict[tuple[str, str], object] = {}
        self._temporary: list[str] = []

    def add_probe(self, path: str) -> None:
        if path not in self.order:
            self.order.append(path)

    def palette(self, space: str) -> dict[str, np.ndarray]:
        if space not in self._palettes:
            self._palettes[space] = probe_palette(len(self.order), space)
        return dict(zip(self.order, self._palettes[space], strict=True))

    def colours(self, targets: list[str], weights: np.ndarray | None, sky: np.ndarray,
                normals: np.ndarray | None, space: str) -> np.ndarray:
        """(rows, 3) colours from binding rows; normals (rows, 3) for radiance mode."""
        rows = max(len(sky), 0 if weights is None else len(weights))
        sky = np.broadcast_to(sky.reshape(-1), (rows,)) if len(sky) in (1, rows) else np.ones(rows)
        if not self.options.radiance:
            palette = self.palette(space)
            out = sky[:, None] * sky_grey(space)
            if weights is not None:
                out = out + weights @ np.array([palette[t] for t in targets])
            return out
        out = sky[:, None] * self.sky_environment(space).reflected(normals)
        if weights is not None:
            for slot, target in enumerate(targets):
                environment = self.probe_environment(target, space)
                out = out + weights[:, slot:slot + 1] * environment.reflected(normals)
        return out

    def probe_environment(self, path: str, space: str):
        key = (path, space)
        if key not in self._environments:
            self._environments[key] = self._load_probe(path, space)
        return self._environments[key]

    def _load_probe(self, path: str, space: str):
        prim = self.stage.GetPrimAtPath(path)
        intensity_attr = prim.GetAttribute(INTENSITY) if prim else None
        intensity = float(intensity_attr.Get() if intensity_attr and intensity_attr.HasValue() else 1.0)
        asset = cubemap_asset(prim) if prim else None
        if asset is None or not asset.resolved:
            self.report.notes.append(f"probe {path}: no readable cubemap; the sky is shown for it")
            return self.sky_environment(space)
        try:
            info = read_cubemap(asset)
            env = environment_from_file(self._local_file(asset.resolved), info.colour_space, space)
        except CubemapError as exc:
            self.report.notes.append(f"probe {path}: cubemap {asset.authored}: {exc}; the sky is shown")
            return self.sky_environment(space)
        env = env.scaled(intensity)
        volume = self.volumes.get(path)
        if volume is not None and not volume.aligned:  # --rotation honor: cubemap in the probe frame
            return env.rotated(volume.axes)
        return env

    def sky_environment(self, space: str):
        key = ("<sky>", space)
        if key not in self._environments:
            self._environments[key] = self._load_dome(space)
        return self._environments[key]

    def _load_dome(self, space: str):
        for prim in Usd.PrimRange.Stage(self.stage):
            if not prim.IsA(UsdLux.DomeLight) and prim.GetTypeName() != "DomeLight_1":
                continue
            light = UsdLux.LightAPI(prim)
            scale = float(light.GetIntensityAttr().Get() or 1.0) * 2.0 ** float(
                light.GetExposureAttr().Get() or 0.0)
            tint = np.asarray(light.GetColorAttr().Get() or (1.0, 1.0, 1.0), dtype=np.float64)
            file_attr = prim.GetAttribute("inputs:texture:file")
            value = file_attr.Get() if file_attr else None
            rotation = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(
                bake_time(self.options.bake.time)))[:3, :3]
            rotation = rotation / np.linalg.norm(rotation, axis=1, keepdims=True)
            if value is not None and value.resolvedPath:
                colour_space = str(file_attr.GetColorSpace() or "") or ""
                try:
                    path = self._local_file(value.resolvedPath)
                    tag = colour_space or _file_colour_space(path)
                    env = environment_from_file(path, tag, space).scaled(scale * tint)
                    return env.rotated(rotation)
                except CubemapError as exc:
                    self.report.notes.append(f"DomeLight {prim.GetPath()}: {exc}; its colour is used")
            return constant_environment(scale * tint, space)
        return constant_environment(sky_grey(space), space)

    def _local_file(self, resolved: str) -> str:
        """A file OIIO can open: package-relative assets (usdz) are copied out through Ar."""
        if not Ar.IsPackageRelativePath(resolved):
            return resolved
        asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
        suffix = Path(Ar.SplitPackageRelativePathInner(resolved)[1]).suffix
        with tempfile.NamedTemporaryFile(prefix="usdprobe-env-", suffix=suffix, delete=False) as out:
            out.write(bytes(asset.GetBuffer()))
        self._temporary.append(out.name)
        return out.name

    def close(self) -> None:
        for name in self._temporary:
            Path(name).unlink(missing_ok=True)


def _file_colour_space(path: str) -> str:
    import OpenImageIO as oiio

    from ..source.cubemap import cubemap_colour_space

    image = oiio.ImageInput.open(path)
    if image is None:
        return "lin_rec709"
    spec = image.spec()
    image.close()
    is_float = spec.format.basetype in (oiio.HALF, oiio.FLOAT, oiio.DOUBLE)
    return cubemap_colour_space("", spec.get_string_attribute("oiio:ColorSpace"), is_float)[0]


def preview_stage(stage: Usd.Stage, options: PreviewOptions | None = None) -> PreviewReport:
    """Author the preview into the stage's edit target; bake into the session layer first when
    the stage holds no binding. Returns what was authored (and writes ``options.png``)."""
    options = options or PreviewOptions()
    rule = get_rule(options.bake.rule)
    report = PreviewReport(mode="radiance" if options.radiance else "weights")
    report.baked_on_the_fly = bake_on_the_fly(stage, options.bake)
    code = bake_time(options.bake.time)
    frame = read_frame(stage, code, options.bake.rotation, options.bake.scale)
    probes, xforms = frame.probes, frame.xforms
    items, _ = renderable_prims(stage, code)
    colourer = _Colourer(stage, probes, options, report)
    bindings = [(item, *_binding(item.prim)) for item in items]
    for _, targets, _, _ in bindings:
        for t in targets:
            colourer.add_probe(t)
    report.palette = {k: tuple(float(c) for c in v)
                      for k, v in colourer.palette(DEFAULT_RENDERING_SPACE).items()}
    spaces = set()
    meshes: list[PictureMesh] = []
    try:
        for item, targets, weights, sky in bindings:
            if not options.colours or (options.paths is not None
                                       and str(item.prim.GetPath()) not in options.paths):
                continue
            space = rendering_space(item.prim)
            spaces.add(space)
            try:
                picture = _colour_item(read_item(item, frame), targets, weights, sky, space,
                                       colourer, frame, picture=bool(options.png))
            except UnreadablePrimError as exc:
                report.notes.append(f"{item.prim.GetPath()}: not coloured: {exc}")
                continue
            report.coloured.append(str(item.prim.GetPath()))
            meshes.extend(picture)
    finally:
        colourer.close()
    for index, volume in enumerate(probes.volumes if options.guides else ()):
        space = rendering_space(stage.GetPrimAtPath(volume.path))
        colour = colourer.palette(space)[volume.path]
        # The guide draws the bake's world volume (for --rotation ignore the world-aligned
        # box, whatever the probe's rotation; an engine rule's own volume, SPEC §9).
        guide = author_guide(stage, volume.path, volume_segments(probes, index, rule), colour,
                             space, xforms)
        if guide:
            report.guides.append(guide)
        else:
            report.notes.append(f"probe {volume.path}: inside a native instance; no guide authored")
    report.colour_space = ", ".join(sorted(spaces)) or DEFAULT_RENDERING_SPACE
    if options.png:
        palette = colourer.palette(DEFAULT_RENDERING_SPACE)
        # The picture outlines what the guides draw: each rule's own volume.
        boxes = [PictureBox(volume_segments(probes, i, rule), palette[v.path], v.path)
                 for i, v in enumerate(probes.volumes)]
        up = UsdGeom.GetStageUpAxis(stage)
        report.picture = render_picture(meshes, boxes, options.png, up_axis=str(up),
                                        legend_extra=(("sky", sky_grey()),),
                                        title=report.mode)
    return report


def _colour_item(geometry: ItemGeometry, targets, weights, sky, space, colourer, frame: Frame,
                 picture: bool = True):
    """Author one item's displayColor; returns its picture meshes (colours in lin_rec709), or
    none without ``picture``: the triangles' corners and colours (144 bytes a triangle) are
    gathered only for a picture."""
    radiance = colourer.options.radiance
    item = geometry.item
    prim = item.prim
    if item.kind.per_point:
        surface = geometry.surfaces[0]
        assert surface is not None
        triangles = surface.triangles
        if is_left_handed(prim):
            triangles = triangles[:, [0, 2, 1]]
        rows = max(len(sky), 0 if weights is None else len(weights))
        normals = None
        if radiance:  # a skinned mesh's authored normals are at rest: use the posed faces
            normals = (_mesh_normals(prim, surface.points, triangles, frame.code, frame.xforms)
                       if item.kind is ItemKind.MESH else vertex_normals(surface.points, triangles))
        if radiance and rows == 1:  # constant binding: the colour still follows the normal
            rows = len(surface.points)
        if normals is not None and rows != len(surface.points):
            raise UnreadablePrimError(f"binding has {rows} rows for {len(surface.points)} points")
        colours = colourer.colours(targets, weights, sky, normals, space)
        if len(colours) == 1:
            author_display_color(prim, colours, UsdGeom.Tokens.constant, space)
            per_point = np.repeat(colours, len(surface.points), axis=0)
        else:
            if len(colours) != len(surface.points):
                raise UnreadablePrimError(
                    f"binding has {len(colours)} rows for {len(surface.points)} points")
            author_display_color(prim, colours, UsdGeom.Tokens.vertex, space)
            per_point = colours
        if not picture:
            return []
        shown = convert_rgb(per_point, space, DEFAULT_RENDERING_SPACE)
        return [PictureMesh(surface.points, triangles, shown)]
    n = len(geometry.surfaces)  # an instance root: 1 (constant); a PointInstancer: per instance
    if weights is not None and len(weights) == 1:
        weights = np.repeat(weights, n, axis=0)
    sky = np.broadcast_to(sky, (n,)) if len(sky) == 1 else sky
    if len(sky) != n or (weights is not None and len(weights) != n):
        raise UnreadablePrimError(f"binding has {len(sky)} rows for {n} instances")
    colours, pictures = [], []
    for i, surface in enumerate(geometry.surfaces):
        row_w = None if weights is None else weights[i:i + 1]
        colour = _mean_colour(colourer, targets, row_w, sky[i:i + 1], surface, space, radiance)
        colours.append(colour)
        if picture and surface is not None and len(surface.triangles):
            shown = convert_rgb(colour, space, DEFAULT_RENDERING_SPACE)
            pictures.append(PictureMesh(surface.points, surface.triangles,
                                        np.broadcast_to(shown, (len(surface.points), 3))))
    # A PointInstancer's vertex primvar is per instance (UsdImaging); an instance root's
    # constant one inherits into its prototype.
    interpolation = UsdGeom.Tokens.vertex if item.kind.per_instance else UsdGeom.Tokens.constant
    author_display_color(prim, np.array(colours).reshape(-1, 3), interpolation, space)
    return pictures


def _mean_colour(colourer, targets, weights, sky, surface, space, radiance) -> np.ndarray:
    """One colour for a whole instance: its constant weights' colour, or in radiance mode the
    area-weighted mean over its points of what each point reflects (``surface`` None: an
    instance that is not drawn)."""
    if not radiance or surface is None or len(surface.points) == 0:
        return colourer.colours(targets, weights, sky, None if not radiance else np.zeros((1, 3)),
                                space)[0]
    n = len(surface.points)
    normals = vertex_normals(surface.points, surface.triangles)
    w = None if weights is None else np.repeat(weights, n, axis=0)
    per_point = colourer.colours(targets, w, np.repeat(sky, n), normals, space)
    return area_weighted_mean(per_point, surface.points, surface.triangles)


def _mesh_normals(prim, points, triangles, code, xforms) -> np.ndarray:
    """World unit normals per point: authored vertex/varying normals, else from the faces."""
    authored = read_point_normals(prim, code, len(points))
    if authored is not None:
        m = np.array(xforms.GetLocalToWorldTransform(prim))[:3, :3]
        normals = authored @ np.linalg.inv(m).T
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        return np.where(length > 0, normals / np.where(length > 0, length, 1), [0.0, 1.0, 0.0])
    return vertex_normals(points, triangles)
