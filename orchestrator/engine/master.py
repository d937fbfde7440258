"""The master algorithm: fixed communication step, Gauss-Seidel (default) or Jacobi.

Per communication point t_k: the transfers of `schedule.transfer_order` (each one raw
fmi2Get*/fmi2Set* call on preallocated buffers; a source that feeds one destination reads
straight into its input buffer, one that feeds several into its own, then copies), then the
observers at output instants (a recorded output the exchange has just read is taken from its
buffer, not asked again), then fmi2DoStep(t_k, h) on every component. Time is
t_k = start + k h, never accumulated. A Discard/Error/Fatal, a failing observer or Ctrl-C stop
the run cleanly: the observers are finished with what they have. An FMU's own request to end
(Discard with fmi2Terminated, fmu.SimulationEnded) completes it there.
"""

import contextlib
import ctypes
import functools
import logging
import math
import signal
import threading
import time as clock
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.errors import RunError, RunFailure
from quadcosim.hotpaths import compiled_function, stepping_loop
from quadcosim.orchestrator.engine.checks import SystemCheckError, check_system
from quadcosim.orchestrator.engine.fmu import (
    FmuCallError,
    FmuInstance,
    FmuPool,
    SimulationEnded,
    UnpackError,
    open_instance,
)
from quadcosim.orchestrator.engine.interface import FmuInterface, read_interface
from quadcosim.orchestrator.engine.interrupts import NotedInterrupt
from quadcosim.orchestrator.engine.recording import compile_recording, record_groups
from quadcosim.orchestrator.engine.reuse import InstanceKeeper
from quadcosim.orchestrator.engine.schedule import ALGORITHMS, transfer_order
from quadcosim.orchestrator.engine.system import (
    Endpoint,
    Experiment,
    System,
    SystemDefinitionError,
)
from quadcosim.orchestrator.engine.transfers import compile_transfers, variable

RECORDABLE = ("Real", "Integer", "Boolean", "Enumeration")
POLL_STEPS = 100  # Ctrl-C waits at most this many steps (0.1 s of the paper loop at 1 kHz)
LOG = logging.getLogger(__name__)  # what the master does, for `quadcosim --verbose`


def _hand(observers, row: list) -> None:
    for observer in observers:
        try:
            observer.record(row)
        except Exception as error:
            raise ObserverError(observer, f"at t = {row[0]:.6g} s", error) from error




class OutputIntervalError(RunError):
    """Raised when the output interval is no whole number of communication steps."""


@dataclass
class RunResult:
    """How a run ended.

    Attributes
    ----------
    status : str
        "completed", "failed" or "interrupted" (Ctrl-C).
    message : str
        Why it failed or was interrupted, or how an FMU ended it; "" for a plain completion.
    end_time : float
        The simulated time reached, in seconds.
    steps : int
        The communication steps done.
    wall_time : float
        The run's wall-clock time, in seconds.
    columns : list of str
        The recorded columns: "time", then `instance.variable` in row order.
    guids : dict of str to str
        Component name -> the GUID of its FMU.
    terminated_by : str
        The FMU that ended a completed run before the stop time, if any ("" otherwise).
    """

    status: str
    message: str
    end_time: float
    steps: int
    wall_time: float
    columns: list[str]
    guids: dict[str, str] = field(default_factory=dict)
    terminated_by: str = ""

    @property
    def ok(self) -> bool:
        """Whether the run completed."""
        return self.status == "completed"


class Observer:
    """Receives the recorded rows of a run; subclasses override what they need.

    The master calls `start` once, `record` at every output instant, `finish` once at the
    end. An exception raised by any of them stops the run as failed (an `ObserverError`
    in the result's message); every observer is finished all the same.
    """

    def start(self, system: System, columns: list[str]) -> None:
        """Called once before the first row.

        Parameters
        ----------
        system : System
            The system being run.
        columns : list of str
            The recorded columns after "time", `instance.variable`, in row order.
        """

    def record(self, row: list) -> None:
        """Called with each recorded row, in time order.

        Parameters
        ----------
        row : list of float
            The time, then one value per column given to `start` (NaN where a failed FMU
            could not be read, in the last row of a failed run). A new list per row, the same
            one for every observer: an observer may keep it, but not change it.
        """

    def finish(self, result: RunResult) -> None:
        """Called once at the end, whatever the outcome.

        Parameters
        ----------
        result : RunResult
            How the run ended; an observer whose work failed may set its status to "failed"
            and say why in its message.
        """


