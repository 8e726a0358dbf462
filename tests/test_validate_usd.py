"""The checks through USD's own registry: ValidationContext(keywords=["usdprobe"]) reports what
``usdprobe validate`` reports, and the plugInfo metadata matches the check registry."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT, SAMPLES
from pxr import Usd, UsdValidation

from usdprobe.validation import usd_registry as validators
from usdprobe.validation.files import validate_files
from usdprobe.validation.findings import INTERNAL_ERROR
from usdprobe.validation.registry import CHECKS, Check

SAMPLE_FILES = sorted((SAMPLES / "bad").glob("RP*.usda")) + sorted((SAMPLES / "clean").glob("*.usda")) \
    + [SAMPLES / "room.usda"]


def usd_route(path, keywords):
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    errors = UsdValidation.ValidationContext(keywords=keywords).Validate(stage)
    return {(f.code, f.path, f.severity, f.message)
            for f in (validators.finding_from_error(e, str(path)) for e in errors)}


def cli_route(path, check_bake):
    result = validate_files([str(path)], check_bake=check_bake)
    return {(f.code, f.path, f.severity, f.message) for f in result.findings
            if f.code.startswith("RP")}


@pytest.mark.usd_diagnostics_expected  # RP005's missing file makes the stock validator warn
@pytest.mark.parametrize("path", SAMPLE_FILES, ids=lambda p: p.name)
def test_validation_context_reports_what_the_cli_reports(path):
    assert usd_route(path, ["usdprobe"]) == cli_route(path, check_bake=False)
    assert usd_route(path, ["usdprobe", validators.BAKE_KEYWORD]) == cli_route(path, check_bake=True)


def test_validators_carry_plugin_metadata():
    registry = UsdValidation.ValidationRegistry()
    names = sorted(m.name for m in registry.GetValidatorMetadataForKeyword("usdprobe"))
    assert names == [f"usdprobe:{c}" for c in sorted(CHECKS) if not CHECKS[c].needs_bake]
    metadata = registry.GetValidatorMetadata("usdprobe:RP001")
    assert metadata.plugin is not None and metadata.plugin.name == "usdprobe"
    assert list(metadata.GetSchemaTypes()) == ["UsdProbeReflectionProbeAPI"]
    assert CHECKS["RP001"].summary in metadata.doc
    assert registry.HasValidator("usdprobe:RP013")
    validators.register()  # idempotent: guarded with HasValidator


def test_pluginfo_validators_section_is_up_to_date():
    path = ROOT / "plugInfo" / "plugInfo.json"
    current = path.read_text(encoding="utf-8")
    assert validators.fresh_pluginfo(current) == current, (
        "plugInfo.json's Validators section is stale; regenerate it with "
        "`python -m usdprobe.validation.validator_info`")
    info = json.loads(current)["Plugins"][0]["Info"]
    assert sorted(info["Validators"]) == sorted(CHECKS)


def test_a_raising_check_is_one_internal_error_not_an_aborted_validate(monkeypatch):
    def explode(prim, facts):
        """Always raises."""
        raise RuntimeError("boom")

    monkeypatch.setitem(CHECKS, "RP999", Check("RP999", "Explode", "error", "probe", explode))
    stage = Usd.Stage.Open(str(SAMPLES / "room.usda"))
    prim = stage.GetPrimAtPath("/World/Probes/Room")
    (error,) = validators._prim_task("RP999")(prim, None)
    assert error.GetName() == validators.INTERNAL_ERROR_NAME
    assert error.GetType() == UsdValidation.ValidationErrorType.Error
    assert "RuntimeError: boom" in error.GetMessage()
    assert validators.site_path(error.GetSites()[0]) == "/World/Probes/Room"
    assert INTERNAL_ERROR == "internal-error"


LAZY_CHILD = """
import json, sys
from pxr import Usd, UsdValidation
ctx = UsdValidation.ValidationContext(keywords=["usdprobe"])
stage = Usd.Stage.Open(sys.argv[1])
print(json.dumps({"imported": "usdprobe" in sys.modules,
                  "errors": sorted(e.GetIdentifier() for e in ctx.Validate(stage))}))
"""


def test_a_host_with_only_the_plugin_path_gets_the_validators():
    """No `import usdprobe`: Plug imports it when the context asks for usdprobe validators."""
    env = dict(os.environ, PXR_PLUGINPATH_NAME=str(ROOT / "plugInfo"), PYTHONPATH=str(ROOT))
    sample = SAMPLES / "bad" / "RP001_box_size_zero.usda"
    proc = subprocess.run([sys.executable, "-c", LAZY_CHILD, str(sample)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=True)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"imported": True, "errors": ["usdprobe:RP001.NonPositiveBoxSize"]}
