"""The FMI 3.0 side of the blocks' one class hierarchy, over pythonfmu3.

The FMI 3.0 build bundles this module under the name of `binding` (the FMI 2.0 side), so that
`base.TableSlave` and every block derive from pythonfmu3's slave there, unchanged. What differs
is here: the variables are Float64 and Int32 (same names and value references as FMI 2.0),
`time` is registered last as the independent variable, the metadata pythonfmu3 resets in its
`__init__` is set again, and the FMI 3.0 getters and setters lead to TableSlave's FMI 2.0 ones.
pythonfmu3 does not pass fmi3EnterInitializationMode's start time on (and calls no
setup_experiment): the block's clock starts at the first fmi3DoStep.
"""

import re

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32
from pythonfmu3.default_experiment import DefaultExperiment
from pythonfmu3.enums import Fmi3Status as Status

__all__ = ["DefaultExperiment", "FMI_VERSION", "Status", "fmi_name", "Slave"]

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


class Slave(Fmi3Slave):
    """pythonfmu3's slave with the hooks TableSlave calls on either version."""

    SETS_UP_EXPERIMENT = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name in METADATA:
            setattr(self, name, getattr(type(self), name, None))
        if self.description:  # the blocks describe their timing in FMI 2.0 calls
            self.description = re.sub(r"fmi2\w+", lambda m: fmi_name(m.group()),
                                      self.description)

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

    def get_float64(self, vrs: list[int]) -> list[float]:
        if vrs != self._last_reals and self.time_reference in vrs:
            others = [i for i in vrs if i != self.time_reference]
            values = iter(self.get_real(others))
            return [self.time if i == self.time_reference else next(values) for i in vrs]
        return self.get_real(vrs)

    def set_float64(self, vrs: list[int], values: list[float]) -> None:
        self.set_real(vrs, values)

    def get_int32(self, vrs: list[int]) -> list[int]:
        return self.get_integer(vrs)

    def set_int32(self, vrs: list[int], values: list[int]) -> None:
        self.set_integer(vrs, values)
