"""usdprobe: reflection-probe schemas for USD, and a bake that binds probes to meshes.

Architecture: folders are the pipeline's stages, and imports run downward only
(``tests/test_imports.py`` keeps it so)::

    Usd.Stage ─> source/ ─> core/ ─> sink/ ─> layer (and EXR files)
                 readers    numpy    writers
                     └──────── bake/ ───────┘   validation/  preview/  live/  view/  cli/
                  (plan ─> weigh ─> write)

* ``core/`` (pure numpy, never pxr): the rule registry ``rules`` (a `Rule` is one object:
  how it selects, weighs and explains, and its traits), URP's rules in ``urp`` and the SPEC §9
  engine rules ``hdrp``, ``godot``, ``eevee``, ``bevy`` on a shared ``mapping``; probe
  ``volumes`` and ``weights``; ``order`` (how rules compare their keys), ``choice`` (what a rule
  decides), ``probe_fields`` (a probe as authored), ``selection``/``broadphase``/``area``
  (candidates and their ranking), ``surface``/``topology``, and texture mode's
  ``texels``/``rasterise``/``padding``.
* ``source/``: the only code that reads a stage. ``kinds`` is the one enumeration of bake item
  kinds; ``items`` turns an item and a frame into the surfaces the rules weigh (the bake,
  fingerprints, inspect, preview and validation all read items through it); ``walk`` finds
  the items, ``probes`` and ``probe_values`` read the probes, ``meshes``, ``skinning`` and
  ``instances`` the geometry, ``uv`` the UV sets, ``cubemap`` the probes' images,
  ``binding_reader`` what a bake wrote, ``weights_texture`` its texture-mode files.
* ``sink/``: the only code that writes: ``binding`` (ReflectionProbeBindingAPI opinions),
  ``texture_file`` (OpenEXR weights), ``cubemap_file`` (lat-long cubemaps), ``layers``
  (output layers, atomic saves, layer data), ``instancing`` (instancing turned off),
  ``preview`` (display colours and guides), ``carry`` and ``stitch`` (bindings copied by
  incremental and tiled bakes), ``page_file`` (the view's HTML page).
* ``bake/``: the three stages ``plan`` (`plan_bake`), ``weigh`` and ``write``; ``run``
  (`bake_stage`, with an executor from ``executors``: this process, local processes, dask);
  ``options`` (`BakeOptions`, `RunOptions`), ``files`` (`bake_file`: what ``usdprobe bake``
  does), ``fingerprints``/``incremental`` (``--incremental``), ``tiles``, ``recorded``
  (options stored in the output), ``report``.
* ``validation/``: ``findings`` (records), ``registry`` and ``checks`` (RP001… each a small
  function), ``files`` (validating files), ``usd_registry`` (the same checks as
  UsdValidation validators).
* ``preview/``: ``explain`` (``usdprobe inspect``), ``layer`` (the preview layer) with ``palette``,
  ``picture``, ``radiance``, ``cubefaces`` and ``colourspaces``; ``latlong`` (``usdprobe
  cubemaps``: the probes' cubemaps as lat-long images).
* ``live/``: ``engine`` (`LiveBake`, notice-driven re-bakes) and ``session`` (what the usdview
  plugin in `usdprobe.usdview_plugin` calls). ``cli/``: the usdprobe command, one module per
  command.
* ``view/``: ``usdprobe view``, one offline HTML page: ``scene`` gathers what it shows,
  ``decimate`` fits it to the budget, ``page`` renders the template (``page.html``,
  ``page.js``) with three.js from ``vendor/`` inlined.
* ``runtime/``: process plumbing — ``signals``, ``cleanup`` of temporaries, worker ``pools``,
  the ``allocator``.
* At the top: ``errors`` (one root, `UsdProbeError`; only `UnreadablePrimError` skips a prim),
  ``tokens`` (schema names and fallbacks), ``plugin`` (registration), ``schema_gen``.

The codeless schemas live in ``schema/`` with their USD plugin in ``plugInfo/``;
importing this package registers the plugin (see :mod:`usdprobe.plugin`), which has to
happen before USD builds its schema registry. Hosts that load USD content first set
``PXR_PLUGINPATH_NAME`` to :func:`plugin_path` before they start.
"""

from .runtime import early as _early

_early.hold()  # a Ctrl-C while USD loads is held, not swallowed by its module loader

from . import plugin  # noqa: E402
from .plugin import plugin_path  # noqa: E402

#: The version of this package (also ``usdprobe --version``).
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

# The library API, imported on first use so that ``import usdprobe`` stays light.
_LAZY = {
    # bake
    "BakeOptions": "bake.options", "RunOptions": "bake.options", "BakeReport": "bake.report",
    "bake_stage": "bake.run", "bake_file": "bake.files", "plan_bake": "bake.plan",
    "weigh": "bake.weigh", "write": "bake.write",
    # validate
    "validate_files": "validation.files", "validate_stage": "validation.files",
    # inspect and preview
    "explain_prim": "preview.explain", "preview_stage": "preview.layer",
    "PreviewOptions": "preview.layer",
    # view
    "gather_scene": "view.scene", "render_page": "view.page", "ViewOptions": "view.scene",
    # rules
    "Rule": "core.rules", "RULES": "core.rules", "get_rule": "core.rules",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'usdprobe' has no attribute {name!r}")


__all__ = ["__version__", "plugin_path", *_LAZY]
