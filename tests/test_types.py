"""The package type-checks clean with mypy (configured in pyproject.toml): the whole package as
configured, and the pipeline's lower layers (``core``, ``source``, ``sink``) with ``--strict``
too (issue 22)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# Checked with --strict on top of the configured run (a separate invocation: pyproject's
# [tool.mypy] section says so); the layers above them are not annotated that far yet.
STRICT = ("usdprobe/core", "usdprobe/source", "usdprobe/sink")


def _mypy(*args: str) -> subprocess.CompletedProcess:
    pytest.importorskip("mypy", reason="mypy is in the test extras: pip install '.[test]'")
    return subprocess.run([sys.executable, "-m", "mypy", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_mypy_is_clean_on_the_package(tmp_path):
    proc = _mypy("--cache-dir", str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_mypy_strict_is_clean_on_core_source_and_sink(tmp_path):
    # The layers above are followed (imports) but not judged by --strict: silent. (An editable
    # install hid their errors, a plain `pip install .` in a fresh clone showed them.)
    proc = _mypy("--strict", "--follow-imports=silent", "--cache-dir", str(tmp_path), *STRICT)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
