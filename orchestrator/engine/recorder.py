"""Observers of a run: the CSV stream, the in-memory array, the progress line (the tracking
metrics are observed in studies/metrics.py, summary.json is written by studies/run.py).
Each sees only the rows the master hands it (libcosim's observer idea)."""

import itertools
import math
import os
import subprocess
import sys
import threading
import time as clock
from array import array
from pathlib import Path
from typing import TextIO

import numpy as np

from quadcosim.errors import SetupError
from quadcosim.orchestrator.engine.master import Observer, RunResult
from quadcosim.orchestrator.engine.system import System

WRITER = Path(__file__).with_name("csv_writer.py")
# Bytes per send by default: half of a Linux pipe's 64 KiB, so that a send fits beside what the
# writer has not read yet instead of waiting for it to format (an 8-vehicle row is 3 KB).
SEND_BYTES = 1 << 15


class CsvRecorder(Observer):
    """An observer that streams the rows to a results.csv file.

    The header is `time,<instance>.<variable>,...`, the values have 17 significant digits
    (they read back exactly). The formatting runs in a child process (csv_writer.py) fed with
    the raw float64 rows at least every `flush_seconds` of wall time, which writes and flushes
    each batch: a crash of the run keeps what was sent, the master's own cost per row is an
    array append.

    Parameters
    ----------
    path : Path
        The CSV file; its folder is made if missing, a file there is replaced.
    flush_seconds : float
        The longest wall time rows wait before they are sent to the writer; default 1.
    batch_rows : int, optional
        Rows per send; default as many as fit in SEND_BYTES.
    """

    def __init__(self, path: Path, flush_seconds: float = 1.0,
                 batch_rows: int | None = None) -> None:
        self.path, self.flush_seconds, self.batch_rows = Path(path), flush_seconds, batch_rows
        self.rows = 0
        self.writer: subprocess.Popen | None = None
        # A stop signal's watchdog may finish the recorder from its thread while the run's
        # thread still records (interrupts.NotedInterrupt): one at a time, no row lost.
        self._sending = threading.Lock()

    def start(self, system: System, columns: list[str]) -> None:
        """Write the header and start the writer process.

        Parameters
        ----------
        system : System
            The system being run.
        columns : list of str
            The recorded columns after "time".
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Not through a symbolic link: one planted as results.csv would have its target written.
        header = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        with open(header, "w", encoding="utf-8") as out:
            out.write(",".join(["time", *columns]) + "\n")
        width = len(columns) + 1
        rows = self.batch_rows if self.batch_rows is not None else SEND_BYTES // (8 * width)
        self.batch_values = width * max(1, rows)
        self.batch = array("d")
        self.last_send = clock.monotonic()
        # Its own session: a Ctrl-C meant for the run does not stop the writer mid-batch.
        self.writer = subprocess.Popen(
            [sys.executable, "-I", "-S", str(WRITER), str(self.path), str(len(columns) + 1)],
            stdin=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)

    def record(self, row: list) -> None:
        """Queue a row, sending the batch to the writer when it is full or due.

        Parameters
        ----------
        row : list of float
            The time, then one value per column.

        Raises
        ------
        OSError
            When the writer has stopped (a full disk); the message gives its last word.
        """
        with self._sending:
            self.batch.fromlist(row)  # half the time of extend() for a list (measured)
            self.rows += 1
            if (len(self.batch) >= self.batch_values
                    or clock.monotonic() - self.last_send >= self.flush_seconds):
                self._send()

    def _send(self) -> None:
        try:
            self.writer.stdin.write(self.batch)
            self.writer.stdin.flush()
        except BrokenPipeError:
            raise OSError(f"writing {self.path} failed: {self._writer_error()}") from None
        del self.batch[:]
        self.last_send = clock.monotonic()

    def finish(self, result: RunResult) -> None:
        """Send the last rows and wait until the writer has written them.

        Parameters
        ----------
        result : RunResult
            How the run ended (the rows are written whatever the outcome).

        Raises
        ------
        OSError
            When the writer failed (a full disk); the message gives its last word.
        """
        if self.writer is None:
            return
        with self._sending:
            self._finish_writer()

    def _finish_writer(self) -> None:
        try:
            if self.writer.poll() is None:
                self._send()
            self.writer.stdin.close()
            if self.writer.wait() != 0:
                raise OSError(f"writing {self.path} failed: {self._writer_error()}")
        finally:
            self.writer.stderr.close()

    def _writer_error(self) -> str:
        self.writer.wait()
        text = self.writer.stderr.read().decode("utf-8", "replace").strip()
        return text.splitlines()[-1] if text else f"writer exit status {self.writer.returncode}"


class MemoryRecorder(Observer):
    """An observer that keeps every row in memory.

    Attributes
    ----------
    columns : list of str
        "time", then the recorded columns.
    rows : list of list of float
        The rows as the master handed them.
    """

    def __init__(self) -> None:
        self.columns, self.rows = ["time"], []

    def start(self, system: System, columns: list[str]) -> None:
        """Forget the rows of an earlier run and take this run's columns.

        Parameters
        ----------
        system : System
            The system being run.
        columns : list of str
            The recorded columns after "time".
        """
        self.columns = ["time", *columns]
        self.rows: list[list] = []

    def record(self, row: list) -> None:
        """Keep the row.

        Parameters
        ----------
        row : list of float
            The time, then one value per column.
        """
        self.rows.append(row)

    @property
    def data(self) -> np.ndarray:
        """The rows as a numpy structured array with one float64 field per column.

        Only the time column, and no row, when the run failed before it started recording.
        """
        if not self.rows:
            return np.zeros(0, dtype=[(name, "f8") for name in self.columns])
        return structured(np.array(self.rows, dtype="f8"), self.columns)


class ResultsError(SetupError):
    """Raised for a file that is not a readable results.csv."""


def read_results(path: Path) -> np.ndarray:
    """A results.csv read back as the structured array `MemoryRecorder.data` gives.

    A last line without its newline is the row a full disk or a killed writer cut short (the
    writer ends every row with one): it is left out, the whole rows before it are read.

    Parameters
    ----------
    path : Path
        The results.csv (of `quadcosim run`, `run_system` or a `CsvRecorder`).

    Returns
    -------
    numpy.ndarray
        One float64 field per column, the column names kept verbatim; no row when the file
        holds only its header.

    Raises
    ------
    ResultsError
        Naming the file, when it cannot be read or is not a results.csv (no whole header
        line, a value that is no number, a row wider or narrower than the header).
    """
    try:
        with Path(path).open(encoding="utf-8", newline="\n") as f:
            first_line = f.readline()
            if not first_line.endswith("\n"):
                raise ValueError("no whole header line")
            header = first_line.strip().split(",")
            dtype = np.dtype([(name, "f8") for name in header])
            rows = (line for line in f if line.endswith("\n"))
            first = next(rows, None)
            if first is None:
                return np.zeros(0, dtype=dtype)
            values = np.loadtxt(itertools.chain([first], rows), delimiter=",", ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError, TypeError) as error:
        raise ResultsError(f"{path} is not a results.csv of quadcosim run ({error})") from None
    if values.shape[1] != len(header):
        raise ResultsError(f"{path}: {values.shape[1]} values per row under a header of "
                           f"{len(header)} columns")
    return structured(values, header)


def structured(values: np.ndarray, names: list[str]) -> np.ndarray:
    """A 2-D float array as a structured array with one field per column: a view of the
    same numbers, without building a tuple per row."""
    dtype = np.dtype([(name, "f8") for name in names])
    return np.ascontiguousarray(values, dtype="f8").view(dtype).ravel()


def progress_text(label: str, t: float, t0: float, t_stop: float, elapsed: float,
                  width: int = 24, detail: bool = True) -> str:
    """One run's progress as a bar, its percentage and the ETA ('IDA-PBC [######......]  50 %
    ETA 3.2 s'), with the simulated time and real-time factor when `detail`.

    Parameters
    ----------
    label : str
        What runs.
    t, t0, t_stop : float
        The simulated time reached, the start and the stop time, in s.
    elapsed : float
        Wall time since the run started, in s.
    width : int
        Characters of the bar.
    detail : bool
        Add the simulated time and the real-time factor.

    Returns
    -------
    str
        The text, without a line end.
    """
    done = t - t0
    fraction = min(max(done / max(t_stop - t0, 1e-12), 0.0), 1.0)
    rtf = done / elapsed if elapsed > 0 else (math.inf if done > 0 else 0.0)
    eta = (t_stop - t) / rtf if rtf > 0 else math.inf  # nothing done yet: no estimate
    fill = int(width * fraction)
    text = f"{label} [{'#' * fill}{'.' * (width - fill)}] {100 * fraction:3.0f} %"
    if detail:
        text += f"  t = {t:7.2f} s  {rtf:5.1f}x real time"
    return f"{text}  ETA {eta:4.1f} s" if math.isfinite(eta) else f"{text}  ETA    ? s"


class Progress(Observer):
    """A one-line progress display (bar, percentage, simulated time, real-time factor, ETA) on
    a terminal."""

    def __init__(self, label: str, stream: TextIO = sys.stderr, every_seconds: float = 0.2
                 ) -> None:
        self.label, self.stream, self.every = label, stream, every_seconds

    def start(self, system: System, columns: list[str]) -> None:
        self.t0, self.t_stop = system.experiment.start, system.experiment.stop
        self.wall0 = self.last = clock.perf_counter()

    def record(self, row: list) -> None:
        now = clock.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        self.stream.write("\r" + progress_text(self.label, row[0], self.t0, self.t_stop,
                                                now - self.wall0) + " ")
        self.stream.flush()

    def finish(self, result: RunResult) -> None:
        self.stream.write("\r" + " " * 90 + "\r")
        self.stream.flush()
