"""The shape of the code: the numeric middle never imports pxr (STYLE: USD at the edges)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "usdprobe"

# Pure numpy kernels: they must stay testable and reusable without USD.
KERNELS = ["volumes", "weights", "area", "topology", "surface", "selection", "rules",
           "rasterise", "padding", "broadphase"]


def _imports(module: str) -> set[str]:
    tree = ast.parse((PACKAGE / f"{module}.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import of a sibling module
                names.add("." + (node.module or "").split(".")[0])
            else:
                names.add(node.module.split(".")[0])
    return names


def test_kernels_do_not_import_pxr():
    for module in KERNELS:
        assert "pxr" not in _imports(module), f"usdprobe/{module}.py imports pxr"


def test_kernels_import_only_kernels():
    allowed = {"." + k for k in KERNELS} | {".errors"}
    for module in KERNELS:
        siblings = {n for n in _imports(module) if n.startswith(".")}
        assert siblings <= allowed, f"usdprobe/{module}.py imports {siblings - allowed}"


def test_only_the_edges_author_usd():
    """Only the sinks author.py and carry.py (incremental bakes: bindings copied from a previous
    output) and the file edge, layers.py, create specs or save layers."""
    for path in PACKAGE.glob("*.py"):
        if path.stem in {"author", "carry", "layers", "schema_gen"}:
            continue
        text = path.read_text()
        for call in ("Sdf.AttributeSpec(", "Sdf.CreatePrimInLayer(", ".Export(", ".Save("):
            assert call not in text, f"{path.name} calls {call}"
