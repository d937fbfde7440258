"""The master algorithm: fixed communication step, Gauss-Seidel (default) or Jacobi.

Per communication point t_k: the transfers of `schedule.transfer_order` (each one raw
fmi2Get*/fmi2Set* call on preallocated buffers; a source that feeds one destination reads
straight into its input buffer, one that feeds several into its own, then copies), then the
observers at output instants (a recorded output the exchange has just read is taken from its
buffer, not asked again), then fmi2DoStep(t_k, h) on every component. Time is
t_k = start + k h, never accumulated. A Discard/Error/Fatal, a failing observer or Ctrl-C stop
the run cleanly: the observers are finished with what they have.
"""

import contextlib
import ctypes
import hashlib
import linecache
import logging
import math
import signal
import threading
import time as clock
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.orchestrator.engine.checks import check_system
from quadcosim.orchestrator.engine.fmu import FmuCallError, FmuInstance, FmuPool, UnpackError
from quadcosim.orchestrator.engine.interface import FmuInterface, Variable, read_interface
from quadcosim.orchestrator.engine.interrupts import NotedInterrupt
from quadcosim.orchestrator.engine.schedule import ALGORITHMS, Get, Set, transfer_order
from quadcosim.orchestrator.engine.system import (
    Connection,
    Endpoint,
    Experiment,
    System,
    SystemDefinitionError,
)

RECORDABLE = ("Real", "Integer", "Boolean", "Enumeration")
POLL_STEPS = 100  # Ctrl-C waits at most this many steps (0.1 s of the paper loop at 1 kHz)


# The stepping loop, compiled per system (Master._steps_function). Per step: the transfers in
# order, the observers at output instants, fmi2DoStep on every component; the first refusal
# ends the run.
_STEPS = """
def take_steps(master, observers, steps, start, h, every, poll, terms=terms):
    [{terms}] = terms
    step_size, no_rejection = c_double(h), c_int(1)
    for k in range(steps):
        t = start + k * h
{transfers}
        if k % poll == 0:
            if master.stop_requested:
                master._record(t, observers)  # the state where the run stops
                raise KeyboardInterrupt
            if k % every == 0:
                master._record(t, observers)
        now = c_double(t)
{do_steps}
        master.completed = k + 1
"""
_TRANSFER = """        status = f{i}(c{i}, refs{i}, n{i}, values{i})
        if status > 1:
            master._fail(name{i}, f{i}.__name__, status, t)"""
_DO_STEP = """        status = do_step{i}(s{i}, now, step_size, no_rejection)
        if status > 1:
            master._fail(stepper{i}, "fmi2DoStep", status, t)"""


def _copy(dst, src, nbytes: ctypes.c_size_t, _unused) -> int:
    """A transfer step that duplicates a fanned-out source's values (status OK)."""
    ctypes.memmove(dst, src, nbytes.value)
    return 0


def _hand(observers, row: list) -> None:
    for observer in observers:
        try:
            observer.record(row)
        except Exception as error:
            raise ObserverError(observer, f"at t = {row[0]:.6g} s", error) from error


def _coalesce(spots: list[tuple[ctypes.Array, int]]) -> list[tuple[ctypes.Array, int, int]]:
    """(buffer, index) per column -> (buffer, start, stop) slices, neighbours merged."""
    pieces: list[list] = []
    for buffer, index in spots:
        if pieces and pieces[-1][0] is buffer and pieces[-1][2] == index:
            pieces[-1][2] = index + 1
        else:
            pieces.append([buffer, index, index + 1])
    return [tuple(p) for p in pieces]


class RunError(RuntimeError):
    """The run cannot start (bad settings) - nothing was simulated."""


