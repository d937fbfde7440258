"""Where a sweep's runs go: an embedded LocalCluster of single-threaded worker processes
(pythonfmu FMUs run in their host's interpreter, under its GIL, so threads would gain
nothing), or an existing Dask scheduler; and what the client asks of the cluster besides the
runs (the dashboard's link, the kept instances freed at the end).
"""

import contextlib
import logging
import os
import signal
import sys
from dataclasses import dataclass

from quadcosim.orchestrator.studies.sweep.errors import SweepError
from quadcosim.orchestrator.studies.sweep.worker import release_instances

# Dask's housekeeping on the embedded cluster, where it shares the cores with the runs: the
# worker's stack sampler (every 10 ms by default), its event-loop tick (20 ms), its system
# and memory monitors (500 and 100 ms). Each wakes a worker whose one thread is running an
# FMU loop and takes the GIL from it. Applied only where the user's Dask config keeps
# distributed's default (docs/sweeps.md, "Benchmark").
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "200ms",
                 "distributed.admin.system-monitor.interval": "2s",
                 "distributed.worker.memory.monitor-interval": "500ms"}


@dataclass
class Cluster:
    """Where the runs go: `scheduler` (an address) or an embedded LocalCluster of `workers`
    single-threaded worker processes (default: one per core)."""

    scheduler: str | None = None
    workers: int | None = None

    @contextlib.contextmanager
    def client(self):
        """A connected dask.distributed Client (and its LocalCluster, closed after)."""
        from distributed import Client

        if self.scheduler:
            try:
                client = Client(self.scheduler, timeout="10s")
            except OSError as error:
                raise SweepError(f"cannot reach the Dask scheduler at {self.scheduler}: "
                                 f"{error}") from None
            with client:
                yield client
            return
        with local_cluster(self.workers or os.cpu_count() or 1) as cluster, \
                Client(cluster) as client:
            yield client


@contextlib.contextmanager
def local_cluster(workers: int):
    """An embedded LocalCluster of `workers` single-threaded worker processes.

    A worker that dies runs its task again once; a second death fails the task. Forked
    workers start with this process's imports (dask's and the engine's) instead of importing
    them again; this process has loaded no FMU library, only read the modelDescriptions.
    """
    import dask
    from distributed import LocalCluster

    if not logging.getLogger().isEnabledFor(logging.DEBUG):  # quadcosim --verbose shows it
        logging.getLogger("distributed").setLevel(logging.ERROR)
    method = "fork" if sys.platform == "linux" else "spawn"
    with dask.config.set({**_quiet_where_default(), "distributed.scheduler.allowed-failures": 1,
                          "distributed.worker.multiprocessing-method": method}):
        with _sigint_ignored_by_children():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
        with cluster:
            yield cluster


def _quiet_where_default() -> dict:
    """The QUIET_CLUSTER settings the user's Dask config leaves at distributed's defaults."""
    import dask

    defaults = dask.config.merge(*dask.config.defaults)
    return {key: value for key, value in QUIET_CLUSTER.items()
            if dask.config.get(key) == dask.config.get(key, config=defaults)}


@contextlib.contextmanager
def _sigint_ignored_by_children():
    """Ctrl-C ignored while the workers start, so that they inherit that: a press reaches the
    whole terminal's process group, and only the client is to act on it (it stops the sweep
    and closes the workers), not each worker with a traceback of its own."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals are not ours to set
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def dashboard_link(client) -> str | None:
    """The Dask dashboard's address, when one is up (with bokeh installed).

    Parameters
    ----------
    client : distributed.Client
        The sweep's client.

    Returns
    -------
    str or None
    """
    try:
        import bokeh  # noqa: F401  (the dashboard is up only with it)
    except ImportError:
        return None
    return client.dashboard_link


def release_kept_instances(client) -> None:
    """Have every worker free the FMU instances it kept (none of its runs is left running).
    Best effort: a worker that cannot be reached frees them when its process ends.

    Parameters
    ----------
    client : distributed.Client
        The sweep's client.
    """
    try:
        client.run(release_instances)
    except Exception as error:  # a worker gone meanwhile
        logging.getLogger(__name__).debug("releasing kept instances: %s", error)
