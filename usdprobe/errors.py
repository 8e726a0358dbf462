"""The one exception root of usdprobe and the few kinds a caller needs to tell apart."""


class UsdProbeError(Exception):
    """Root of every error usdprobe raises on purpose (bad input, bad argument, bad setup).

    The message is written for the user: it names the bad value, where it is and what
    would be valid. The CLI prints it as one line and exits 2; anything else is a bug.
    """


class UsageError(UsdProbeError):
    """A bad argument or option value (unknown rule, malformed frame range, ...)."""


def check_choice(what: str, value, available) -> None:
    """UsageError unless ``value`` is one of ``available``: "unknown WHAT 'x'; available: …"."""
    if value not in available:
        raise UsageError(f"unknown {what} {value!r}; available: {', '.join(available)}")


class InputError(UsdProbeError):
    """A file that cannot be opened, read or written as asked."""


class RegistrationError(UsdProbeError):
    """The usdprobe schemas are not known to USD's schema registry in this process."""


class UnreadablePrimError(UsdProbeError):
    """A prim the bake cannot read (no or non-finite points, bad topology, a broken
    instancer, a failed skinning step): it is skipped with this reason, and the rest bakes.

    Only this exception means "skip the prim"; anything else raised while baking a prim is a
    bug and ends the bake (exit 1, ``internal error``, with the prim's path).
    """


class WorkerError(UsdProbeError):
    """A worker process (a ``--jobs`` helper, a dask worker or scheduler) failed for a reason
    of its own, not of a prim: it died, could not open the input, or did not answer in time.
    The bake fails as a whole (the CLI exits 1 with this one line; the old output stays)."""
