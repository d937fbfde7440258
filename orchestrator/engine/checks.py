"""Static checks of a system before anything runs. Like fmpy's validation, `check_system`
returns every problem it finds (empty when the system can run); each message names the offender
and what would be valid. `SystemCheckError` carries such a list to the caller."""

import difflib
import math
import numbers
import os
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from functools import lru_cache
from pathlib import Path

import fmpy

from quadcosim.advice import fmu_build_advice
from quadcosim.errors import RunError
from quadcosim.orchestrator.engine.fmu import SLAVE_MODULE, is_pythonfmu, unpack_problem
from quadcosim.orchestrator.engine.interface import (
    FmuInterface,
    InterfaceError,
    Variable,
    read_interface,
)
from quadcosim.orchestrator.engine.schedule import AlgebraicLoopError, transfer_order
from quadcosim.orchestrator.engine.system import (
    Endpoint,
    LinearTransformation,
    System,
    value_problem,
)


class SystemCheckError(RunError):
    """Raised when the static checks or a trial initialization find a system cannot run.

    The system cannot run (or be exported) as given: the static checks, or the FMUs taken
    through initialization with their parameters, found problems.

    Parameters
    ----------
    problems : list of str
        Every problem found, each naming the offender and what would be valid.

    Attributes
    ----------
    problems : list of str
        As given; the message lists them one a line.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("the system cannot run:\n" + "\n".join(f"  - {p}" for p in problems))


def _suggest(name: str, valid) -> str:
    valid = sorted(valid)
    close = difflib.get_close_matches(name, valid, n=3)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    return f"{hint}; valid: {', '.join(valid)}"


def _load(system: System) -> tuple[dict[str, FmuInterface], list[str]]:
    interfaces, problems = {}, []
    names = [c.name for c in system.components]
    for duplicate in sorted({n for n in names if names.count(n) > 1}):
        problems.append(f"component name {duplicate!r} is used more than once")
    for c in system.components:
        path = Path(c.fmu)
        if not path.exists():
            problems.append(f"{c.name}: FMU file {c.shown} does not exist (for the "
                            f"project's FMUs: {fmu_build_advice()})")
            continue
        if not path.is_file():
            problems.append(f"{c.name}: {c.shown} is a folder; the master runs .fmu archives")
            continue
        try:
            interfaces[c.name] = read_interface(path, c.shown)
        except InterfaceError as error:
            problems.append(f"{c.name}: {error}")
            continue
        problems += [f"{c.name}: {c.shown} {p}" for p in archive_problems(interfaces[c.name])]
    return interfaces, problems


def archive_problems(interface: FmuInterface) -> list[str]:
    """What the archive lacks to be instantiated on this platform.

    Parameters
    ----------
    interface : FmuInterface
        The FMU's interface (its archive is opened at `interface.path`).

    Returns
    -------
    list of str
        A missing binary for this platform and, in a PythonFMU archive, a missing slave script
        (pythonfmu 0.7 crashes the host process, fmpy's too, when it cannot load its slave);
        empty when nothing is missing.
    """
    stat = os.stat(interface.path)
    return list(_archive_problems(str(interface.path), stat.st_mtime_ns, stat.st_size,
                                  interface.generation_tool.startswith("PythonFMU"),
                                  interface.model_identifier, interface.fmi_version))


@lru_cache(maxsize=64)  # a sweep's worker checks the same archives before every run
def _archive_problems(path: str, _mtime_ns: int, _size: int, python: bool,
                      model_identifier: str, fmi_version: str) -> tuple[str, ...]:
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        if not python:
            script = None
        elif SLAVE_MODULE in names:
            script = archive.read(SLAVE_MODULE).decode("utf-8", "replace").strip()
        else:
            script = ""
    problems = []
    platform = fmpy.platform_tuple if fmi_version.startswith("3") else fmpy.platform
    binary = f"binaries/{platform}/{model_identifier}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        found = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2})
        problems.append(f"has no binary for this platform ({binary}; it has binaries for: "
                        f"{', '.join(found) or 'none'}): rebuild it here or use the one built "
                        "for this platform")
    if script == "":
        problems.append(f"is a PythonFMU archive without {SLAVE_MODULE}: rebuild it")
    elif script and f"resources/{script}.py" not in names:
        problems.append(f"is a PythonFMU archive whose slave script resources/{script}.py is "
                        "missing: rebuild it")
    return tuple(problems)


def unpack_problems(interfaces: Iterable[FmuInterface]) -> list[str]:
    """Whether the PythonFMUs among `interfaces` can run from where the master unpacks them.

    Parameters
    ----------
    interfaces : iterable of FmuInterface
        The system's FMUs; only the PythonFMUs among them are concerned.

    Returns
    -------
    list of str
        One problem naming them all when they cannot be unpacked into the temp folder and
        find themselves there; empty when they can.
    """
    python = [i.path.name for i in interfaces if is_pythonfmu(i.path)]  # as FmuPool judges
    why = unpack_problem(Path(tempfile.gettempdir())) if python else None
    return [f"{', '.join(python)}: {why}"] if why else []


def _check_parameters(system: System, interfaces: dict[str, FmuInterface]) -> list[str]:
    """Values for parameters, or start values for inputs no connection drives."""
    problems = []
    driven = {c.target: c.source for c in system.connections}
    for c in system.components:
        interface = interfaces.get(c.name)
        if interface is None:
            continue
        settable = [n for n, x in interface.variables.items() if x.causality == "parameter"
                    or (x.causality == "input" and Endpoint(c.name, n) not in driven)]
        for name, value in c.parameters.items():
            v = interface.variables.get(name)
            source = driven.get(Endpoint(c.name, name))
            if v is None:
                problems.append(f"{c.name}.{name}: no such variable{_suggest(name, settable)}")
            elif v.causality not in ("parameter", "input"):
                problems.append(f"{c.name}.{name} is an {v.causality}, not a parameter; "
                                f"parameters of {c.name}: {', '.join(settable)}")
            elif source is not None:
                problems.append(f"{c.name}.{name} is an input connected to {source}, which sets "
                                f"it every step; parameters of {c.name}: {', '.join(settable)}")
            elif (why := value_problem(value, v.type)) is not None:
                problems.append(f"{c.name}.{name} = {value!r} {why} ({v.type} expected)")
            elif (why := v.bound_problem(value)) is not None:
                problems.append(f"{c.name}.{name} = {value!r} {why}")
    return problems


def substep_problems(interface: FmuInterface, step: float, values: Mapping[str, object],
                     where: str = "") -> list[str]:
    """What the FMU's sub-step rules refuse of its parameter `values` at the step `step`.

    A sub-step rule (quadcosim.quantity.SubstepRule: the step over a number of sub-steps must
    not exceed a time constant) relates three values, which no declared range can say; the
    project's FMUs declare theirs in quadcosim's vendor annotation (the plant's: n_substeps
    and tau_rotor), and the FMU itself refuses a step that breaks it, at its first doStep.
    An FMU without the annotation (a foreign plant) is not checked here: what its parameters
    mean is its makers' to say.

    Parameters
    ----------
    interface : FmuInterface
        The FMU's interface, with its rules.
    step : float
        The communication step, s (a valid one: Experiment.problem found none).
    values : mapping of str to object
        The FMU's parameter values as run (FmuInterface.parameters_as_run).
    where : str
        Prefixed to the parameters' names in the messages ("plant.").

    Returns
    -------
    list of str
        One problem per rule broken, naming the smallest number of sub-steps (or the largest
        step) that fits; none for values the parameter checks refuse already.
    """
    problems = []
    for rule in interface.substep_rules:
        substeps, lag = (interface.variables.get(name) for name in (rule.substeps, rule.lag))
        n, tau = values.get(rule.substeps), values.get(rule.lag)
        if substeps is None or lag is None or not (_is_count(n) and _is_time(tau)) \
                or substeps.bound_problem(n) or lag.bound_problem(tau):
            continue  # a value the parameter checks refuse, or a rule naming no parameter
        maximum = None if substeps.maximum is None else int(substeps.maximum)
        if why := rule.problem(step, int(n), float(tau), maximum, where):
            problems.append(why)
    return problems


def _is_count(value: object) -> bool:
    """A whole number >= 1 (an Integer's value may arrive as 5.0)."""
    return _is_time(value) and value >= 1 and value == int(value)


def _is_time(value: object) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value))


