"""One scenario run once per controller, in parallel worker processes when the cores allow.

Kept apart from the study's analysis and plotting so that a worker process imports only what
a run needs (the master, the recorders), not numpy's analysis or matplotlib.
"""

import multiprocessing
import os
import queue as queues
import sys
import time as clock
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from orchestrator.master import Observer
from orchestrator.recorder import Progress
from orchestrator.run import run_system
from orchestrator.scenarios import closed_loop, load_scenario

_progress_queue = None  # a worker's end of the progress queue (set by _init_worker)


class QueueProgress(Observer):
    """Sends (label, simulated time) to the parent process about five times a second."""

    def __init__(self, queue, label: str) -> None:
        self.queue, self.label, self.last = queue, label, 0.0

    def record(self, row: list) -> None:
        now = clock.monotonic()
        if now - self.last >= 0.2:
            self.last = now
            self.queue.put((self.label, row[0]))


def _init_worker(queue) -> None:
    global _progress_queue
    _progress_queue = queue


def run_one(scenario_path: str, controller: str, fmu_dir: str, out_dir: str, overrides: dict,
            stop: float | None, label: str | None = None) -> dict:
    """One controller's run into out_dir/<controller>/; returns its summary. In a worker the
    progress goes to the parent's queue; `label` shows it here instead."""
    scenario = load_scenario(Path(scenario_path))
    system = closed_loop(scenario, Path(fmu_dir), controller).with_parameters(overrides)
    if stop is not None:
        system = system.with_experiment(stop=stop)
    observers = [QueueProgress(_progress_queue, controller)] if _progress_queue else []
    observers += [Progress(label)] if label else []
    outcome = run_system(system, Path(out_dir) / controller, scenario.algorithm,
                         scenario.output_interval, observers=observers)
    return outcome.summary


def run_controllers(scenario_path: Path, controllers: tuple[str, ...], fmu_dir: Path,
                    out_dir: Path, overrides: dict, stop: float | None,
                    labels: dict[str, str] | None = None) -> dict[str, dict]:
    """Every controller's run (summaries by controller); `labels` turns on a progress line."""
    args = [(str(scenario_path), c, str(fmu_dir), str(out_dir), overrides, stop)
            for c in controllers]
    workers = min(len(controllers), os.cpu_count() or 1)
    if workers < 2:
        return {a[1]: run_one(*a, labels.get(a[1], a[1]) if labels else None) for a in args}
    context = multiprocessing.get_context("spawn")  # no FMU or interpreter state inherited
    progress = context.Queue() if labels else None
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                             initargs=(progress,)) as pool:
        futures = {a[1]: pool.submit(run_one, *a) for a in args}
        if progress is not None:
            _show_progress(progress, futures, labels)
        return {c: f.result() for c, f in futures.items()}


def _show_progress(progress, futures, labels: dict[str, str]) -> None:
    latest = {c: 0.0 for c in futures}
    while not all(f.done() for f in futures.values()):
        try:
            label, t = progress.get(timeout=0.3)
            latest[label] = t
        except queues.Empty:
            pass
        line = "  ".join(f"{labels.get(c, c)}: t = {t:6.1f} s" for c, t in latest.items())
        sys.stderr.write(f"\r{line}   ")
        sys.stderr.flush()
    sys.stderr.write("\r" + " " * 80 + "\r")
