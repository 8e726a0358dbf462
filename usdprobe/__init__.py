"""usdprobe: reflection-probe schemas for USD, and a bake that binds probes to meshes.

Architecture (USD at the edges, numpy in the middle)::

    Usd.Stage ──> read ──> probes ──> selection ──> weights ──> author ──> new layer
      scene.py     │      volumes.py  selection.py  weights.py   author.py  layers.py
      instances.py │      surface.py  broadphase.py rules.py
                   │                  area.py
                   └── world-space points, boxes and matrices as numpy arrays

* ``scene`` / ``instances``: walk the stage (references, payloads, variants, native
  instances, PointInstancers, UsdSkel) and read probes and surfaces in world space (USD in).
* ``volumes``: probe transforms and box values to world-space boxes (SPEC §3);
  ``surface`` / ``topology``: a mesh as world points and fan triangles.
* ``broadphase`` / ``selection`` / ``area``: the probes near a prim, their ranking, the
  surface area inside a box.
* ``weights`` / ``rules``: per-point weights of an engine rule (``urp``, ...; SPEC §4).
* ``author``: writes ReflectionProbeBindingAPI opinions into the edit target (USD out).
* ``bake`` ties these together (``parallel`` spreads it over processes or dask);
  ``cli`` is the ``usdprobe`` command.
* Texture mode: ``rasterise`` and ``padding`` (numpy), ``texture`` (UVs to texel weights),
  ``texture_file`` (OpenEXR out).
* Validation: ``checks`` (RP001–RP014, one registry), ``cubemap`` (Ar + OpenImageIO) and
  ``validate`` produce ``findings``; ``validators`` registers the checks with UsdValidation.
* Inspection: ``inspect`` (why a prim got its probes), ``preview`` with ``palette``,
  ``picture`` and ``radiance`` (``cubefaces``, ``colourspaces``).
* Live updates: ``fingerprints`` and ``carry`` (``--incremental``), ``incremental`` (the
  notice-driven engine), ``session`` (what the usdview plugin in ``usdview_plugin`` calls).

The codeless schemas live in ``schema/`` with their USD plugin in ``plugInfo/``;
importing this package registers the plugin (see :mod:`usdprobe.plugin`), which has to
happen before USD builds its schema registry. Hosts that load USD content first set
``PXR_PLUGINPATH_NAME`` to :func:`plugin_path` before they start.
"""

from . import _early

_early.hold()  # a Ctrl-C while USD loads is held, not swallowed by its module loader

from . import plugin  # noqa: E402
from .plugin import plugin_path  # noqa: E402

__version__ = "0.1.0"

plugin.register()


def _register_validators() -> None:
    """Bind the checks to their UsdValidation names (plugInfo ``Validators``): Plug imports
    this package when a ValidationContext asks for ``usdprobe:*`` validators."""
    import warnings

    try:
        from .validation import usd_registry as validators

        validators.register()
    except Exception as exc:  # never break `import usdprobe` over validation
        warnings.warn(f"usdprobe's UsdValidation validators are not registered: {exc}",
                      plugin.UsdProbeRegistrationWarning, stacklevel=2)


_register_validators()
_early.release()

_LAZY = {"BakeOptions": "bake.run", "bake_stage": "bake.run", "BakeReport": "bake.report"}


def __getattr__(name: str):
    """The bake API, imported on first use so that ``import usdprobe`` stays light."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'usdprobe' has no attribute {name!r}")


__all__ = ["BakeOptions", "BakeReport", "__version__", "bake_stage", "plugin_path"]
