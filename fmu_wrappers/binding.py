"""The FMI 2.0 side of the blocks' one class hierarchy: what `base.TableSlave` takes from
pythonfmu. The FMI 3.0 build bundles `binding_fmi3` under this module's name instead, so that
the same TableSlave and the same blocks export FMI 3.0 (docs/internals.md, "FMI 3.0").
"""

import functools

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status as Status

__all__ = ["DefaultExperiment", "FMI_VERSION", "Status", "fmi_name", "Slave"]

FMI_VERSION = "2.0"
VARIABILITY = {"parameter": Fmi2Variability.fixed, "input": Fmi2Variability.continuous,
               "output": Fmi2Variability.continuous}


def fmi_name(name: str) -> str:
    """The name of an FMI 2.0 function in this version's messages: itself."""
    return name


class Slave(Fmi2Slave):
    """pythonfmu's FMI 2.0 slave, with the hooks TableSlave calls on either version."""

    SETS_UP_EXPERIMENT = True  # the host calls fmi2SetupExperiment before initialization

    def register_table(self) -> None:
        """One scalar variable per entry of the table, value reference = index."""
        for i, v in enumerate(self.VARIABLES):
            self.register_variable(self.scalar(v, functools.partial(self._value, i),
                                               functools.partial(self._store, i)))

    def scalar(self, v, getter, setter):
        """The pythonfmu variable of the table entry `v` (a base.Var)."""
        variability = VARIABILITY[v.causality]
        if v.integer and v.causality == "output":
            variability = Fmi2Variability.discrete
        kind = Integer if v.integer else Real
        return kind(v.name, causality=Fmi2Causality[v.causality], variability=variability,
                    description=v.description, getter=getter, setter=setter)

    def register_independent(self) -> None:
        """FMI 2.0 has no time variable."""
