"""A sweep's client: it submits the runs to the cluster (sweep.cluster) as tasks
(sweep.task), a bounded number in flight (a few per worker thread), writes each row as its run
ends (sweep.results), shows the progress (sweep.progress), records where the rows come from
(sweep.provenance), and at the end sorts runs.csv by run id, so that an interrupted and
resumed sweep ends with the file an uninterrupted one writes. A full disk or a lost scheduler
stops it with every whole row kept (sweep.errors).
"""

import contextlib
import itertools
import json
import os
import time as clock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from quadcosim.orchestrator.engine.master import Master
from quadcosim.orchestrator.studies.room import check_room, trajectory_shape
from quadcosim.orchestrator.studies.sweep.cluster import (
    Cluster,
    dashboard_link,
    release_kept_instances,
)
from quadcosim.orchestrator.studies.sweep.errors import SchedulerLost, SweepError
from quadcosim.orchestrator.studies.sweep.progress import Progress
from quadcosim.orchestrator.studies.sweep.provenance import (
    fmi_version_of,
    fmu_hashes,
    sweep_fmus,
    sweep_record,
)
from quadcosim.orchestrator.studies.sweep.results import (
    RUNS,
    STATUSES,
    SWEEP,
    RunsWriteError,
    RunsWriter,
    header,
    read_rows,
    rewrite_sorted,
    write_json,
)
from quadcosim.orchestrator.studies.sweep.spec import RunPoint, SweepSpec
from quadcosim.orchestrator.studies.sweep.task import Task, run_task, task_system

IN_FLIGHT_PER_THREAD = 4  # enough to keep a worker busy between two answers of the client
LIVENESS_S = 2.0  # how often a client waiting for rows looks whether it still has a scheduler
TRAJECTORIES = "trajectories"  # the folder of the kept trajectories, in the sweep's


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
    record = sweep_record(spec, total, started)
    # The sessions before this one (a resume): those that ended, by Ctrl-C or normally.
    sessions = _read_json(out_dir / SWEEP).get("sessions", []) if resume else []
    write_json(out_dir / SWEEP, {**record, "state": "running", "sessions": sessions})
    writer = RunsWriter(out_dir / RUNS, columns)
    progress = progress or Progress(total, len(done))
    interrupted, running, stopped = False, _Stopwatch(), None
    try:
        if first is not None:  # else nothing to run: no cluster to start
            with cluster.client() as client:
                if link := dashboard_link(client):
                    echo(f"Dask dashboard: {link}")
                with running:
                    kept = ((str((out_dir / TRAJECTORIES).resolve()), trajectory_every_s)
                            if trajectory_every_s else (None, None))
                    _drive(client, spec, itertools.chain([first], pending), timeout, writer,
                           progress, kept)
                release_kept_instances(client)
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


