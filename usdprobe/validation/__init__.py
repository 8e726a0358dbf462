"""The checks RP001–RP021 as small registered functions, run on files, on stages and
as UsdValidation validators; findings are frozen records."""

from .._exports import lazy

_NAMES = {
    "validate_files": "files", "validate_stage": "files", "ValidationResult": "files",
    "Finding": "findings", "CHECKS": "checks",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
