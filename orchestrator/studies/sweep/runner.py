"""A sweep's runs on Dask distributed: an embedded LocalCluster, or an existing scheduler.

Each task is one co-simulation, run in a worker process through the project's engine (the
same loop as `quadcosim study` builds, the same Master, the same TrackingMetrics as
`quadcosim run`), and returns the run's row of runs.csv. pythonfmu FMUs run in their host's
interpreter, so the workers are processes with one thread each. A worker unpacks and
instantiates the FMUs once and resets them between its runs (sweep.worker, engine.reuse),
which gives the rows fresh instances give.

The client keeps a bounded number of tasks in flight (a few per worker thread), writes each
row as its run ends, and at the end sorts runs.csv by run id, so that an interrupted and
resumed sweep ends with the file an uninterrupted one writes.
"""

import contextlib
import hashlib
import itertools
import json
import logging
import math
import os
import platform
import signal
import sys
import time as clock
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

from quadcosim.errors import RunFailure, SetupError
from quadcosim.orchestrator.engine.fmu import forget_removed_resource_folders
from quadcosim.orchestrator.engine.interface import InterfaceError, read_interface
from quadcosim.orchestrator.engine.interrupts import STOP_SECONDS
from quadcosim.orchestrator.engine.master import Master, Observer, RunResult
from quadcosim.orchestrator.engine.reuse import InstanceKeeper
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.batch import study_system
from quadcosim.orchestrator.studies.loop_columns import LoopView
from quadcosim.orchestrator.studies.metrics import TrackingMetrics
from quadcosim.orchestrator.studies.room import check_room, trajectory_shape
from quadcosim.orchestrator.studies.scenarios import (
    BLOCKS,
    CONTROLLERS,
    Scenario,
    controller_fmu,
    load_scenario,
    mapped_columns,
)
from quadcosim.orchestrator.studies.scenarios.blocks import is_built_in
from quadcosim.orchestrator.studies.sweep.results import (
    RUNS,
    STATUSES,
    SWEEP,
    RunsWriteError,
    RunsWriter,
    header,
    metric_names,
    moved_into_place,
    read_rows,
    rewrite_sorted,
    write_json,
)
from quadcosim.orchestrator.studies.sweep.spec import RunPoint, SweepSpec
from quadcosim.orchestrator.studies.sweep.stuck import StuckRunGuard
from quadcosim.orchestrator.studies.sweep.worker import kept_instances, release_instances

IN_FLIGHT_PER_THREAD = 4  # enough to keep a worker busy between two answers of the client
LIVENESS_S = 2.0  # how often a client waiting for rows looks whether it still has a scheduler
DIVERGED = "left the model's domain"  # the plant's Discard: the state left where it is defined
PROGRESS_EVERY_S = (0.5, 30.0)  # on a terminal, else (a log file)
TRAJECTORIES = "trajectories"  # the folder of the kept trajectories, in the sweep's
# Dask's housekeeping on the embedded cluster, where it shares the cores with the runs: the
# worker's stack sampler (every 10 ms by default), its event-loop tick (20 ms), its system
# and memory monitors (500 and 100 ms). Each wakes a worker whose one thread is running an
# FMU loop and takes the GIL from it. Applied only where the user's Dask config keeps
# distributed's default (docs/sweeps.md, "Benchmark").
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "200ms",
                 "distributed.admin.system-monitor.interval": "2s",
                 "distributed.worker.memory.monitor-interval": "500ms"}


class SweepError(SetupError):
    """A sweep that cannot start: a folder holding another sweep, a resume that does not
    match, a scheduler that cannot be reached (exit 2)."""


class SchedulerLost(RunFailure):
    """The Dask scheduler went away in the middle of a sweep: the sweep stops, every row
    written before kept (exit 1)."""


