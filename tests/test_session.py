"""The usdview plugin: the session-layer functions its menu calls, its plugInfo and Plug
registration, and the plugin module itself (run against a stand-in for usdview's plugin API,
since usdview is not installable from pip)."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import ROOT, SAMPLES
from pxr import Gf, Usd, UsdGeom

from usdprobe.cli.app import main
from usdprobe.live.session import ProbeSession, explain_selection, validate_text
from usdprobe.plugin import usdview_plugin_path
from usdprobe.preview.layer import GUIDE_NAME

PLUGIN_DIR = ROOT / "usdprobe" / "usdview_plugin"
CONTAINER = "usdprobe.usdview_plugin.ReflectionProbesPluginContainer"


@pytest.fixture
def room():
    stage = Usd.Stage.Open(str(SAMPLES / "room.usda"), Usd.Stage.LoadAll)
    before = stage.GetRootLayer().ExportToString()
    yield stage
    assert stage.GetRootLayer().ExportToString() == before, "the session functions edited the root layer"


def _session_has(stage, path: str, prop: str | None = None) -> bool:
    layer = stage.GetSessionLayer()
    spec = layer.GetPrimAtPath(path)
    return spec is not None and (prop is None or prop in spec.properties)


def test_live_bake_colours_and_volumes_stay_in_the_session_layer(room):
    session = ProbeSession(room)
    first = session.start_live()
    assert "/World/Room/Floor" in first.rebaked
    assert _session_has(room, "/World/Room/Floor", "reflectionProbe:probes")

    guides = session.show_volumes(True)
    assert f"/World/Probes/Table/{GUIDE_NAME}" in guides
    guide = room.GetPrimAtPath(guides[0])
    assert UsdGeom.Imageable(guide).ComputePurpose() == UsdGeom.Tokens.guide
    assert _session_has(room, guides[0])

    coloured = session.show_colours(True)
    assert "/World/Room/Floor" in coloured
    assert _session_has(room, "/World/Room/Floor", "primvars:displayColor")

    # A live edit: the probe over the table moves; the refresh re-bakes and recolours what it touched.
    table = "/World/Props/Table/Geom"
    colour_before = list(UsdGeom.Mesh(room.GetPrimAtPath(table)).GetDisplayColorAttr().Get())
    probe = room.GetPrimAtPath("/World/Probes/Table")
    room.SetEditTarget(Usd.EditTarget(room.GetSessionLayer()))  # as a usdview user would: not on disk
    UsdGeom.Xformable(probe).GetOrderedXformOps()[0].Set(Gf.Vec3d(-3.5, 0.9, -2.5))
    result = session.refresh()
    assert table in result.rebaked and len(result.rebaked) < len(first.rebaked)
    colour_after = list(UsdGeom.Mesh(room.GetPrimAtPath(table)).GetDisplayColorAttr().Get())
    assert colour_after != colour_before
    assert session.refresh() is None  # nothing pending: the engine ignored its own writes

    assert session.show_volumes(False) == guides
    assert not room.GetPrimAtPath(guides[0])
    assert table in session.show_colours(False)
    assert not _session_has(room, table, "primvars:displayColor")
    session.close()
    room.GetSessionLayer().Clear()
    room.SetEditTarget(Usd.EditTarget(room.GetRootLayer()))


def test_explain_selection_texts(room):
    text = explain_selection(room, ["/World/Props/Table/Geom"])
    assert "/World/Probes/Table" in text and "why this place" in text
    under = explain_selection(room, ["/World/Props"])
    assert "/World/Props/Table/Geom (mesh" in under
    assert explain_selection(room, ["/World/Nope"]) == "/World/Nope: no such prim"
    session = ProbeSession(room)
    session.start_live()
    probe = session.explain(["/World/Probes/Table"])
    assert probe.startswith("probe /World/Probes/Table: bound by ") and "/World/Props/Table/Geom" in probe
    session.close()
    room.GetSessionLayer().Clear()


def test_validate_text(room):
    result, text = validate_text(room)
    assert any(f.code == "RP010" for f in result.findings)  # the room's intended pair
    assert text.splitlines()[-1].endswith("in 1 file(s)")


def test_plugin_path_command_and_plug_info():
    assert Path(usdview_plugin_path()) == PLUGIN_DIR
    info = json.loads((PLUGIN_DIR / "plugInfo.json").read_text())
    (plugin,) = info["Plugins"]
    assert plugin["Type"] == "python" and plugin["Name"] == "usdprobe.usdview_plugin"
    assert plugin["Info"]["Types"][CONTAINER]["bases"] == ["pxr.Usdviewq.plugin.PluginContainer"]


def test_plugin_path_cli(capsys):
    assert main(["plugin-path", "--usdview"]) == 0
    assert capsys.readouterr().out.strip() == str(PLUGIN_DIR)


def _run(code: str, env_extra: dict[str, str]) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env.update(env_extra)
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_container_type_registers_through_plug():
    out = _run(f"""
        from pxr import Plug, Tf
        plugin = Plug.Registry().GetPluginWithName("usdprobe.usdview_plugin")
        assert plugin is not None and plugin.isPythonModule
        t = Tf.Type.FindByName("{CONTAINER}")
        assert not t.isUnknown
        print([b.typeName for b in t.baseTypes])
        print(Plug.Registry().GetPluginForType(t).name)
    """, {"PXR_PLUGINPATH_NAME": str(PLUGIN_DIR)})
    assert out.split("\n")[:2] == ["['pxr.Usdviewq.plugin.PluginContainer']", "usdprobe.usdview_plugin"]


def test_plugin_module_needs_usdview():
    try:
        importlib.import_module("pxr.Usdviewq")
    except ImportError:
        pass
    else:
        pytest.skip("usdview is installed here")
    with pytest.raises(ImportError, match="runs inside usdview"):
        importlib.import_module("usdprobe.usdview_plugin")


# A stand-in for the parts of pxr.Usdviewq a plugin touches (plugin.PluginContainer with
# deferredImport, qt.QtCore.QTimer), and usdview's loading sequence: Plug finds the container
# type, Load() imports the module, then registerPlugins and configureView.
STAND_IN = """
import importlib, sys, types
from pxr import Plug, Tf, Usd

