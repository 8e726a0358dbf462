"""What the usdview plugin's Reflection Probes menu does, as plain functions on a stage.

Every edit goes to the stage's session layer (never to a layer on disk): the live bake's
bindings, the weight colours (``primvars:displayColor``) and the probe volume guides. No Qt
and no usdview imports here, so hosts and tests call these directly; the plugin
(`usdprobe.usdview_plugin`) only registers menu items that call them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace

from pxr import Sdf, Usd

from ..bake.options import BakeOptions
from ..core.rules import get_rule
from ..errors import UsageError
from ..preview.explain import explain_prim
from ..preview.layer import PreviewOptions, preview_stage
from ..sink.preview import DISPLAY_COLOR, remove_display_color, remove_guide
from ..source.probes import has_probe_api, probe_prims
from ..source.walk import bake_time, renderable_prims
from ..tokens import PROBES_REL
from ..validation.facts import CheckOptions
from ..validation.files import ValidationResult, text_report, validate_stage
from .engine import LiveBake, Refresh

EXPLAIN_LIMIT = 20  # bake items explained per selected prim (a selected root holds thousands)


@contextmanager
def session_edits(stage: Usd.Stage) -> Iterator[Sdf.Layer]:
    """Author into the stage's session layer for the duration, then restore the edit target."""
    target = stage.GetEditTarget()
    stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
    try:
        yield stage.GetSessionLayer()
    finally:
        stage.SetEditTarget(target)


def show_probe_volumes(stage: Usd.Stage, options: BakeOptions | None = None) -> list[str]:
    """Author a guide (``purpose = guide``, the probe's palette colour) outlining every probe's
    volume as the bake uses it; returns the guide prim paths."""
    with session_edits(stage):
        report = preview_stage(stage, PreviewOptions(bake=options or BakeOptions(), colours=False))
    return report.guides


def hide_probe_volumes(stage: Usd.Stage) -> list[str]:
    """Remove the guides `show_probe_volumes` authored; returns their paths."""
    removed = []
    with session_edits(stage):
        for prim in probe_prims(stage):
            if path := remove_guide(stage, str(prim.GetPath())):
                removed.append(path)
    return removed


def colour_by_weights(stage: Usd.Stage, options: BakeOptions | None = None,
                      paths: Iterable[str] | None = None) -> list[str]:
    """Colour every bound prim (or only ``paths``) by its weights: Σ wᵢ·colourᵢ + sky·grey,
    the `usdprobe preview` colours. A stage without bindings is baked into the session layer
    first. Returns the coloured prims."""
    chosen = frozenset(paths) if paths is not None else None
    with session_edits(stage):
        report = preview_stage(stage, PreviewOptions(bake=options or BakeOptions(), guides=False,
                                                     paths=chosen))
    return report.coloured


def clear_colours(stage: Usd.Stage) -> list[str]:
    """Remove the session layer's displayColor from every bake item; returns those prims."""
    layer = stage.GetSessionLayer()
    cleared = []
    with session_edits(stage):
        for item in renderable_prims(stage, Usd.TimeCode.EarliestTime())[0]:
            path = item.prim.GetPath()
            if layer.GetPropertyAtPath(path.AppendProperty(DISPLAY_COLOR)):
                remove_display_color(item.prim)
                cleared.append(str(path))
    return cleared


def explain_selection(stage: Usd.Stage, paths: Iterable[str], options: BakeOptions | None = None,
                      limit: int = EXPLAIN_LIMIT) -> str:
    """The `usdprobe inspect` text for each selected prim: a bake item explains itself, an
    ancestor explains the items under it (at most ``limit``), a prim inside a native
    instance explains its instance root, a probe lists the prims that bind it."""
    options = options or BakeOptions()
    items, skipped = renderable_prims(stage, bake_time(options.time))
    by_path = {str(i.prim.GetPath()): i for i in items}
    why_skipped = {s.path: s.reason for s in skipped}
    blocks = []
    for path in paths:
        path = str(path)
        prim = stage.GetPrimAtPath(path)
        if not prim:
            blocks.append(f"{path}: no such prim")
            continue
        if has_probe_api(prim):
            blocks.append(_probe_text(path, items))
            continue
        owner = next((str(p) for p in Sdf.Path(path).GetAncestorsRange() if str(p) in by_path), None)
        if owner is not None:
            targets = [owner]
        else:
            targets = [p for p in by_path if p.startswith(path.rstrip("/") + "/")]
        if not targets:
            reason = why_skipped.get(
                path, "not a mesh, instance root or PointInstancer, and none is under it")
            blocks.append(f"{path}: not baked: {reason}")
            continue
        for target in targets[:limit]:
            try:
                blocks.append(explain_prim(stage, target, options).to_text())
            except UsageError as exc:
                blocks.append(str(exc))
        if len(targets) > limit:
            blocks.append(f"… and {len(targets) - limit} more prims under {path}")
    return "\n\n".join(blocks)


