"""A sweep's files: runs.csv, appended row by row as runs finish, and sweep.json.

runs.csv has one row per run: run_id, point, controller, every varied inst.param (empty where
the parameter is not the controller's), seed, status, end_time_s, message, then every metric
of a run's summary.json under the same name (empty where the run gave none). Floats are
written as Python's repr, so a value read back is the value computed. Each row is flushed as
it is written: a killed sweep loses only its runs in flight, and at most a last line cut in
half, which `read_rows` leaves out (that run is then missing, and `--resume` runs it again).
"""

import contextlib
import csv
import io
import json
import os
from pathlib import Path

from quadcosim.errors import RunFailure
from quadcosim.orchestrator.studies.metrics import POSE, REFERENCE, TrackingMetrics

RUNS = "runs.csv"
SWEEP = "sweep.json"
LEAD = ("run_id", "point", "controller")
OUTCOME = ("seed", "status", "end_time_s", "message")
STATUSES = ("completed", "failed", "diverged", "timeout")


def metric_names() -> list[str]:
    """The names of the metrics of summary.json, in its order (those of TrackingMetrics on a
    loop that records the rotor commands and the saturation count, as the paper loop does)."""
    columns = ([f"plant.{n}" for n in POSE] + [f"reference.{n}" for n in REFERENCE]
               + [f"plant.Omega2_applied_{i}" for i in range(1, 5)] + ["plant.saturated_steps"])
    observer = TrackingMetrics(hover_omega2=1.0)
    observer.start(None, ["time", *columns])
    observer.record([0.0] * (1 + len(columns)))
    return list(observer.summary())


def header(varied: list[str]) -> list[str]:
    """The columns of runs.csv for a sweep varying `varied`."""
    return [*LEAD, *varied, *OUTCOME, *metric_names()]


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def encode(row: dict, columns: list[str]) -> str:
    """One runs.csv line (with its newline) of `row`."""
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow([_cell(row.get(c)) for c in columns])
    return out.getvalue()


class RunsWriteError(RunFailure):
    """runs.csv could not be written (a full disk, a size limit): the sweep stops, the rows
    written before it kept whole (exit 1)."""


class RunsWriter:
    """Appends rows to runs.csv, each written to the operating system as it comes (no buffer
    in this process), so a killed sweep loses only its runs in flight.

    Parameters
    ----------
    path : Path
        The runs.csv file; its header is written when it is new or empty. Not followed
        through a symbolic link.
    columns : list of str
        The columns (`header`).
    """

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path, self.columns, self.rows = Path(path), columns, 0
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW
                          | os.O_CLOEXEC, 0o644)
        self.size = os.fstat(self.fd).st_size
        if self.size == 0:
            self._write(encode(dict(zip(columns, columns)), columns))

    def append(self, row: dict) -> None:
        """Write one run's row.

        Raises
        ------
        RunsWriteError
            When the disk takes no more: the file is cut back to its last whole row.
        """
        self._write(encode(row, self.columns))
        self.rows += 1

    def _write(self, text: str) -> None:
        data = text.encode("utf-8")
        written = 0
        try:
            while written < len(data):
                written += os.write(self.fd, memoryview(data)[written:])
        except OSError as error:
            os.ftruncate(self.fd, self.size)  # the row that did not fit, left out whole
            raise RunsWriteError(
                f"cannot write {self.path}: {error.strerror or error}; the sweep stops with "
                f"the {self.rows} rows of this session written before kept: make room, then "
                "run the same command with --resume") from None
        self.size += len(data)

    def close(self) -> None:
        os.close(self.fd)


def read_rows(path: Path) -> tuple[list[str], list[dict]]:
    """The header and the whole rows of a runs.csv (a last line cut short left out).

    Parameters
    ----------
    path : Path
        The runs.csv file.

    Returns
    -------
    tuple of (list of str, list of dict)
        The columns and one {column: text} per complete row.
    """
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]  # the line being written when the sweep was killed
    reader = csv.reader(io.StringIO(text))
    columns = next(reader, [])
    rows = [dict(zip(columns, cells)) for cells in reader if len(cells) == len(columns)]
    return columns, rows


def rewrite_sorted(path: Path, columns: list[str], rows: list[dict]) -> None:
    """runs.csv again, whole, with `rows` sorted by run id (one row per id, the last kept),
    through a file moved into place (never a half-written runs.csv).

    Raises
    ------
    OSError
        When the disk takes no copy (the partial file removed, runs.csv left as it was).
    """
    unique = {int(r["run_id"]): r for r in rows}
    with moved_into_place(Path(path)) as out:
        out.write(encode(dict(zip(columns, columns)), columns))
        for run_id in sorted(unique):
            out.write(encode(unique[run_id], columns))


def write_json(path: Path, data: dict) -> None:
    """`data` as indented JSON in `path`, through a file moved into place.

    Raises
    ------
    OSError
        As rewrite_sorted.
    """
    with moved_into_place(Path(path)) as out:
        out.write(json.dumps(data, indent=2, default=str) + "\n")


@contextlib.contextmanager
def moved_into_place(path: Path):
    """A text file written beside `path` and moved over it when whole, or removed.

    Parameters
    ----------
    path : Path
        The file to write.

    Returns
    -------
    context manager
        Gives the open text file.
    """
    partial = path.with_name(f".{path.name}.part")
    try:
        with open(partial, "w", encoding="utf-8", newline="") as out:
            yield out
            out.flush()
            os.fsync(out.fileno())
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
