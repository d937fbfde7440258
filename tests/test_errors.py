"""One error family: every exception class the project defines is a QuadcosimError (a
SetupError or a RunFailure), crosses a process boundary intact, and the CLI turns it into its
exit code in one handler."""

import ast
import importlib
import inspect
import pickle
import pkgutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from quadcosim.errors import QuadcosimError, RunError, RunFailure, SetupError
from quadcosim.fmu_wrappers.bundle import collect
from quadcosim.fmu_wrappers.catalog import CATALOG
from quadcosim.orchestrator.cli import commands
from quadcosim.orchestrator.engine.master import Observer
from quadcosim.orchestrator.studies.batch import _picklable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pytest depends on tomli there
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
FAMILY_BASES = (QuadcosimError, SetupError, RunFailure)
# Raised inside an FMU and turned into an FMI status there (see quadcosim.errors): a caller
# never sees them. Exempt only while their module is bundled into an FMU.
FMU_INTERNAL = {("quadcosim.fmu_wrappers.base", "FmuUsageError"),
                ("quadcosim.plant.vehicle", "LeftDomain")}
# Control flow the engine raises and catches itself, as StopIteration is: never an error.
SIGNALS = {("quadcosim.orchestrator.engine.fmu", "SimulationEnded")}
# Constructor arguments of the errors that take more than a message.
SAMPLE_ARGUMENTS = {
    "FmuCallError": ("plant", "fmi2DoStep", 3, 0.25, "m must be > 0\nTraceback ..."),
    "ObserverError": (Observer(), "at t = 0.5 s", OSError(28, "No space left on device")),
    "SystemCheckError": (["plant.m: -1 is below the minimum 0", "plant.mass: no such variable"],),
    "SweepSpecError": (["plant.mass: no such parameter of QuadrotorPlant"],),
}


def project_modules() -> list[ModuleType]:
    """Every module of the distribution: each package pyproject.toml installs, and its
    modules (the packages map to folders outside quadcosim/, so no single walk finds them)."""
    with (REPO / "pyproject.toml").open("rb") as f:
        packages = tomllib.load(f)["tool"]["setuptools"]["packages"]
    names = set(packages)
    for package in packages:
        path = importlib.import_module(package).__path__
        names |= {info.name for info in pkgutil.iter_modules(path, package + ".")}
    return [importlib.import_module(name) for name in sorted(names)]


def exception_classes() -> list[type[BaseException]]:
    """The exception classes the project's modules define (not the ones they import)."""
    found = []
    for module in project_modules():
        found += [obj for obj in vars(module).values() if isinstance(obj, type)
                  and issubclass(obj, BaseException) and obj.__module__ == module.__name__]
    return found


def project_errors() -> list[type[QuadcosimError]]:
    return [c for c in exception_classes() if issubclass(c, QuadcosimError)
            and c not in FAMILY_BASES]


def sample(cls: type[QuadcosimError]) -> QuadcosimError:
    return cls(*SAMPLE_ARGUMENTS.get(cls.__name__, (f"a {cls.__name__} for the test",)))


def test_the_walk_sees_every_part_of_the_project():
    names = {m.__name__ for m in project_modules()}
    for expected in ("quadcosim.errors", "quadcosim.plant.vehicle", "quadcosim.fmu_wrappers.bundle",
                     "quadcosim.orchestrator.engine.master", "quadcosim.orchestrator.cli.commands",
                     "quadcosim.orchestrator.studies.scenarios"):
        assert expected in names


def test_every_exception_the_project_defines_is_a_quadcosim_error():
    outside = [f"{c.__module__}.{c.__qualname__} ({', '.join(b.__name__ for b in c.__bases__)})"
               for c in exception_classes() if not issubclass(c, QuadcosimError)
               and (c.__module__, c.__name__) not in FMU_INTERNAL | SIGNALS]
    assert outside == [], "derive these from quadcosim.errors.SetupError or RunFailure"


def test_the_engines_signals_exist_and_never_leave_the_master():
    defined = {(c.__module__, c.__name__) for c in exception_classes()}
    master = (REPO / "orchestrator" / "engine" / "master.py").read_text(encoding="utf-8")
    for module, name in SIGNALS:
        assert (module, name) in defined, f"{module}.{name} is gone: drop its exemption"
        assert f"except {name}" in master, f"the master must catch {name}"


def test_the_exempt_exceptions_exist_and_live_only_in_fmu_bundles():
    defined = {(c.__module__, c.__name__) for c in exception_classes()}
    bundled = {module for spec in CATALOG for module in collect(spec.module)}
    for module, name in FMU_INTERNAL:
        assert (module, name) in defined, f"{module}.{name} is gone: drop its exemption"
        assert module in bundled, f"{module} is no FMU's: {name} must join the family"


