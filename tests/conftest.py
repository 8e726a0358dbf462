"""Shared test helpers: usdprobe registered first, and USD diagnostics fail the test."""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import UsdUtils

import usdprobe  # noqa: F401  registers the schemas before any stage exists

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED = ROOT.parent / "shared"


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "usd_diagnostics_expected: the test provokes USD warnings or errors on purpose")


@pytest.fixture(autouse=True)
def no_usd_diagnostics(request):
    """Fail a test on any USD warning or error it did not ask for (usd-exchange's habit)."""
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    yield delegate
    found = delegate.TakeUncoalescedDiagnostics()
    if request.node.get_closest_marker("usd_diagnostics_expected"):
        return
    messages = [f"{d.diagnosticCodeString}: {d.commentary}" for d in found
                if "STATUS" not in d.diagnosticCodeString]
    assert not messages, "unexpected USD diagnostics:\n" + "\n".join(messages)
