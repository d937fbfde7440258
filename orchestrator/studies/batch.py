"""One scenario run once per controller, in parallel worker processes when the cores allow.

Kept apart from the study's analysis and plotting so that a worker process imports only what
a run needs (the master, the recorders), not numpy's analysis or matplotlib.

Ctrl-C: the workers run in their own process group, so the terminal's SIGINT reaches only this
process, which forwards each press to every worker (a press made while a worker starts, once it
is ready). A worker's master then stops its run as `quadcosim run` does, at its next poll, and
its summary comes back "interrupted"; a third press terminates the workers (for a step that
never returns). A worker whose parent dies stops its run the same way.
"""

import contextlib
import logging
import multiprocessing
import multiprocessing.connection
import multiprocessing.queues
import os
import pickle
import queue as queues
import signal
import sys
import threading
import time as clock
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from quadcosim.orchestrator.engine.fmu import end_process
from quadcosim.orchestrator.engine.master import Observer
from quadcosim.orchestrator.engine.recorder import Progress, progress_text
from quadcosim.orchestrator.engine.system import System
from quadcosim.orchestrator.studies.loop_columns import add_loop_columns
from quadcosim.orchestrator.studies.run import run_system
from quadcosim.orchestrator.studies.scenarios import (
    Scenario,
    as_scenario,
    closed_loop,
    controller_label,
    for_controller,
    mapped_columns,
)

STOP_GRACE_S = 30.0  # how long interrupted workers get to finish their files


class QueueProgress(Observer):
    """Sends ("progress", label, (t, start, stop, wall time so far)) to the parent about five
    times a second."""

    def __init__(self, queue: multiprocessing.queues.Queue, label: str) -> None:
        self.queue, self.label, self.last = queue, label, 0.0

    def start(self, system: System, columns: list[str]) -> None:
        self.t0, self.t_stop = system.experiment.start, system.experiment.stop
        self.wall0 = clock.monotonic()

    def record(self, row: list) -> None:
        now = clock.monotonic()
        if now - self.last >= 0.2:
            self.last = now
            self.queue.put(("progress", self.label,
                            (row[0], self.t0, self.t_stop, now - self.wall0)))


def study_system(scenario: Scenario, fmu_dir: Path, controller: str, overrides: dict,
                 stop: float | None) -> System:
    """The paper loop of `scenario` with `controller`, the overrides and the stop time.

    A study runs both controllers from one --set: controller.<name> goes to the controllers
    that have it (scenarios.for_controller), as a scenario's "controller" block does."""
    system = closed_loop(scenario, Path(fmu_dir), controller).with_parameters(overrides)
    given = system.component("controller")
    routed = replace(given, parameters=for_controller(given.parameters, controller, fmu_dir))
    system = replace(system, components=[routed if c is given else c
                                         for c in system.components])
    return system if stop is None else system.with_experiment(stop=stop)


def run_one(scenario_path: "str | Scenario", controller: str, fmu_dir: str, out_dir: str,
            overrides: dict, stop: float | None, observers: Sequence[Observer] = ()) -> dict:
    """One controller's run into out_dir/<its label>/ (a built-in's name, an FMU's stem);
    returns its summary."""
    scenario = as_scenario(scenario_path)
    system = study_system(scenario, Path(fmu_dir), controller, overrides, stop)
    run_dir = Path(out_dir) / controller_label(controller)
    outcome = run_system(system, run_dir, scenario.algorithm, scenario.output_interval,
                         observers=list(observers))
    add_loop_columns(run_dir / "results.csv", mapped_columns(scenario, fmu_dir, controller))
    return outcome.summary


def _worker(args: tuple, messages, show_progress: bool, log_levels: tuple[int, int]) -> None:
    """A worker process: its own process group, then SIGINT unblocked and back to the default,
    the parent's logging levels (root, FMU messages), one run whose summary (or the exception
    that stopped it) goes to the parent. It stops its run as if interrupted when the parent
    dies, and ends without the interpreter's teardown (see orchestrator.engine.fmu.end_process)."""
    os.setpgrp()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a press until now: ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    logging.basicConfig(level=log_levels[0], format="%(name)s: %(message)s")
    logging.getLogger("quadcosim.fmu").setLevel(log_levels[1])
    threading.Thread(target=_stop_when_orphaned, args=(messages,), daemon=True).start()
    controller = args[1]
    messages.put(("ready", controller, None))
    observers = [QueueProgress(messages, controller)] if show_progress else []
    try:
        message = ("done", controller, run_one(*args, observers))
    except KeyboardInterrupt:  # a press before the master's own handler was in place
        message = ("done", controller, {"status": "interrupted",
                                        "message": "interrupted by the user (Ctrl-C)"})
    except Exception as error:
        message = ("error", controller, _picklable(error))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a late press must not lose the summary
    messages.put(message)
    messages.close()
    messages.join_thread()
    end_process(0)


def _stop_when_orphaned(messages) -> None:
    """In a worker: once the parent is gone (killed, hung up), stop the run as a Ctrl-C
    would, and never wait on a queue no one reads."""
    multiprocessing.connection.wait([multiprocessing.parent_process().sentinel])
    messages.cancel_join_thread()
    os.kill(os.getpid(), signal.SIGINT)


def _picklable(error: Exception) -> Exception:
    """`error`, or its text in a RuntimeError when it cannot cross to the parent. The trip is
    tried both ways: an exception whose constructor takes more than its message pickles, then
    fails to load in the parent (the project's own errors make that trip, see quadcosim.errors)."""
    try:
        pickle.loads(pickle.dumps(error))
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")
    return error