class DeadlineMaster(Master):
    """A Master whose run stops, as a Ctrl-C stops it, once `timeout` seconds of wall time
    have passed in its simulation (looked at every few steps: see master.POLL_STEPS).

    Parameters
    ----------
    system, algorithm, output_interval
        As for Master.
    timeout : float or None
        The wall-time limit of the simulation in seconds (None: none).
    keeper : InstanceKeeper, optional
        As for Master.
    """

    def __init__(self, system, algorithm: str, output_interval: float,
                 timeout: float | None, keeper: InstanceKeeper | None = None) -> None:
        super().__init__(system, algorithm, output_interval, keeper=keeper)
        self.timeout, self.deadline, self.timed_out = timeout, None, False

    @property
    def stop_requested(self) -> bool:
        if self.deadline is not None and clock.monotonic() > self.deadline:
            self.timed_out = True
        return self.timed_out or super().stop_requested

    def _simulate(self, observers) -> None:
        # Armed only while stepping: the master asks once more after the run, and a deadline
        # passed then must not turn a completed run into a press of Ctrl-C.
        if self.timeout is not None:
            self.deadline = clock.monotonic() + self.timeout
        try:
            super()._simulate(observers)
        finally:
            self.deadline = None


@dataclass(frozen=True)
class Task:
    """What a worker needs for one run (plain data: it crosses to other machines).

    Parameters
    ----------
    run : RunPoint
        The run.
    scenario : str
        The scenario file's path.
    fmu_dir : str
        The FMU folder's path (the same path on every worker machine).
    overrides : dict
        The run's `inst.param` values.
    stop : float or None
        The stop time, or None for the scenario's.
    timeout : float or None
        The run's wall-time limit.
    trajectory_dir : str or None
        Where to write the run's trajectory, `run_<id>.csv` (None: not kept).
    trajectory_every_s : float or None
        The trajectory's sampling interval, rounded to a multiple of the output interval.
    blocks, mappings : tuple of (str, str)
        The spec's block choices and mapping files (role or label, value), over the
        scenario's.
    """

    run: RunPoint
    scenario: str
    fmu_dir: str
    overrides: dict
    stop: float | None
    timeout: float | None
    trajectory_dir: str | None = None
    trajectory_every_s: float | None = None
    blocks: tuple[tuple[str, str], ...] = ()
    mappings: tuple[tuple[str, str], ...] = ()


class Trajectory(Observer):
    """Every n-th recorded row of a run (and its last), written to a CSV file when the run
    ends, floats as repr: a downsampled trajectory kept beside runs.csv.

    Parameters
    ----------
    path : Path
        The CSV file (written through a file moved into place).
    every : int
        Keep one recorded row in `every`.
    """

    def __init__(self, path: Path, every: int) -> None:
        self.path, self.every = Path(path), max(1, every)

    def start(self, system, columns: list[str]) -> None:
        self.columns, self.rows, self.seen, self.last = ["time", *columns], [], 0, None

    def record(self, row: list) -> None:
        if self.seen % self.every == 0:
            self.rows.append(list(row))
        self.seen += 1
        self.last = row

    def finish(self, result: RunResult) -> None:
        if self.last is not None and (not self.rows or self.rows[-1] != list(self.last)):
            self.rows.append(list(self.last))  # where the run ended (or failed)
        lines = [",".join(self.columns)] + [",".join(map(repr, r)) for r in self.rows]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with moved_into_place(self.path) as out:  # a full disk: the partial file removed
            out.write("\n".join(lines) + "\n")


def run_task(task: Task) -> dict:
    """One run in this process; its row of runs.csv (a failure is a row, never raised).

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict
        run_id, point, controller, the varied values, seed, status (completed / failed /
        diverged / timeout), end_time_s, message and the metrics.
    """
    logging.getLogger("quadcosim.fmu").setLevel(logging.CRITICAL + 1)  # the row tells
    run = task.run
    row = {"run_id": run.run_id, "point": run.point, "controller": run.controller,
           **run.values, "seed": run.seed}
    try:
        scenario, system = task_system(task)
        master = DeadlineMaster(system, scenario.algorithm, scenario.output_interval,
                                task.timeout, kept_instances())
        metrics = TrackingMetrics()
        observers = [LoopView(metrics, mapped_columns(scenario, Path(task.fmu_dir),
                                                      run.controller))]
        if task.trajectory_dir:
            every = round(task.trajectory_every_s / scenario.output_interval)
            observers.append(Trajectory(Path(task.trajectory_dir) / f"run_{run.run_id}.csv",
                                        every))
        with StuckRunGuard(task.timeout) as guard:
            result = master.run(observers)
    except Exception as error:  # refused before it ran: a row all the same
        row.update(status="failed", end_time_s=None, message=f"{type(error).__name__}: {error}")
        return row
    finally:
        forget_removed_resource_folders()
    if guard.fired:
        row.update(status="timeout", end_time_s=result.end_time,
                   message=f"stopped after the --timeout of {task.timeout:g} s wall time, in an "
                   f"FMU call that had not returned {STOP_SECONDS:g} s later ({result.message})")
        return row
    row.update(status=_status(result, master.timed_out), end_time_s=result.end_time,
               message=_message(result, master.timed_out, task.timeout))
    row.update(metrics.summary() or {})
    return row


