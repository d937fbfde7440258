"""What both controller FMUs share, so that they are interchangeable in a diagram: the 24 inputs
(plant state and reference), the rotor-command outputs and the direct-feedthrough behaviour.

Outputs are a memoryless function of the current inputs: they are recomputed lazily on
fmi2GetReal after any fmi2SetReal, refusing non-finite inputs, and doStep only advances time
(checking the inputs set since the last command).
"""

from quadcosim.controllers.signals import (
    CONTROLLER_INPUT_DESCRIPTION,
    CONTROLLER_INPUT_DISPLAY_UNIT_OF,
    CONTROLLER_INPUT_UNIT_OF,
    CONTROLLER_INPUTS,
)
from quadcosim.fmu_wrappers.base import TableSlave, Var, signals_of
from quadcosim.plant.signals import ROTOR_COMMANDS

INPUTS = signals_of(CONTROLLER_INPUTS, "input", CONTROLLER_INPUT_UNIT_OF,
                    CONTROLLER_INPUT_DESCRIPTION, CONTROLLER_INPUT_DISPLAY_UNIT_OF)
N_IN = len(INPUTS)
COMMAND = N_IN  # value reference of Omega2_1; diagnostics follow Omega2_4


def command_outputs(meaning: str) -> tuple[Var, ...]:
    """Omega2_1..4, described as `meaning` (raw: the plant clamps them)."""
    return tuple(
        Var(n, "output", "rad2/s2", f"Commanded Omega^2 of rotor {i}{meaning} (raw: the plant "
            "clamps it)")
        for i, n in enumerate(ROTOR_COMMANDS, 1)
    )


class ControllerSlave(TableSlave):
    """A control law `LAW(PARAMETERS)` with `command(state12, ref12)`; subclasses publish
    their diagnostics in `publish(law)`."""

    DIRECT_FEEDTHROUGH = True

    def refresh(self) -> None:
        law = self.current_law()
        if law is None:
            return
        self.check_finite(0, N_IN)  # a command from a NaN state would look like one
        v = self.values
        try:
            v[COMMAND:COMMAND + 4] = law.command(v[0:12], v[12:N_IN])
        except (ArithmeticError, ValueError) as error:
            self.fail(f"the control law is undefined at theta = {v[4]!r} rad ({error}); the "
                      "design model needs |theta| < 90 deg")
        self.publish(law)

    def publish(self, law: object) -> None:
        """Write the law's diagnostic outputs (after the four commands)."""

    def advance(self, step_size: float) -> bool:
        if self.stale:  # inputs set since the last command (which checked them)
            self.check_finite(0, N_IN)
        return True
