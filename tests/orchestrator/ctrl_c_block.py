"""CtrlCBlock.fmu, for the tests only: one output, and a Ctrl-C (SIGINT to its own process)
from inside its fmi2ExitInitializationMode, as a user's press lands while an FMU's Python code
runs (pythonfmu would turn the KeyboardInterrupt raised there into fmi2Fatal)."""

import signal

from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var


class CtrlCBlock(Fmi2Slave):
    """Presses Ctrl-C when initialized."""

    description = "A block that sends SIGINT to its process at initialization (test FMU)."
    VARIABLES = (Var("y", "output", "s", "always 0 s"),)

    def start(self) -> None:
        signal.raise_signal(signal.SIGINT)
