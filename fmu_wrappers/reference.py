"""ReferenceTrajectory.fmu: the reference path and its exact derivatives as an FMI 2.0 CS slave.

Timing: no inputs; the outputs are the reference at the FMU's current time: the start time after
initialization, t + h after doStep(t, h).
"""

from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.controllers.signals import (
    REFERENCE_DESCRIPTION,
    REFERENCE_DISPLAY_UNIT_OF,
    REFERENCE_SIGNALS,
    REFERENCE_UNIT_OF,
)
from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import parameters_of, signals_of

OUTPUTS = signals_of(REFERENCE_SIGNALS, "output", REFERENCE_UNIT_OF, REFERENCE_DESCRIPTION,
                     REFERENCE_DISPLAY_UNIT_OF)


class ReferenceTrajectory(Fmi2Slave):
    """x, y, z, psi references with exact first and second derivatives, f(time)."""

    description = (
        "Reference trajectory for the quadrotor controllers: x_ref, y_ref, z_ref, psi_ref and "
        "their exact first and second time derivatives; `path` selects the paper's climbing "
        "helix, a hover point or a lemniscate. Outputs are the reference at the FMU's current "
        "time: the start time after initialization, t + h after doStep(t, h)."
    )
    PARAMETERS, LAW = ReferenceParameters, Reference
    VARIABLES = OUTPUTS + parameters_of(ReferenceParameters)

    def refresh(self) -> None:
        law = self.current_law()
        if law is not None:
            self.values[0:len(OUTPUTS)] = law.at(self.time)
