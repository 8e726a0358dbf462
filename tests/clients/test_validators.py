"""NVIDIA's asset validator and every UsdValidation validator find nothing on an output
(each primvar layout, a texture bake, a preview) that they do not find on its input."""

from __future__ import annotations

import logging

import pytest
from client_runs import need, run
from conftest import SAMPLES
from pxr import Usd, UsdValidation

# NVIDIA's IndexedPrimvarChecker (VG.009) warns on any non-constant primvar with repeated
# values that is not indexed: a storage hint. usdprobe writes flat primvars (see docs/output-format.md).
STORAGE_HINT = "VG.009"

OUTPUTS = {
    "packed": ("bake", ()),
    "slots": ("bake", ("--primvars", "slots")),
    "both": ("bake", ("--primvars", "both")),
    "texture": ("bake", ("--mode", "texture", "--texture-size", "32")),
    "preview": ("preview", ()),
}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs")
    made = {}
    for name, (command, options) in OUTPUTS.items():
        out = folder / f"room.{name}.usda"
        run(command, str(SAMPLES / "room.usda"), "-o", str(out), *options)
        made[name] = out
    return made


def _nvidia(path) -> set[tuple[str, str, str, str]]:
    """(severity, rule, code, site path) of every issue; layer-wide issues have no site, so
    the same rule on the output's own layer counts as the input's."""
    import omni.asset_validator as validator

    logging.getLogger("omni.asset_validator").setLevel(logging.ERROR)
    found = set()
    for issue in validator.ValidationEngine().validate(str(path)).issues():
        site = getattr(issue.at, "path", None) if issue.at is not None else None
        found.add((str(issue.severity), issue.rule.__name__ if issue.rule else "",
                   str(issue.code or ""), str(site or "")))
    return found


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_nvidia_asset_validator_finds_nothing_new(outputs, name):
    need("omni.asset_validator", "NVIDIA's omniverse-asset-validator")
    new = _nvidia(outputs[name]) - _nvidia(SAMPLES / "room.usda")
    assert {n for n in new if n[2] != STORAGE_HINT} == set()


@pytest.mark.xfail(reason="flat primvars: VG.009 asks for indexed primvars where values repeat")
def test_nvidia_asset_validator_storage_hint(outputs):
    need("omni.asset_validator", "NVIDIA's omniverse-asset-validator")
    assert {n for n in _nvidia(outputs["slots"]) if n[2] == STORAGE_HINT} <= _nvidia(SAMPLES / "room.usda")


def _usd_validation(path) -> set[tuple[str, str, tuple[str, ...]]]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    stage = Usd.Stage.Open(str(path))
    found = set()
    for error in UsdValidation.ValidationContext(validators).Validate(stage):
        validator = error.GetValidator()
        sites = tuple(sorted(str(s.GetPrim().GetPath()) for s in error.GetSites() if s.IsPrim()))
        found.add((validator.GetMetadata().name if validator else "", error.GetName(), sites))
    return found


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_every_usd_validation_validator_finds_nothing_new(outputs, name):
    assert _usd_validation(outputs[name]) - _usd_validation(SAMPLES / "room.usda") == set()
