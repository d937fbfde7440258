"""One loaded FMI 3.0 co-simulation instance, for the same master as FMI 2.0 (engine.fmu).

The master calls every transfer as `function(instance, refs, n, values)` and every step as
`do_step(instance, t, h, no_rejection)`, as the FMI 2.0 C functions take them. FMI 3.0's take
more (fmi3GetFloat64 the number of values too, fmi3DoStep four flags), so each raw call gets a
small adapter over preallocated ctypes objects; Booleans (C bool in FMI 3.0, int in the master's
buffers) and Enumerations (Int64) are converted on the way. An instance is made with
eventModeUsed and earlyReturnAllowed false: a step that asks to terminate ends the run at that
time (as an FMI 2.0 fmi2Terminated does), an early return is refused.
"""

import contextlib
import ctypes
import logging
from collections import deque
from pathlib import Path

from fmpy import freeLibrary
from fmpy.fmi3 import FMU3Slave

from quadcosim.orchestrator.engine.fmu import (
    _LEVEL,
    DISCARD,
    FmuCallError,
    FmuInstance,
    SimulationEnded,
    load_slave,
    note_library_loaded,
)
from quadcosim.orchestrator.engine.interface import FmuInterface

# fmi3DoStep's status is 0-4; these two tell FmuInstance.fail what the flags said.
ASKED_TO_TERMINATE, RETURNED_EARLY = 16, 17
# The master's type name -> (FMI 3.0 name in the C functions, its C type; None: the master's
# own buffer type, passed straight through).
FMI3_CALLS = {"Real": ("Float64", None), "Integer": ("Int32", None),
              "Boolean": ("Boolean", ctypes.c_bool), "Enumeration": ("Int64", ctypes.c_int64)}
SETTERS = {"Real": ("setFloat64", float), "Integer": ("setInt32", int),
           "Enumeration": ("setInt64", int), "Boolean": ("setBoolean", bool),
           "String": ("setString", str)}


def _direct(raw, name: str):
    """fmi3Get/SetX(instance, refs, n, values, n): one value per reference (scalars)."""
    def call(instance, refs, n, values):
        return raw(instance, refs, n, values, n)

    call.__name__ = name
    return call


def _converted(raw, name: str, ctype, reading: bool):
    """fmi3Get/SetX through a scratch array of the FMI 3.0 C type, for the master's ints."""
    def call(instance, refs, n, values):
        count = n.value
        scratch = (ctype * count)()
        if not reading:
            for i in range(count):
                scratch[i] = values[i]
        status = raw(instance, refs, n, scratch, n)
        if reading:
            for i in range(count):
                values[i] = int(scratch[i])
        return status

    call.__name__ = name
    return call


