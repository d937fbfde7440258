"""What the orchestrator knows of an FMU: its modelDescription, read once per file.

A run never imports the blocks; everything the master needs (names, causality, units, start
values, declared ranges, value references, direct feedthrough) comes from here. (Only
`quadcosim study` imports the FMU build, to build the FMUs that are missing or stale.)
"""

import math
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fmpy import read_model_description

from quadcosim.errors import SetupError
from quadcosim.quantity import ANNOTATION_TOOL, SubstepRule

NUMERIC = ("Real", "Integer", "Enumeration")  # the types FMI gives min/max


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
    minimum: float | None = None  # declared min/max (inclusive), None where not declared
    maximum: float | None = None
    excludes_minimum: bool = False  # the FMU's vendor annotation: that end is not valid itself
    excludes_maximum: bool = False
    items: tuple[tuple[str, int], ...] = ()  # an Enumeration's (name, value), as its type has
    declared_type: str = ""

    @property
    def range_text(self) -> str:
        """The declared range: '[-1.5708, 1.5708]', '(0, 1.5708)', '>= 0', '> 0', '<= 2', or
        '' when none is."""
        low, high = self.minimum, self.maximum
        if low is not None and high is not None:
            return (f"{'(' if self.excludes_minimum else '['}{low:g}, "
                    f"{high:g}{')' if self.excludes_maximum else ']'}")
        if low is not None:
            return f"{'>' if self.excludes_minimum else '>='} {low:g}"
        return "" if high is None else f"{'<' if self.excludes_maximum else '<='} {high:g}"

    @property
    def start_value(self) -> float | int | str | None:
        """The start value typed: a Real's a float, an Integer's an int, else as declared."""
        if self.start is None or self.type not in ("Real", "Integer"):
            return self.start
        return float(self.start) if self.type == "Real" else int(self.start)

    def bound_problem(self, value: object) -> str | None:
        """Why `value`, which `system.value_problem` accepts for this variable's type, lies
        outside the declared range or, for an Enumeration, is none of its type's items (None
        when it is within them, or when none is declared)."""
        if self.items and int(value) not in {number for _, number in self.items}:
            listing = ", ".join(f"{name} ({number})" for name, number in self.items)
            return (f"is none of the items of its Enumeration type {self.declared_type}: "
                    f"{listing}")
        if self.type not in NUMERIC or (self.minimum is None and self.maximum is None):
            return None
        number = float(value)
        if self.minimum is not None and number < self.minimum:
            return f"is below the minimum {self._exact(self.minimum)} the FMU declares"
        if self.maximum is not None and number > self.maximum:
            return f"is above the maximum {self._exact(self.maximum)} the FMU declares"
        for end, bound, excluded in (("minimum", self.minimum, self.excludes_minimum),
                                     ("maximum", self.maximum, self.excludes_maximum)):
            if excluded and number == bound:
                return (f"is the {end} {self._exact(bound)}, which the FMU excludes (valid: "
                        f"{self.range_text}{' ' + self.unit if self.unit else ''})")
        return None

    def _exact(self, bound: float) -> str:
        """A bound as declared, never rounded (1.5708 would read as above 1.5708)."""
        shown = repr(bound) if self.type == "Real" or bound != int(bound) else str(int(bound))
        return f"{shown} {self.unit}" if self.unit else shown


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
    fmi_version: str = "2.0"
    substep_rules: tuple[SubstepRule, ...] = ()  # the FMU's vendor annotation declares them

    def of_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == causality]

    def parameters_as_run(self, given: Mapping[str, object]) -> dict[str, object]:
        """Every parameter's value in a run: `given`, else its start value (a Real's as a
        float, an Integer's as an int)."""
        return {v.name: given.get(v.name, v.start_value) for v in self.of_causality("parameter")}

    @property
    def has_direct_feedthrough(self) -> bool:
        return any(self.feedthrough.values())


def _declared(v, attribute: str):
    """An attribute of the variable, or else of its declared type (FMI 2.0 TypeDefinitions)."""
    own = getattr(v, attribute, None)
    return own if own not in (None, "") else getattr(v.declaredType, attribute, None)


def _unit(v) -> str:
    return _declared(v, "unit") or ""


