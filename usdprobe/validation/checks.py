"""Every check, registered by the decorator `registry.check` in each module: importing this
module fills `registry.CHECKS`.

RP001–RP011 are in `probe_checks`, RP012–RP013 in `binding_checks`, RP014–RP015 in
`coverage_checks`, the SPEC §9 checks RP016–RP019 and RP021 in `engine_checks`, and texture mode's
RP020 in `texture_checks`.
"""

from . import (  # noqa: F401  (they register)
    binding_checks,
    coverage_checks,
    engine_checks,
    probe_checks,
    texture_checks,
)
from .registry import CHECKS

__all__ = ["CHECKS"]
