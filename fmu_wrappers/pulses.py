"""ForcePulses.fmu: the paper's impulse disturbances as an FMI 2.0 CS slave.

Timing: no inputs; the outputs are the force at the FMU's current time: the start time after
initialization, t + h after doStep(t, h). A pulse is on for t in [t_i, t_i + width).
"""

from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var, parameters_of

OUTPUTS = tuple(
    Var(f"F_{axis}", "output", "N", f"Disturbance force along world +{axis.upper()} (connect to "
        f"the plant's F_dist_{axis})")
    for axis in ("x", "y", "z")
)


class ForcePulses(Fmi2Slave):
    """Rectangular force pulses along +X, +Y, +Z at t_x, t_y, t_z, f(time)."""

    description = (
        "Rectangular disturbance force pulses of 'Passivity Based Control of a Quadrotor UAV' "
        "(section 4): `amplitude` along world +X at t_x, +Y at t_y, +Z at t_z, each on for t in "
        "[t_i, t_i + width). Outputs are the force at the FMU's current time: the start time "
        "after initialization, t + h after doStep(t, h)."
    )
    PARAMETERS, LAW = PulseParameters, Pulses
    VARIABLES = OUTPUTS + parameters_of(PulseParameters)

    def refresh(self) -> None:
        law = self.current_law()
        if law is not None:
            self.values[0:3] = law.force(self.time)
