"""The checks as USD validators: RP001–RP015 registered with ``UsdValidation`` under the keyword
``usdprobe``, so ``UsdValidation.ValidationContext(keywords=["usdprobe"])`` in any tool reports
what ``usdprobe validate`` reports.

The metadata (name ``usdprobe:RPxxx``, doc, keywords, schemaTypes) lives in the ``Validators``
section of plugInfo.json, so hosts see the validators before importing usdprobe; Plug imports
``usdprobe`` when a context asks for them, and ``import usdprobe`` calls :func:`register`, which
binds each name to a Python task that runs the same check function as the CLI. When the
ValidationRegistry was built before usdprobe's plugin was registered (so the metadata is
unknown), :func:`register` registers the validators explicitly with the same metadata instead.

RP013 (a fresh bake) has the keyword ``usdprobe-check-bake`` only, as the CLI runs it only with
``--check-bake``. A check that raises yields one ``InternalError`` validation error for that prim
rather than aborting ``Validate()`` (which a Python exception in a task would do).

``python -m usdprobe.validation.validator_info [--check]`` rewrites (or checks) the plugInfo section from the
check registry.
"""

from __future__ import annotations

from pxr import Sdf, Usd, UsdValidation

from .findings import ERROR, INFO, INTERNAL_ERROR, WARNING, Finding

# The checks (and numpy behind them) are imported when a validator first runs, not on
# `import usdprobe`, which registers these validators and must stay light.

KEYWORD = "usdprobe"
BAKE_KEYWORD = "usdprobe-check-bake"
PLUGIN = "usdprobe"
INTERNAL_ERROR_NAME = "InternalError"

_PROBE_TYPE = "UsdProbeReflectionProbeAPI"
_BINDING_TYPE = "UsdProbeReflectionProbeBindingAPI"
_SCHEMA_TYPES = {"probe": [_PROBE_TYPE], "binding": [_BINDING_TYPE],
                 "schema": [_PROBE_TYPE, _BINDING_TYPE], "mesh": [], "item": []}

_TO_TYPE = {ERROR: UsdValidation.ValidationErrorType.Error,
            WARNING: UsdValidation.ValidationErrorType.Warn,
            INFO: UsdValidation.ValidationErrorType.Info}
_FROM_TYPE = {UsdValidation.ValidationErrorType.Error: ERROR,
              UsdValidation.ValidationErrorType.Warn: WARNING,
              UsdValidation.ValidationErrorType.Info: INFO}


def validator_name(code: str) -> str:
    return f"{PLUGIN}:{code}"


def _keywords(chk) -> list[str]:
    return [BAKE_KEYWORD] if chk.needs_bake else [KEYWORD]


def _schema_types(chk) -> list[str]:
    # Stage-wide checks run once per stage: schemaTypes would make them prim validators.
    return [] if chk.stage_wide else _SCHEMA_TYPES[chk.scope]


def pluginfo_section() -> dict:
    """The ``Validators`` section of plugInfo.json, derived from the check registry."""
    from .checks import CHECKS

    section = {}
    for chk in CHECKS.values():
        entry = {"doc": f"{chk.code} ({chk.severity}): {chk.description}",
                 "keywords": _keywords(chk)}
        types = _schema_types(chk)
        if types:
            entry["schemaTypes"] = types
        section[chk.code] = entry
    return section


# --- tasks -----------------------------------------------------------------------------------


def _error(chk, finding: Finding, stage: Usd.Stage) -> UsdValidation.ValidationError:
    site = UsdValidation.ValidationErrorSite(stage, Sdf.Path(finding.path))
    name = INTERNAL_ERROR_NAME if finding.code == INTERNAL_ERROR else chk.name
    return UsdValidation.ValidationError(name, _TO_TYPE[finding.severity], [site], finding.message)


def _prim_task(code: str):
    """The task of a prim validator: check ``code`` on one prim."""
    def task(prim: Usd.Prim, time_range=None):
        from .checks import CHECKS
        from .facts import CheckOptions, StageFacts
        from .registry import internal_error, run_check

        chk = CHECKS[code]
        stage = prim.GetStage()
        try:
            found = run_check(chk, prim, StageFacts(stage, CheckOptions()), "")
        except Exception as exc:  # never let a Python exception abort Validate()
            found = [internal_error("", chk, str(prim.GetPath()), exc)]
        return [_error(chk, f, stage) for f in found]
    return task


