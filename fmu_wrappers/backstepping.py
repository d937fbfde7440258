"""BacksteppingController.fmu: the paper's cascaded backstepping comparison controller as an
FMI 2.0 CS slave, with the same inputs and rotor-command outputs as IdaPbcController.

Timing: the outputs are a memoryless function of the current inputs (direct feedthrough,
declared in ModelStructure): they are recomputed lazily on fmi2GetReal after any fmi2SetReal,
and doStep only advances time (after checking the inputs are finite).
"""

from controllers.backstepping import Backstepping, BacksteppingParameters
from controllers.signals import (
    CONTROLLER_INPUT_DESCRIPTION,
    CONTROLLER_INPUT_DISPLAY_UNIT_OF,
    CONTROLLER_INPUT_UNIT_OF,
    CONTROLLER_INPUTS,
    CONTROLLER_TIMING,
)
from fmu_wrappers.base import TableSlave as Fmi2Slave  # pythonfmu finds "(Fmi2Slave)" by text
from fmu_wrappers.base import Var, parameters_of
from plant.signals import ROTOR_COMMANDS

INPUTS = tuple(
    Var(n, "input", CONTROLLER_INPUT_UNIT_OF[n], CONTROLLER_INPUT_DESCRIPTION[n], 0.0,
        CONTROLLER_INPUT_DISPLAY_UNIT_OF.get(n, ""))
    for n in CONTROLLER_INPUTS
)
OUTPUTS = tuple(
    Var(n, "output", "rad2/s2", f"Commanded Omega^2 of rotor {i} (raw: the plant clamps it)")
    for i, n in enumerate(ROTOR_COMMANDS, 1)
) + (
    Var("U1", "output", "N", "Commanded total thrust of the outer loop (>= 0)"),
    Var("phi_d", "output", "rad", "Desired roll from the outer loop (|phi_d| <= max_tilt)",
        display_unit="deg"),
    Var("theta_d", "output", "rad", "Desired pitch from the outer loop (|theta_d| <= max_tilt)",
        display_unit="deg"),
)
N_IN = len(INPUTS)
COMMAND, OUTER = N_IN, N_IN + 4


class BacksteppingController(Fmi2Slave):
    """Cascaded backstepping after Bouabdallah & Siegwart on the untilted design model."""

    description = (
        "Cascaded backstepping controller (Bouabdallah & Siegwart), the comparison controller "
        "of 'Passivity Based Control of a Quadrotor UAV': outer x, y, z loops give thrust and "
        "desired roll/pitch (exact asin inversion, limited by max_tilt, their derivatives "
        "neglected), inner loops give the torques; untilted mixer. " + CONTROLLER_TIMING
    )
    DIRECT_FEEDTHROUGH = True
    VARIABLES = INPUTS + OUTPUTS + parameters_of(BacksteppingParameters)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.law: Backstepping | None = None

    def start(self) -> None:
        p = self.read(BacksteppingParameters)
        problems = p.problems()
        if problems:
            self.fail("invalid parameters: " + "; ".join(problems))
        self.law = Backstepping(p)

    def refresh(self) -> None:
        law = self.law if self.law is not None else self._preview_law()
        if law is None:
            return
        v = self.values
        v[COMMAND:OUTER] = law.command(v[0:12], v[12:N_IN])
        v[OUTER:OUTER + 3] = (law.U1, law.phi_d, law.theta_d)

    def _preview_law(self) -> Backstepping | None:
        """Before initialization ends: the law for the parameters set so far, if they are valid,
        so that outputs read in initialization mode already mean something."""
        p = self.read(BacksteppingParameters)
        return None if p.problems() else Backstepping(p)

    def advance(self, current_time: float, step_size: float) -> bool:
        self.check_finite(0, N_IN)
        return True
