"""``python -m usdprobe.validation.validator_info [--check]``: rewrite (or check) the ``Validators`` section
of plugInfo.json from the check registry (docstrings, keywords, schemaTypes).

A module of its own because ``import usdprobe`` already imports :mod:`usdprobe.validation.usd_registry`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..plugin import plugin_path
from .usd_registry import fresh_pluginfo

COMMAND = "python -m usdprobe.validation.validator_info"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog=COMMAND,
        description="Rewrite the Validators section of plugInfo.json from usdprobe's checks.")
    parser.add_argument("--check", action="store_true", help="exit 1 if the section is stale")
    args = parser.parse_args(argv)
    path = Path(plugin_path()) / "plugInfo.json"
    current = path.read_text(encoding="utf-8")
    fresh = fresh_pluginfo(current)
    if args.check:
        if fresh != current:
            print(f"{path}: the Validators section is stale; run {COMMAND}")
            return 1
        print(f"{path}: the Validators section is up to date")
        return 0
    if fresh != current:
        path.write_text(fresh, encoding="utf-8", newline="\n")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
