"""The shape of the code: folders are the pipeline's stages and imports run downward only.

``runtime`` (process plumbing) stands alone; ``core`` is pure numpy (no pxr); ``source`` (the
only stage readers) and ``sink`` (the only writers) sit on it; ``bake`` ties them together;
``validation`` and ``preview`` use the bake; ``live`` and ``view`` use all of those; ``cli`` and the
usdview plugin are the thin edges on top. Every import counts, function-level ones too.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "usdprobe"

# Layer of each subpackage (top-level modules are their own): an import may go to a lower
# layer or within its own subpackage, never up or sideways.
LAYERS = {
    "errors": 0, "tokens": 0, "runtime": 0, "_exports": 0,
    "core": 1,
    "plugin": 2, "source": 2, "sink": 2,
    "bake": 3,
    "validation": 4, "preview": 4,
    "live": 5, "view": 5,
    "cli": 6, "usdview_plugin": 6, "schema_gen": 6,
    "__init__": 7, "__main__": 7,  # the package root re-exports the library API
}


def _modules() -> dict[str, Path]:
    """Dotted module name below usdprobe (``core.weights``) -> file."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, top_level_only: bool = False) -> set[str]:
    """usdprobe modules (dotted below usdprobe) and outside packages that a module imports."""
    tree = ast.parse(path.read_text())
    is_package = path.name == "__init__.py"
    here = name.split(".") if is_package else name.split(".")[:-1]
    if name == "__init__":
        here = []
    nodes = tree.body if top_level_only else _runtime_nodes(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.add(alias.name.removeprefix("usdprobe.") if alias.name.startswith("usdprobe.")
                          else alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import a, b: each name may be a module
                    for alias in node.names:
                        found.add(".".join(base + [alias.name]))
                else:
                    found.add(module)
            elif node.module.startswith("usdprobe"):
                found.add(node.module.removeprefix("usdprobe").removeprefix("."))
            else:
                found.add(node.module.split(".")[0])
    return found


def _runtime_nodes(tree: ast.AST):
    """Every node but those under ``if TYPE_CHECKING:`` (imports for type hints only)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", None) == "TYPE_CHECKING":
                todo.extend(child.orelse)
                continue
            todo.append(child)


def _layer(module: str) -> int:
    return LAYERS[module.split(".")[0]]


def _internal(imported: set[str], modules: dict[str, Path]) -> set[str]:
    return {m for m in imported if m in modules or m.split(".")[0] in LAYERS}


def test_every_subpackage_has_a_layer():
    for name in _modules():
        assert name.split(".")[0] in LAYERS, f"usdprobe/{name}: add it to a layer in this test"


def test_core_does_not_import_pxr_or_anything_above_it():
    modules = _modules()
    for name, path in modules.items():
        if not name.startswith("core"):
            continue
        imported = _imports(name, path)
        assert "pxr" not in imported, f"usdprobe/{name} imports pxr"
        above = {m for m in _internal(imported, modules) if _layer(m) > 1}
        assert not above, f"usdprobe/{name} imports {above}"


def test_imports_run_downward():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        for target in _internal(_imports(name, path), modules):
            if target.split(".")[0] != name.split(".")[0] and _layer(target) >= _layer(name):
                wrong.append(f"usdprobe/{name} (layer {_layer(name)}) imports usdprobe/{target} "
                             f"(layer {_layer(target)})")
    assert not wrong, "\n".join(sorted(wrong))


def test_no_import_cycles():
    """Function-level imports included: a lazy import that closes a cycle is still a cycle."""
    modules = _modules()
    graph = {name: {t for t in _internal(_imports(name, path), modules)
                    if t in modules and t != name}
             for name, path in modules.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(trail + [node, nxt]))
            if nxt not in state:
                visit(nxt, trail + [node])
        state[node] = 2

    for name in graph:
        if name not in state:
            visit(name, [])


# What authors USD: creating or changing specs, values, metadata, instancing, saving layers.
_AUTHORING = ("Sdf.AttributeSpec(", "Sdf.RelationshipSpec(", "Sdf.CreatePrimInLayer(", "Sdf.CopySpec(",
              ".Export(", ".Save(", "SetInstanceable(", "customLayerData =", "CreatePrimvar(",
              "Define(", "CreateAttribute(", "RemoveProperty(", "RemovePrim(", ".SetInfo(",
              "SetTimeSample(", "SetActive(", ".Set(", ".default = ")


def test_only_the_sinks_author_usd():
    """Only ``sink/`` (binding author, texture files, layers, instancing, preview prims,
    incremental carry-over) and the schema generator create or change specs or save
    layers; the usdview plugin's ``Tf.Type.Define`` registers a type, not a prim."""
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == "sink" or rel.stem == "schema_gen":
            continue
        text = path.read_text().replace("Tf.Type.Define(", "")
        for call in _AUTHORING:
            assert call not in text, f"{rel} calls {call}"


def test_process_plumbing_lives_in_runtime():
    """Signals, clean-up, worker pools and the allocator are `usdprobe.runtime`'s: nothing
    else looks modules up by name or reaches into multiprocessing's internals."""
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        text = path.read_text()
        if rel.parts[0] != "runtime":
            for word in ("sys.modules", "signal.signal(", "pthread_sigmask", "mallopt",
                         "_processes", "_run_finalizers", "_forkserver"):
                assert word not in text, f"{rel} uses {word} (process plumbing: usdprobe/runtime)"
        elif rel.name != "pools.py":
            for word in ("_processes", "_run_finalizers", "_forkserver_pid"):
                assert word not in text, f"{rel} uses {word} (CPython internals: runtime/pools.py)"


def test_the_package_docstring_names_modules_that_exist():
    import re

    import usdprobe

    doc = usdprobe.__doc__ or ""
    modules = _modules()
    bullets = re.findall(r"^\* ``(\w+)/``[^:\n]*:(.*?)(?=\n\* |\n\n|\Z)", doc, re.DOTALL | re.MULTILINE)
    assert len(bullets) >= 8, "the package docstring lists the folders as '* ``core/``: …' bullets"
    for folder, names in bullets:
        for name in re.findall(r"``(\w+)``", names):
            if f"{folder}.{name}" not in modules and f"{folder}.engines.{name}" not in modules:
                raise AssertionError(f"the package docstring names {folder}/{name}, which does not exist")


def test_no_module_tests_a_rule_by_name():
    """A rule's traits are fields of its `Rule` (STYLE habit 11): outside the rule registry
    and the rules' own modules no code spells a rule's name."""
    import re

    from usdprobe.core.rules import RULES

    names = "|".join(re.escape(name) for name in RULES)
    literal = re.compile(rf"""["']({names})["']""")
    own = {"core/rules.py", "core/urp.py"}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in own or rel.startswith("core/engines/"):
            continue
        found = literal.search(path.read_text())
        assert found is None, f"usdprobe/{rel} spells the rule name {found.group(0)}"
