"""Validation findings as data: a frozen record per finding, and the severities (SPEC §7).

Checks produce findings, reports render them; nothing here prints.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

ERROR, WARNING, INFO = "error", "warning", "info"
SEVERITIES = (ERROR, WARNING, INFO)

# A check that raised: not an asset failure as such, but the asset could not be verified.
INTERNAL_ERROR = "internal-error"


@dataclass(frozen=True, slots=True)
class Finding:
    """One thing wrong (or worth knowing) about an asset.

    ``file`` is the input as given, ``code`` an RPxxx code, a stock USD validator's
    identifier or ``internal-error``; ``path`` the prim or property; ``message`` names the
    bad value and what would be valid.
    """

    file: str
    code: str
    severity: str
    path: str
    message: str

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity {self.severity!r}; expected one of {', '.join(SEVERITIES)}")

    def to_json(self) -> dict[str, str]:
        return {"file": self.file, "code": self.code, "severity": self.severity,
                "path": self.path, "message": self.message}


def summarise(findings: Iterable[Finding]) -> dict[str, int]:
    """``{"error": n, "warning": n, "info": n}``."""
    counts = dict.fromkeys(SEVERITIES, 0)
    for finding in findings:
        counts[finding.severity] += 1
    return counts
