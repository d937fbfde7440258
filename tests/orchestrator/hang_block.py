"""HangBlock.fmu, for the tests only: one output, and a doStep that never returns from
t = 0.05 s on (an FMU stuck in its own code), to show that a stop signal still ends the run
within a bounded wall time."""

import time

from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var

HANGS_AT = 0.05


class HangBlock(Fmi2Slave):
    """Steps normally, then hangs in its step."""

    description = "A block whose doStep never returns from t = 0.05 s (test FMU)."
    VARIABLES = (Var("y", "output", "s", "its time"),)

    def advance(self, step_size: float) -> bool:
        while self.time >= HANGS_AT:
            time.sleep(0.01)  # the main thread: Python runs signal handlers between sleeps
        self.values[0] = self.time + step_size
        return True
