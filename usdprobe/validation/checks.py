"""Every check, registered in code order: importing this module fills `registry.CHECKS`.

RP001–RP011 are in `probe_checks`, RP012–RP013 in `binding_checks`, RP014–RP015 in
`coverage_checks`, and the SPEC §9 checks RP016–RP019 in `engine_checks`.
"""

from . import binding_checks, coverage_checks, probe_checks  # noqa: F401  (they register)
from .engine_checks import ENGINE_CHECKS
from .registry import CHECKS, check

for _code, _name, _severity, _scope, _run in ENGINE_CHECKS:
    check(_code, _name, _severity, _scope)(_run)

__all__ = ["CHECKS"]
