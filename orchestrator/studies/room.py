"""Room on the disk for what a run or a sweep writes, checked before it starts.

A run's results.csv grows with its stop time over its output interval; a sweep's runs.csv
takes about a kilobyte and a half per run, and its kept trajectories (`--keep-trajectories`)
far more. A run or a sweep left overnight must not fill the disk its folder is on. The
estimates count every value at its longest repr (24 characters and a comma), so they err on
the large side.
"""

import math
import shutil
from collections.abc import Sequence
from pathlib import Path

from quadcosim.errors import SetupError

VALUE_BYTES = 25  # the longest float repr, -1.2345678901234567e-300, and its comma
HEADROOM = 0.9  # of the free space a sweep may plan to take: the rest for everything else


class DiskRoomError(SetupError):
    """A run or a sweep would write more than its output folder's disk has free (exit 2)."""


def planned_bytes(runs: int, runs_columns: int, trajectory: tuple[int, int] | None) -> int:
    """The bytes `runs` more rows of runs.csv and their trajectories take at most.

    Parameters
    ----------
    runs : int
        Runs still to run.
    runs_columns : int
        Columns of runs.csv.
    trajectory : tuple of (int, int) or None
        Rows and columns of one kept trajectory (None: none kept).

    Returns
    -------
    int
    """
    per_run = runs_columns * VALUE_BYTES
    if trajectory:
        rows, columns = trajectory
        per_run += (rows + 1) * columns * VALUE_BYTES
    return runs * per_run


def trajectory_shape(stop: float, output_interval: float, every_s: float,
                     columns: int) -> tuple[int, int]:
    """Rows and columns of one kept trajectory: one recorded row in round(every_s /
    output_interval), and the row where the run ended.

    Parameters
    ----------
    stop : float
        The runs' stop time in s.
    output_interval : float
        The scenario's output interval in s.
    every_s : float
        The trajectory's sampling interval in s.
    columns : int
        Recorded columns, time included.

    Returns
    -------
    tuple of (int, int)
    """
    recorded = math.floor(stop / output_interval + 1e-9) + 1
    every = max(1, round(every_s / output_interval))
    return math.ceil(recorded / every) + 1, columns


def check_room(folder: Path, runs: int, runs_columns: int,
               trajectory: tuple[int, int] | None, every_s: float | None) -> None:
    """Refuse a sweep that would take more than HEADROOM of the free space at `folder`.

    Parameters
    ----------
    folder : Path
        The sweep's output folder (or where it will be made).
    runs, runs_columns, trajectory
        As for planned_bytes.
    every_s : float or None
        The --keep-trajectories interval, named in the message.

    Raises
    ------
    DiskRoomError
        Naming what would be written, what is free, and a --keep-trajectories that fits.
    """
    free = shutil.disk_usage(_existing(folder)).free
    need = planned_bytes(runs, runs_columns, trajectory)
    if need <= HEADROOM * free:
        return
    what = f"{runs:,} runs would write up to {_size(need)} into {folder}"
    if trajectory:
        rows, columns = trajectory
        what += (f" (--keep-trajectories {every_s:g}: {rows:,} rows of {columns} columns per "
                 "run)")
    fix = "free space, or write the sweep to another disk"
    if trajectory:
        fix = _fitting_interval(free, runs, runs_columns, trajectory, every_s) + ", " + fix
    raise DiskRoomError(f"{what}, and its disk has {_size(free)} free: {fix}")


def check_run_room(folder: Path, stop_s: float, step: float, output_interval: float,
                   columns: Sequence[int], reclaimed: int = 0,
                   interval_option: str = "--output-interval") -> None:
    """Refuse runs whose results.csv files would take more than HEADROOM of the free space.

    Parameters
    ----------
    folder : Path
        The runs' output folder (or where it will be made).
    stop_s : float
        The simulated time from start to stop, in s.
    step : float
        The communication step in s (an output interval is a whole number of them).
    output_interval : float
        Seconds between recorded rows.
    columns : sequence of int
        Recorded columns of each run, time included (one entry: one run; a study's runs
        write at the same time).
    reclaimed : int
        Bytes the runs free before they write (earlier results.csv files they replace).
    interval_option : str
        Where the user sets the output interval, named in the message.

    Raises
    ------
    DiskRoomError
        Naming the size, the free space and an output interval that would fit.
    """
    free = shutil.disk_usage(_existing(folder)).free + reclaimed
    rows = math.floor(stop_s / output_interval + 1e-9) + 1
    need = (rows + 1) * sum(columns) * VALUE_BYTES
    if need <= HEADROOM * free:
        return
    fitting = math.ceil(output_interval * need / (HEADROOM * free) / step) * step
    runs = "a run" if len(columns) == 1 else f"{len(columns)} runs"
    shape = (f"{rows:,} rows of {columns[0]} columns" if len(columns) == 1
             else f"{rows:,} rows each, of {', '.join(map(str, columns))} columns")
    raise DiskRoomError(
        f"{runs} of {stop_s:g} s recorded every {output_interval:g} s would write up to "
        f"{_size(need)} of results.csv ({shape}) into {folder}, and its disk has "
        f"{_size(free)} free: record less often ({interval_option} "
        f"{float(f'{fitting:.12g}'):g} or more), a shorter --stop-time, or another --output")


def _rounded_up(x: float) -> float:
    """`x` rounded up to two significant figures (a figure that fits, shown plainly)."""
    return float(f"{x * 1.05:.2g}")


def _fitting_interval(free: int, runs: int, runs_columns: int, trajectory: tuple[int, int],
                      every_s: float) -> str:
    """'give --keep-trajectories S' with an S whose trajectories fit, or leave them out."""
    rows, columns = trajectory
    budget = HEADROOM * free - planned_bytes(runs, runs_columns, None)
    fitting_rows = budget / (runs * columns * VALUE_BYTES) - 2
    if fitting_rows < 2:
        return "leave --keep-trajectories out"
    return f"give --keep-trajectories {_rounded_up(every_s * rows / fitting_rows):g} or more"


def _existing(folder: Path) -> Path:
    """`folder`, or its nearest ancestor that exists (the disk it will be made on)."""
    folder = Path(folder).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def _size(n: float) -> str:
    if n < 1000:
        return f"{n:.0f} B"
    for unit in ("kB", "MB", "GB"):
        n /= 1000
        if n < 1000:
            return f"{n:.1f} {unit}"
    return f"{n / 1000:.1f} TB"