def test_each_error_is_a_setup_error_or_a_run_failure_with_its_exit_code():
    errors = project_errors()
    setup = {c.__name__ for c in errors if issubclass(c, SetupError)}
    failures = {c.__name__ for c in errors if issubclass(c, RunFailure)}
    assert setup.isdisjoint(failures) and setup | failures == {c.__name__ for c in errors}
    assert {"SystemDefinitionError", "InterfaceError", "AlgebraicLoopError", "SystemCheckError",
            "RunError", "OutputIntervalError", "SspError", "ResultsError", "ScenarioError",
            "UsageError", "BundleError"} <= setup
    assert {"FmuCallError", "UnpackError", "ObserverError"} <= failures
    # what the master's constructor refuses is a RunError, as its docstring says
    run_errors = {c.__name__ for c in errors if issubclass(c, RunError)}
    assert run_errors == {"RunError", "SystemCheckError", "OutputIntervalError"}
    assert (SetupError.exit_code, RunFailure.exit_code) == (2, 1)
    # what callers catch by the built-in kind
    assert issubclass(SetupError, ValueError) and issubclass(RunFailure, RuntimeError)


def test_every_error_crosses_to_the_parent_process_intact():
    custom = {c.__name__ for c in project_errors() if "__init__" in vars(c)}
    assert custom == set(SAMPLE_ARGUMENTS), "give SAMPLE_ARGUMENTS constructor arguments"
    for cls in project_errors():
        error = sample(cls)
        assert _picklable(error) is error, cls
        back = pickle.loads(pickle.dumps(error))
        assert (type(back), str(back), vars(back), back.exit_code) == \
            (cls, str(error), vars(error), cls.exit_code)
    problems = SAMPLE_ARGUMENTS["SystemCheckError"][0]
    [check_error] = [c for c in project_errors() if c.__name__ == "SystemCheckError"]
    assert pickle.loads(pickle.dumps(check_error(problems))).problems == problems


FOREIGN_EXCEPTION = """
import pickle
from quadcosim.orchestrator.studies.batch import _picklable

class TwoArguments(Exception):
    def __init__(self, what, where):
        super().__init__(f"{what} at {where}")

pickle.dumps(TwoArguments("a bug", "t = 1 s"))  # it pickles, by reference
sent = _picklable(TwoArguments("a bug", "t = 1 s"))
print(type(sent).__name__, str(sent), sep="|")
"""


def test_a_foreign_exception_that_cannot_load_crosses_as_its_text():
    # In a fresh interpreter, as the study's processes are: importing distributed (the sweep
    # tests do) makes every exception pickle by value (tblib), so in this process the same
    # exception would load.
    done = subprocess.run([sys.executable, "-c", FOREIGN_EXCEPTION], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "RuntimeError|TwoArguments: a bug at t = 1 s"


@pytest.mark.parametrize("cls", project_errors(), ids=lambda c: c.__name__)
def test_the_cli_prints_each_error_as_one_line_and_ends_with_its_exit_code(cls, monkeypatch,
                                                                           capsys):
    error = sample(cls)

    def failing(_args) -> int:
        raise error

    monkeypatch.setitem(commands.COMMANDS, "info", failing)
    assert commands.run_command(["info", "anything.fmu"]) == (2 if isinstance(error, SetupError)
                                                              else 1)
    assert capsys.readouterr().err == f"error: {error}\n"


def _caught(handler: ast.ExceptHandler) -> list[object]:
    """The objects an except clause of the CLI module names (nothing for a bare except)."""
    if handler.type is None:
        return []
    nodes = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return [eval(compile(ast.Expression(node), "<except>", "eval"), vars(commands))
            for node in nodes]


def test_the_cli_catches_the_project_errors_once():
    tree = ast.parse(inspect.getsource(commands))
    handlers = [(function.name, handler) for function in ast.walk(tree)
                if isinstance(function, ast.FunctionDef) for handler in ast.walk(function)
                if isinstance(handler, ast.ExceptHandler)]
    family = [(name, handler, _caught(handler)) for name, handler in handlers
              if any(isinstance(c, type) and issubclass(c, QuadcosimError)
                     for c in _caught(handler))]
    assert [(name, caught) for name, _, caught in family if QuadcosimError in caught] == \
        [("run_command", [QuadcosimError])]
    # No other clause maps a project error to an exit code: the commands' own (validate
    # reporting a file's problem and going on) turn it into a problem or another error.
    for name, handler, caught in family:
        if QuadcosimError in caught:
            continue
        assert name != "run_command", ast.unparse(handler)
        codes = [node for node in ast.walk(handler) if isinstance(node, ast.Return)
                 and isinstance(node.value, ast.Constant) and isinstance(node.value.value, int)]
        assert codes == [], ast.unparse(handler)


def test_the_errors_a_caller_catches_are_public():
    import quadcosim

    exported = {name: getattr(quadcosim, name) for name in quadcosim.__all__
                if isinstance(getattr(quadcosim, name), type)
                and issubclass(getattr(quadcosim, name), BaseException)}
    assert set(FAMILY_BASES) <= set(exported.values())
    assert all(issubclass(cls, QuadcosimError) for cls in exported.values())
    for name in ("SystemCheckError", "RunError", "SspError", "ScenarioError",
                 "SystemDefinitionError", "ResultsError"):
        assert name in exported
