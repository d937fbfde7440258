"""One run of a sweep, in a worker process: the task's plain data, the run through the
project's engine (the loop `quadcosim study` builds, the same Master and TrackingMetrics as
`quadcosim run`) and its row of runs.csv. A failure is a row, never raised. A worker keeps
its FMU instances from run to run (sweep.worker, engine.reuse), which gives the rows fresh
instances give.
"""

import logging
import time as clock
from dataclasses import dataclass, replace
from pathlib import Path

from quadcosim.orchestrator.engine.fmu import forget_removed_resource_folders
from quadcosim.orchestrator.engine.interrupts import STOP_SECONDS
from quadcosim.orchestrator.engine.master import Master, Observer, RunResult
from quadcosim.orchestrator.engine.reuse import InstanceKeeper
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.batch import study_system
from quadcosim.orchestrator.studies.loop_columns import LoopView
from quadcosim.orchestrator.studies.metrics import TrackingMetrics
from quadcosim.orchestrator.studies.scenarios import Scenario, load_scenario, mapped_columns
from quadcosim.orchestrator.studies.sweep.results import moved_into_place
from quadcosim.orchestrator.studies.sweep.spec import RunPoint
from quadcosim.orchestrator.studies.sweep.stuck import StuckRunGuard
from quadcosim.orchestrator.studies.sweep.worker import kept_instances

DIVERGED = "left the model's domain"  # the plant's Discard: the state left where it is defined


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
