"""BacksteppingController.fmu: the paper's cascaded backstepping comparison controller as an
FMI 2.0 CS slave, with the same inputs and rotor-command outputs as IdaPbcController.

Timing: the outputs are a memoryless function of the current inputs (direct feedthrough,
declared in ModelStructure): they are recomputed lazily on fmi2GetReal after any fmi2SetReal,
and doStep only advances time (after checking the inputs are finite).
"""

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters
from quadcosim.controllers.signals import CONTROLLER_TIMING
from quadcosim.fmu_wrappers.base import Var, parameters_of
from quadcosim.fmu_wrappers.controller_io import COMMAND, INPUTS, command_outputs
from quadcosim.fmu_wrappers.controller_io import (
    ControllerSlave as Fmi2Slave,  # found by text "(Fmi2Slave)"
)

OUTPUTS = command_outputs("") + (
    Var("U1", "output", "N", "Commanded total thrust of the outer loop (>= 0)"),
    Var("phi_d", "output", "rad", "Desired roll from the outer loop (|phi_d| <= max_tilt)",
        display_unit="deg"),
    Var("theta_d", "output", "rad", "Desired pitch from the outer loop (|theta_d| <= max_tilt)",
        display_unit="deg"),
)
OUTER = COMMAND + 4


class BacksteppingController(Fmi2Slave):
    """Cascaded backstepping after Bouabdallah & Siegwart on the untilted design model."""

    description = (
        "Cascaded backstepping controller (Bouabdallah & Siegwart), the comparison controller "
        "of 'Passivity Based Control of a Quadrotor UAV': outer x, y, z loops give thrust and "
        "desired roll/pitch (exact asin inversion, limited by max_tilt, their derivatives "
        "neglected), inner loops give the torques; untilted mixer. " + CONTROLLER_TIMING
    )
    PARAMETERS, LAW = BacksteppingParameters, Backstepping
    VARIABLES = INPUTS + OUTPUTS + parameters_of(BacksteppingParameters)

    def publish(self, law: Backstepping) -> None:
        self.values[OUTER:OUTER + 3] = (law.U1, law.phi_d, law.theta_d)
