"""The table-driven pythonfmu slave that every quadcosim FMU derives from.

A wrapper declares its interface once, as a tuple of `Var` (name, causality, unit, description,
start); the build reads the same table to write units, display units and dependencies into
modelDescription.xml. Values live in one flat list indexed by value reference, and `get_real`,
`set_real` and `get_integer` are overridden so that one call costs one list comprehension (or
slice) instead of pythonfmu's per-variable getter calls (this is the per-step hot path).
"""

import ctypes
import functools
import json
import math
import os
import sys
import traceback
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NoReturn

from quadcosim.fmu_wrappers.binding import FMI_VERSION, DefaultExperiment, Slave, Status, fmi_name
from quadcosim.fmu_wrappers.pythonfmu_exit import release_state_at_exit
from quadcosim.quantity import declared_range, excluded_ends


@dataclass(frozen=True)
class Var:
    """One FMU variable: causality is "parameter", "input" or "output"."""

    name: str
    causality: str
    unit: str = ""
    description: str = ""
    start: float = 0.0
    display_unit: str = ""
    integer: bool = False
    minimum: float | None = None  # the declared (inclusive) range, None where unbounded
    maximum: float | None = None
    excludes_minimum: bool = False  # an open range: the end itself is not valid
    excludes_maximum: bool = False


def signals_of(names: tuple[str, ...], causality: str, unit_of: dict[str, str],
               description_of: dict[str, str],
               display_unit_of: dict[str, str]) -> tuple[Var, ...]:
    """FMU inputs or outputs for the loop's signal `names`, described from its vocabulary.

    Parameters
    ----------
    names : tuple of str
        The signals, in value-reference order.
    causality : str
        "input" or "output".
    unit_of, description_of : dict
        Each signal's SI unit and description.
    display_unit_of : dict
        The display unit of the signals that have one.

    Returns
    -------
    tuple of Var
        One variable per name, starting at 0.0.
    """
    return tuple(Var(n, causality, unit_of[n], description_of[n], 0.0, display_unit_of.get(n, ""))
                 for n in names)


def parameters_of(cls: type, exclude: tuple[str, ...] = ()) -> tuple[Var, ...]:
    """FMU parameters from a parameter dataclass whose fields are `quadcosim.quantity` fields."""
    return tuple(
        Var(f.name, "parameter", f.metadata["unit"], f.metadata["description"], f.default,
            f.metadata["display_unit"], isinstance(f.default, int), *declared_range(f),
            *excluded_ends(f))
        for f in fields(cls) if f.name not in exclude
    )


class FmuUsageError(ValueError):
    """A bad parameter or input. Its repr is its message, because pythonfmu reports only the repr
    of an exception to the FMI logger."""

    def __repr__(self) -> str:
        return str(self)


# The FMU's Linux front libraries loaded in this process (fmi2_guard.c, one per unpacked copy
# of the FMU): told when the slave survived an error, so that they return fmi2Error rather than
# pythonfmu's fmi2Fatal, and when bytes hold no state. Their flags are per call and thread.
_FRONTS: dict[str, ctypes.PyDLL] = {}