usdviewq = types.ModuleType("pxr.Usdviewq"); usdviewq.__path__ = []
plugin_mod = types.ModuleType("pxr.Usdviewq.plugin")
qt = types.ModuleType("pxr.Usdviewq.qt")

class PluginContainer:
    def deferredImport(self, name):
        return importlib.import_module(name, type(self).__module__)

PluginContainer.__module__ = "pxr.Usdviewq.plugin"
plugin_mod.PluginContainer = PluginContainer
timers = []
class QTimer:
    @staticmethod
    def singleShot(ms, fn):
        timers.append(fn)
qt.QtCore = types.SimpleNamespace(QTimer=QTimer)
sys.modules.update({"pxr.Usdviewq": usdviewq, "pxr.Usdviewq.plugin": plugin_mod, "pxr.Usdviewq.qt": qt})
Tf.Type.Define(PluginContainer)

class Registry:
    def __init__(self): self.commands = {}
    def registerCommandPlugin(self, name, label, callback, description):
        assert name not in self.commands
        self.commands[name] = (label, callback)
        return name

class Menu:
    def __init__(self): self.items = []
    def addItem(self, cmd, shortcut=None): self.items.append(cmd)
    def addSeparator(self): self.items.append("-")

class Builder:
    def __init__(self): self.menus = {}
    def findOrCreateMenu(self, name): return self.menus.setdefault(name, Menu())

class Api:
    def __init__(self, stage):
        self.stage, self.frame, self.status, self.selection = stage, Usd.TimeCode.Default(), [], []
        self.selectedPaths = ["/World/Props/Table/Geom"]
        self.prim = None
    def PrintStatus(self, text): self.status.append(text)
    def UpdateViewport(self): pass
    def ClearPrimSelection(self): self.selection = []
    def AddPrimToSelection(self, prim): self.selection.append(str(prim.GetPath()))

# usdview's loadPlugins: every TfType derived from PluginContainer, loaded, instantiated.
(t,) = Plug.Registry.GetAllDerivedTypes(Tf.Type.Find(PluginContainer))
assert t.typeName == "usdprobe.usdview_plugin.ReflectionProbesPluginContainer"
Plug.Registry().GetPluginForType(t).Load()
container = t.pythonClass()
registry, builder = Registry(), Builder()
stage = Usd.Stage.Open(sys.argv[1], Usd.Stage.LoadAll)
api = Api(stage)
container.registerPlugins(registry, api)
container.configureView(registry, builder)
print("MENU", builder.menus["Reflection Probes"].items)
for name in ["usdprobe.liveBake", "usdprobe.showVolumes", "usdprobe.colourWeights",
             "usdprobe.explain", "usdprobe.validate"]:
    registry.commands[name][1](api)
from pxr import Gf, UsdGeom
stage.SetEditTarget(Usd.EditTarget(stage.GetSessionLayer()))
UsdGeom.Xformable(stage.GetPrimAtPath("/World/Probes/Table")).GetOrderedXformOps()[0].Set(Gf.Vec3d(-3, 1, -2))
assert timers, "the edit scheduled no refresh"
timers.pop()()
print("STATUS", api.status)
print("SELECTION", sorted(set(api.selection)))
assert "ReflectionProbeBindingAPI" not in stage.GetRootLayer().ExportToString()
"""


def test_plugin_commands_with_a_stand_in_for_usdview(tmp_path):
    script = tmp_path / "usdview_stand_in.py"
    script.write_text(STAND_IN)
    proc = subprocess.run([sys.executable, str(script), str(SAMPLES / "room.usda")], capture_output=True,
                          text=True, cwd=ROOT, timeout=120, check=False,
                          env={**os.environ, "PXR_PLUGINPATH_NAME": str(PLUGIN_DIR)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = {line.split(" ", 1)[0]: line.split(" ", 1)[1] for line in proc.stdout.splitlines()
             if line.startswith(("MENU ", "STATUS ", "SELECTION "))}
    menu, status, selection = lines["MENU"], lines["STATUS"], lines["SELECTION"]
    assert menu == str(["usdprobe.liveBake", "usdprobe.refresh", "usdprobe.nextRule", "-",
                        "usdprobe.showVolumes",
                        "usdprobe.colourWeights", "-", "usdprobe.explain", "usdprobe.validate"])
    assert "live bake of 10 prim(s)" in status and "re-baked" in status
    assert "/World/Probes/Left" in selection  # RP010 is reported on the room's Left/Right pair


def test_the_rule_picker_rebakes_live_with_the_next_rule(room):
    session = ProbeSession(room)
    session.start_live()
    session.show_volumes(True)
    first = session.use_rule("hdrp")
    assert session.options.rule == "hdrp" and session.live.options.rule == "hdrp"
    assert "/World/Room/Floor" in first.rebaked
    floor = room.GetPrimAtPath("/World/Room/Floor")
    assert floor.GetAttribute("reflectionProbe:rule").Get() == "hdrp"
    result, _ = session.validate()  # for the session's rule: hdrp ignores the Sofa rig's scale
    assert {f.path for f in result.findings if f.code == "RP011"} == {"/World/Probes/SofaRig/Sofa"}
    session.close()