def _check_substeps(system: System, interfaces: dict[str, FmuInterface]) -> list[str]:
    """substep_problems of every component, at the system's step."""
    return [p for c in system.components if (interface := interfaces.get(c.name))
            for p in substep_problems(interface, system.experiment.step,
                                      interface.parameters_as_run(c.parameters), f"{c.name}.")]


def _endpoint_problem(end: Endpoint, interfaces: dict[str, FmuInterface], causality: str,
                      known: list[str]) -> str | None:
    if end.component not in known:
        return f"{end}: no component {end.component!r}{_suggest(end.component, known)}"
    interface = interfaces.get(end.component)
    if interface is None:
        return None  # already reported as a missing FMU
    v = interface.variables.get(end.variable)
    valid = [v.name for v in interface.of_causality(causality)]
    if v is None:
        return f"{end}: no such variable{_suggest(end.variable, valid)}"
    if v.causality != causality:
        return (f"{end} is an {v.causality}; a connection needs an {causality} there "
                f"(causality mismatch); {causality}s of {end.component}: {', '.join(valid)}")
    return None


def _check_connections(system: System, interfaces: dict[str, FmuInterface]) -> list[str]:
    problems, driven = [], {}
    known = [c.name for c in system.components]
    for conn in system.connections:
        p1 = _endpoint_problem(conn.source, interfaces, "output", known)
        p2 = _endpoint_problem(conn.target, interfaces, "input", known)
        problems += [p for p in (p1, p2) if p]
        if p1 or p2 or conn.source.component not in interfaces \
                or conn.target.component not in interfaces:
            continue
        if conn.target in driven:
            problems.append(f"{conn.target} is connected twice: from {driven[conn.target]} and "
                            f"from {conn.source}")
        driven[conn.target] = conn.source
        src = interfaces[conn.source.component].variables[conn.source.variable]
        dst = interfaces[conn.target.component].variables[conn.target.variable]
        if why := _connection_problem(src, dst, conn.transformation):
            problems.append(f"{conn}: {why}")
    for c in system.components:
        interface = interfaces.get(c.name)
        for v in interface.of_causality("input") if interface else []:
            if Endpoint(c.name, v.name) not in driven and v.start is None \
                    and v.name not in c.parameters:
                problems.append(f"{c.name}.{v.name} is an unconnected input without a start "
                                "value: connect it or give it a value")
    return problems


