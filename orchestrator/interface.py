"""What the orchestrator knows of an FMU: its modelDescription, read once per file.

The orchestrator never imports the blocks; everything it needs (names, causality, units, start
values, value references, direct feedthrough) comes from here.
"""

import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fmpy import read_model_description


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str  # "Real", "Integer", "Boolean", "String", "Enumeration"
    causality: str  # "parameter", "input", "output", "local", ...
    variability: str
    unit: str
    start: str | None
    description: str


@dataclass(frozen=True)
class FmuInterface:
    path: Path
    model_identifier: str
    guid: str
    description: str
    variables: dict[str, Variable]
    feedthrough: dict[str, tuple[str, ...]]  # output -> inputs it depends on directly
    default_step: float | None
    generation_tool: str = ""

    def of_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == causality]

    @property
    def has_direct_feedthrough(self) -> bool:
        return any(self.feedthrough.values())


def _unit(v) -> str:
    if v.unit:
        return v.unit
    declared = getattr(v, "declaredType", None)
    return getattr(declared, "unit", None) or ""


def _kind_problem(path: str) -> str | None:
    """Why the archive is not an FMI 2.0 co-simulation FMU, from its modelDescription's root
    (None when it is one, or when the archive cannot be read this way: fmpy then says why)."""
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            elements = (e for _, e in ET.iterparse(xml, events=("start",)))
            version = next(elements).get("fmiVersion")
            if version != "2.0":
                return f"fmiVersion {version}: quadcosim runs FMI 2.0 co-simulation FMUs"
            co_simulation = any(e.tag == "CoSimulation" for e in elements)
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError, StopIteration):
        return None
    if not co_simulation:
        return ("a model-exchange FMU (no CoSimulation element): quadcosim runs FMI 2.0 "
                "co-simulation FMUs")
    return None


@lru_cache(maxsize=64)
def _read(path: str, mtime: float) -> FmuInterface:
    if why := _kind_problem(path):
        raise InterfaceError(why)
    md = read_model_description(path, validate=False)
    variables = {
        v.name: Variable(v.name, v.valueReference, v.type, v.causality, v.variability,
                         _unit(v), v.start, v.description or "")
        for v in md.modelVariables
    }
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    feedthrough = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:  # attribute absent: depends on every input
            feedthrough[unknown.variable.name] = tuple(inputs)
        else:
            feedthrough[unknown.variable.name] = tuple(
                d.name for d in unknown.dependencies if d.causality == "input")
    experiment = md.defaultExperiment
    step = float(experiment.stepSize) if experiment and experiment.stepSize else None
    return FmuInterface(Path(path), md.coSimulation.modelIdentifier, md.guid,
                        md.description or "", variables, feedthrough, step,
                        md.generationTool or "")


class InterfaceError(ValueError):
    """A file whose modelDescription cannot be read."""


def read_interface(path: Path, shown: str | None = None) -> FmuInterface:
    """The interface of the FMU at `path` (re-read when the file changes); raises
    InterfaceError naming the file (as `shown`, if given) when it is not a readable FMU."""
    path = Path(path)
    shown = shown or str(path)
    try:
        return _read(str(path.resolve()), path.stat().st_mtime)
    except InterfaceError as error:
        raise InterfaceError(f"{shown} is not an FMU quadcosim can run: {error}") from None
    except Exception as error:  # fmpy raises many kinds for a broken archive
        raise InterfaceError(f"{shown} is not a readable FMU ({type(error).__name__}: "
                             f"{error})") from None