def _probe_text(path: str, items) -> str:
    binders = []
    for item in items:
        rel = item.prim.GetRelationship(PROBES_REL)
        if rel and path in (str(t) for t in rel.GetTargets()):
            binders.append(str(item.prim.GetPath()))
    lines = [f"probe {path}: bound by {len(binders)} prim(s)"]
    lines += [f"  {p}" for p in binders[:EXPLAIN_LIMIT]]
    if len(binders) > EXPLAIN_LIMIT:
        lines.append(f"  … and {len(binders) - EXPLAIN_LIMIT} more")
    return "\n".join(lines)


def validate_text(stage: Usd.Stage, rotation: str = "ignore",
                  rule: str | None = None) -> tuple[ValidationResult, str]:
    """Run the RP checks and the stock validators on the composed stage (the session layer's
    bindings included); returns the result and its text report."""
    name = stage.GetRootLayer().identifier
    findings, notes = validate_stage(stage, name, CheckOptions(rotation=rotation, rule=rule))
    result = ValidationResult(files=[name], findings=findings, cubemaps=notes)
    return result, text_report(result)


@dataclass
class ProbeSession:
    """The Reflection Probes menu's state for one stage in a viewer.

    `start_live` bakes into the session layer and keeps the bindings current as the stage is
    edited: the host calls `refresh` when ``on_dirty`` fires (usdview: on the next event
    loop turn). While colours or guides are shown they are refreshed with the bindings:
    colours of the re-baked prims only (all of them when probes were added or removed, since
    the palette follows the probe count), guides when a probe changed.
    """

    stage: Usd.Stage
    options: BakeOptions = field(default_factory=BakeOptions)
    live: LiveBake | None = None
    colours_shown: bool = False
    volumes_shown: bool = False

    def start_live(self, on_dirty: Callable[[LiveBake], None] | None = None) -> Refresh:
        self.stop_live()
        self.live = LiveBake(self.stage, self.options, self.stage.GetSessionLayer(), on_dirty)
        if self.colours_shown:
            with self._own_writes():
                colour_by_weights(self.stage, self.options)
        return self.live.last

    def stop_live(self) -> None:
        if self.live is not None:
            self.live.close()
            self.live = None

    def refresh(self) -> Refresh | None:
        if self.live is None or not self.live.pending:
            return None
        before = set(self.live.prints.probes)
        result = self.live.refresh()
        probes = result.dirty.probes
        with self._own_writes():
            if self.colours_shown and (result.rebaked or probes):
                added_or_removed = before != set(self.live.prints.probes)
                colour_by_weights(self.stage, self.options,
                                  None if added_or_removed else result.rebaked)
            if self.volumes_shown and probes:
                hide_probe_volumes(self.stage)
                show_probe_volumes(self.stage, self.options)
        return result

    def show_volumes(self, show: bool = True) -> list[str]:
        self.volumes_shown = show
        with self._own_writes():
            return show_probe_volumes(self.stage, self.options) if show else hide_probe_volumes(self.stage)

    def show_colours(self, show: bool = True) -> list[str]:
        self.colours_shown = show
        with self._own_writes():
            return colour_by_weights(self.stage, self.options) if show else clear_colours(self.stage)

    def _own_writes(self):
        return self.live.own_writes() if self.live is not None else nullcontext()

    def use_rule(self, rule: str) -> Refresh | None:
        """Bake with ``rule`` from now on (the menu's rule picker): a live bake restarts with
        it, and shown colours and guides are redrawn; returns the restarted live bake's first
        refresh, if one was running."""
        get_rule(rule)
        self.options = replace(self.options, rule=rule)
        result = None
        if self.live is not None:
            result = self.start_live(self.live.on_dirty)
        if self.volumes_shown:
            self.show_volumes(True)
        if self.colours_shown:
            self.show_colours(True)
        return result

    def explain(self, paths: Iterable[str]) -> str:
        return explain_selection(self.stage, paths, self.options)

    def validate(self) -> tuple[ValidationResult, str]:
        return validate_text(self.stage, self.options.rotation, self.options.rule)

    def close(self) -> None:
        self.stop_live()