TRANSFERRED = ("Real", "Integer", "Boolean", "Enumeration")  # what the master's buffers hold


def _connection_problem(src: Variable, dst: Variable,
                        transformation: LinearTransformation | None) -> str | None:
    """Why the master cannot pass `src`'s value to `dst` (None: it can). A unit on one side
    only is accepted (system_notes tells it): many exporters declare none."""
    if src.type != dst.type:
        return f"type mismatch ({src.type} -> {dst.type})"
    if src.type not in TRANSFERRED:
        return (f"a {src.type} connection; the master transfers "
                f"{', '.join(TRANSFERRED[:-1])} and {TRANSFERRED[-1]} values (give the input "
                "a value instead, or leave it its start value)")
    if transformation is not None:
        if src.type != "Real":
            return ("a linear transformation applies to Real connections only (this one is "
                    f"{src.type})")
        return transformation.problem()
    if src.unit and dst.unit and src.unit != dst.unit:
        return (f"unit mismatch ({src.unit} -> {dst.unit}): convert with a linear "
                "transformation on the connection (ssc:LinearTransformation factor and offset "
                "in the SSP)")
    return None


def system_notes(system: System) -> list[str]:
    """What a run of `system` does that its description does not say outright.

    Parameters
    ----------
    system : System
        The system; components whose FMU cannot be read are skipped (`check_system`
        reports them).

    Returns
    -------
    list of str
        For `validate` and summary.json: how a step the description lacks was chosen, values
        passed between a unit and none or converted, String outputs results.csv leaves out.
    """
    notes = [system.experiment.step_note] if system.experiment.step_note else []
    interfaces, _ = _load(system)
    for conn in system.connections:
        src, dst = (interfaces[end.component].variables.get(end.variable)
                    if end.component in interfaces else None
                    for end in (conn.source, conn.target))
        if src is None or dst is None or src.type != "Real":
            continue
        units = f"{src.unit or 'no unit'} -> {dst.unit or 'no unit'}"
        if conn.transformation is not None:
            notes.append(f"{conn}: {units}, converted as {conn.transformation}")
        elif bool(src.unit) != bool(dst.unit):
            notes.append(f"{conn}: {units}; the value is passed on as it is")
    for c in system.components:
        interface = interfaces.get(c.name)
        notes += [f"{c.name}.{v.name} is a {v.type} output: results.csv holds numbers only, "
                  "so it is not recorded"
                  for v in (interface.of_causality("output") if interface else [])
                  if v.type not in TRANSFERRED]
    return notes


