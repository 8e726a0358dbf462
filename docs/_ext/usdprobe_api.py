"""The API reference's two directives, so that the reference follows each package's ``__all__``
instead of a hand-kept list.

``.. usdprobe-api:: PACKAGE`` documents a module's docstring and every name of its ``__all__``
under ``PACKAGE.NAME`` (usdprobe's packages load their names lazily, so autodoc's own member
scan would find none): classes with their members, functions, and data with the ``#:`` doc
comment of the module that defines them (a name without one is a warning, so an error in the
strict build). A module without ``__all__`` gets autodoc's own ``:members:``. Options:
``:extra:`` more objects by their full names; ``:exclude: PACKAGE`` leaves out the names of
that package's ``__all__`` (documented beside it already).

``.. usdprobe-names::`` is the table of the top-level ``usdprobe`` names, each linked to the
page that documents it; a name whose target no page documents is a warning.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from types import ModuleType

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)


def _names(text: str | None) -> list[str]:
    return [n.strip() for n in (text or "").replace("\n", ",").split(",") if n.strip()]


def _attribute_doc(module: ModuleType, name: str) -> list[str] | None:
    """The ``#:`` doc comment (or docstring after the assignment) of ``name`` in ``module``."""
    try:
        docs = ModuleAnalyzer.for_module(module.__name__).find_attr_docs()
    except Exception:
        return None
    return docs.get(("", name))


def _data_home(package: ModuleType, name: str, value: object) -> tuple[ModuleType, list[str]] | None:
    """The module that defines ``name`` (``package`` itself or one of its submodules, holding
    ``value``) with its doc comment."""
    candidates = [package]
    for info in pkgutil.iter_modules(getattr(package, "__path__", [])):
        candidates.append(importlib.import_module(f"{package.__name__}.{info.name}"))
    for module in candidates:
        if module.__dict__.get(name) is value:
            doc = _attribute_doc(module, name)
            if doc:
                return module, doc
    return None


def _data_lines(package: ModuleType, name: str, value: object, where: str) -> list[str]:
    home = _data_home(package, name, value)
    if home is None:
        logger.warning(f"{package.__name__}.{name}: no '#:' doc comment where it is defined, "
                       f"so the API reference cannot describe it", location=where)
        return []
    module, doc = home
    lines = [f".. py:data:: {name}", f"   :module: {package.__name__}"]
    annotation = module.__dict__.get("__annotations__", {}).get(name)
    if annotation is not None:
        lines.append(f"   :type: {annotation if isinstance(annotation, str) else annotation.__name__}")
    lines.append("")
    lines += [f"   {line}" for line in doc]
    lines.append(f"   (Defined in :py:mod:`{module.__name__}`.)" if module is not package else "")
    return lines + [""]


def _object_lines(full: str, value: object) -> list[str]:
    if inspect.isclass(value):
        return [f".. autoclass:: {full}", "   :members:", "   :undoc-members:", ""]
    if callable(value):
        return [f".. autofunction:: {full}", ""]
    raise ValueError(full)


class UsdprobeApi(SphinxDirective):
    required_arguments = 1
    option_spec = {"extra": directives.unchanged, "exclude": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        name = self.arguments[0]
        where = self.get_location()
        module = importlib.import_module(name)
        lines = [f".. automodule:: {name}"]
        exported = getattr(module, "__all__", None)
        if exported is None:
            lines += ["   :members:", ""]
            excluded = set()
            for package in _names(self.options.get("exclude")):
                excluded.update(importlib.import_module(package).__all__)
            if excluded:
                lines.insert(2, f"   :exclude-members: {', '.join(sorted(excluded))}")
        else:
            lines.append("")
            for member in exported:
                value = getattr(module, member)
                if inspect.isclass(value) or callable(value):
                    lines += _object_lines(f"{name}.{member}", value)
                else:
                    lines += _data_lines(module, member, value, where)
        for full in _names(self.options.get("extra")):
            owner, _, member = full.rpartition(".")
            lines += _object_lines(full, getattr(importlib.import_module(owner), member))
        return self._parse(lines)

    def _parse(self, lines: list[str]) -> list[nodes.Node]:
        holder = nodes.section()
        holder.document = self.state.document
        self.state.nested_parse(StringList(lines, source=self.get_source_info()[0]),
                                self.content_offset, holder)
        return holder.children


# The packages whose pages document the top-level names (usdprobe's own __all__ points into them).
HOMES = ("usdprobe.bake", "usdprobe.core", "usdprobe.validation", "usdprobe.preview",
         "usdprobe.view", "usdprobe.live", "usdprobe.source", "usdprobe.sink")


def top_level_target(name: str) -> str:
    """Where the top-level name ``usdprobe.NAME`` is documented."""
    import usdprobe

    value = getattr(usdprobe, name)
    for home in HOMES:
        package = importlib.import_module(home)
        if name in package.__all__ and getattr(package, name) is value:
            return f"{home}.{name}"
    if inspect.isclass(value) or callable(value):
        return f"{value.__module__}.{name}"
    return f"usdprobe.{name}"  # data of the package itself (__version__)


def _summary(value: object) -> str:
    doc = inspect.getdoc(value) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    return first.split(". ")[0].rstrip(".") + "." if first else ""


class UsdprobeNames(SphinxDirective):
    def run(self) -> list[nodes.Node]:
        import usdprobe

        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
                 "   * - name", "     - what it is (documented at the link)"]
        for name in usdprobe.__all__:
            value = getattr(usdprobe, name)
            target = top_level_target(name)
            what = (_summary(value) if inspect.isclass(value) or callable(value)
                    else "The version of this package.")
            lines += [f"   * - :py:obj:`usdprobe.{name} <{target}>`", f"     - {what}"]
        self.env.note_dependency(usdprobe.__file__)
        holder = nodes.section()
        holder.document = self.state.document
        self.state.nested_parse(StringList(lines + [""], source=self.get_source_info()[0]),
                                self.content_offset, holder)
        return holder.children


def _check_targets(app: Sphinx, env) -> None:
    """Every top-level name's target is documented on some page."""
    import usdprobe

    objects = env.get_domain("py").objects
    for name in usdprobe.__all__:
        target = top_level_target(name)
        if target not in objects:
            logger.warning(f"usdprobe.{name}: its target {target} is documented on no page of "
                           f"the API reference (docs/api/)")


def setup(app: Sphinx) -> dict:
    app.add_directive("usdprobe-api", UsdprobeApi)
    app.add_directive("usdprobe-names", UsdprobeNames)
    app.connect("env-check-consistency", _check_targets)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
