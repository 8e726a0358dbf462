"""Registering the usdprobe USD plugin (the codeless schemas) with Plug.

USD builds its schema registry once per process, the first time a typed prim is defined
or composed or ``Usd.SchemaRegistry()`` is called. A plugin registered after that point
is known to Plug (and Tf) but its schemas never reach the registry: ``ApplyAPI`` then
raises "Cannot find a valid schema for the provided schema identifier". Hence:

* ``import usdprobe`` calls :func:`register` at once;
* hosts that import USD content first (usdview, DCCs) point ``PXR_PLUGINPATH_NAME`` at
  :func:`plugin_path` before the process starts;
* code that needs USD itself to know the schemas (``ApplyAPI``, their fallbacks) calls
  :func:`ensure_registered`, which raises :class:`usdprobe.errors.RegistrationError` with
  the fix when they are unknown. The bake and the checks do not: they read the applied
  schema names from the prim type info and the fallbacks from their own table.

Side effect to know: :func:`register` checks the result with ``Usd.SchemaRegistry()``,
which builds the registry. Schema plugins of other packages must therefore be registered
before ``import usdprobe`` (or through ``PXR_PLUGINPATH_NAME``), as for any USD schema.

A second copy of the plugin (same Name ``usdprobe``, another folder, e.g. a checkout on
``PXR_PLUGINPATH_NAME`` while a wheel is installed) makes Plug silently ignore this one;
that is accepted as long as the schemas resolve, and named in the message when they do
not.

:func:`plugin_path` does not import pxr.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

from .errors import RegistrationError
from .tokens import BINDING_API, IMPORTANCE, PROBE_API, PROBES_REL

PLUGIN_NAME = "usdprobe"

_PACKAGE_DIR = Path(__file__).resolve().parent
# Wheel layout first (usdprobe/plugInfo beside usdprobe/schema), then the checkout or an
# editable install (plugInfo/ beside schema/ at the repository root).
_CANDIDATES = (_PACKAGE_DIR / "plugInfo", _PACKAGE_DIR.parent / "plugInfo")


class UsdProbeRegistrationWarning(UserWarning):
    """``import usdprobe`` could not make its schemas known to USD in this process."""


# Outcome of the last register(): None when the schemas resolve, else the message.
_problem: str | None = None
_registered_once = False
_warned = False


def plugin_path() -> str:
    """The folder holding usdprobe's ``plugInfo.json`` (for ``PXR_PLUGINPATH_NAME``).

    The installed package's ``usdprobe/plugInfo`` if present, else the checkout's
    ``plugInfo/``. Does not import pxr. Raises RegistrationError if neither exists.
    """
    for candidate in _CANDIDATES:
        if (candidate / "plugInfo.json").is_file():
            return str(candidate)
    looked = ", ".join(str(c / "plugInfo.json") for c in _CANDIDATES)
    raise RegistrationError(
        f"usdprobe's USD plugin is missing: no plugInfo.json at {looked}. The installation "
        "is incomplete; reinstall usdprobe, or in a checkout regenerate the file with "
        "`python -m usdprobe.schema_gen`."
    )


def usdview_plugin_path() -> str:
    """The folder holding the usdview plugin's ``plugInfo.json`` (the Reflection Probes menu),
    to add to ``PXR_PLUGINPATH_NAME`` beside :func:`plugin_path`. Does not import pxr."""
    folder = _PACKAGE_DIR / "usdview_plugin"
    if not (folder / "plugInfo.json").is_file():
        raise RegistrationError(f"usdprobe's usdview plugin is missing: no {folder / 'plugInfo.json'}; "
                                "reinstall usdprobe")
    return str(folder)


def _too_late_message(path: str) -> str:
    return (
        "usdprobe's USD schemas (ReflectionProbeAPI, ReflectionProbeBindingAPI) are not "
        "known to USD in this process: USD's schema registry was built before usdprobe "
        "registered its plugin, and USD never adds schemas to a registry once it is built. "
        "Fix: import usdprobe before any USD stage with typed prims is opened, or set "
        f"PXR_PLUGINPATH_NAME={path} before the process starts."
    )


def _shadow_message(path: str, other: str) -> str:
    return (
        "usdprobe's USD schemas (ReflectionProbeAPI, ReflectionProbeBindingAPI) are not "
        "known to USD in this process: another plugin named 'usdprobe' was registered "
        f"first (resources at {other}), so USD ignored this one ({path}), and that copy "
        "does not provide them. Fix: remove the stale copy from PXR_PLUGINPATH_NAME (or point "
        f"it at {path})."
    )


# One property per schema that its definition must hold: a definition without it comes
# from a copy of the plugin whose generatedSchema.usda is missing or stale.
_KEY_PROPERTIES = {
    PROBE_API: IMPORTANCE,
    BINDING_API: PROBES_REL,
}


def _schemas_resolve() -> bool:
    from pxr import Usd

    registry = Usd.SchemaRegistry()
    for name, prop in _KEY_PROPERTIES.items():
        definition = registry.FindAppliedAPIPrimDefinition(name)
        if definition is None or prop not in definition.GetPropertyNames():
            return False
    return True


def _other_copy(path: str) -> str | None:
    """Where a different 'usdprobe' plugin was registered from, if it was."""
    from pxr import Plug

    plugin = Plug.Registry().GetPluginWithName(PLUGIN_NAME)
    if plugin is None:
        return None
    ours = os.path.realpath(os.path.join(path, "..", "schema"))
    theirs = plugin.resourcePath
    if theirs and os.path.realpath(theirs) == ours:
        return None
    return theirs or plugin.path


def register() -> None:
    """Register usdprobe's plugin with Plug and check that its schemas resolve.

    Idempotent. On failure it records the reason (see :func:`ensure_registered`) and emits
    one :class:`UsdProbeRegistrationWarning` per process; it never raises.
    """
    global _problem, _registered_once, _warned
    try:
        path = plugin_path()
    except RegistrationError as exc:
        _problem = str(exc)
    else:
        from pxr import Plug

        Plug.Registry().RegisterPlugins(path)  # returns [] when already registered
        if _schemas_resolve():
            _problem = None  # possibly from another copy of the plugin: that is fine
        else:
            other = _other_copy(path)
            _problem = _shadow_message(path, other) if other else _too_late_message(path)
    _registered_once = True
    if _problem is not None and not _warned:
        _warned = True
        warnings.warn(_problem, UsdProbeRegistrationWarning, stacklevel=2)


def ensure_registered() -> None:
    """Raise :class:`usdprobe.errors.RegistrationError` unless the schemas are usable."""
    if not _registered_once:
        register()
    if _problem is None and _schemas_resolve():
        return
    if _problem is not None:
        raise RegistrationError(_problem)
    # The schemas resolved at registration but do not now: cannot happen with a USD
    # registry that only ever grows, but report it rather than fail later.
    raise RegistrationError(_too_late_message(_safe_plugin_path()))


def _safe_plugin_path() -> str:
    try:
        return plugin_path()
    except RegistrationError:
        return str(_CANDIDATES[0])


def dump_json(data: object) -> str:
    """The one serialisation used for plugInfo.json (deterministic)."""
    return json.dumps(data, indent=4, sort_keys=True, ensure_ascii=False) + "\n"
