"""One loaded FMU instance: fmpy loads and instantiates it, the master then calls the FMI C
functions directly with value references resolved once and preallocated ctypes buffers.

Logging is always on (fmpy drops every FMU message, even the fatal one, when it is off) and is
routed to Python `logging` under `quadcosim.fmu.<instance>`; the last messages are kept so an
error report can quote the FMU's own words.
"""

import contextlib
import ctypes
import logging
import os
import shutil
import sys
import tempfile
import threading
import zipfile
from collections import deque
from pathlib import Path, PurePath, PureWindowsPath
from urllib.parse import quote

from fmpy import extract, fmi2, freeLibrary
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
)

from quadcosim.errors import RunFailure
from quadcosim.orchestrator.engine.interface import FmuInterface, Variable, read_interface
from quadcosim.orchestrator.engine.interrupts import NotedInterrupt
from quadcosim.orchestrator.engine.system import Component, System

SLAVE_MODULE = "resources/slavemodule.txt"  # where PythonFMU names the slave script
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
DISCARD = 2
_LEVEL = (logging.DEBUG, logging.WARNING, logging.ERROR, logging.ERROR, logging.CRITICAL,
          logging.INFO)
RAW_FUNCTIONS = ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal",
                 "fmi2SetInteger", "fmi2SetBoolean", "fmi2DoStep")
C_TYPE = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
          "Enumeration": ctypes.c_int}


_loaded_here = False  # whether an FMU library was ever loaded into this process
# fmpy loads a library with os.chdir into its folder and back (not back when the load fails):
# the working directory of the whole process. Loads go one at a time and always end where they
# began; a relative path that another thread resolves meanwhile still points elsewhere.
_LOADING = threading.Lock()


def _load(slave_class: type, **kwargs) -> object:
    """fmpy's slave object (it loads the library), the working directory kept."""
    with _LOADING:
        cwd = os.getcwd()
        try:
            return slave_class(**kwargs)
        finally:
            os.chdir(cwd)


def load_slave(slave_class: type, name: str, interface: FmuInterface, unzip_dir: Path,
               instantiate: str) -> object:
    """fmpy's slave object of the FMU unpacked in `unzip_dir`, its library loaded; for a
    PythonFMU, only when its slave module is there (FmuCallError naming `instantiate`, the
    call that would crash the host, else)."""
    try:
        slave = _load(slave_class, guid=interface.guid, unzipDirectory=str(unzip_dir),
                      modelIdentifier=interface.model_identifier, instanceName=name)
    except Exception as error:  # fmpy's "Failed to load shared library ...: <dlerror>"
        raise FmuCallError(name, "loading its library", None, 0.0, str(error)) from None
    if hasattr(slave.dll, "finalizePythonInterpreter") and (
            why := slave_module_problem(unzip_dir)):  # a PythonFMU's library
        slave.freeLibrary()
        raise FmuCallError(name, instantiate, None, 0.0, why)
    return slave


def fmu_libraries_loaded() -> bool:
    return _loaded_here


def note_library_loaded() -> None:
    """Remember that an FMU library was loaded into this process (fmu_libraries_loaded)."""
    global _loaded_here
    _loaded_here = True


