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


@pytest.fixture
def local_cluster():
    """A 2-worker dask LocalCluster; this process's environment as it was, after. Starting
    its nannies, distributed writes its worker settings (MALLOC_TRIM_THRESHOLD_=65536,
    OMP_NUM_THREADS=1, …) into os.environ, which every later child process would inherit."""
    import os

    distributed = pytest.importorskip("distributed")
    before = dict(os.environ)
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
            os.environ.clear()  # the workers have started: the test's own children get ours
            os.environ.update(before)
            yield cluster
    finally:
        os.environ.clear()
        os.environ.update(before)