class ObserverError(RunFailure):
    """Raised when an observer fails (a full disk, a dead writer): the run stops as failed."""

    def __init__(self, observer: Observer, action: str, error: Exception) -> None:
        super().__init__(f"{type(observer).__name__} failed {action}: "
                         f"{type(error).__name__}: {error}")


def record_selection(system: System, interfaces: dict[str, FmuInterface],
                     names: list[str] | None) -> list[Endpoint]:
    """The recorded variables of a run.

    Parameters
    ----------
    system : System
        The system run.
    interfaces : dict of str to FmuInterface
        Component name -> its FMU's interface.
    names : list of str or None
        The `instance.variable` names to record; None: every output of a recordable type.

    Returns
    -------
    list of Endpoint
        The recorded variables, in the order given.

    Raises
    ------
    RunError
        Naming every name that is not a recordable variable of the system (not a string, no
        such component or variable, a String, named twice).
    """
    if names is None:
        return [Endpoint(c.name, v.name) for c in system.components
                for v in interfaces[c.name].of_causality("output") if v.type in RECORDABLE]
    if isinstance(names, str):
        raise RunError(f"record takes a list of 'instance.variable' names, not the string "
                       f"{names!r}")
    chosen, problems = [], []
    for name in names:
        if not isinstance(name, str):
            problems.append(f"{name!r} is not a name (a string 'instance.variable')")
            continue
        try:
            end = Endpoint.parse(name)
        except SystemDefinitionError as error:
            problems.append(str(error))
            continue
        if end in chosen:
            problems.append(f"{name} is named twice")
            continue
        interface = interfaces.get(end.component)
        variable = interface.variables.get(end.variable) if interface else None
        if interface is None:
            problems.append(f"{name}: no component {end.component!r} (components: "
                            f"{', '.join(interfaces)})")
        elif variable is None:
            problems.append(f"{name}: {end.component} has no variable {end.variable!r}")
        elif variable.type not in RECORDABLE:
            problems.append(f"{name} is a {variable.type}; recordable types: "
                            f"{', '.join(RECORDABLE)}")
        else:
            chosen.append(end)
    if problems:
        raise RunError("cannot record " + "; ".join(problems))
    return chosen


@functools.lru_cache(maxsize=32)  # one per shape of system: a sweep's worker runs one shape
def compiled_stepping_loop(transfers: int, components: int) -> Callable:
    """The master's stepping loop for a system of that many transfers and components.

    Parameters
    ----------
    transfers : int
        Raw fmi2Get*/fmi2Set* calls (and buffer copies) per communication step.
    components : int
        fmi2DoStep calls per communication step.

    Returns
    -------
    Callable
        ``take_steps(master, observers, steps, start, h, every, poll, terms)``, compiled from
        quadcosim.hotpaths.stepping_loop.
    """
    namespace = {"c_double": ctypes.c_double, "c_int": ctypes.c_int} if components else {}
    return compiled_function("take_steps", stepping_loop(transfers, components), __name__,
                             namespace, variant=f"{transfers} transfers, {components} components")


def _nearest(interval: float, experiment: Experiment) -> str:
    """' (nearest: 0.008 or 0.012 s)': the multiples of the step either side of a positive
    interval (the step alone below it); nothing for one that is not positive and finite."""
    if not (math.isfinite(interval) and interval > 0):
        return ""
    below = math.floor(interval / experiment.step)
    options = [k * experiment.step for k in (below, below + 1) if k >= 1]
    return " (nearest: " + " or ".join(f"{v:.12g}" for v in options) + " s)"


