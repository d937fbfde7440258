"""Ctrl-C, SIGTERM and SIGHUP while FMUs run: noted, acted on between FMU calls, and within a
bounded wall time whatever the FMUs do.

A KeyboardInterrupt raised inside an FMU's Python code comes back from pythonfmu as a failed
FMI call (fmi2Fatal, or no instance at all), which the caller would then report as the FMU's
problem. So whoever calls FMUs notes a stop signal instead and acts on it when the call is
over: the master at its next poll, with every observer finished (results.csv whole,
summary.json written) and the unpacked FMUs removed.

A call that does not return (an FMU that hangs, or one step that takes minutes) would hold
that off for good. So a noted signal also starts a watchdog: when the run has not wound up
STOP_SECONDS later, the watchdog thread runs the owner's `overdue` callback (the master
finishes the observers with what they have and removes the unpacked FMUs) and ends the
process with 128 + the signal number. An FMU whose C code never returns while holding the
interpreter lock leaves no Python thread to run: HARD_STOP_SECONDS after the signal,
faulthandler prints where every thread is and ends the process (exit 1), without summary.
"""

import contextlib
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
STOP_SECONDS = 5.0  # from the signal until a run that has not stopped is wound up anyway
HARD_STOP_SECONDS = 20.0  # from the signal until a process that could not even do that ends
SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C (SIGINT)", signal.SIGTERM: "SIGTERM",
                signal.SIGHUP: "SIGHUP (its terminal closed)"}

_last_signal: int | None = None


def last_stop_signal() -> int | None:
    """The stop signal this process noted last (None: none), for its exit status 128 + n."""
    return _last_signal


@contextlib.contextmanager
def terminate_as_ctrl_c() -> Iterator[None]:
    """For the duration of the `with`, SIGTERM and SIGHUP act as Ctrl-C: whoever handles SIGINT
    (a study, which forwards it to its runs' processes) acts on them, and the exit status
    still names the signal (last_stop_signal). Not over an inherited SIG_IGN; and while SIGINT
    is ignored, the signal keeps its own default action."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, _as_ctrl_c) for signum in STOP_SIGNALS[1:]
                if signal.getsignal(signum) not in (signal.SIG_IGN, None)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _as_ctrl_c(signum: int, _frame) -> None:
    global _last_signal
    _last_signal = signum
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)
    signal.raise_signal(signal.SIGINT)


class NotedInterrupt:
    """For the duration of a `with`, SIGINT, SIGTERM and SIGHUP set `pressed` instead of
    raising or ending the process. Only in the main thread (the only one Python delivers
    signals to), and never over an inherited SIG_IGN: a background job keeps ignoring Ctrl-C,
    a nohup'ed one SIGHUP.

    Attributes
    ----------
    pressed : bool
        A stop signal arrived during the `with`.
    signum : int or None
        The first one.
    overdue : callable or None
        Run by the watchdog STOP_SECONDS after the signal, when the `with` has not ended: it
        winds up what it can and returns True, after which the process ends with status
        128 + signum; False (the owner is winding up by itself) lets the process go on.
    """

    def __init__(self, stop_seconds: float = STOP_SECONDS) -> None:
        self.pressed, self.signum = False, None
        self.overdue: Callable[[], bool] | None = None
        self.stop_seconds = stop_seconds
        self._previous: dict[int, object] = {}
        self._watchdog: threading.Timer | None = None
        self._active = False
        self._pipe: tuple[int, int] | None = None
        self._wakeup = -1
        self._noting = threading.RLock()  # the handler and the listener may both note one

    def __enter__(self) -> "NotedInterrupt":
        self.pressed, self.signum, self._active = False, None, True
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                if signal.getsignal(signum) not in (signal.SIG_IGN, None):
                    self._previous[signum] = signal.signal(signum, self._note)
            if self._previous:
                self._listen()
        return self

    def _listen(self) -> None:
        """Python runs a signal handler in the main thread only, between two of its bytecodes:
        while the main thread is inside a foreign call that never returns (an FMU's C code,
        called without the GIL), `_note` would never run. The C-level handler also writes the
        signal's number to the wakeup fd, which a thread of our own reads, to note it there."""
        reading, writing = os.pipe()
        os.set_blocking(writing, False)
        try:
            self._wakeup = signal.set_wakeup_fd(writing, warn_on_full_buffer=False)
        except ValueError:  # not the main thread of the main interpreter
            os.close(reading)
            os.close(writing)
            return
        self._pipe = (reading, writing)
        threading.Thread(target=self._wait_for_signal, args=(reading,), daemon=True,
                         name="quadcosim-signal-listener").start()

    def _wait_for_signal(self, reading: int) -> None:
        try:
            while data := os.read(reading, 64):
                for signum in data:
                    if signum in self._previous and self._active:
                        self._note(signum, None)
        except OSError:  # closed by __exit__
            pass

    def __exit__(self, *_exc) -> None:
        with self._noting:  # no watchdog armed after this: the listener may be noting now
            self._active = False
            watchdog, self._watchdog = self._watchdog, None
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()
        if self._pipe is not None:
            signal.set_wakeup_fd(self._wakeup)
            for fd in self._pipe:
                os.close(fd)  # the listener's read ends (EOF or EBADF)
            self._pipe = None
        if watchdog is not None:
            watchdog.cancel()
            faulthandler.cancel_dump_traceback_later()

    @property
    def reason(self) -> str:
        """'interrupted by Ctrl-C (SIGINT)', '... by SIGTERM', as a run's message says it."""
        return f"interrupted by {SIGNAL_NAMES.get(self.signum, 'a signal')}"

    def _note(self, signum: int, _frame) -> None:
        global _last_signal
        with self._noting:
            if self.pressed or not self._active:
                return  # pressing again changes nothing: the first one is being acted on
            self.pressed, self.signum, _last_signal = True, signum, signum
            # Armed under the lock: a `with` ending meanwhile would leave them armed for good,
            # and faulthandler would end the process HARD_STOP_SECONDS later.
            self._watchdog = threading.Timer(self.stop_seconds, self._give_up)
            self._watchdog.daemon = True
            self._watchdog.start()
            faulthandler.dump_traceback_later(HARD_STOP_SECONDS, exit=True)

    def _give_up(self) -> None:
        """In the watchdog thread: the run did not stop in time."""
        if not self._active:
            return
        try:
            wound_up = self.overdue is None or self.overdue()
        except Exception as error:  # the process must end all the same
            print(f"quadcosim: winding up the run failed: {error!r}", file=sys.stderr)
            wound_up = True
        if not wound_up:
            return
        print(f"quadcosim: {self.reason}; the run had not stopped {self.stop_seconds:g} s later "
              "(an FMU call that does not return?): its files are wound up, the process ends",
              file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(128 + (self.signum or signal.SIGINT))

    def raise_if_pressed(self) -> None:
        if self.pressed:
            raise KeyboardInterrupt(self.reason)
