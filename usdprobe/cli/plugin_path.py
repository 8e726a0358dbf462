"""``usdprobe plugin-path``: the folder to add to PXR_PLUGINPATH_NAME."""

from __future__ import annotations

import argparse

from .parsing import EXIT_OK


def add_parser(commands, selection) -> None:
    path = commands.add_parser(
        "plugin-path", help="print the folder to add to PXR_PLUGINPATH_NAME",
        description="Print the folder holding usdprobe's plugInfo.json, for hosts (usdview, "
                    "DCCs) that should know the schemas without importing usdprobe.",
        epilog='example: export PXR_PLUGINPATH_NAME="$(usdprobe plugin-path):'
               '$(usdprobe plugin-path --usdview)"')
    path.add_argument("--usdview", action="store_true",
                      help="print the folder of the usdview plugin (the Reflection Probes menu) instead")
    path.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..plugin import plugin_path, usdview_plugin_path

    print(usdview_plugin_path() if args.usdview else plugin_path())
    return EXIT_OK