def task_system(task: Task) -> tuple[Scenario, System]:
    """The scenario of `task` (its blocks and mappings over the file's) and the system it runs.

    Parameters
    ----------
    task : Task

    Returns
    -------
    tuple of (Scenario, System)
    """
    scenario = load_scenario(Path(task.scenario))
    scenario = replace(scenario, blocks={**scenario.blocks, **dict(task.blocks)},
                       mappings={**scenario.mappings, **dict(task.mappings)})
    return scenario, study_system(scenario, Path(task.fmu_dir), task.run.controller,
                                  task.overrides, task.stop)


def _status(result: RunResult, timed_out: bool) -> str:
    if timed_out and result.status == "interrupted":
        return "timeout"
    if result.ok:
        return "completed"
    return "diverged" if DIVERGED in result.message else "failed"


def _message(result: RunResult, timed_out: bool, timeout: float | None) -> str:
    if timed_out and result.status == "interrupted":
        return f"stopped after the --timeout of {timeout:g} s wall time"
    return result.message


def versions() -> dict[str, str]:
    """The versions a sweep ran with."""
    found = {"python": platform.python_version()}
    for package in ("quadcosim", "fmpy", "pythonfmu", "numpy", "dask", "distributed"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed"
    return found


def sweep_fmus(fmu_dir: Path, controllers: tuple[str, ...],
               blocks: dict[str, str] | None = None) -> dict[str, Path]:
    """The FMU file of every block and controller a sweep runs, by file name (by path for one
    given by path).

    Parameters
    ----------
    fmu_dir : Path
        Where the built-in blocks and controllers are.
    controllers : tuple of str
        The sweep's controllers (built-in names or FMU paths).
    blocks : dict of str to str, optional
        "plant", "reference", "disturbance" -> a built-in name or an FMU path.

    Returns
    -------
    dict of str to Path
        Name (as sweep.json records it) -> the FMU file.
    """
    given = blocks or {}
    files = {}
    for role, name in BLOCKS.items():
        if role in given and not is_built_in(role, given[role]):
            files[given[role]] = Path(given[role])
        else:
            files[name] = Path(fmu_dir) / name
    files.update({CONTROLLERS.get(c, c): controller_fmu(c, Path(fmu_dir)) for c in controllers})
    return files


def fmi_version_of(files: dict[str, Path]) -> str:
    """The FMI version of the FMUs `files` (sweep_fmus): "2.0", "3.0", or, for a loop mixing
    the two, "2.0 and 3.0" ("unknown" for a file that cannot be read).

    Parameters
    ----------
    files : dict of str to Path
        The FMUs, by name.

    Returns
    -------
    str
        Their FMI versions, distinct and sorted, joined by " and ".
    """
    versions = set()
    for path in files.values():
        try:
            versions.add(read_interface(path).fmi_version)
        except InterfaceError:
            versions.add("unknown")
    return " and ".join(sorted(versions))


def fmu_hashes(fmu_dir: Path, controllers: tuple[str, ...],
               blocks: dict[str, str] | None = None) -> dict[str, str]:
    """SHA-256 of every FMU a sweep runs, by file name (by path for one given by path)."""
    return {name: hashlib.sha256(path.read_bytes()).hexdigest()
            for name, path in sweep_fmus(fmu_dir, controllers, blocks).items()}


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


@dataclass
class Outcome:
    """What a sweep did: counts by status, wall time, throughput, and whether it was cut
    short by Ctrl-C."""

    counts: dict[str, int]
    wall_time_s: float
    runs_this_session: int
    interrupted: bool = False
    running_s: float = 0.0  # the wall time with the cluster up: its start-up and close left out

    @property
    def throughput(self) -> float:
        return self.runs_this_session / self.wall_time_s if self.wall_time_s > 0 else 0.0


def prepare(spec: SweepSpec, out_dir: Path, resume: bool) -> tuple[list[str], set[int]]:
    """The runs.csv columns and the run ids already in it; SweepError when `out_dir` holds a
    sweep and `resume` is off, or holds another sweep than `spec`."""
    columns = header(spec.varied)
    runs_path, sweep_path = out_dir / RUNS, out_dir / SWEEP
    if not runs_path.exists():
        return columns, set()
    if not resume:
        raise SweepError(f"{out_dir} holds a sweep already ({RUNS}); pass --resume to run what "
                         "it misses, or choose another --output")
    recorded = _read_json(sweep_path)
    if recorded.get("spec") != spec.source:
        raise SweepError(f"{out_dir} holds another sweep than this one (its {SWEEP} records "
                         "another spec): resume it with the same spec and options, or "
                         "choose another --output")
    if recorded.get("fmu_sha256") != fmu_hashes(spec.fmu_dir, spec.controllers, spec.blocks):
        raise SweepError(f"the FMUs in {spec.fmu_dir} differ from those {out_dir} was run "
                         f"with (fmu_sha256 in its sweep.json){_fmi_hint(recorded, spec)}: "
                         "its rows and new ones would not compare")
    found, rows = read_rows(runs_path)
    if found != columns:
        raise SweepError(f"{runs_path} has other columns than this sweep writes")
    rewrite_sorted(runs_path, columns, rows)  # drops a half-written last line
    return columns, {int(r["run_id"]) for r in rows}


def _fmi_hint(recorded: dict, spec: SweepSpec) -> str:
    """Where a resume takes other FMI versions than the sweep ran: what it ran, and the option
    that takes those again."""
    ran = recorded.get("fmi_version")
    now = fmi_version_of(sweep_fmus(spec.fmu_dir, spec.controllers, spec.blocks))
    if ran is None or ran == now:
        return ""
    advice = {"2.0": ": resume without --fmi 3", "3.0": ": resume with --fmi 3"}.get(ran, "")
    return f"; it ran FMI {ran} FMUs, these are FMI {now}{advice}"


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def run_sweep(spec: SweepSpec, out_dir: Path, cluster: Cluster, resume: bool = False,
              timeout: float | None = None, echo: Callable[[str], object] = print,
              progress: "Progress | None" = None,
              trajectory_every_s: float | None = None) -> Outcome:
    """Run every run of `spec` that `out_dir/runs.csv` does not hold yet.

    Parameters
    ----------
    spec : SweepSpec
        The validated sweep.
    out_dir : Path
        Where runs.csv and sweep.json go (made if need be).
    cluster : Cluster
        The Dask cluster to use.
    resume : bool
        Run only the run ids missing from an earlier, interrupted sweep of the same spec.
    timeout : float or None
        Each run's wall-time limit in seconds.
    echo : callable
        Where one-line messages go.
    progress : Progress or None
        The progress display (default: one on stderr).
    trajectory_every_s : float or None
        Keep each run's trajectory, one row every so many seconds, in
        out_dir/trajectories/run_<id>.csv (None: none kept).

    Returns
    -------
    Outcome

    Raises
    ------
    SweepError
        When the folder holds another sweep, or the scheduler cannot be reached.
    """
    out_dir = Path(out_dir)
    columns, done = prepare(spec, out_dir, resume)
    total = spec.run_count()
    pending = (r for r in spec.runs() if r.run_id not in done)
    first = next(pending, None)
    if first is not None:  # checked before the folder is made: a refusal leaves nothing
        shape = (_trajectory_shape(_task(spec, first, None, (None, trajectory_every_s)))
                 if trajectory_every_s else None)
        check_room(out_dir, total - len(done), len(columns), shape, trajectory_every_s)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # a file on the way, no permission
        raise SweepError(f"cannot make the output folder {out_dir}: "
                         f"{error.strerror or error}") from None
    started = clock.time()
    wall0 = clock.perf_counter()
    record = _record(spec, total, started)
    # The sessions before this one (a resume): those that ended, by Ctrl-C or normally.
    sessions = _read_json(out_dir / SWEEP).get("sessions", []) if resume else []
    write_json(out_dir / SWEEP, {**record, "state": "running", "sessions": sessions})
    writer = RunsWriter(out_dir / RUNS, columns)
    progress = progress or Progress(total, len(done))
    interrupted, running, stopped = False, _Stopwatch(), None
    try:
        if first is not None:  # else nothing to run: no cluster to start
            with cluster.client() as client:
                if link := _dashboard(client):
                    echo(f"Dask dashboard: {link}")
                with running:
                    kept = ((str((out_dir / TRAJECTORIES).resolve()), trajectory_every_s)
                            if trajectory_every_s else (None, None))
                    _drive(client, spec, itertools.chain([first], pending), timeout, writer,
                           progress, kept)
                _release_kept_instances(client)
    except KeyboardInterrupt:
        interrupted = True
    except (RunsWriteError, SchedulerLost) as error:  # the rows so far stay, whole
        stopped = error
    finally:
        writer.close()
        progress.close()
        rows = _settle(out_dir / RUNS, columns)
    wall = clock.perf_counter() - wall0
    counts = {s: sum(1 for r in rows if r["status"] == s) for s in STATUSES}
    outcome = Outcome(counts, wall, len(rows) - len(done), interrupted, running.seconds)
    sessions.append({"started": started, "wall_time_s": wall, "running_s": running.seconds,
                     "runs": outcome.runs_this_session,
                     "throughput_runs_per_s": outcome.throughput,
                     "cluster": cluster.scheduler or f"LocalCluster of "
                     f"{cluster.workers or os.cpu_count()} single-threaded processes"})
    state = "stopped" if stopped else "interrupted" if interrupted else "finished"
    with contextlib.suppress(OSError):  # a full disk: runs.csv is the record
        write_json(out_dir / SWEEP, {
            **record, "state": state, "runs_recorded": len(rows), "counts": counts,
            "wall_time_s": sum(s["wall_time_s"] for s in sessions),
            "throughput_runs_per_s": outcome.throughput, "sessions": sessions})
    if stopped:
        raise stopped
    return outcome


def _settle(path: Path, columns: list[str]) -> list[dict]:
    """runs.csv's whole rows, the file sorted by run id where the disk has room for a copy
    (else left in the order the runs ended, which --resume sorts)."""
    _, rows = read_rows(path)
    with contextlib.suppress(OSError):
        rewrite_sorted(path, columns, rows)
    return rows


class _Stopwatch:
    """The seconds spent inside its `with` blocks."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self) -> "_Stopwatch":
        self._start = clock.perf_counter()
        return self

    def __exit__(self, *_exc) -> None:
        self.seconds += clock.perf_counter() - self._start


def _record(spec: SweepSpec, total: int, started: float) -> dict:
    return {"spec": spec.source, "runs": total, "controllers": list(spec.controllers),
            "varied": spec.varied, "metrics": metric_names(), "scenario": str(spec.scenario),
            "fmu_dir": str(spec.fmu_dir.resolve()), "versions": versions(),
            "fmu_sha256": fmu_hashes(spec.fmu_dir, spec.controllers, spec.blocks),
            "fmi_version": fmi_version_of(sweep_fmus(spec.fmu_dir, spec.controllers,
                                                     spec.blocks)),
            "platform": f"{platform.system()} {platform.machine()}", "started": started}


def _dashboard(client) -> str | None:
    try:
        import bokeh  # noqa: F401  (the dashboard is up only with it)
    except ImportError:
        return None
    return client.dashboard_link


def _drive(client, spec: SweepSpec, pending, timeout: float | None, writer: RunsWriter,
           progress: "Progress", kept: tuple[str | None, float | None]) -> None:
    """Submit the pending runs a window at a time, and write each row as its run ends."""
    threads = max(1, sum(client.nthreads().values()))
    window = threads * IN_FLIGHT_PER_THREAD

    def submit(run: RunPoint):
        task = _task(spec, run, timeout, kept)
        future = client.submit(run_task, task, key=f"quadcosim-sweep-run-{run.run_id}-"
                               f"{os.getpid()}-{clock.monotonic_ns()}", pure=False)
        runs[future] = run
        return future

    runs: dict = {}
    address = client.scheduler.address
    for run in _take(pending, window):
        submit(run)
    progress.running(len(runs), threads)
    while runs:
        for future in _ended(client, list(runs), address):
            row = _row_of(future, runs.pop(future))
            writer.append(row)
            for nxt in _take(pending, 1):
                submit(nxt)
            progress.finished(row["status"])
            future.release()
        progress.running(len(runs))


def _ended(client, futures: list, address: str) -> set:
    """The futures among `futures` that have ended, once one has; SchedulerLost when the
    client has lost its scheduler (Dask then cancels every future, or closes the client)."""
    from distributed import wait

    while True:
        try:
            done, _ = wait(futures, timeout=LIVENESS_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except Exception:  # the client closed under the wait; anything else is a bug
            if client.status == "running":
                raise
            done = set()
        if client.status not in ("running", "connecting") or any(
                f.status == "cancelled" for f in done):
            raise SchedulerLost(f"lost the Dask scheduler {address} with "
                                f"{len(futures)} runs in flight (not recorded): start it "
                                "again, then run the same command with --resume")
        if done:
            return done


def _task(spec: SweepSpec, run: RunPoint, timeout: float | None,
          kept: tuple[str | None, float | None]) -> Task:
    return Task(run, str(Path(spec.scenario).resolve()), str(spec.fmu_dir.resolve()),
                spec.overrides(run), spec.stop_time, timeout, *kept,
                tuple(spec.blocks.items()), tuple(spec.mappings.items()))


def _trajectory_shape(task: Task) -> tuple[int, int]:
    """Rows and columns of a kept trajectory of `task`'s system (its FMUs read, not loaded)."""
    scenario, system = task_system(task)
    master = Master(system, scenario.algorithm, scenario.output_interval)
    stop = system.experiment.stop - system.experiment.start
    return trajectory_shape(stop, scenario.output_interval, task.trajectory_every_s,
                            1 + len(master.columns))


def _release_kept_instances(client) -> None:
    """Have every worker free the FMU instances it kept (none of its runs is left running).
    Best effort: a worker that cannot be reached frees them when its process ends."""
    try:
        client.run(release_instances)
    except Exception as error:  # a worker gone meanwhile
        logging.getLogger(__name__).debug("releasing kept instances: %s", error)


def _take(iterator, n: int) -> list:
    out = []
    for item in iterator:
        out.append(item)
        if len(out) == n:
            break
    return out


def _row_of(future, run: RunPoint) -> dict:
    """The row a finished task returned, or the failed row of a task whose worker died (a
    KilledWorker once Dask's retry is spent) or that could not run at all."""
    if future.status == "finished":
        return future.result()
    error = future.exception()
    kind = type(error).__name__
    why = (f"the worker process running it died, and again on the retry ({error})"
           if kind == "KilledWorker" else f"{kind}: {error}")
    return {"run_id": run.run_id, "point": run.point, "controller": run.controller,
            **run.values, "seed": run.seed, "status": "failed", "end_time_s": None,
            "message": why}


class Progress:
    """Done / failed / running counts, runs per second and an ETA on stderr: redrawn in place
    twice a second on a terminal, else one line every 30 s.

    Parameters
    ----------
    total : int
        Runs in the sweep.
    already : int
        Runs recorded before this session (a resume).
    stream : file, optional
        Where to write (default sys.stderr).
    """

    def __init__(self, total: int, already: int = 0, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every = PROGRESS_EVERY_S[0] if self.tty else PROGRESS_EVERY_S[1]
        self.total, self.done, self.failed, self.in_flight = total, already, 0, 0
        self.threads = None  # the cluster's worker threads, once known
        self.already, self.start, self.shown = already, clock.perf_counter(), 0.0

    def running(self, n: int, threads: int | None = None) -> None:
        """`n` runs submitted and not ended, of which at most `threads` run at a time."""
        self.in_flight = n
        self.threads = threads or self.threads

    def finished(self, status: str) -> None:
        self.done += 1
        self.failed += status != "completed"
        now = clock.perf_counter()
        if now - self.shown >= self.every or self.done == self.total:
            self.shown = now
            self._show(now)

    def line(self, now: float) -> str:
        elapsed = now - self.start
        rate = (self.done - self.already) / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = _duration(left / rate) if rate > 0 else "?"
        return (f"sweep: {self.done}/{self.total} done ({self.failed} not completed), "
                f"{self._running_text()}, {rate:.2f} runs/s, ETA {eta}")

    def _running_text(self) -> str:
        if self.threads is None:
            return f"{self.in_flight} in flight"
        running = min(self.in_flight, self.threads)
        queued = self.in_flight - running
        return f"{running} running" + (f", {queued} queued" if queued else "")

    def _show(self, now: float) -> None:
        text = self.line(now)
        self.stream.write(f"\r{text}   " if self.tty else f"{text}\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    minutes, secs = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"