def end_process(code: int) -> None:
    """Flush what the process wrote and end it without the interpreter's teardown.

    For processes that loaded FMUs. pythonfmu 0.7 decrements a count in freed memory when a
    process exits with an FMU library loaded, and glibc then aborts now and then, after all
    output was written ("corrupted double-linked list", exit -6). quadcosim's FMUs release that
    state from Python's atexit first (fmu_wrappers.pythonfmu_exit); an FMU built with plain
    pythonfmu 0.7 does not, so skipping the teardown still keeps the exit code the run earned."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


class UnpackError(RunFailure):
    """An FMU cannot be unpacked where it could find itself again (see unpack_problem)."""


def unpack_problem(folder: PurePath) -> str | None:
    """Why a PythonFMU unpacked under the absolute `folder` would not find itself (None: it
    would); a PureWindowsPath is judged as on Windows.

    pythonfmu 0.7's library takes the file URI of its resources apart by hand: it strips
    "file://" ("file:///" on Windows) and decodes %20, nothing else. Under a folder whose URI
    needs another escape (a letter beyond ASCII, '+', '#', '[', '%' ...) or names a host, the
    FMU cannot import its slave module, and the host process then crashes (SIGSEGV) instead of
    failing the instantiation."""
    windows = isinstance(folder, PureWindowsPath)
    prefix = "file:///" if windows else "file://"
    decoded = folder.as_uri().replace("%20", " ")[len(prefix):]
    if type(folder)(decoded) == folder:
        return None
    separators = "/\\:" if windows else "/"
    odd = "".join(sorted({ch for ch in str(folder)
                          if ch not in separators and quote(ch, safe=" ") != ch}))
    why = f"whose path has {odd!r}" if odd else "a network path"
    return (f"FMUs are unpacked under {folder}, {why}: a PythonFMU cannot read that back from "
            "the URI of its resources (pythonfmu 0.7 decodes only %20, and the process would "
            "crash); set TMPDIR (TEMP on Windows) to a folder whose path has only ASCII "
            "letters, digits, spaces and / _ . - ~")


def slave_module_problem(unzip_dir: Path) -> str | None:
    """Why the PythonFMU unpacked in `unzip_dir` could not import its slave module (None: it
    could). pythonfmu 0.7 then crashes its host in fmi2Instantiate (SIGSEGV) rather than
    failing it (docs/internals.md, "pythonfmu and fmpy workarounds")."""
    resources = Path(unzip_dir) / "resources"
    try:  # pythonfmu reads the first line, as it is
        module = (resources / "slavemodule.txt").read_text(encoding="utf-8").split("\n")[0]
    except (OSError, UnicodeDecodeError) as error:
        return f"the FMU's resources/slavemodule.txt cannot be read ({error})"
    if not module or not (resources / f"{module}.py").is_file():
        return (f"the FMU's resources/slavemodule.txt names the module {module!r}, but there "
                f"is no resources/{module}.py")
    return None


def is_pythonfmu(path: Path) -> bool:
    with zipfile.ZipFile(path) as archive:
        return SLAVE_MODULE in archive.namelist()


class FmuCallError(RunFailure):
    """An FMI call returned Discard, Error or Fatal (status None: fmi2Instantiate failed)."""

    def __init__(self, instance: str, function: str, status: int | None, time: float,
                 message: str):
        self.instance, self.function, self.status, self.time = instance, function, status, time
        text = (f"{instance}: {function} failed" if status is None else
                f"{instance}: {function} returned {STATUS[status]} at t = {time:.6g} s")
        first_line = message.split("\n", 1)[0]
        super().__init__(f"{text}: {first_line}" if message else text)


def forget_removed_resource_folders() -> None:
    """Forget the resources folders of PythonFMUs whose unpacked copies are gone.

    pythonfmu 0.7 puts an instance's resources folder on the module search path at every
    fmi2Instantiate and never takes it off (docs/internals.md); a process that runs thousands
    of co-simulations (a sweep's worker) would keep them all and search them at every import.
    """
    sys.path[:] = [p for p in sys.path if not p or os.path.exists(p)]


class SimulationEnded(Exception):
    """An FMU ended the simulation itself (FMI 2.0: fmi2DoStep returned Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true): the run completes at `time`, not a failure.

    Parameters
    ----------
    instance : str
        The FMU instance that ended it.
    time : float
        Where it ended: the instance's fmi2LastSuccessfulTime within the step, else the step's
        start.
    message : str
        The instance's own last words ('' if none).
    how : str
        How it asked (FMI 3.0 says it otherwise).
    """

    def __init__(self, instance: str, time: float, message: str,
                 how: str = "fmi2DoStep returned Discard with "
                            "fmi2GetBooleanStatus(fmi2Terminated) true") -> None:
        self.instance, self.time = instance, time
        text = f"{instance} ended the simulation at t = {time:.6g} s ({how})"
        super().__init__(f"{text}: {message.splitlines()[0]}" if message else text)


def linear_transform(values: ctypes.Array, index: int, factor: float, offset: float) -> int:
    """A transfer step of the master (status OK): values[index] converted in place, between the
    fmi2GetReal that filled it and the fmi2SetReal that passes it on (a connection's
    LinearTransformation)."""
    values[index] = factor * values[index] + offset
    return 0


def clean_message(message: str) -> str:
    """pythonfmu wraps exceptions as 'Fatal py exception encountered: [where] ...\\nrepr'."""
    if message.startswith("Fatal py exception encountered"):
        return message.split("\n", 1)[-1].strip()
    return message.strip()


class FmuInstance:
    """An instantiated FMU with raw access for the master's hot path."""

    def __init__(self, name: str, interface: FmuInterface, unzip_dir: Path) -> None:
        self.name = name
        self.interface = interface
        self.log = logging.getLogger(f"quadcosim.fmu.{name}")
        self.messages: deque[tuple[int, str]] = deque(maxlen=20)
        self._logger = fmi2CallbackLoggerTYPE(self._on_message)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = self._logger
        callbacks.allocateMemory = fmi2.defaultCallbacks.allocateMemory
        callbacks.freeMemory = fmi2.defaultCallbacks.freeMemory
        global _loaded_here
        _loaded_here = True
        self.time = 0.0
        self.step = 0.0  # the communication step: an end the FMU asks for lies within one
        self.failed_status: int | None = None
        self.slave = load_slave(FMU2Slave, name, interface, unzip_dir, "fmi2Instantiate")
        try:
            self.slave.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:  # fmpy's "Failed to instantiate model": the FMU returned NULL
            self.slave.freeLibrary()
            raise FmuCallError(name, "fmi2Instantiate", None, 0.0, self.last_message()
                               or "the FMU returned no instance") from None
        self.component = self.slave.component
        self.handle = ctypes.c_void_p(self.component)  # the raw calls' first argument
        dll = self._fast_library()
        self.raw = {
            "get": {"Real": dll.fmi2GetReal, "Integer": dll.fmi2GetInteger,
                    "Boolean": dll.fmi2GetBoolean, "Enumeration": dll.fmi2GetInteger},
            "set": {"Real": dll.fmi2SetReal, "Integer": dll.fmi2SetInteger,
                    "Boolean": dll.fmi2SetBoolean, "Enumeration": dll.fmi2SetInteger},
        }
        self.do_step = dll.fmi2DoStep

    def _fast_library(self) -> ctypes.CDLL:
        """The FMU's library once more, for the master's hot path, without argument types: the
        master passes ready ctypes objects of the exact C types (`handle`, arrays or pointers,
        c_size_t, c_double, c_int), which spares ctypes converting every argument of every
        call. A PythonFMU's as a PyDLL, whose calls keep the GIL instead of releasing it around
        every call (its code takes it straight back); any other FMU's as a CDLL, whose calls
        release it, so that a call that never returns leaves the stop signal's watchdog
        (interrupts.NotedInterrupt) a thread to run in."""
        kind = ctypes.PyDLL if hasattr(self.slave.dll, "finalizePythonInterpreter") \
            else ctypes.CDLL
        fast = kind(self.slave.dll._name)
        for name in RAW_FUNCTIONS:
            getattr(fast, name).restype = ctypes.c_int  # fmi2Status
        self._fast = fast
        return fast

    def _on_message(self, _env, _name, status, _category, message) -> None:
        text = message.decode("utf-8", "replace")
        self.messages.append((status, text))
        self.log.log(_LEVEL[status] if 0 <= status < 6 else logging.ERROR, "%s", text)

    def last_message(self) -> str:
        """The FMU's most telling recent message: its own Error/Discard text if any."""
        for status, text in reversed(self.messages):
            if status in (2, 3):
                return clean_message(text)
        return clean_message(self.messages[-1][1]) if self.messages else ""

    def fail(self, function: str, status: int) -> None:
        """Raise what a refused call at self.time means: SimulationEnded when a step's Discard
        comes with the FMU's request to terminate, else FmuCallError."""
        self.failed_status = status
        if function == "fmi2DoStep" and status == DISCARD and self._asks_to_terminate():
            raise SimulationEnded(self.name, self._last_successful_time(), self.last_message())
        raise FmuCallError(self.name, function, status, self.time, self.last_message())

    def _asks_to_terminate(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated), except from a PythonFMU: pythonfmu answers
        true after every Discard (its do_step returning False), so there the flag tells
        nothing and a Discard stays a failure (this project's plant leaving its domain)."""
        if self.interface.generation_tool.startswith("PythonFMU"):
            return False
        try:
            return self.slave.getBooleanStatus(fmi2Terminated)
        except Exception:  # an FMU without the status (fmi2Error): a plain Discard
            return False

    def _last_successful_time(self) -> float:
        """fmi2LastSuccessfulTime, if the FMU gives one within the step [time, time + step],
        else the step's start."""
        try:
            reached = self.slave.getRealStatus(fmi2LastSuccessfulTime)
        except Exception:
            return self.time
        return reached if self.time <= reached <= self.time + self.step else self.time

    def call(self, function: str, *args) -> None:
        """Call an fmpy-wrapped FMI function and turn a failure into an FmuCallError."""
        try:
            getattr(self.slave, function)(*args)
        except Exception as error:  # fmpy raises FMICallException (status > Warning)
            self.fail(f"fmi2{function[0].upper()}{function[1:]}", getattr(error, "status", 3))

    def set_values(self, values: dict[str, object]) -> None:
        """Set named values (parameters or start values), each with the call of its type."""
        for name, value in values.items():
            v = self.interface.variables[name]
            vr = [v.value_reference]
            if v.type == "Real":
                self.call("setReal", vr, [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.call("setInteger", vr, [int(value)])
            elif v.type == "Boolean":
                self.call("setBoolean", vr, [bool(value)])
            else:
                self.call("setString", vr, [str(value)])

    def buffer(self, variables: list[Variable]) -> tuple[ctypes.Array, ctypes.Array]:
        """(value references, values) ctypes arrays for one transfer of same-typed variables."""
        kind = variables[0].type
        refs = (ctypes.c_uint * len(variables))(*(v.value_reference for v in variables))
        return refs, (C_TYPE[kind] * len(variables))()

    def reset(self) -> bool:
        """Terminate and fmi2Reset: back to the state after fmi2Instantiate, for another run
        (engine.reuse). False when the FMU refuses either; the instance is then to be freed."""
        with contextlib.suppress(Exception):  # a Discarded instance may refuse to terminate
            self.slave.terminate()
        try:
            self.slave.reset()
        except Exception:
            return False
        self.time, self.step, self.failed_status = 0.0, 0.0, None
        self.messages.clear()
        return True

    def free(self) -> None:
        """Terminate (unless the instance reported Error or Fatal, after which FMI allows only
        freeing it) and free."""
        if (self.failed_status or 0) <= 2:
            with contextlib.suppress(Exception):  # a Discarded instance may refuse
                self.slave.terminate()
        self.slave.freeInstance()
        freeLibrary(self._fast._handle)  # the second handle: now the library can unload


def _file_identity(path: Path) -> tuple[int, int, int]:
    """What tells a rebuilt FMU file from the one unpacked before."""
    stat = os.stat(path)
    return stat.st_ino, stat.st_size, stat.st_mtime_ns


class FmuPool:
    """Unzips each FMU file once and removes the copies when closed."""

    def __init__(self) -> None:
        self._dirs: dict[Path, Path] = {}
        self._unzipped_from: dict[Path, tuple[int, int, int]] = {}

    def unzip(self, path: Path) -> Path:
        """The folder `path` is unpacked in (once); UnpackError naming the file when it cannot
        be, or when a PythonFMU would not find itself there."""
        path = Path(path).resolve()
        if path not in self._dirs:
            try:
                python = is_pythonfmu(path)
            except (OSError, zipfile.BadZipFile) as error:
                raise UnpackError(f"cannot unpack {path.name}: {error}") from error
            if python and (why := unpack_problem(Path(tempfile.gettempdir()))):
                raise UnpackError(f"cannot unpack {path.name}: {why}")
            folder = Path(tempfile.mkdtemp())
            try:
                extract(str(path), unzipdir=folder)
            except Exception as error:  # a damaged member (zlib.error), a full disk, a bad name
                shutil.rmtree(folder, ignore_errors=True)
                raise UnpackError(f"cannot unpack {path.name}: {error}") from error
            self._dirs[path] = folder
            self._unzipped_from[path] = _file_identity(path)
        return self._dirs[path]

    def changed_since_unzipped(self, path: Path) -> bool:
        """Whether the file at `path` was replaced or changed since this pool unpacked it."""
        path = Path(path).resolve()
        if path not in self._dirs:
            return False
        try:
            return _file_identity(path) != self._unzipped_from[path]
        except OSError:  # removed: a new unpack will say so
            return True

    def forget(self, path: Path) -> None:
        """Remove the copy of `path` (unpacked again when next asked for)."""
        path = Path(path).resolve()
        if (folder := self._dirs.pop(path, None)) is not None:
            shutil.rmtree(folder, ignore_errors=True)
            del self._unzipped_from[path]

    def close(self) -> None:
        for folder in self._dirs.values():
            shutil.rmtree(folder, ignore_errors=True)
        self._dirs.clear()
        self._unzipped_from.clear()


def open_instance(name: str, interface: FmuInterface, unzip_dir: Path) -> FmuInstance:
    """The instance of an FMI 2.0 or FMI 3.0 FMU (engine.fmu3), as its modelDescription says.

    Parameters
    ----------
    name : str
        The instance name.
    interface : FmuInterface
        The FMU's interface.
    unzip_dir : Path
        Where the FMU is unpacked.

    Returns
    -------
    FmuInstance
        Instantiated, with the master's raw calls.

    Raises
    ------
    FmuCallError
        The library does not load or the FMU refuses to instantiate.
    """
    if interface.fmi_version.startswith("3"):
        from quadcosim.orchestrator.engine.fmu3 import Fmu3Instance

        return Fmu3Instance(name, interface, unzip_dir)
    return FmuInstance(name, interface, unzip_dir)


def initialization_problems(system: System) -> list[str]:
    """What the FMUs refuse of the system's values at initialization, which no modelDescription
    can declare in min/max (an inertia that is not positive definite): each component
    instantiated alone with its parameters, taken through initialization and freed; one problem
    per component that fails. Alone means without the start values a run passes along the
    connections: this project's FMUs check only their parameters there, another FMU may refuse
    what it is then given."""
    pool, problems = FmuPool(), []
    with NotedInterrupt() as interrupt:
        try:
            for c in system.components:
                problem = _initialization_problem(c, system.experiment.start, pool)
                interrupt.raise_if_pressed()  # pressed while that FMU ran: stop before the next
                problems += [problem] if problem else []
        finally:
            pool.close()
    interrupt.raise_if_pressed()  # pressed while the copies were removed
    return problems


def _initialization_problem(component: Component, start: float, pool: FmuPool) -> str | None:
    try:
        inst = open_instance(component.name, read_interface(component.fmu),
                             pool.unzip(Path(component.fmu)))
    except FmuCallError as error:
        return str(error)
    except UnpackError as error:
        return f"{component.name}: {error}"
    try:
        inst.time = start
        inst.call("setupExperiment", None, start)
        inst.set_values(component.parameters)
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
    except FmuCallError as error:
        return str(error)
    finally:
        inst.free()
    return None