class SystemCheckError(RunError):
    """The system cannot run: the static checks (or, for export-ssp, the FMUs at
    initialization) found problems; `problems` lists them all."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("the system cannot run:\n" + "\n".join(f"  - {p}" for p in problems))

    def __reduce__(self):  # rebuilt from the list, not the text, across processes
        return type(self), (self.problems,)


class OutputIntervalError(RunError):
    """The output interval is no whole number of communication steps."""


@dataclass
class RunResult:
    status: str  # "completed", "failed", "interrupted"
    message: str
    end_time: float
    steps: int
    wall_time: float
    columns: list[str]
    guids: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "completed"


class Observer:
    """Receives the recorded rows; override what you need."""

    def start(self, system: System, columns: list[str]) -> None:
        """Called once before the first row."""

    def record(self, row: list) -> None:
        """One row: time, then one value per column after 'time'."""

    def finish(self, result: RunResult) -> None:
        """Called once at the end, whatever the outcome."""


class ObserverError(RuntimeError):
    """An observer failed (a full disk, a dead writer): the run stops as failed."""

    def __init__(self, observer: Observer, action: str, error: Exception) -> None:
        super().__init__(f"{type(observer).__name__} failed {action}: "
                         f"{type(error).__name__}: {error}")


def record_selection(system: System, interfaces: dict[str, FmuInterface],
                     names: list[str] | None) -> list[Endpoint]:
    """The recorded variables: the given 'instance.variable' names, or every output; raises
    RunError naming every name that is not a recordable variable of the system."""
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


def _nearest(interval: float, experiment: Experiment) -> str:
    """' (nearest: 0.008 or 0.012 s)': the multiples of the step either side of a positive
    interval (the step alone below it); nothing for one that is not positive and finite."""
    if not (math.isfinite(interval) and interval > 0):
        return ""
    below = math.floor(interval / experiment.step)
    options = [k * experiment.step for k in (below, below + 1) if k >= 1]
    return " (nearest: " + " or ".join(f"{v:.12g}" for v in options) + " s)"


class Master:
    """Runs one System; `run(observers)` returns a RunResult and never raises for a failed
    simulation. The constructor raises RunError when the run cannot start: SystemCheckError
    with every problem of the static checks (engine.checks), or a bad setting. One run at
    a time per Master; Masters in several threads share one interpreter (no speed-up) and only
    the main thread's run answers Ctrl-C."""

    def __init__(self, system: System, algorithm: str = "gauss-seidel",
                 output_interval: float = 0.01, record: list[str] | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise RunError(f"unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
        self.system, self.algorithm = system, algorithm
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
        self.record_groups = self._record_groups()
        self.columns = [str(e) for *_, chosen in self.record_groups for e in chosen]
        self.kinds = {c: self._variable(c.source).type for c in system.connections}
        self.order = transfer_order([c.name for c in system.components], system.connections,
                                    self.interfaces, self.kinds, algorithm)

    def _variable(self, end: Endpoint) -> Variable:
        return self.interfaces[end.component].variables[end.variable]

    def _record_groups(self) -> list[tuple[str, str, list[Endpoint]]]:
        """The recorded variables as (component, FMI call type, endpoints), in column order:
        one fmi2Get* call each."""
        groups = []
        for c in self.system.components:
            mine = [e for e in self.recorded if e.component == c.name]
            for kind in ("Real", "Integer", "Boolean"):
                chosen = [e for e in mine if self._variable(e).type in
                          ((kind, "Enumeration") if kind == "Integer" else (kind,))]
                if chosen:
                    groups.append((c.name, kind, chosen))
        return groups

    # --- set-up -----------------------------------------------------------------------------
    def _instantiate(self, pool: FmuPool) -> None:
        """Into self._instances one by one, so that those made before a failure are freed."""
        for c in self.system.components:
            interface = self.interfaces[c.name]
            self._instances[c.name] = FmuInstance(c.name, interface, pool.unzip(self._fmus[c.name]))

    def _compile(self, instances: dict[str, FmuInstance]) -> None:
        """Resolve every transfer to (function, component, refs, n, values, name).

        Each destination has one input buffer per type, one fmi2Set* call writes it. A source
        that feeds one destination reads its outputs straight into that destination's buffer;
        one that feeds several reads into its own buffer, then copies each destination's run.
        """
        segments: dict[Get, list[tuple[str, int, list[Connection]]]] = {}
        inputs: dict[Set, tuple] = {}
        for node in (n for n in self.order if isinstance(n, Set)):
            mine = [c for c in self.system.connections
                    if c.target.component == node.component and self.kinds[c] == node.kind]
            # Grouped by source, so that each source's values form one contiguous run.
            conns = [c for s in dict.fromkeys(c.source.component for c in mine)
                     for c in mine if c.source.component == s]
            refs, values = instances[node.component].buffer([self._variable(c.target)
                                                             for c in conns])
            inputs[node] = (refs, values)
            for source in dict.fromkeys(c.source.component for c in conns):
                run = [c for c in conns if c.source.component == source]
                segments.setdefault(Get(source, node.kind), []).append(
                    (node.component, conns.index(run[0]), run))
        self.ops, self._keep = [], []
        self.landing: dict[Endpoint, tuple[ctypes.Array, int]] = {}  # where a read output sits
        for position_in_order, node in enumerate(self.order):
            inst = instances[node.component]
            if isinstance(node, Set):
                refs, values = inputs[node]
                self.ops.append((inst.raw["set"][node.kind], inst.handle, refs,
                                 ctypes.c_size_t(len(refs)), values, inst.name))
                continue
            runs = segments[node]
            wanted = [self._variable(c.source) for _, _, run in runs for c in run]
            refs, own = inst.buffer(wanted)
            fresh = self._fresh_after(position_in_order)
            if len(runs) == 1:
                target, offset, run = runs[0]
                buffer = inputs[Set(target, node.kind)][1]
                self._land(run, buffer, offset, fresh)
                self.ops.append((inst.raw["get"][node.kind], inst.handle, refs,
                                 ctypes.c_size_t(len(refs)), self._offset(buffer, offset),
                                 inst.name))
                continue
            self.ops.append((inst.raw["get"][node.kind], inst.handle, refs,
                             ctypes.c_size_t(len(refs)), own, inst.name))
            position = 0
            for target, offset, run in runs:
                self._land(run, own, position, fresh)
                dst = self._offset(inputs[Set(target, node.kind)][1], offset)
                src = self._offset(own, position)
                nbytes = ctypes.c_size_t(len(run) * ctypes.sizeof(own._type_))
                self.ops.append((_copy, dst, src, nbytes, None, inst.name))
                position += len(run)
        self._keep.append(inputs)
        self.steppers = [(inst.do_step, inst.handle, inst.name) for inst in instances.values()]
        self._compile_recorder(instances)

    def _fresh_after(self, position: int):
        """A test of an output's name: does its value, read at `position` of the transfer order,
        still hold at the end of the exchange (no input it depends on directly is set later)?"""
        node = self.order[position]
        later = {c.target.variable for c in self.system.connections
                 if c.target.component == node.component and Set(node.component, self.kinds[c])
                 in self.order[position + 1:]}
        feedthrough = self.interfaces[node.component].feedthrough
        return lambda variable: not later.intersection(feedthrough.get(variable, ()))

    def _land(self, run: list[Connection], buffer, offset: int, fresh) -> None:
        for j, c in enumerate(run):
            if fresh(c.source.variable):
                self.landing.setdefault(c.source, (buffer, offset + j))

    def _offset(self, array, index: int):
        """A pointer to array[index], for FMI calls that fill or read a slice in place."""
        ctype = array._type_
        self._keep.append(array)
        return ctypes.cast(ctypes.addressof(array) + index * ctypes.sizeof(ctype),
                           ctypes.POINTER(ctype))

    def _compile_recorder(self, instances: dict[str, FmuInstance]) -> None:
        """Two plans for the same columns: `reads` asks every recorded output of its FMU (the
        row after a failure), `extra_reads` + `pieces` take what the exchange has just read
        from its buffers and ask the FMUs only for the rest (every other row)."""
        reads, extra_reads, pieces = [], [], []
        for name, kind, chosen in self.record_groups:
            inst = instances[name]
            get = inst.raw["get"][kind]
            refs, values = inst.buffer([self._variable(e) for e in chosen])
            reads.append((get, inst.handle, refs, ctypes.c_size_t(len(refs)), values, name))
            extra = [e for e in chosen if e not in self.landing]
            spot = {}
            if extra:
                refs, values = inst.buffer([self._variable(e) for e in extra])
                extra_reads.append((get, inst.handle, refs, ctypes.c_size_t(len(refs)),
                                    values, name))
                self._keep.append(values)
                spot = {e: (values, i) for i, e in enumerate(extra)}
            pieces += [self.landing.get(e) or spot[e] for e in chosen]
        self.reads, self.extra_reads = reads, extra_reads
        self.pieces = _coalesce(pieces)

    def _initialize(self, instances: dict[str, FmuInstance]) -> None:
        """Parameters, then initialization mode with start values propagated along the
        connections in dependency order."""
        experiment = self.system.experiment
        for c in self.system.components:
            inst = instances[c.name]
            inst.time = experiment.start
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
        self._call(self.extra_reads, t)
        row = [t]
        for values, lo, hi in self.pieces:
            row += values[lo:hi]
        _hand(observers, row)

    def _simulate(self, observers) -> None:
        """Step to the stop time (self.completed counts the steps done)."""
        experiment = self.system.experiment
        # Ctrl-C is looked at every `poll` steps, a divisor of `every` (one test per step
        # covers both), at least every POLL_STEPS steps whatever the output interval.
        poll = math.gcd(self.every, POLL_STEPS)
        self.completed = 0
        self._steps_function()(self, observers, experiment.steps, experiment.start,
                               experiment.step, self.every, poll)
        t_end = experiment.start + experiment.steps * experiment.step
        self._exchange(t_end)
        self._record(t_end, observers)

    def _steps_function(self):
        """The stepping loop with this system's transfers and doSteps written out one by one
        (_STEPS): loops over them cost the master 1.5 % of the paper loop's time (twelve
        paired runs of the old and the new master, each beside the floor loop of
        benchmarks/loops.py, which has them written out: 1.027 -> 1.011 x the floor)."""
        transfers = "\n".join(_TRANSFER.format(i=i) for i in range(len(self.ops)))
        do_steps = "\n".join(_DO_STEP.format(i=i) for i in range(len(self.steppers)))
        terms = ", ".join([f"f{i}, c{i}, refs{i}, n{i}, values{i}, name{i}"
                           for i in range(len(self.ops))]
                          + [f"do_step{i}, s{i}, stepper{i}" for i in range(len(self.steppers))])
        source = _STEPS.format(terms=terms, transfers=transfers or "        pass",
                               do_steps=do_steps or "        pass")
        # Filed by its text: two systems of one name but other wiring keep their own lines.
        digest = hashlib.sha256(source.encode()).hexdigest()[:10]
        filename = f"<quadcosim master steps: {self.system.name} {digest}>"
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
        scope = {"__name__": __name__, "c_double": ctypes.c_double, "c_int": ctypes.c_int,
                 "terms": (*(x for op in self.ops for x in op),
                           *(x for stepper in self.steppers for x in stepper))}
        exec(compile(source, filename, "exec"), scope)
        return scope["take_steps"]

    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Instantiate, initialize, simulate, free; observers see every recorded row. Ctrl-C
        stops the simulation and nothing after it: the clean-up and the observers' finish
        (the last rows on their way to disk) run to the end whatever is pressed. A press made
        after the simulation had ended is passed on once all that is done (KeyboardInterrupt
        from here with the default handler), so that a caller running one simulation after
        another stops too."""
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
        pool, self._instances = FmuPool(), {}
        wall0 = clock.perf_counter()
        self._finishing = threading.Lock()  # taken by the run's end, or by _abandon
        self._interrupt.overdue = lambda: self._abandon(observers, pool, wall0)
        status, message, self.completed, self._started = "completed", "", 0, False
        try:
            self._instantiate(pool)
            self._compile(self._instances)
            for observer in observers:
                try:
                    observer.start(self.system, self.columns)
                except Exception as error:
                    raise ObserverError(observer, "to start", error) from error
            self._started = True
            self._initialize(self._instances)
            self._simulate(observers)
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
            for inst in self._instances.values():
                inst.free()
            pool.close()
        end_time = experiment.start + self.completed * experiment.step
        result = RunResult(status, message, end_time, self.completed,
                           clock.perf_counter() - wall0, ["time", *self.columns],
                           {n: i.guid for n, i in self.interfaces.items()})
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
        t = error.time + (self.system.experiment.step if error.function == "fmi2DoStep" else 0)
        broken = {n for n, i in self._instances.items() if (i.failed_status or 0) > 2}
        row = [t]
        with contextlib.suppress(FmuCallError):
            for f, c, refs, n, values, name in self.reads:
                if name in broken:
                    row += [float("nan")] * n.value
                    continue
                status = f(c, refs, n, values)
                if status > 1:
                    self._fail(name, f.__name__, status, t)
                row += values
        row += [float("nan")] * (1 + len(self.columns) - len(row))  # what a failed read left
        with contextlib.suppress(ObserverError):
            _hand(observers, row)
