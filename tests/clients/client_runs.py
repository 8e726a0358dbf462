"""What the client tests share: skips when a client is not installed, bakes through the CLI,
Blender in its own process, pxr's per-point values."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED
from pxr import Usd, UsdGeom

from usdprobe.cli.app import main

HERE = Path(__file__).resolve().parent
INSTALL = "pip install '.[clients]'"


def need(module: str, client: str) -> None:
    """Skip the test when ``module`` (the client) is not installed."""
    try:
        found = importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a parent package (``omni``) is missing
        found = False
    if not found:
        pytest.skip(f"{client} is not installed (module '{module}'): {INSTALL}")


def asset(relative: str) -> Path:
    """A file of the shared assets (beside the checkout, or under $USDPROBE_SHARED)."""
    for root in (SHARED, Path(os.environ.get("USDPROBE_SHARED", SHARED))):
        if (root / "assets" / relative).exists():
            return root / "assets" / relative
    pytest.skip(f"shared asset {relative} not found (../shared/assets or $USDPROBE_SHARED)")


def run(*args: str) -> dict:
    """``usdprobe ARGS --json`` in this process; the report."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main([*args, "--json"])
    assert code == 0, out.getvalue()
    return json.loads(out.getvalue())


def blender(target: Path, mode: str, *args: str) -> dict[str, np.ndarray]:
    """What Blender reads (tests/clients/blender_dump.py in a child process)."""
    result = subprocess.run([sys.executable, str(HERE / "blender_dump.py"), str(target), mode,
                             *map(str, args)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    with np.load(target) as data:
        return {key: data[key] for key in data.files}


EARLIEST = Usd.TimeCode.EarliestTime()


def per_point(prim: Usd.Prim, name: str, time=EARLIEST) -> np.ndarray:
    """A primvar's values per point as pxr flattens them, constant ones repeated."""
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    values = np.array(primvar.ComputeFlattened(time), dtype=np.float64)
    n = len(UsdGeom.Mesh(prim).GetPointsAttr().Get(time))
    if primvar.GetInterpolation() == UsdGeom.Tokens.constant and len(values):
        values = np.broadcast_to(values, (n, *values.shape[1:]))
    return values


def recipe_function(page: Path, name: str):
    """The Python recipe ``name`` (the ```python block that defines it), run as
    written in this process; the function."""
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), re.S)
    (code,) = [b for b in blocks if f"def {name}(" in b]
    namespace: dict = {}
    exec(compile(code, str(page), "exec"), namespace)
    return namespace[name]