def check_system(system: System, algorithm: str = "gauss-seidel") -> list[str]:
    """Every problem that would stop a system from running, found without running it.

    Like fmpy's validation, it lists them all rather than stopping at the first: component
    names, FMU files (present, readable, with a binary for this platform), parameter and start
    values against the FMUs' declarations (their ranges, and the sub-step rules that tie two
    of them to the step: `substep_problems`), connections (endpoints, causality, types, units,
    inputs fed twice or not at all), the experiment, and algebraic loops.

    Parameters
    ----------
    system : System
        The system to check; its FMUs are read, not instantiated.
    algorithm : str
        "gauss-seidel" (default) or "jacobi": only Gauss-Seidel can meet an algebraic loop.

    Returns
    -------
    list of str
        Every problem, each naming the offender and what would be valid; empty when the
        system can run.
    """
    problems = [p for c in system.components if (p := name_problem(c.name))]
    interfaces, found = _load(system)
    problems += found
    problems += unpack_problems(interfaces.values())
    problems += _check_parameters(system, interfaces)
    problems += _check_connections(system, interfaces)
    if why := system.experiment.problem():
        note = system.experiment.step_note  # where a step the description lacks came from
        problems.append(f"{why} ({note})" if note else why)
    else:
        problems += _check_substeps(system, interfaces)
    problems += _check_loops(system, interfaces, algorithm)
    return problems


def name_problem(name: object) -> str | None:
    """Why `name` cannot name a component.

    A name heads its columns in a comma-separated header (<name>.<variable>). A name with a
    '.' runs, but `--set` and `record` read "a.b.c" as component "a".

    Parameters
    ----------
    name : object
        The name given.

    Returns
    -------
    str or None
        Why it is no name (not a non-empty string, or one holding ',', '"' or control
        characters); None when it is one.
    """
    if not isinstance(name, str) or not name:
        return f"component name {name!r}: a name is a non-empty string"
    odd = sorted({ch for ch in name if ch in ',"' or not ch.isprintable()})
    if odd:
        return (f"component name {name!r} has {''.join(odd)!r}: a name may not hold ',', '\"', "
                "tabs, line breaks or other control characters")
    return None


def _check_loops(system: System, interfaces: dict[str, FmuInterface],
                 algorithm: str) -> list[str]:
    """An algebraic loop (Gauss-Seidel only: Jacobi delays every connection by a step),
    whenever every connection resolves (other problems or not)."""
    kinds = {}
    for c in system.connections:
        interface = interfaces.get(c.source.component)
        variable = interface.variables.get(c.source.variable) if interface else None
        if variable is None or c.target.component not in interfaces:
            return []
        kinds[c] = variable.type
    try:
        transfer_order([c.name for c in system.components], system.connections, interfaces,
                       kinds, algorithm)
    except AlgebraicLoopError as error:
        return [str(error)]
    return []
