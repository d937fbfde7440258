"""The sweep's own errors, shared by the client and the cluster code (the house's error
family, quadcosim.errors: SetupError exits 2, RunFailure 1)."""

from quadcosim.errors import RunFailure, SetupError


class SweepError(SetupError):
    """A sweep that cannot start: a folder holding another sweep, a resume that does not
    match, a scheduler that cannot be reached (exit 2)."""


class SchedulerLost(RunFailure):
    """The Dask scheduler went away in the middle of a sweep: the sweep stops, every row
    written before kept (exit 1)."""