def _find_front(resources: str | None, model_identifier: str) -> None:
    """Remember the front library beside `resources` if the host has loaded it (not on
    Windows, nor in the build process, which only imports the slave)."""
    if resources is None or sys.platform != "linux":
        return
    path = str(Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so")
    if path in _FRONTS:
        return
    try:
        front = ctypes.PyDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        front.quadcosim_state_refused.argtypes = [ctypes.c_char_p]
        front.quadcosim_instance_survived.argtypes = []
    except (OSError, AttributeError):  # not loaded, or pythonfmu's library without the front
        return
    _FRONTS[path] = front


def entry_point(method):
    """Guard an FMI entry point: report the error, then survive pythonfmu's cleanup.

    pythonfmu 0.7 turns an exception into fmi2Fatal and, in doing so, releases its references to
    the slave class, the instance and its log queue, then releases them again when the instance
    is freed: the instance dies under the host and the class's count goes wrong (a segfault at
    exit, seen here). One extra reference to each, taken just before the exception leaves, keeps
    the counts right and the instance usable for fmi2FreeInstance.
    """

    @functools.wraps(method)
    def guarded(self, *args):
        try:
            return method(self, *args)
        except BaseException as error:
            self._survive(error)
            raise

    return guarded


# The FMI 2.0 co-simulation states an instance goes through, in order (fmi2Reset goes back to
# the first): their FMI names and how a host reaches each.
INSTANTIATED, INITIALIZING, STEPPING, TERMINATED = range(4)
PHASE_NAMES = ("instantiated", "initializationMode", "stepComplete", "terminated")
REACHED_BY = ("fmi2Instantiate or fmi2Reset", "fmi2EnterInitializationMode",
              "fmi2ExitInitializationMode", "fmi2Terminate")
VALUE_REFERENCES = 2 ** 32  # fmi2ValueReference is an unsigned int; pythonfmu passes it signed
STATE_KEYS = ("values", "time", "phase", "model")
# How far (relative to 1 s + |t|) a step may start from where the last one ended: masters
# compute t_k in their own way (a running sum, start + k h, integer nanoseconds), a few ulp
# apart; a larger gap is a step going backwards or skipping time.
TIME_SLACK = 1e-9


def _reached_by(phase: int) -> str:
    """How a host reaches `phase`, in this FMI version's function names."""
    return " or ".join(fmi_name(name) for name in REACHED_BY[phase].split(" or "))


def _article(word: str) -> str:
    return "an" if word[0] in "AEIOU" else "a"


class TableSlave(Slave):
    """Base of the quadcosim FMUs; subclasses set VARIABLES and implement the hooks below.

    `Slave` is pythonfmu's FMI 2.0 slave here, pythonfmu3's FMI 3.0 one in the FMI 3.0 build
    (binding.py, binding_fmi3.py): the same class exports both versions."""

    VARIABLES: tuple[Var, ...] = ()
    DIRECT_FEEDTHROUGH = False  # do outputs depend on inputs at the same instant?
    PARAMETERS: type | None = None  # the parameter dataclass (quadcosim.quantity fields)
    LAW: type | None = None  # the block's model, built from valid PARAMETERS at initialization
    # The paper's run: what a tool that imports one FMU proposes (the scenarios set their own).
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        release_state_at_exit(self.resources, type(self).__name__)
        _find_front(self.resources, type(self).__name__)
        self.values = [v.start for v in self.VARIABLES]
        self.index = {v.name: i for i, v in enumerate(self.VARIABLES)}
        self.phase = INSTANTIATED
        self.initialized = False  # phase >= STEPPING: the parameters are fixed, the model built
        self.experiment_set = False
        self.law = None
        self.stale = True
        self.time = 0.0
        self._checked_sets: set = set()
        self._last_checked = None
        self._last_run: tuple[int, int] | None = None  # _last_checked as a slice, if it is one
        self._last_integers = None  # the last value references read by fmi2GetInteger, checked
        self._last_reals = None  # the same for fmi2GetReal
        self.register_table()
        self.register_independent()

    def _value(self, i: int):
        if self.stale:
            self.refresh()
            self.stale = False
        return self.values[i]

    def _store(self, i: int, x) -> None:
        self._check_settable((i,), fmi_name("fmi2Set"), self.VARIABLES[i].integer)
        self.values[i] = x
        self.stale = True

    # --- FMI entry points (the hot ones, get/set_real, do_step and get_integer, guard
    # themselves: no decorator frame). The state and value-reference checks of a get or set
    # run when its references differ from the last call's; every change of state forgets
    # those, so that a master transferring the same references every step pays one list
    # compare. ----------------------------------------------------------------------------------
    def get_real(self, vrs: list[int]) -> list[float]:
        try:
            if vrs != self._last_reals:
                self._check_readable(vrs, fmi_name("fmi2GetReal"), integer=False)
                self._last_reals = vrs
            if self.stale:
                self.refresh()
                self.stale = False
            v = self.values
            return [v[i] for i in vrs]
        except BaseException as error:
            self._survive(error)
            raise

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        try:
            if vrs != self._last_checked:
                key = (self.phase, *vrs)
                if key not in self._checked_sets:
                    self._check_settable(vrs, fmi_name("fmi2SetReal"), integer=False)
                    self._checked_sets.add(key)
                self._last_checked = vrs
                # A master sets the same run of inputs every step: one slice assignment then.
                lo = vrs[0] if vrs else 0
                hi = lo + len(vrs)
                self._last_run = (lo, hi) if vrs == list(range(lo, hi)) else None
            if self._last_run:
                self.values[self._last_run[0]:self._last_run[1]] = values
            else:
                v = self.values
                for i, x in zip(vrs, values):
                    v[i] = x
            self.stale = True
        except BaseException as error:
            self._survive(error)
            raise

    @entry_point
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._require("fmi2SetupExperiment", INSTANTIATED)
        if not math.isfinite(start_time):
            self.fail(f"fmi2SetupExperiment: startTime = {start_time!r} s is not finite")
        if stop_time is not None and not stop_time >= start_time:
            self.fail(f"fmi2SetupExperiment: stopTime = {stop_time!r} s is before startTime = "
                      f"{start_time!r} s")
        self.time = start_time
        self.experiment_set = True

    @entry_point
    def enter_initialization_mode(self) -> None:
        self._require(fmi_name("fmi2EnterInitializationMode"), INSTANTIATED)
        if self.SETS_UP_EXPERIMENT and not self.experiment_set:
            self.fail("fmi2EnterInitializationMode before fmi2SetupExperiment: FMI 2.0 has the "
                      "experiment set up first, in state instantiated")
        self._enter(INITIALIZING)

    @entry_point
    def exit_initialization_mode(self) -> None:
        self._require(fmi_name("fmi2ExitInitializationMode"), INITIALIZING)
        self.start()
        self._enter(STEPPING)
        self.stale = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if not (0.0 < step_size < math.inf and self.phase == STEPPING
                    and abs(current_time - self.time) <= TIME_SLACK * (1.0 + abs(self.time))):
                self._check_step(current_time, step_size)
            ok = self.advance(step_size)
            self.time = current_time + step_size
            self.stale = True
            return ok
        except BaseException as error:
            self._survive(error)
            raise

    @entry_point
    def terminate(self) -> None:
        self._require(fmi_name("fmi2Terminate"), INITIALIZING, STEPPING)
        self._enter(TERMINATED)

    @entry_point
    def _get_fmu_state(self) -> dict:
        """The whole instance as plain JSON-able data (also what fmi2SerializeFMUstate writes)."""
        return {"values": list(self.values), "time": self.time, "phase": self.phase,
                "model": self.snapshot()}

    @entry_point
    def _set_fmu_state(self, state: dict) -> None:
        """Into any instance: the model is rebuilt from the restored parameters (they may not
        be this instance's), and the checks cached for the old state are dropped. A state that
        does not fit, or whose model part the model refuses, leaves the instance as it was."""
        if problem := self._state_problem(state):
            self.fail(f"{fmi_name('fmi2SetFMUstate')}: {problem}")
        before = self._get_fmu_state()
        try:
            self._apply_state(state)
        except Exception as error:
            self._apply_state(before)
            self.fail(f"{fmi_name('fmi2SetFMUstate')}: the state does not fit this FMU "
                      f"({error!r})")

    def _apply_state(self, state: dict) -> None:
        self.values[:] = state["values"]
        self.time = state["time"]
        # a state from initialization on holds a time the next step must start from
        self.experiment_set = self.experiment_set or state["phase"] >= INITIALIZING
        self._enter(state["phase"])
        self.rebuild()
        self.restore(state["model"])
        self.stale = True

    @classmethod
    def _state_problem(cls, state: object) -> str | None:
        """What makes `state` no state of this FMU (None: it is one)."""
        if not isinstance(state, dict):
            return f"not a state of {cls.__name__}"
        if "invalid" in state:
            return state["invalid"]
        if sorted(state) != sorted(STATE_KEYS):
            return f"a state of {cls.__name__} has the keys {list(STATE_KEYS)}, not {list(state)}"
        values, time, phase = state["values"], state["time"], state["phase"]
        if not (isinstance(values, list) and len(values) == len(cls.VARIABLES)
                and all(type(x) in (int, float) for x in values)):
            return f"a state of {cls.__name__} holds {len(cls.VARIABLES)} numbers"
        if type(time) not in (int, float) or not math.isfinite(time):
            return f"time {time!r} is not a finite number"
        if phase not in (INSTANTIATED, INITIALIZING, STEPPING, TERMINATED):
            return f"state {phase!r} is none of {list(range(4))}"
        return None

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> dict:
        """The state in `data`; never raises, because pythonfmu would then release the
        instance's objects once per call (the second bad call leaves the host a freed
        instance): bytes that hold no state give a state that fmi2SetFMUstate refuses with
        the reason."""
        try:
            state = json.loads(data.decode("utf-8"))
            problem = cls._state_problem(state)
        except (ValueError, RecursionError) as error:  # bad UTF-8 or JSON, nesting too deep
            problem = f"{type(error).__name__}: {error}"
        if problem is None:
            return state
        reason = f"the bytes hold no state of {cls.__name__} ({problem})"
        for front in _FRONTS.values():
            front.quadcosim_state_refused(reason.encode("utf-8", "replace"))
        return {"invalid": reason}

    def get_integer(self, vrs: list[int]) -> list[int]:
        try:
            if vrs != self._last_integers:
                self._check_readable(vrs, fmi_name("fmi2GetInteger"), integer=True)
                self._last_integers = vrs
            if self.stale:
                self.refresh()
                self.stale = False
            v = self.values
            return [int(v[i]) for i in vrs]
        except BaseException as error:
            self._survive(error)
            raise

    @entry_point
    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._check_settable(vrs, fmi_name("fmi2SetInteger"), integer=True)
        for i, x in zip(vrs, values):
            self.values[i] = x
        self.stale = True

    # No Boolean or String variables: pythonfmu's versions would fail without the guard.
    @entry_point
    def get_boolean(self, vrs: list[int]) -> NoReturn:
        self._no_variables_of("Boolean", vrs)

    @entry_point
    def set_boolean(self, vrs: list[int], values: list[bool]) -> NoReturn:
        self._no_variables_of("Boolean", vrs)

    @entry_point
    def get_string(self, vrs: list[int]) -> NoReturn:
        self._no_variables_of("String", vrs)

    @entry_point
    def set_string(self, vrs: list[int], values: list[str]) -> NoReturn:
        self._no_variables_of("String", vrs)

    def to_xml(self, model_options: dict | None = None):
        """pythonfmu's modelDescription; it reads the start values through get_real and
        get_integer, which FMI allows only from initialization mode on."""
        self._enter(INITIALIZING)
        try:
            return super().to_xml(model_options or {})
        finally:
            self._enter(INSTANTIATED)

    def log(self, msg: str, status: Status = Status.ok, category=None,
            debug=None) -> None:
        """FMI passes a message to the host's logger as a printf format: a '%' in it (an
        instance name, a value) would be read as a conversion, and '%s' or '%n' crash a C
        host."""
        super().log(msg.replace("%", "%%"), status, category, debug)

    def _survive(self, error: BaseException) -> None:
        """Report the error, then take the references pythonfmu is about to drop twice: the
        instance stays usable, which the front library is told."""
        self._report(error)
        for obj in (type(self), self, self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        for front in _FRONTS.values():
            front.quadcosim_instance_survived()

    def _report(self, error: BaseException) -> None:
        """Log the error with status Error (pythonfmu then adds its own Fatal line, repr only)."""
        if isinstance(error, FmuUsageError):
            self.log(str(error), Status.error)
        else:
            text = "".join(traceback.format_exception(error)).rstrip()
            self.log(f"{self.instance_name}: internal error at t = {self.time:.6g} s: "
                     f"{type(error).__name__}: {error}\n{text}", Status.error)

    def _enter(self, phase: int) -> None:
        """Move to `phase`; the checks cached for the last one no longer hold."""
        self.phase = phase
        self.initialized = phase >= STEPPING
        self._last_checked = self._last_run = self._last_integers = self._last_reals = None

    def _require(self, function: str, *phases: int) -> None:
        """A usage error unless the instance is in one of `phases`."""
        if self.phase not in phases:
            allowed = " or ".join(f"{PHASE_NAMES[p]} (after {_reached_by(p)})" for p in phases)
            self.fail(f"{function} in state {PHASE_NAMES[self.phase]} (after "
                      f"{_reached_by(self.phase)}): FMI {FMI_VERSION} allows it only in state "
                      f"{allowed}")

    def _check_step(self, current_time: float, step_size: float) -> None:
        """Refuse a step out of turn; the first step of a block that was not told its start
        time (FMI 3.0, pythonfmu3) sets the block's clock instead."""
        self._require(fmi_name("fmi2DoStep"), STEPPING)
        if not 0.0 < step_size < math.inf:
            self.fail(f"communication step size {step_size!r} s: it must be a finite number > 0")
        if not (self.SETS_UP_EXPERIMENT or self.experiment_set) and math.isfinite(current_time):
            self.time, self.experiment_set = current_time, True
            return
        self.fail(f"{fmi_name('fmi2DoStep')} from t = {current_time!r} s: the last step ended "
                  f"at t = {self.time!r} s, where the next one must start")

    def _unknown_reference(self, vrs) -> FmuUsageError | None:
        """The usage error for the first value reference in `vrs` that names no variable
        (None when all do). pythonfmu passes a reference of 2**31 or more as a negative
        number: the error names the one the host gave."""
        unknown = [i for i in vrs if not 0 <= i < len(self.VARIABLES)]
        if unknown and unknown[0] == getattr(self, "time_reference", None):
            return FmuUsageError(f"{self.instance_name}: valueReference {unknown[0]} is time, "
                                 f"the independent variable: read it with "
                                 f"{fmi_name('fmi2GetReal')}; it cannot be set")
        if unknown:
            return FmuUsageError(f"{self.instance_name}: no variable has valueReference "
                                 f"{unknown[0] % VALUE_REFERENCES} (they are 0 to "
                                 f"{len(self.VARIABLES) - 1})")
        return None

    def _no_variables_of(self, kind: str, vrs: list[int]) -> NoReturn:
        self.fail(f"has no {kind} variables (valueReference "
                  f"{[i % VALUE_REFERENCES for i in vrs]} asked for); its variables are "
                  f"{fmi_name('Real')} and {fmi_name('Integer')}")

    def _check_type(self, vrs, integer: bool, verb: str) -> None:
        """Every reference names a variable of the call's type; `verb`: "Get" or "Set"."""
        if unknown := self._unknown_reference(vrs):
            raise unknown
        for i in vrs:
            v = self.VARIABLES[i]
            if v.integer != integer:
                right = "Integer" if v.integer else "Real"
                kind = fmi_name(right)
                raise FmuUsageError(f"{self.instance_name}: {v.name} is {_article(kind)} "
                                    f"{kind}; {'read' if verb == 'Get' else 'set'} it with "
                                    f"{fmi_name(f'fmi2{verb}{right}')}")

    def _check_readable(self, vrs, function: str, integer: bool) -> None:
        self._require(function, INITIALIZING, STEPPING, TERMINATED)
        self._check_type(vrs, integer, "Get")

    def _check_settable(self, vrs, function: str, integer: bool) -> None:
        self._require(function, INSTANTIATED, INITIALIZING, STEPPING)
        self._check_type(vrs, integer, "Set")
        for i in vrs:
            v = self.VARIABLES[i]
            if v.causality == "output":
                raise FmuUsageError(f"{self.instance_name}: {v.name} is an output; only inputs "
                                    "and parameters can be set")
            if v.causality == "parameter" and self.initialized:
                raise FmuUsageError(f"{self.instance_name}: parameter {v.name} is fixed after "
                                    "initialization; set it before "
                                    f"{fmi_name('fmi2ExitInitializationMode')}")

    # --- helpers for subclasses -------------------------------------------------------------
    def read(self, cls: type) -> object:
        """An instance of the parameter dataclass `cls` from the current parameter values."""
        kwargs = {}
        for f in fields(cls):
            value = self.values[self.index[f.name]]
            kwargs[f.name] = int(value) if isinstance(f.default, int) else float(value)
        return cls(**kwargs)

    def valid_parameters(self) -> object:
        """The PARAMETERS instance of the current values, or a usage error listing every
        problem."""
        p = self.read(self.PARAMETERS)
        problems = p.problems()
        if problems:
            self.fail("invalid parameters: " + "; ".join(problems))
        return p

    def current_law(self) -> object | None:
        """The law; before initialization ends, the one for the parameters set so far (None
        while they are invalid), so that outputs read in initialization mode already mean
        something."""
        if self.law is not None:
            return self.law
        p = self.read(self.PARAMETERS)
        return None if p.problems() else self.LAW(p)

    def fail(self, message: str) -> NoReturn:
        """Stop with a usage error that names this instance."""
        raise FmuUsageError(f"{self.instance_name}: {message}")

    def check_finite(self, first: int, count: int) -> None:
        """Raise a usage error naming the first non-finite value among values[first:first+count].

        One sum decides in the common case: it is finite when every term is (an overflow to
        inf only costs the element-wise look)."""
        total = sum(self.values[first:first + count])
        if total - total == 0.0:
            return
        for i in range(first, first + count):
            if not math.isfinite(self.values[i]):
                self.fail(f"input {self.VARIABLES[i].name} = {self.values[i]!r} at "
                          f"t = {self.time:.6g} s is not finite")

    # --- hooks ------------------------------------------------------------------------------
    def refresh(self) -> None:
        """Bring outputs up to date with the current inputs and parameters (called lazily)."""

    def start(self) -> None:
        """Validate the parameters and build the law (if the block has one), at
        fmi2ExitInitializationMode."""
        if self.LAW is not None:
            self.law = self.LAW(self.valid_parameters())

    def rebuild(self) -> None:
        """The model for the parameter values just restored by fmi2SetFMUstate (valid when
        the state was taken after initialization)."""
        self.law = None
        if self.LAW is not None and self.initialized:
            self.law = self.LAW(self.read(self.PARAMETERS))

    def advance(self, step_size: float) -> bool:
        """One communication step; False means Discard."""
        return True

    def snapshot(self) -> object:
        """Internal model state beyond the variable values, as JSON-able data (None if none)."""
        return None

    def restore(self, snapshot: object) -> None:
        """Undo to a `snapshot()`."""