class Fmu3Instance(FmuInstance):
    """An instantiated FMI 3.0 co-simulation FMU with the raw access of FmuInstance."""

    def __init__(self, name: str, interface: FmuInterface, unzip_dir: Path) -> None:
        self.name = name
        self.interface = interface
        self.log = logging.getLogger(f"quadcosim.fmu.{name}")
        self.messages: deque[tuple[int, str]] = deque(maxlen=20)
        note_library_loaded()
        self.time = self.start = 0.0
        self.step = 0.0
        self.failed_status: int | None = None
        self.slave = load_slave(FMU3Slave, name, interface, unzip_dir,
                                "fmi3InstantiateCoSimulation")
        try:
            self.slave.instantiate(loggingOn=True, logMessage=self._on_message3)
        except Exception:  # fmpy's "Failed to instantiate FMU": the FMU returned NULL
            self.slave.freeLibrary()
            raise FmuCallError(name, "fmi3InstantiateCoSimulation", None, 0.0,
                               self.last_message() or "the FMU returned no instance") from None
        self.component = self.slave.component
        self.handle = ctypes.c_void_p(self.component)
        self._fast = ctypes.PyDLL(self.slave.dll._name)
        self.raw = {"get": {}, "set": {}}
        for kind, (fmi3_type, ctype) in FMI3_CALLS.items():
            for verb in ("get", "set"):
                function = f"fmi3{verb.capitalize()}{fmi3_type}"
                raw = getattr(self._fast, function)
                raw.restype = ctypes.c_int
                self.raw[verb][kind] = (_direct(raw, function) if ctype is None else
                                        _converted(raw, function, ctype, verb == "get"))
        self._flags = [ctypes.c_bool(False) for _ in range(3)]  # event, terminate, early
        self._reached = ctypes.c_double(0.0)
        self._step_arguments = (ctypes.c_bool(True), *map(ctypes.byref, self._flags),
                                ctypes.byref(self._reached))
        self.do_step = self._do_step_function()

    def _do_step_function(self):
        """do_step(instance, t, h, no_rejection) -> status, as the master calls fmi2DoStep;
        a request to terminate or an early return comes back as a status of its own."""
        raw = self._fast.fmi3DoStep
        raw.restype = ctypes.c_int
        no_set_state_prior, event, terminate, early, reached = self._step_arguments
        _, terminate_flag, early_flag = self._flags

        def do_step(instance, now, step_size, _no_rejection):
            status = raw(instance, now, step_size, no_set_state_prior, event, terminate,
                         early, reached)
            if terminate_flag.value and status <= DISCARD:
                return ASKED_TO_TERMINATE
            if early_flag.value and status <= 1:
                return RETURNED_EARLY
            return status

        do_step.__name__ = "fmi3DoStep"
        return do_step

    def _on_message3(self, _env, status, _category, message) -> None:
        text = message.decode("utf-8", "replace")
        self.messages.append((status, text))
        self.log.log(_LEVEL[status] if 0 <= status < 5 else logging.ERROR, "%s", text)

    def fail(self, function: str, status: int) -> None:
        """As FmuInstance.fail: SimulationEnded when the step asked to terminate (with OK,
        Warning or Discard), a clear refusal of an early return, else FmuCallError."""
        function = function.replace("fmi2", "fmi3")
        for flag in self._flags:  # an FMU may leave them set: a reused instance starts clear
            flag.value = False
        if status == ASKED_TO_TERMINATE:
            self.failed_status = None
            reached = self._reached.value
            end = reached if self.time <= reached <= self.time + self.step else self.time
            raise SimulationEnded(self.name, end, self.last_message(),
                                  "fmi3DoStep returned terminateSimulation = true")
        self.failed_status = status if status < ASKED_TO_TERMINATE else 3
        if status == RETURNED_EARLY:
            raise FmuCallError(self.name, function, 3, self.time,
                               "returned earlyReturn = true, which it may not: quadcosim "
                               "instantiates FMI 3.0 FMUs with earlyReturnAllowed = false "
                               "and steps with fixed communication points")
        raise FmuCallError(self.name, function, status, self.time, self.last_message())

    def call(self, function: str, *args) -> None:
        """An fmpy-wrapped call by its FMI 2.0 name, as the master makes it: setupExperiment
        keeps the start time, which FMI 3.0 passes to fmi3EnterInitializationMode."""
        if function == "setupExperiment":
            self.start = args[1]
            return
        if function == "enterInitializationMode":
            args = (None, self.start)
        try:
            getattr(self.slave, function)(*args)
        except Exception as error:  # fmpy raises FMICallException (status > Warning)
            self.failed_status = getattr(error, "status", 3)
            raise FmuCallError(self.name, f"fmi3{function[0].upper()}{function[1:]}",
                               self.failed_status, self.time, self.last_message()) from None

    def set_values(self, values: dict[str, object]) -> None:
        """Set named values (parameters or start values), each with the call of its type."""
        for name, value in values.items():
            v = self.interface.variables[name]
            function, convert = SETTERS.get(v.type, ("setString", str))
            self.call(function, [v.value_reference], [convert(value)])

    def free(self) -> None:
        """Terminate (unless the instance reported Error or Fatal) and free."""
        if (self.failed_status or 0) <= DISCARD:
            with contextlib.suppress(Exception):  # a Discarded instance may refuse
                self.slave.terminate()
        self.slave.freeInstance()
        freeLibrary(self._fast._handle)  # the second handle: now the library can unload
