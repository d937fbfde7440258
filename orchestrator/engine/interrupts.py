"""Ctrl-C while FMUs run: noted, and acted on between FMU calls.

A KeyboardInterrupt raised inside an FMU's Python code comes back from pythonfmu as a failed
FMI call (fmi2Fatal, or no instance at all), which the caller would then report as the FMU's
problem. So whoever calls FMUs notes a press instead and acts on it when the call is over."""

import signal
import threading


class NotedInterrupt:
    """For the duration of a `with`, SIGINT sets `pressed` instead of raising. Only in the main
    thread (the only one Python delivers signals to), and never over an inherited SIG_IGN: a
    background job keeps ignoring Ctrl-C."""

    def __init__(self) -> None:
        self.pressed = False
        self._previous = None

    def __enter__(self) -> "NotedInterrupt":
        self.pressed = False
        current = signal.getsignal(signal.SIGINT)
        if threading.current_thread() is threading.main_thread() \
                and current not in (signal.SIG_IGN, None):
            self._previous = signal.signal(signal.SIGINT, self._note)
        return self

    def __exit__(self, *_exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def _note(self, _signum, _frame) -> None:
        self.pressed = True

    def raise_if_pressed(self) -> None:
        if self.pressed:
            raise KeyboardInterrupt
