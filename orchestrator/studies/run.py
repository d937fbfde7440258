"""One run of a system into an output folder: checks, master, results.csv, summary.json.

This is the Python API behind `quadcosim run`:

    from quadcosim.orchestrator.studies.run import run_system
    outcome = run_system(system, "results/idapbc")
    outcome.data["plant.z"]      # numpy structured array, one field per column
"""

import hashlib
import json
import os
import platform
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from pathlib import Path

import numpy as np

from quadcosim.errors import RunError
from quadcosim.orchestrator.engine.checks import system_notes
from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.master import Master, Observer, RunResult
from quadcosim.orchestrator.engine.recorder import (
    CsvRecorder,
    MemoryRecorder,
    Progress,
    read_results,
)
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.folder_lock import folder_lock
from quadcosim.orchestrator.studies.metrics import TrackingMetrics
from quadcosim.orchestrator.studies.room import check_run_room


@dataclass
class Outcome:
    """What `run_system` made of a run.

    Attributes
    ----------
    result : RunResult
        How the run ended.
    metrics : dict or None
        The tracking metrics (`TrackingMetrics.summary()`); None for a system without a
        reference.
    summary : dict
        What summary.json holds.
    output_dir : Path
        The folder of results.csv and summary.json.
    memory : MemoryRecorder or None
        The rows in memory, when they were kept (`keep_in_memory`).
    """

    result: RunResult
    metrics: dict | None
    summary: dict
    output_dir: Path
    memory: MemoryRecorder | None

    @property
    def data(self) -> np.ndarray:
        """Every recorded row as a structured array (from memory if kept, else results.csv).

        One float64 field per column (`outcome.data["plant.z"]`).
        """
        if self.memory is not None:
            return self.memory.data
        return read_results(self.output_dir / "results.csv")


@cache  # importlib.metadata scans site-packages: ~20 ms, once per process is enough
def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("quadcosim", "fmpy", "pythonfmu", "numpy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def summarize(system: System, result: RunResult, metrics: dict | None, algorithm: str,
              output_interval: float) -> dict:
    experiment = system.experiment
    simulated = result.end_time - experiment.start
    return {
        "system": system.name,
        "status": result.status,
        "message": result.message,
        "terminated_by": result.terminated_by or None,  # an FMU that ended the run itself
        "notes": system_notes(system),
        "settings": {"algorithm": algorithm, "start_time": experiment.start,
                     "stop_time": experiment.stop, "step": experiment.step,
                     "output_interval": output_interval},
        "components": {c.name: {"fmu": Path(c.fmu).name, "guid": result.guids.get(c.name),
                                "sha256": _sha256(c.fmu), "parameters": c.parameters,
                                "parameters_as_run": read_interface(c.fmu).parameters_as_run(
                                    c.parameters)}
                       for c in system.components},
        "end_time": result.end_time,
        "steps": result.steps,
        "wall_time_s": result.wall_time,
        "real_time_factor": simulated / result.wall_time if result.wall_time > 0 else None,
        "versions": dict(_versions()),
        "platform": f"{platform.system()} {platform.machine()}",
        "metrics": metrics,
    }


