"""Pure numpy, never pxr: probe volumes and weights, the rule registry and its rules
(URP's and the SPEC §9 engines'), selection and ranking, texture mode's kernels."""

from .._exports import lazy

_NAMES = {
    "Rule": "rules", "RULES": "rules", "get_rule": "rules", "register": "rules",
    "Selection": "choice", "Choice": "choice", "RuleProbes": "choice", "KeyOrder": "order",
    "ProbeSet": "selection", "ProbeVolume": "volumes", "probe_volume": "volumes",
    "probe_volumes": "volumes", "ProbeFields": "probe_fields", "Surface": "surface",
    "probe_weight": "weights", "texture_weights": "texels",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
