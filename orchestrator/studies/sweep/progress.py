"""A sweep's progress on stderr: done, not completed, running and queued, runs per second and
an ETA; redrawn in place on a terminal, a line now and then in a log."""

import math
import sys
import time as clock

PROGRESS_EVERY_S = (0.5, 30.0)  # on a terminal, else (a log file)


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