def run_system(system: System, output_dir: Path, algorithm: str = "gauss-seidel",
               output_interval: float = 0.01, record: list[str] | None = None,
               progress: bool = False, keep_in_memory: bool = False,
               observers: Sequence[Observer] = ()) -> Outcome:
    """Check and run a system into an output folder: results.csv, summary.json, metrics.

    The Python API behind `quadcosim run`. The results of an earlier run in the folder are
    removed before it starts; summary.json is written when the run ends (a folder without one
    holds a run that did not end normally).

    Parameters
    ----------
    system : System
        The system to run.
    output_dir : Path
        The folder for results.csv and summary.json, made if missing.
    algorithm : str
        "gauss-seidel" (default) or "jacobi".
    output_interval : float
        Seconds between recorded rows, a whole number of steps; default 0.01.
    record : list of str, optional
        The `instance.variable` names to record; default every output.
    progress : bool
        Show a progress line (simulated time, real-time factor, ETA) on stderr.
    keep_in_memory : bool
        Keep the rows in memory as well (`Outcome.data` then reads no file).
    observers : sequence of Observer
        More observers, handed every row after the CSV recorder and the metrics.

    Returns
    -------
    Outcome
        The run's result, metrics and summary, possibly of a failed or interrupted run.

    Raises
    ------
    SystemCheckError
        When the static checks find problems (nothing written then).
    DiskRoomError
        When results.csv would take more than 90 % of the free space of the folder's disk.
    FolderInUseError
        When another live run or study holds the output folder.
    RunError
        When the run cannot start otherwise: a bad setting (`Master`'s), or an output folder
        that cannot be made.
    """
    master = Master(system, algorithm, output_interval, record)  # checks: nothing written yet
    output_dir = Path(output_dir)
    experiment = system.experiment
    check_run_room(output_dir, experiment.stop - experiment.start, experiment.step,
                   output_interval, [1 + len(master.columns)],
                   size_of(output_dir / "results.csv"))
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # a file there, no permission
        raise RunError(f"cannot make the output folder {output_dir}: "
                       f"{error.strerror or error}") from None
    with folder_lock(output_dir, "quadcosim run"):  # FolderInUseError: another run writes there
        for earlier in ("results.csv", "summary.json"):  # an earlier run's would mix with ours
            earlier_file = output_dir / earlier
            if earlier_file.is_symlink() or earlier_file.is_file():  # a link: not followed
                earlier_file.unlink()
        return _run_in(master, system, output_dir, algorithm, output_interval, keep_in_memory,
                       observers, progress)


def size_of(path: Path) -> int:
    """The size of the regular file `path` in bytes (0: none there, or a link).

    Parameters
    ----------
    path : Path

    Returns
    -------
    int
    """
    try:
        return path.lstat().st_size if path.is_file() else 0
    except OSError:
        return 0


def _run_in(master: Master, system: System, output_dir: Path, algorithm: str,
            output_interval: float, keep_in_memory: bool, observers: Sequence[Observer],
            progress: bool) -> Outcome:
    """The run into its (locked) output folder."""
    metrics = TrackingMetrics()
    memory = MemoryRecorder() if keep_in_memory else None
    summary = SummaryWriter(output_dir / "summary.json", system, metrics, algorithm,
                            output_interval)
    everyone = [CsvRecorder(output_dir / "results.csv"), metrics, *observers]
    everyone += [memory] if memory else []
    everyone += [Progress(system.name)] if progress else []
    result = master.run([*everyone, summary])  # the summary last: it tells what all made of it
    return Outcome(result, metrics.summary(), summary.summary, output_dir, memory)


class SummaryWriter(Observer):
    """summary.json, written whole when the run ends, inside the master's run (a Ctrl-C
    pressed while the run winds up cannot lose it) and after every other observer finished
    (it tells what they made of the run). A folder without one holds a run that did not end
    normally."""

    def __init__(self, path: Path, system: System, metrics: TrackingMetrics, algorithm: str,
                 output_interval: float) -> None:
        self.path, self.system, self.metrics = Path(path), system, metrics
        self.algorithm, self.output_interval = algorithm, output_interval
        self.summary: dict = {}

    def finish(self, result: RunResult) -> None:
        try:
            self.summary = summarize(self.system, result, self.metrics.summary(),
                                     self.algorithm, self.output_interval)
            _write_whole(self.path, json.dumps(self.summary, indent=2, default=_plain) + "\n")
        except Exception as error:  # a full disk, most likely; the run's own failure comes first
            why = (error.strerror if isinstance(error, OSError) and error.strerror
                   else f"{type(error).__name__}: {error}")
            result.status = "failed"
            result.message = "; ".join(filter(None, (result.message,
                                                     f"writing {self.path} failed: {why}")))
            self.summary = {**self.summary, "system": self.system.name,
                            "status": result.status, "message": result.message}


def _plain(value: object) -> object:
    """A value json cannot write as it is: a numpy scalar (a parameter given from numpy)."""
    return value.item() if hasattr(value, "item") else str(value)


def _write_whole(path: Path, text: str) -> None:
    """`text` into `path` through a file moved into place: never a truncated summary, a power
    cut included (the data reach the disk before the name does)."""
    partial = path.with_name(f".{path.name}.part")
    try:
        with open(partial, "w", encoding="utf-8") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def interactive() -> bool:
    return sys.stderr.isatty()
