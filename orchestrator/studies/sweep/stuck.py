"""A sweep run that its --timeout cannot stop: the master looks at its deadline between steps,
so a run still going STOP_SECONDS past it is inside an FMU call that has not returned (an FMU
that hangs), and its worker would be lost to the sweep for good.

`StuckRunGuard` then raises RunStuck in the run's thread, which lands in the FMU's Python code
(a PythonFMU: pythonfmu turns it into fmi2Fatal, the master fails the run and winds it up, and
the row says timeout). Code that never returns to Python cannot take it: STOP_SECONDS later the
guard ends the worker process, which Dask counts as a worker that died running the task.
"""

import ctypes
import os
import sys
import threading

from quadcosim.errors import RunFailure
from quadcosim.orchestrator.engine.interrupts import STOP_SECONDS

STUCK_EXIT_STATUS = 70  # the worker process's, when even RunStuck could not end the run


class RunStuck(RunFailure):
    """Raised in a run's thread whose FMU call did not return by its deadline."""


class StuckRunGuard:
    """For the duration of a `with` in the run's thread: RunStuck raised in that thread
    `timeout` + STOP_SECONDS seconds in, and the process ended STOP_SECONDS after that, unless
    the `with` has ended by then.

    Parameters
    ----------
    timeout : float or None
        The run's wall-time limit (None: no guard).

    Attributes
    ----------
    fired : bool
        RunStuck was raised: the run was stuck in a call past its deadline.
    """

    def __init__(self, timeout: float | None) -> None:
        self.timeout, self.fired = timeout, False
        self._lock = threading.Lock()
        self._done = False
        self._timers: list[threading.Timer] = []

    def __enter__(self) -> "StuckRunGuard":
        if self.timeout is not None:
            self._thread = threading.get_ident()
            self._start(self.timeout + STOP_SECONDS, self._interrupt)
            self._start(self.timeout + 2 * STOP_SECONDS, self._end_process)
        return self

    def _start(self, seconds: float, action) -> None:
        timer = threading.Timer(seconds, action)
        timer.daemon = True
        timer.start()
        self._timers.append(timer)

    def _interrupt(self) -> None:
        with self._lock:
            if self._done:
                return
            self.fired = True
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread),
                                                       ctypes.py_object(RunStuck))

    def _end_process(self) -> None:
        with self._lock:
            if self._done:
                return
        print(f"quadcosim: a sweep run stuck in an FMU call {2 * STOP_SECONDS:g} s past its "
              "--timeout: its worker process ends", file=sys.stderr, flush=True)
        os._exit(STUCK_EXIT_STATUS)

    def __exit__(self, *_exc) -> None:
        with self._lock:
            self._done = True
            for timer in self._timers:
                timer.cancel()
            if self.fired:  # not delivered yet (or already): never after the `with`
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), None)
