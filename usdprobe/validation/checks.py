"""Every check, registered by the decorator `registry.check` in each module: importing this
module fills `registry.CHECKS`.

RP001–RP011 are in `probe_checks`, RP012–RP013 in `binding_checks`, RP014–RP015 in
`coverage_checks`, and the SPEC §9 checks RP016–RP019 in `engine_checks`.
"""

from . import binding_checks, coverage_checks, engine_checks, probe_checks  # noqa: F401  (they register)
from .registry import CHECKS

__all__ = ["CHECKS"]
