"""Observers of a run: the CSV stream, the in-memory array, the tracking metrics, the progress
line. Each sees only the rows the master hands it (libcosim's observer idea)."""

import math
import sys
import time as clock
from pathlib import Path

import numpy as np

from orchestrator.master import Observer, RunResult
from orchestrator.system import System


class CsvRecorder(Observer):
    """Streams rows to results.csv (header `time,<instance>.<variable>,...`), flushed at least
    every `flush_seconds` of wall time so that a crash keeps the data. Values are written with
    17 significant digits (they read back exactly) through one preformatted template: repr()
    per value costs twice as much."""

    def __init__(self, path: Path, flush_seconds: float = 1.0) -> None:
        self.path, self.flush_seconds = Path(path), flush_seconds
        self.rows = 0

    def start(self, system: System, columns: list[str]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = self.path.open("w", encoding="utf-8", newline="\n")
        self.file.write(",".join(["time", *columns]) + "\n")
        self.line = ",".join(["%.17g"] * (len(columns) + 1)) + "\n"
        self.file.flush()
        self.last_flush = clock.monotonic()

    def record(self, row: list) -> None:
        self.file.write(self.line % tuple(row))
        self.rows += 1
        now = clock.monotonic()
        if now - self.last_flush >= self.flush_seconds:
            self.file.flush()
            self.last_flush = now

    def finish(self, result: RunResult) -> None:
        if hasattr(self, "file"):
            self.file.close()


class MemoryRecorder(Observer):
    """Keeps every row; `data` is a numpy structured array with one field per column."""

    def start(self, system: System, columns: list[str]) -> None:
        self.columns = ["time", *columns]
        self.rows: list[list] = []

    def record(self, row: list) -> None:
        self.rows.append(row)

    @property
    def data(self) -> np.ndarray:
        dtype = [(name, "f8") for name in self.columns]
        return np.array([tuple(r) for r in self.rows], dtype=dtype)


def read_results(path: Path) -> np.ndarray:
    """results.csv back as the same structured array (column names kept verbatim)."""
    with Path(path).open(encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    dtype = np.dtype([(name, "f8") for name in header])
    values = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if values.size == 0:
        return np.zeros(0, dtype=dtype)
    return np.ascontiguousarray(values, dtype="f8").view(dtype).ravel()


class Progress(Observer):
    """A one-line progress display (simulated time, real-time factor, ETA) on a terminal."""

    def __init__(self, label: str, stream=sys.stderr, every_seconds: float = 0.2) -> None:
        self.label, self.stream, self.every = label, stream, every_seconds

    def start(self, system: System, columns: list[str]) -> None:
        self.t0, self.t_stop = system.experiment.start, system.experiment.stop
        self.wall0 = self.last = clock.perf_counter()

    def record(self, row: list) -> None:
        now = clock.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        done = row[0] - self.t0
        elapsed = now - self.wall0
        rtf = done / elapsed if elapsed > 0 else math.inf
        eta = (self.t_stop - row[0]) / rtf if rtf > 0 else math.inf
        width = 24
        fill = int(width * done / max(self.t_stop - self.t0, 1e-12))
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] "
                          f"t = {row[0]:7.2f} s  {rtf:5.1f}x real time  ETA {eta:4.1f} s ")
        self.stream.flush()

    def finish(self, result: RunResult) -> None:
        self.stream.write("\r" + " " * 90 + "\r")
        self.stream.flush()
