"""IdaPbcController.fmu: the paper's IDA-PBC path-tracking law as an FMI 2.0 CS slave.

Timing: the outputs are a memoryless function of the current inputs (direct feedthrough,
declared in ModelStructure): they are recomputed lazily on fmi2GetReal after any fmi2SetReal,
and doStep only advances time (after checking the inputs are finite).
"""

from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.controllers.signals import CONTROLLER_TIMING
from quadcosim.fmu_wrappers.base import Var, parameters_of
from quadcosim.fmu_wrappers.controller_io import COMMAND, INPUTS, command_outputs
from quadcosim.fmu_wrappers.controller_io import (
    ControllerSlave as Fmi2Slave,  # found by text "(Fmi2Slave)"
)

OUTPUTS = command_outputs(", u_me + u_aa") + (
    Var("H_d", "output", "J", "Desired closed-loop energy 1/2 q_dot_e' M_d q_dot_e + U_d(q_e)"),
) + tuple(
    Var(f"u_me_{i}", "output", "rad2/s2", f"Energy-shaping part of Omega2_{i}, eq. (23)")
    for i in range(1, 5)
) + tuple(
    Var(f"u_aa_{i}", "output", "rad2/s2", f"Damping part of Omega2_{i} (reading: damping)")
    for i in range(1, 5)
)
ENERGY = COMMAND + 4


class IdaPbcController(Fmi2Slave):
    """Single-loop IDA-PBC on the tilted design model (paper section 3)."""

    description = (
        "IDA-PBC path-tracking controller of 'Passivity Based Control of a Quadrotor UAV' "
        "(section 3): energy shaping on the design model (6) with rotor tilt alpha_d, damping "
        "injection in the reading chosen by `damping` (docs/damping.md). " + CONTROLLER_TIMING
    )
    PARAMETERS, LAW = IdaPbcParameters, IdaPbc
    VARIABLES = INPUTS + OUTPUTS + parameters_of(IdaPbcParameters)

    def publish(self, law: IdaPbc) -> None:
        v = self.values
        v[ENERGY] = law.H_d
        v[ENERGY + 1:ENERGY + 5] = law.u_me
        v[ENERGY + 5:ENERGY + 9] = law.u_aa