class Master:
    """The fixed-step co-simulation master of one System.

    The constructor checks everything that can be checked without running (the static
    checks of engine.checks, the settings); `run(observers)` then returns a RunResult and
    never raises for a failed simulation. One run at a time per Master; Masters in several
    threads share one interpreter (no speed-up) and only the main thread's run answers Ctrl-C.

    Parameters
    ----------
    system : System
        The system to run.
    algorithm : str
        "gauss-seidel" (default: a feedthrough component, such as a controller, is read
        only after all its inputs are written) or "jacobi" (every output is read before any
        input is written: each component sees the others as they were after the last step).
    output_interval : float
        Seconds between recorded rows, a whole number of communication steps; default 0.01.
    record : list of str, optional
        The `instance.variable` names to record; default every output of a recordable type
        (Real, Integer, Boolean, Enumeration).
    keeper : InstanceKeeper, optional
        Where runs take their FMU instances from and give them back to, reset, for the next
        run (engine.reuse); default none: every run unpacks, instantiates and frees its own.

    Attributes
    ----------
    system : System
        As given.
    algorithm : str
        As given.
    interfaces : dict of str to FmuInterface
        Component name -> its FMU's interface.
    recorded : list of Endpoint
        The recorded variables.
    columns : list of str
        The recorded columns after "time", in row order.
    order : list
        The transfers of one communication point, in the order they are made.

    Raises
    ------
    SystemCheckError
        With every problem the static checks find.
    OutputIntervalError
        For an output interval that is no positive multiple of the step (the nearest valid
        ones are named).
    RunError
        For an unknown algorithm or a `record` name that is no recordable variable.
    """

    def __init__(self, system: System, algorithm: str = "gauss-seidel",
                 output_interval: float = 0.01, record: list[str] | None = None,
                 keeper: InstanceKeeper | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise RunError(f"unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
        self.system, self.algorithm, self.keeper = system, algorithm, keeper
        self._interrupt = NotedInterrupt()
        self._running = threading.Lock()
        experiment = system.experiment
        problems = check_system(system, algorithm)
        if problems:
            raise SystemCheckError(problems)
        # Resolved now, not when a run loads them (fmu._LOADING: fmpy changes the
        # working directory of the process while it loads a library).
        self._fmus = {c.name: Path(c.fmu).resolve() for c in system.components}
        finite = math.isfinite(output_interval)
        self.every = round(output_interval / experiment.step) if finite else 0
        mismatch = abs(self.every * experiment.step - output_interval)
        if self.every < 1 or mismatch > 1e-9 * output_interval:
            raise OutputIntervalError(
                f"output interval {output_interval} s must be a positive multiple of the step "
                f"{experiment.step} s{_nearest(output_interval, experiment)}")
        self.interfaces = {c.name: read_interface(c.fmu) for c in system.components}
        self.recorded = record_selection(system, self.interfaces, record)
        self.record_groups = record_groups(system, self.interfaces, self.recorded)
        self.columns = [str(e) for *_, chosen in self.record_groups for e in chosen]
        self.kinds = {c: variable(self.interfaces, c.source).type for c in system.connections}
        self.order = transfer_order([c.name for c in system.components], system.connections,
                                    self.interfaces, self.kinds, algorithm)

    # --- set-up -----------------------------------------------------------------------------
    def _log_settings(self) -> None:
        """The run's settings and the order of one exchange, at debug level."""
        if not LOG.isEnabledFor(logging.DEBUG):
            return
        experiment = self.system.experiment
        LOG.debug("%s: %s master, %d components, %d connections, %g to %g s, step %g s "
                  "(%d steps), output interval %g s (every %d steps), %d columns recorded",
                  self.system.name, self.algorithm, len(self.system.components),
                  len(self.system.connections), experiment.start, experiment.stop,
                  experiment.step, experiment.steps, self.every * experiment.step, self.every,
                  len(self.columns))
        exchange = ", ".join(f"{type(node).__name__.lower()} {node.component} ({node.kind})"
                             for node in self.order)
        LOG.debug("one exchange, in order: %s; then doStep on %s", exchange,
                  ", ".join(c.name for c in self.system.components))

    def _log_instances(self) -> None:
        """Each FMU instantiated, at debug level: its file, FMI version, model and GUID."""
        for name in self._instances:
            interface = self.interfaces[name]
            made_by = interface.generation_tool and f", made by {interface.generation_tool}"
            LOG.debug("loaded %s: %s, FMI 2.0 co-simulation, model %s, GUID %s%s", name,
                      self._fmus[name], interface.model_identifier, interface.guid, made_by)

    def _instantiate(self, pool: FmuPool) -> None:
        """Into self._instances one by one, so that those made before a failure are freed."""
        for c in self.system.components:
            interface, fmu = self.interfaces[c.name], self._fmus[c.name]
            self._instances[c.name] = (self.keeper.take(c.name, interface, fmu) if self.keeper
                                       else open_instance(c.name, interface, pool.unzip(fmu)))

    def _release(self, pool: FmuPool) -> None:
        """The run's instances freed (or given back to the keeper) and its copies removed."""
        for name, inst in self._instances.items():
            if self.keeper:
                self.keeper.give_back(inst, self._fmus[name])
            else:
                inst.free()
        if not self.keeper:  # a keeper's copies stay for the next run
            pool.close()

    def _compile(self, instances: dict[str, FmuInstance]) -> None:
        """The exchange (engine.transfers) as self.ops, the doSteps as self.steppers, then the
        recorder's reads."""
        transfers = compile_transfers(self.system, self.interfaces, self.order, self.kinds,
                                      instances)
        self.ops, self.landing, self._keep = transfers.ops, transfers.landing, transfers.buffers
        self.steppers = [(inst.do_step, inst.handle, inst.name) for inst in instances.values()]
        self._compile_recorder(instances)

    def _compile_recorder(self, instances: dict[str, FmuInstance]) -> None:
        """The recorded columns' reads (engine.recording), taking what the exchange reads from
        where it lands (self.landing)."""
        self.recording = compile_recording(self.record_groups, self.interfaces, instances,
                                           self.landing)

    def _initialize(self, instances: dict[str, FmuInstance]) -> None:
        """Parameters, then initialization mode with start values propagated along the
        connections in dependency order."""
        experiment = self.system.experiment
        for c in self.system.components:
            inst = instances[c.name]
            inst.time, inst.step = experiment.start, experiment.step
            inst.call("setupExperiment", None, experiment.start)
            inst.set_values(c.parameters)
        for inst in instances.values():
            inst.call("enterInitializationMode")
        self._exchange(experiment.start)
        for inst in instances.values():
            inst.call("exitInitializationMode")

    # --- the run ----------------------------------------------------------------------------
    def _exchange(self, t: float) -> None:
        self._call(self.ops, t)

    def _call(self, ops: list[tuple], t: float) -> None:
        """Each raw fmi2Get*/fmi2Set* of `ops` in order; the first refusal ends the run."""
        for f, c, refs, n, values, name in ops:
            status = f(c, refs, n, values)
            if status > 1:
                self._fail(name, f.__name__, status, t)

    def _fail(self, name: str, function: str, status: int, t: float) -> None:
        inst = self._instances[name]
        inst.time = t
        inst.fail(function, status)

    def _record(self, t: float, observers: Sequence[Observer]) -> None:
        self._call(self.recording.extra_reads, t)
        _hand(observers, self.recording.row(t))

    def _simulate(self, observers) -> None:
        """Step to the stop time (self.completed counts the steps done)."""
        experiment = self.system.experiment
        # Ctrl-C is looked at every `poll` steps, a divisor of `every` (one test per step
        # covers both), at least every POLL_STEPS steps whatever the output interval.
        poll = math.gcd(self.every, POLL_STEPS)
        self.completed = 0
        terms = (*(x for op in self.ops for x in op),
                 *(x for stepper in self.steppers for x in stepper))
        self._steps_function()(self, observers, experiment.steps, experiment.start,
                               experiment.step, self.every, poll, terms)
        t_end = experiment.start + experiment.steps * experiment.step
        self._exchange(t_end)
        self._record(t_end, observers)

    def _steps_function(self) -> Callable:
        """The stepping loop with this system's transfers and doSteps written out one by one;
        it takes them, flat, as its last argument."""
        return compiled_stepping_loop(len(self.ops), len(self.steppers))

    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Instantiate, initialize, simulate and free the FMUs; observers see every row.

        A Discard/Error/Fatal of an FMU, a failing observer or Ctrl-C stop the run cleanly:
        the observers are finished with what they have. Ctrl-C stops the simulation and
        nothing after it: the clean-up and the observers' finish (the last rows on their way
        to disk) run to the end whatever is pressed. A press made after the simulation had
        ended is passed on once all that is done (KeyboardInterrupt from here with the
        default handler), so that a caller running one simulation after another stops too.

        Parameters
        ----------
        observers : sequence of Observer
            Each is started, handed every recorded row and finished, in this order.

        Returns
        -------
        RunResult
            Completed, failed or interrupted; a failed simulation raises nothing.

        Raises
        ------
        RunError
            When this Master is running already (in another thread).
        """
        # Ctrl-C sets a flag the loop checks every POLL_STEPS steps, so the interrupt never
        # lands inside an FMU's Python code nor in the clean-up; pressing again changes nothing.
        if not self._running.acquire(blocking=False):
            raise RunError("this Master is running already (in another thread): make one "
                           "Master per run that goes on at the same time")
        try:
            with self._interrupt:
                result = self._run(observers)
        finally:
            self._running.release()
        if self.stop_requested and result.status != "interrupted":
            signal.raise_signal(self._interrupt.signum)
        return result

    @property
    def stop_requested(self) -> bool:
        """Whether Ctrl-C was pressed during the last run."""
        return self._interrupt.pressed

    def _abandon(self, observers: Sequence[Observer], pool: FmuPool, wall0: float) -> bool:
        """In the interrupt's watchdog thread, when a stop signal was not acted on in time (an
        FMU call that does not return): the observers finished with the rows so far and the
        unpacked FMUs removed; False when the run has left its FMU calls and ends by itself."""
        if not self._finishing.acquire(blocking=False):
            return False
        experiment = self.system.experiment
        result = RunResult("interrupted", f"{self._interrupt.reason}; stopped after "
                           f"{self._interrupt.stop_seconds:g} s without waiting for an FMU call "
                           "that had not returned",
                           experiment.start + self.completed * experiment.step, self.completed,
                           clock.perf_counter() - wall0, ["time", *self.columns],
                           {n: i.guid for n, i in self.interfaces.items()})
        for observer in observers:
            with contextlib.suppress(Exception):  # every observer is finished, come what may
                observer.finish(result)
        pool.close()
        return True

    def _run(self, observers: Sequence[Observer]) -> RunResult:
        experiment = self.system.experiment
        pool, self._instances = (self.keeper.pool if self.keeper else FmuPool()), {}
        wall0 = clock.perf_counter()
        self._finishing = threading.Lock()  # taken by the run's end, or by _abandon
        self._interrupt.overdue = lambda: self._abandon(observers, pool, wall0)
        status, message, self.completed, self._started = "completed", "", 0, False
        ended: SimulationEnded | None = None
        try:
            self._log_settings()
            self._instantiate(pool)
            self._log_instances()
            self._compile(self._instances)
            for observer in observers:
                try:
                    observer.start(self.system, self.columns)
                except Exception as error:
                    raise ObserverError(observer, "to start", error) from error
            self._started = True
            self._initialize(self._instances)
            self._simulate(observers)
        except SimulationEnded as ending:  # completed, at the time the FMU chose
            message, ended = str(ending), ending
            if ending.time > experiment.start + self.completed * experiment.step \
                    or self.completed % self.every:  # else that row is recorded already
                self._record_state(observers, ending.time)
        except FmuCallError as error:
            status, message = "failed", str(error)
            if self._started:
                self._record_failure_state(observers, error)
        except (ObserverError, UnpackError) as error:
            status, message = "failed", str(error)
        except KeyboardInterrupt:
            status, message = "interrupted", self._interrupt.reason
        except Exception as error:  # unforeseen: the observers are finished all the same
            logging.getLogger(__name__).debug("the run failed", exc_info=True)
            where = traceback.extract_tb(error.__traceback__)[-1]
            status, message = "failed", (f"{type(error).__name__}: {error} (at {where.filename}"
                                         f":{where.lineno} in {where.name})")
        finally:
            if not self._finishing.acquire(blocking=False):
                threading.Event().wait()  # the watchdog is winding up (interrupts): it ends us
            self._release(pool)
        end_time = ended.time if ended else experiment.start + self.completed * experiment.step
        result = RunResult(status, message, end_time, self.completed,
                           clock.perf_counter() - wall0, ["time", *self.columns],
                           {n: i.guid for n, i in self.interfaces.items()},
                           ended.instance if ended else "")
        for observer in observers:
            try:
                observer.finish(result)
            except Exception as error:  # every observer is finished, the first failure told
                if result.ok:
                    result.status = "failed"
                    result.message = str(ObserverError(observer, "to finish", error))
        return result

    def _record_failure_state(self, observers, error: FmuCallError) -> None:
        """One last row with the outputs as the failure left them: after a failed doStep(t, h)
        at t + h, after a failed transfer at t (best effort; an instance that returned Error or
        Fatal is not asked again)."""
        stepped = error.function in ("fmi2DoStep", "fmi3DoStep")
        t = error.time + (self.system.experiment.step if stepped else 0)
        self._record_state(observers, t)

    def _record_state(self, observers, t: float) -> None:
        """The outputs as they are now, asked again, as the row at `t`."""
        broken = {n for n, i in self._instances.items() if (i.failed_status or 0) > 2}
        row = self.recording.row_after_failure(t, broken, self._fail)
        with contextlib.suppress(ObserverError):
            _hand(observers, row)
