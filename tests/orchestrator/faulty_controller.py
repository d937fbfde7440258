"""FaultyController.fmu, for the tests only: the controller interface, a hover command, and a
ZeroDivisionError inside the control law from t = 0.2 s on."""

from quadcosim.controllers.signals import CONTROLLER_INPUT_UNIT_OF, CONTROLLER_INPUTS
from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var
from quadcosim.plant.signals import ROTOR_COMMANDS

INPUTS = tuple(Var(n, "input", CONTROLLER_INPUT_UNIT_OF[n], "as the real controllers")
               for n in CONTROLLER_INPUTS)
OUTPUTS = tuple(Var(n, "output", "rad2/s2", "hover command") for n in ROTOR_COMMANDS)
HOVER = 2.24 * 9.81 / (4 * 9.5e-6)
FAILS_AT = 0.2


class FaultyController(Fmi2Slave):
    """Hovers, then fails inside its law."""

    description = "A controller that raises ZeroDivisionError from t = 0.2 s (test FMU)."
    DIRECT_FEEDTHROUGH = True
    VARIABLES = INPUTS + OUTPUTS

    def refresh(self) -> None:
        margin = max(0.0, FAILS_AT - self.time)
        self.values[len(INPUTS):] = [HOVER * min(1.0 / margin, 1.0)] * 4  # 1/0 from 0.2 s
