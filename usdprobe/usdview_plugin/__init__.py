"""usdview's Reflection Probes menu: a PluginContainer whose commands call `usdprobe.live.session`.

usdview finds it through this folder's ``plugInfo.json`` (Type ``python``, Name
``usdprobe.usdview_plugin``) when ``PXR_PLUGINPATH_NAME`` holds the folder that
``usdprobe plugin-path --usdview`` prints, and usdprobe is importable by usdview's Python::

    export PXR_PLUGINPATH_NAME="$(usdprobe plugin-path):$(usdprobe plugin-path --usdview)"
    usdview scene.usda

This module imports usdview's own modules, so it only imports inside usdview; everything
the menu does is in `usdprobe.live.session` (no Qt) and imported when a command first runs.
"""

from __future__ import annotations

try:
    from pxr import Tf
    from pxr.Usdviewq.plugin import PluginContainer
except ImportError as exc:  # usd-core has no usdview: say what this module is for
    raise ImportError(
        "usdprobe.usdview_plugin is usdview's Reflection Probes menu and runs inside usdview: "
        f"pxr.Usdviewq is not importable here ({exc}). usd-core does not ship usdview; use an "
        "OpenUSD build (build_usd.py) or a DCC's usdview, and call usdprobe.live.session directly "
        "elsewhere.") from exc

MENU = "Reflection Probes"

# (command name, menu label, function in .commands, description); names are unique across
# all of usdview's plugins, or none of them load.
COMMANDS = (
    ("usdprobe.liveBake", "Live Bake (Session Layer)", "toggle_live",
     "Bake probe weights into the session layer and keep them current while the stage is edited"),
    ("usdprobe.refresh", "Refresh Now", "refresh", "Re-bake what the edits since the last refresh dirtied"),
    ("usdprobe.nextRule", "Next Rule", "next_rule",
     "Switch to the next engine rule (urp, urp-forward-plus, hdrp, godot, eevee, bevy)"),
    None,
    ("usdprobe.showVolumes", "Show Probe Volumes", "toggle_volumes",
     "Outline every probe's volume with a guide prim in the session layer"),
    ("usdprobe.colourWeights", "Colour by Weights", "toggle_colours",
     "Show each prim's probe weights as displayColor (one palette colour per probe, the sky grey)"),
    None,
    ("usdprobe.explain", "Explain Selection", "explain_selection",
     "Print why the selected prims bind the probes they bind (usdprobe inspect)"),
    ("usdprobe.validate", "Validate Stage", "validate_stage",
     "Run the usdprobe checks (RP001-RP021) and select the prims with findings"),
)


class ReflectionProbesPluginContainer(PluginContainer):
    """Registers the Reflection Probes commands and menu."""

    def registerPlugins(self, plugRegistry, usdviewApi):
        commands = self.deferredImport(".commands")
        self._commands = []
        for entry in COMMANDS:
            if entry is None:
                self._commands.append(None)
                continue
            name, label, function, description = entry
            # usdview's DeferredImport hands out attributes that import on first call.
            callback = getattr(commands, function)
            self._commands.append(plugRegistry.registerCommandPlugin(name, label, callback, description))

    def configureView(self, plugRegistry, plugUIBuilder):
        menu = plugUIBuilder.findOrCreateMenu(MENU)
        for command in self._commands:
            if command is None:
                menu.addSeparator()
            else:
                menu.addItem(command)


Tf.Type.Define(ReflectionProbesPluginContainer)
