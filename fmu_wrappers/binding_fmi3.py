"""The FMI 3.0 side of the blocks' one class hierarchy, over pythonfmu3.

The FMI 3.0 build bundles this module under the name of `binding` (the FMI 2.0 side), so that
`base.TableSlave` and every block derive from pythonfmu3's slave there, unchanged. What differs
is here: the variables are Float64 and Int32 (same names and value references as FMI 2.0),
`time` is registered last as the independent variable, the metadata pythonfmu3 resets in its
`__init__` is set again, and the FMI 3.0 getters and setters lead to TableSlave's FMI 2.0 ones.
pythonfmu3 does not pass fmi3EnterInitializationMode's start time on (and calls no
setup_experiment): the block's clock starts at the first fmi3DoStep.

The array variant (a class with ARRAYS, fmus/fmi3/arrays/) shows runs of the table as Float64
arrays, e.g. the plant state as q[6]: its value references are those of `view`, each one
standing for the table indices it covers.
"""

import functools
import re

from pythonfmu3 import Dimension, Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32
from pythonfmu3.default_experiment import DefaultExperiment
from pythonfmu3.enums import Fmi3Status as Status

__all__ = ["DefaultExperiment", "FMI_VERSION", "Status", "fmi_name", "Slave", "view"]

FMI_VERSION = "3.0"
VARIABILITY = {"parameter": Fmi3Variability.fixed, "input": Fmi3Variability.continuous,
               "output": Fmi3Variability.continuous}
# FMI 2.0 names in TableSlave's messages, and their FMI 3.0 counterparts.
_NAMES = {
    "fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetInteger": "fmi3GetInt32", "fmi2SetInteger": "fmi3SetInt32",
    "fmi2Instantiate": "fmi3InstantiateCoSimulation", "fmi2SetFMUstate": "fmi3SetFMUState",
    "Real": "Float64", "Integer": "Int32",
}
# pythonfmu3 resets these to None in its __init__: the blocks set them as class attributes.
METADATA = ("description", "default_experiment", "author", "license", "copyright")


def fmi_name(name: str) -> str:
    """The FMI 3.0 name of an FMI 2.0 function or type named in a message."""
    return _NAMES.get(name, name.replace("fmi2", "fmi3"))


def view(variables, arrays) -> list[tuple[str, tuple[int, ...], str]]:
    """The FMI 3.0 variables over a table: (name, table indices, description), in
    value-reference order; `arrays` holds (name, first element's name, length, description)
    per array, each a run of the table of one causality; the rest stay scalars."""
    names = [v.name for v in variables]
    starts = {names.index(first): (name, length, text) for name, first, length, text in arrays}
    out, i = [], 0
    while i < len(variables):
        if i in starts:
            name, length, text = starts[i]
            if len({v.causality for v in variables[i:i + length]}) != 1:
                raise ValueError(f"array {name} spans more than one causality")
            out.append((name, tuple(range(i, i + length)), text))
            i += length
        else:
            out.append((names[i], (i,), variables[i].description))
            i += 1
    return out


class Slave(Fmi3Slave):
    """pythonfmu3's slave with the hooks TableSlave calls on either version."""

    SETS_UP_EXPERIMENT = False
    ARRAYS: tuple[tuple[str, str, int, str], ...] = ()  # the array variant's arrays (see view)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name in METADATA:
            setattr(self, name, getattr(type(self), name, None))
        if self.description:  # the blocks describe their timing in FMI 2.0 calls
            self.description = re.sub(r"fmi2\w+", lambda m: fmi_name(m.group()),
                                      self.description)

    def register_table(self) -> None:
        """One variable per entry of `view`: the table's scalars, or some of them as arrays."""
        self.view = view(self.VARIABLES, self.ARRAYS) if self.ARRAYS else None
        self._expansions: dict[tuple[int, ...], list[int]] = {}
        entries = self.view or [(v.name, (i,), v.description)
                                for i, v in enumerate(self.VARIABLES)]
        for name, indices, text in entries:
            if len(indices) == 1:
                i = indices[0]
                self.register_variable(self.scalar(self.VARIABLES[i],
                                                   functools.partial(self._value, i),
                                                   functools.partial(self._store, i)))
            else:
                self.register_variable(self._array(name, indices, text))

    def _array(self, name: str, indices: tuple[int, ...], text: str) -> Float64:
        first = self.VARIABLES[indices[0]]
        variable = Float64(name, causality=Fmi3Causality[first.causality],
                           variability=VARIABILITY[first.causality], description=text,
                           getter=lambda: [self._value(i) for i in indices],
                           setter=lambda xs: [self._store(i, x) for i, x in zip(indices, xs)])
        # after construction: pythonfmu3 imports numpy for arrays it is given, these need none
        variable._dimensions = [Dimension(start=str(len(indices)))]
        return variable

    def scalar(self, v, getter, setter):
        """The pythonfmu3 variable of the table entry `v` (a base.Var)."""
        variability = VARIABILITY[v.causality]
        if v.integer and v.causality == "output":
            variability = Fmi3Variability.discrete
        kind = Int32 if v.integer else Float64
        return kind(v.name, causality=Fmi3Causality[v.causality], variability=variability,
                    description=v.description, getter=getter, setter=setter)

    def register_independent(self) -> None:
        """`time`, after the table's variables: their value references stay those of FMI 2.0."""
        self.time_reference = len(self.vars)
        self.register_variable(Float64(
            "time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous,
            description="Simulation time", getter=lambda: self.time))

    def _table(self, vrs: list[int]) -> list[int]:
        """The table indices the array variant's value references stand for (checked once
        per list of references)."""
        key = tuple(vrs)
        indices = self._expansions.get(key)
        if indices is None:
            try:
                indices = [i for vr in vrs for i in self._indices_of(vr)]
            except Exception as error:
                self._survive(error)
                raise
            self._expansions[key] = indices
        return indices

    def _indices_of(self, vr: int) -> tuple[int, ...]:
        if 0 <= vr < len(self.view):
            return self.view[vr][1]
        if vr == self.time_reference:
            self.fail(f"valueReference {vr} is time, the independent variable: read it with "
                      "fmi3GetFloat64; it cannot be set")
        self.fail(f"no variable has valueReference {vr % 2 ** 32} (they are 0 to "
                  f"{len(self.vars) - 1})")

    def get_float64(self, vrs: list[int]) -> list[float]:
        if vrs != self._last_reals and self.time_reference in vrs:
            others = [i for i in vrs if i != self.time_reference]
            values = iter(self.get_float64(others) if others else self.get_real([]))
            return [self.time if i == self.time_reference else next(values) for i in vrs]
        return self.get_real(self._table(vrs) if self.view else vrs)

    def set_float64(self, vrs: list[int], values: list[float]) -> None:
        self.set_real(self._table(vrs) if self.view else vrs, values)

    def get_int32(self, vrs: list[int]) -> list[int]:
        return self.get_integer(self._table(vrs) if self.view else vrs)

    def set_int32(self, vrs: list[int], values: list[int]) -> None:
        self.set_integer(self._table(vrs) if self.view else vrs, values)
