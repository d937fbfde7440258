"""FaultController.fmu, for the tests only: the controller interface and a hover command, and
the fault its parameters choose, from t = strike_time on, inside its doStep: 1 an exception,
2 a hang (a doStep that never returns), 3 a segfault (a read of address 0); 0 none."""

import ctypes
import time

from quadcosim.controllers.signals import CONTROLLER_INPUT_UNIT_OF, CONTROLLER_INPUTS
from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var
from quadcosim.plant.signals import ROTOR_COMMANDS

INPUTS = tuple(Var(n, "input", CONTROLLER_INPUT_UNIT_OF[n], "as the real controllers")
               for n in CONTROLLER_INPUTS)
OUTPUTS = tuple(Var(n, "output", "rad2/s2", "hover command") for n in ROTOR_COMMANDS)
PARAMETERS = (Var("fault", "parameter", "", "0 none, 1 exception, 2 hang, 3 segfault", 0,
                  integer=True, minimum=0, maximum=3),
              Var("strike_time", "parameter", "s", "when the fault strikes", 0.1))
HOVER = 2.24 * 9.81 / (4 * 9.5e-6)


class FaultController(Fmi2Slave):
    """Hovers, then meets the fault chosen."""

    description = "A controller that fails as its parameters choose (test FMU)."
    VARIABLES = INPUTS + OUTPUTS + PARAMETERS

    def refresh(self) -> None:
        self.values[len(INPUTS):len(INPUTS) + len(OUTPUTS)] = [HOVER] * 4

    def advance(self, step_size: float) -> bool:
        fault, strike_time = self.values[-2:]
        if fault and self.time + step_size > strike_time:
            if fault == 1:
                raise RuntimeError(f"injected exception at t = {self.time:g} s")
            while fault == 2:
                time.sleep(0.01)  # Python code: signal handlers run between the sleeps
            ctypes.string_at(0)  # fault 3
        return True
