"""The FMUs this project builds (model identifier -> wrapper module), and the spec of a user's
slave script built with `quadcosim build`."""

import ast
from dataclasses import dataclass
from pathlib import Path

from quadcosim.errors import SetupError


@dataclass(frozen=True)
class FmuSpec:
    name: str  # model identifier, also the wrapper's class name and the .fmu file stem
    module: str  # dotted name of the wrapper module
    path: Path | None = None  # the slave script, for a block outside the package


class SlaveScriptError(SetupError):
    """A file `quadcosim build` cannot make an FMU of."""


def spec_for_file(path: Path) -> FmuSpec:
    """The spec of a user's slave script: its one class deriving from `Fmi2Slave`.

    Parameters
    ----------
    path : Path
        A Python file defining one `class Name(Fmi2Slave)` (pythonfmu finds it by that text).

    Returns
    -------
    FmuSpec
        Named after the class, the module after the file.

    Raises
    ------
    SlaveScriptError
        For a file that is missing, not Python, or without exactly one such class.
    """
    path = Path(path)
    if path.suffix != ".py" or not path.is_file():
        raise SlaveScriptError(f"{path}: give an existing .py file (a slave script)")
    if not path.stem.isidentifier():
        raise SlaveScriptError(f"{path}: the file name must be a Python module name")
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    except (SyntaxError, ValueError, UnicodeDecodeError) as error:
        raise SlaveScriptError(f"{path} is not valid Python: {error}") from None
    slaves = [node.name for node in tree.body if isinstance(node, ast.ClassDef)
              and any(isinstance(b, ast.Name) and b.id == "Fmi2Slave" for b in node.bases)]
    if len(slaves) != 1:
        found = ", ".join(slaves) or "none"
        raise SlaveScriptError(f"{path}: define exactly one class deriving from Fmi2Slave "
                               f"(found: {found})")
    return FmuSpec(slaves[0], path.stem, path.resolve())


CATALOG = (
    FmuSpec("QuadrotorPlant", "quadcosim.fmu_wrappers.plant"),
    FmuSpec("IdaPbcController", "quadcosim.fmu_wrappers.idapbc"),
    FmuSpec("BacksteppingController", "quadcosim.fmu_wrappers.backstepping"),
    FmuSpec("ReferenceTrajectory", "quadcosim.fmu_wrappers.reference"),
    FmuSpec("ForcePulses", "quadcosim.fmu_wrappers.pulses"),
)


def spec_named(name: str) -> FmuSpec:
    for spec in CATALOG:
        if spec.name == name:
            return spec
    known = ", ".join(s.name for s in CATALOG)
    raise KeyError(f"no FMU named {name!r}; known FMUs: {known}")
