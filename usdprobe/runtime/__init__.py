"""Process plumbing, in one place: what a usdprobe process does around a bake.

The contract, for the command and for hosts that call the library:

* `early`: while the package imports, SIGINT, SIGTERM and SIGHUP are held (USD's module
  loader would swallow a Ctrl-C raised inside it); a library import gets them back at once.
* `cleanup`: the sinks register every temporary file and folder of a bake here; they are
  removed unless the output was committed, on an error and on a signal alike.
* `pools`: usdprobe's local worker processes (a forkserver whose workers die with the
  bake), stopped here on a signal.
* `allocator`: glibc's thresholds for a bake's temporaries, in usdprobe's own processes
  (and around a task on a dask worker).
* `signals.install`: what the ``usdprobe`` command calls first; a signal then stops the
  workers, discards the temporaries, prints one line and ends the process with 128 + N.

Nothing here imports pxr or the rest of usdprobe: these modules load before USD does.
"""