def _stage_task(code: str):
    """The task of a stage validator: check ``code`` on every prim of its scope, stage-wide."""
    def task(stage: Usd.Stage, time_range=None):
        from .checks import CHECKS
        from .facts import CheckOptions, StageFacts
        from .registry import internal_error, run_check, scope_prims

        chk = CHECKS[code]
        found = []
        try:
            facts = StageFacts(stage, CheckOptions(check_bake=chk.needs_bake))
            for prim in scope_prims(chk.scope, facts):
                found.extend(run_check(chk, prim, facts, ""))
        except Exception as exc:
            found.append(internal_error("", chk, "/", exc))
        return [_error(chk, f, stage) for f in found]
    return task


def register() -> None:
    """Bind every ``usdprobe:RPxxx`` validator of plugInfo to its check. Idempotent (USD raises on
    a second registration, so each name is guarded with ``HasValidator``).

    A validator without schemaTypes is a stage validator (the stage-wide checks). When the
    registry has no usdprobe metadata (it was built before the plugin was registered), the
    validators are registered explicitly with the metadata plugInfo would have given.
    """
    registry = UsdValidation.ValidationRegistry()
    metadata = [m for m in registry.GetAllValidatorMetadata() if m.name.startswith(f"{PLUGIN}:")]
    if not metadata:
        _register_explicitly(registry)
        return
    for meta in metadata:
        if registry.HasValidator(meta.name):
            continue
        code = meta.name.split(":", 1)[1]
        if meta.GetSchemaTypes():
            registry.RegisterPluginPrimValidator(meta.name, _prim_task(code))
        else:
            registry.RegisterPluginStageValidator(meta.name, _stage_task(code))


def _register_explicitly(registry) -> None:
    from .checks import CHECKS

    for chk in CHECKS.values():
        name = validator_name(chk.code)
        if registry.HasValidator(name):
            continue
        metadata = UsdValidation.ValidatorMetadata(
            name=name, keywords=_keywords(chk), doc=chk.description,
            schemaTypes=_schema_types(chk))
        if chk.stage_wide:
            registry.RegisterStageValidator(metadata, _stage_task(chk.code))
        else:
            registry.RegisterPrimValidator(metadata, _prim_task(chk.code))


# --- reading validation errors back as findings ----------------------------------------------


def site_path(site: UsdValidation.ValidationErrorSite) -> str:
    """The prim or property a site names; "/" for a layer-level site."""
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    for spec in (site.GetPropertySpec(), site.GetPrimSpec()):
        if spec:
            return str(spec.path)
    return "/"


def finding_from_error(error: UsdValidation.ValidationError, file: str) -> Finding:
    """A validation error as a Finding: usdprobe's keep their RPxxx code, stock validators'
    their identifier (``usdUtilsValidators:MissingReferenceValidator.UnresolvableDependency``)."""
    sites = error.GetSites()
    path = site_path(sites[0]) if sites else "/"
    message = error.GetMessage()
    validator = error.GetValidator()
    name = validator.GetMetadata().name if validator else ""
    if name.startswith(f"{PLUGIN}:"):
        code = INTERNAL_ERROR if error.GetName() == INTERNAL_ERROR_NAME else name.split(":", 1)[1]
    else:
        code = error.GetIdentifier() if validator else error.GetName()
        if path == "/" and sites and sites[0].GetLayer():
            message = f"{message} (in layer {sites[0].GetLayer().identifier})"
    severity = _FROM_TYPE.get(error.GetType(), INFO)
    return Finding(file, code, severity, path, message)


def fresh_pluginfo(text: str) -> str:
    """plugInfo.json text with its usdprobe plugin's Validators section rewritten."""
    import json

    from ..plugin import dump_json

    data = json.loads(text)
    for plugin in data.get("Plugins", []):
        if plugin.get("Name") == PLUGIN:
            plugin.setdefault("Info", {})["Validators"] = pluginfo_section()
    return dump_json(data)
