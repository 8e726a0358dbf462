"""usdprobe: reflection-probe schemas for USD, and a bake that binds probes to meshes.

Architecture: folders are the pipeline's stages, and imports run downward only
(``tests/test_imports.py`` keeps it so)::

    Usd.Stage ─> source/ ─> core/ ─> sink/ ─> layer (and EXR files)
                 readers    numpy    writers
                     └──────── bake/ ───────┘   validation/  preview/  live/  cli/

* ``core/`` (pure numpy, never pxr): probe ``volumes``, the probe ``weights``, the rule
  registry ``rules`` with the URP rules in ``urp`` and the SPEC §9 engine rules in
  ``engines/`` (``hdrp``, ``godot``, ``eevee``, ``bevy`` on a shared ``mapping``; each rule
  selects, weighs and explains its ``choice``), ``probe_fields`` (a probe as authored),
  ``selection``/``broadphase``/``area`` (candidates and their ranking),
  ``surface``/``topology``, and texture mode's ``rasterise``/``padding``.
* ``source/``: the only code that reads a stage. ``kinds`` is the one enumeration of bake
  item kinds; ``items.read_item`` turns an item and a ``Frame`` into the surfaces the rules
  weigh — the bake, fingerprints, inspect, preview and validation all read items through it;
  ``scene`` walks the stage and reads probes (``probe_fields`` their §9 properties), meshes
  and skinning, ``instances`` the
  prototypes of native instances and PointInstancers, ``cubemap`` the probes' images.
* ``sink/``: the only code that writes: ``binding`` (ReflectionProbeBindingAPI opinions),
  ``texture_file`` (OpenEXR), ``layers`` (output layers, atomic saves), ``carry`` (bindings
  copied by an incremental bake).
* ``bake/``: ``options`` (``BakeOptions``), ``run`` (``bake_stage``), ``files`` (``bake_file``: what the
  ``bake`` command does), ``executors`` (``--jobs``, dask), ``texture`` (texture mode),
  ``fingerprints``/``incremental`` (``--incremental``), ``recorded`` (options stored in the
  output), ``report``.
* ``validation/``: ``findings`` (records), ``checks`` (RP001… in one registry;
  ``engine_checks`` adds RP016–RP019), ``files``
  (validating files), ``usd_registry`` (the same checks as UsdValidation validators).
* ``preview/``: ``explain`` (``inspect``), ``layer`` (the preview layer) with ``palette``,
  ``picture``, ``radiance``, ``cubefaces`` and ``colourspaces``.
* ``live/``: ``engine`` (``LiveBake``, notice-driven re-bakes) and ``session`` (what the
  usdview plugin in ``usdview_plugin`` calls). ``cli/``: the ``usdprobe`` command.
* ``errors`` (one root, ``UsdProbeError``; only ``UnreadablePrimError`` skips a prim),
  ``tokens`` (schema names), ``plugin`` (registration), ``schema_gen``.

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

_LAZY = {"BakeOptions": "bake.options", "bake_stage": "bake.run", "BakeReport": "bake.report",
         "bake_file": "bake.files"}


def __getattr__(name: str):
    """The bake API, imported on first use so that ``import usdprobe`` stays light."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'usdprobe' has no attribute {name!r}")


__all__ = ["BakeOptions", "BakeReport", "__version__", "bake_file", "bake_stage", "plugin_path"]
