"""The Reflection Probes commands: usdviewApi in, `usdprobe.live.session` calls, status out.

One `ProbeSession` per stage usdview shows; a live bake refreshes on the next turn of Qt's
event loop after an edit (never inside USD's change notice).
"""

from __future__ import annotations

from pxr import Sdf

import usdprobe  # noqa: F401  registers the schemas first
from usdprobe.bake.options import BakeOptions
from usdprobe.live.session import ProbeSession

_sessions: dict[int, ProbeSession] = {}


def _session(usdviewApi) -> ProbeSession:
    stage = usdviewApi.stage
    session = _sessions.get(id(stage))
    if session is None or session.stage is not stage:
        for old in _sessions.values():
            old.close()
        _sessions.clear()
        frame = usdviewApi.frame
        time = None if frame is None or frame.IsDefault() else frame.GetValue()
        session = _sessions[id(stage)] = ProbeSession(stage, BakeOptions(time=time))
    return session


def _status(usdviewApi, text: str) -> None:
    print(text)
    usdviewApi.PrintStatus(text.splitlines()[0] if text else "")


def toggle_live(usdviewApi) -> None:
    session = _session(usdviewApi)
    if session.live is not None:
        session.stop_live()
        _status(usdviewApi, "usdprobe: live bake stopped (the bindings stay in the session layer)")
        return

    def schedule(_live) -> None:
        from pxr.Usdviewq.qt import QtCore

        QtCore.QTimer.singleShot(0, lambda: refresh(usdviewApi))

    result = session.start_live(schedule)
    _status(usdviewApi, f"usdprobe: live bake of {len(result.rebaked)} prim(s) in {result.seconds:.2f} s; "
                        "edits re-bake what they touch")
    usdviewApi.UpdateViewport()


def refresh(usdviewApi) -> None:
    session = _session(usdviewApi)
    result = session.refresh()
    if result is not None and (result.rebaked or result.cleared):
        _status(usdviewApi, f"usdprobe: re-baked {len(result.rebaked)} prim(s) in {result.seconds:.3f} s")
        usdviewApi.UpdateViewport()


def toggle_volumes(usdviewApi) -> None:
    session = _session(usdviewApi)
    shown = not session.volumes_shown
    paths = session.show_volumes(shown)
    _status(usdviewApi, f"usdprobe: {'showing' if shown else 'hid'} {len(paths)} probe volume(s) "
                        "(purpose guide: turn on Display Guides)")
    usdviewApi.UpdateViewport()


def toggle_colours(usdviewApi) -> None:
    session = _session(usdviewApi)
    shown = not session.colours_shown
    paths = session.show_colours(shown)
    _status(usdviewApi, f"usdprobe: {'coloured' if shown else 'cleared the colours of'} {len(paths)} prim(s)")
    usdviewApi.UpdateViewport()


def explain_selection(usdviewApi) -> None:
    paths = [str(p) for p in usdviewApi.selectedPaths] or ([str(usdviewApi.prim.GetPath())]
                                                           if usdviewApi.prim else [])
    if not paths:
        _status(usdviewApi, "usdprobe: select a prim to explain")
        return
    _status(usdviewApi, _session(usdviewApi).explain(paths))


def validate_stage(usdviewApi) -> None:
    result, text = _session(usdviewApi).validate()
    _status(usdviewApi, text.splitlines()[-1] + "\n" + text)
    prims = sorted({str(Sdf.Path(f.path).GetPrimPath()) for f in result.findings
                    if Sdf.Path.IsValidPathString(f.path) and f.path != "/"})
    if prims:
        usdviewApi.ClearPrimSelection()
        for path in prims:
            prim = usdviewApi.stage.GetPrimAtPath(path)
            if prim:
                usdviewApi.AddPrimToSelection(prim)


def next_rule(usdviewApi) -> None:
    """The rule picker: switch to the next registered rule (urp → urp-forward-plus → hdrp →
    godot → eevee → bevy → urp); a live bake, colours and guides follow it."""
    from usdprobe.core.rules import RULES

    session = _session(usdviewApi)
    names = list(RULES)
    rule = names[(names.index(session.options.rule) + 1) % len(names)]
    session.use_rule(rule)
    _status(usdviewApi, f"usdprobe: rule {rule} ({RULES[rule].description})")
    usdviewApi.UpdateViewport()
