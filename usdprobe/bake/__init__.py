"""The bake: three stages (`plan_bake`, `usdprobe.bake.weigh.weigh`, `usdprobe.bake.write.write`),
run by an executor; options, files, fingerprints and incremental bakes, tiles, the report.
(The stages' modules share their functions' names, so the package root does not re-export
``weigh`` and ``write``: ``usdprobe.weigh`` and ``usdprobe.write`` do.)"""

from .._exports import lazy

_NAMES = {
    "plan_bake": "plan", "BakePlan": "plan", "TexturePlace": "plan",
    "ItemResult": "weigh", "finish": "write", "bake_stage": "run",
    "executor_for": "executors", "in_process": "executors", "BakeOptions": "options",
    "RunOptions": "options", "bake_file": "files", "BakeReport": "report",
    "incremental_bake": "incremental", "compute_dirty": "incremental", "bake_tiled": "tiles",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = list(_NAMES)
