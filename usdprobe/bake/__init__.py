"""The bake: options, the run over items, executors, texture mode and incremental bakes."""