def run_controllers(scenario_path: "Path | Scenario", controllers: tuple[str, ...], fmu_dir: Path,
                    out_dir: Path, overrides: dict, stop: float | None,
                    labels: dict[str, str] | None = None,
                    phase: Callable[[str], object] = lambda _text: None) -> dict[str, dict]:
    """Every controller's run (summaries by controller); `labels` turns on a progress bar per
    run, `phase` is told what starts ("running idapbc"). After a Ctrl-C the runs not yet
    started are left out."""
    scenario = scenario_path if isinstance(scenario_path, Scenario) else str(scenario_path)
    args = [(scenario, c, str(fmu_dir), str(out_dir), overrides, stop)
            for c in controllers]
    parallel = (min(len(controllers), os.cpu_count() or 1) >= 2 and hasattr(os, "setpgrp")
                and threading.current_thread() is threading.main_thread())
    if not parallel:
        return _one_after_the_other(args, labels, phase)
    phase(f"running {' and '.join(controller_label(c) for c in controllers)} side by side, "
          "one process each")
    return _side_by_side(args, labels)


def _one_after_the_other(args: list[tuple], labels: dict[str, str] | None,
                         phase: Callable[[str], object]) -> dict[str, dict]:
    summaries = {}
    for a in args:
        phase(f"running {controller_label(a[1])}")
        shown = [Progress(labels.get(a[1], controller_label(a[1])))] if labels else []
        summaries[a[1]] = run_one(*a, shown)
        if summaries[a[1]]["status"] == "interrupted":
            break
    return summaries


def _side_by_side(args: list[tuple], labels: dict[str, str] | None) -> dict[str, dict]:
    return _Workers(args, labels).run()


class _Workers:
    """The worker processes of one batch and the Ctrl-C presses they are owed."""

    def __init__(self, args: list[tuple], labels: dict[str, str] | None) -> None:
        self.args, self.labels = args, labels
        self.context = multiprocessing.get_context("spawn")  # no FMU or interpreter state
        self.messages = self.context.Queue()
        self.presses = 0
        self.ready: set[str] = set()
        self.workers: dict = {}
        self.errors: list[Exception] = []

    def run(self) -> dict[str, dict]:
        """The summaries; raises the first exception a worker's run raised."""
        try:
            self._start()
        except BaseException:
            self._terminate()
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            raise
        # A study started with Ctrl-C ignored (a background job) passes no press on.
        ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        previous = None if ignored else signal.signal(signal.SIGINT, self._press)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a press meanwhile lands
        try:
            summaries = self._collect()
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            for worker in self.workers.values():
                worker.join(STOP_GRACE_S)
            self._terminate()
        if self.errors:
            raise self.errors[0]
        return summaries

    def _terminate(self) -> None:
        for worker in self.workers.values():
            if worker.is_alive():
                worker.terminate()

    def _start(self) -> None:
        """Spawn with SIGINT blocked here (a press waits, not lost) and ignored: the workers
        inherit both, and Python keeps an ignored SIGINT, so that a press before a worker has
        left the terminal's process group does not kill it."""
        levels = (logging.getLogger().getEffectiveLevel(),
                  logging.getLogger("quadcosim.fmu").getEffectiveLevel())
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self.workers = {a[1]: self.context.Process(
                target=_worker, daemon=True,
                args=(a, self.messages, self.labels is not None, levels)) for a in self.args}
            for worker in self.workers.values():
                worker.start()
        finally:
            signal.signal(signal.SIGINT, previous)

    def _press(self, _signum, _frame) -> None:
        self.presses += 1
        if self.presses > 2:  # a worker stuck in a step that does not return
            self._terminate()
            return
        for controller in self.ready:
            self._interrupt(controller, 1)

    def _interrupt(self, controller: str, presses: int) -> None:
        worker = self.workers[controller]
        for _ in range(presses):
            if worker.is_alive():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(worker.pid, signal.SIGINT)

    def _collect(self) -> dict[str, dict]:
        """The workers' summaries as they come, the progress line meanwhile; a worker that
        died without a summary gets a failed one."""
        summaries: dict[str, dict] = {}
        latest: dict[str, tuple | None] = {c: None for c in self.workers}
        silent = set()  # ended, nothing heard for one timeout (its last words may be in transit)
        while len(summaries) < len(self.workers):
            try:
                kind, controller, value = self.messages.get(timeout=0.3)
            except queues.Empty:
                for c, worker in self.workers.items():
                    if c in summaries or worker.is_alive():
                        continue
                    if c in silent:
                        summaries[c] = self._lost(worker)
                    silent.add(c)
                continue
            if kind == "ready":  # it can take the presses made while it started
                self.ready.add(controller)
                self._interrupt(controller, min(self.presses, 1))
            elif kind == "done":
                summaries[controller] = value
            elif kind == "error":
                self.errors.append(value)
                summaries[controller] = {"status": "failed", "message": str(value)}
            else:
                latest[controller] = value
            self._show(latest)
        if self.labels:
            sys.stderr.write("\r" + " " * 100 + "\r")
        return summaries

    def _lost(self, worker) -> dict:
        """The summary of a worker that ended without one."""
        if self.presses > 2:
            return {"status": "interrupted", "message": "ended by a third Ctrl-C"}
        return {"status": "failed", "message": f"the worker process ended with exit code "
                f"{worker.exitcode} before reporting"}

    def _show(self, latest: dict[str, tuple | None]) -> None:
        """Each run's bar, percentage and ETA on one line (run's, recorder.progress_text)."""
        if self.labels:
            parts = [f"{self.labels.get(c, controller_label(c))} starting" if shown is None
                     else progress_text(self.labels.get(c, controller_label(c)), *shown,
                                        width=12, detail=False)
                     for c, shown in latest.items()]
            sys.stderr.write(f"\r{'   '.join(parts)}   ")
            sys.stderr.flush()