def _bound(v, attribute: str) -> float | None:
    """A declared min or max; None when absent or not a finite number (`quadcosim validate`,
    through fmpy's schema check, is where a malformed one is reported)."""
    try:
        bound = float(_declared(v, attribute))
    except (TypeError, ValueError):
        return None
    return bound if math.isfinite(bound) else None


KIND = "quadcosim runs FMI 2.0 and FMI 3.0 co-simulation FMUs"
VERSIONS = ("2.0", "3.0")
# The FMI 3.0 types the master transfers, under the FMI 2.0 names the engine uses for both
# versions (a Float64 is a C double as a Real is, an Int32 a C int; engine.fmu3 converts the
# Booleans and the Int64 of an Enumeration); the other FMI 3.0 types keep their names.
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}


def _annotation(path: str) -> tuple[dict[str, tuple[bool, bool]], tuple[SubstepRule, ...]]:
    """From the modelDescription's <VendorAnnotations><Tool name="quadcosim"> (FMI 3.0:
    <Annotations><Annotation type="quadcosim">): variable ->
    (min excluded, max excluded) of <ExcludedBounds>, and the <SubstepRule>s; neither for an
    FMU without them (a foreign FMU's min and max are inclusive, as FMI says, and no rule ties
    its parameters to the step)."""
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            root = ET.parse(xml).getroot()
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return {}, ()
    tool = root.find(f"VendorAnnotations/Tool[@name='{ANNOTATION_TOOL}']")
    if tool is None:
        tool = root.find(f"Annotations/Annotation[@type='{ANNOTATION_TOOL}']")
    if tool is None:
        return {}, ()
    excluded = {v.get("name"): (v.get("min") == "excluded", v.get("max") == "excluded")
                for bounds in tool.iter("ExcludedBounds") for v in bounds.iter("Variable")}
    rules = tuple(SubstepRule(r.get("substeps", ""), r.get("lag", ""))
                  for r in tool.iter("SubstepRule"))
    return excluded, rules


def _items(v) -> tuple[tuple[tuple[str, int], ...], str]:
    """An Enumeration's items (name, value) and its type's name; none for another type, or
    for items whose values are not integers (fmpy's validation reports those)."""
    declared = v.declaredType
    if v.type != "Enumeration" or declared is None:
        return (), ""
    try:
        items = tuple((item.name or "", int(item.value)) for item in declared.items)
    except (TypeError, ValueError):
        return (), ""
    return items, declared.name or ""


def _version_problem(path: str) -> str | None:
    """Another FMI version, read off the modelDescription's root before fmpy, which fails on
    one in ways that do not say so (None: 2.0 or 3.0, or nothing to read there; fmpy then
    says why)."""
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            version = next(ET.iterparse(xml, events=("start",)))[1].get("fmiVersion")
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError, StopIteration):
        return None
    return None if version in (None, *VERSIONS) else f"fmiVersion {version}: {KIND}"


@lru_cache(maxsize=64)
def _read(path: str, mtime: float) -> FmuInterface:
    if why := _version_problem(path):
        raise InterfaceError(why)
    md = read_model_description(path, validate=False)
    if md.coSimulation is None:
        raise InterfaceError(f"a model-exchange FMU (no CoSimulation element): {KIND}")
    excluded, rules = _annotation(path)
    fmi3 = md.fmiVersion.startswith("3")
    arrays = [v.name for v in md.modelVariables if getattr(v, "dimensions", None)
              and v.causality in ("input", "output", "parameter")]
    if arrays:
        verb = "is an array" if len(arrays) == 1 else "are arrays"
        raise InterfaceError(f"its {', '.join(arrays)} {verb} (FMI 3.0 Dimension): quadcosim "
                             "transfers and sets scalar variables only")
    variables = {
        v.name: Variable(v.name, v.valueReference, FMI3_TYPES.get(v.type, v.type) if fmi3
                         else v.type, v.causality, v.variability,
                         _unit(v), v.start, v.description or "", _bound(v, "min"),
                         _bound(v, "max"), *excluded.get(v.name, (False, False)),
                         *_items(v))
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
                        md.generationTool or "", md.fmiVersion, rules)


class InterfaceError(SetupError):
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
