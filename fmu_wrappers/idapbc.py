"""IdaPbcController.fmu: the paper's IDA-PBC path-tracking law as an FMI 2.0 CS slave.

Timing: the outputs are a memoryless function of the current inputs (direct feedthrough,
declared in ModelStructure): they are recomputed lazily on fmi2GetReal after any fmi2SetReal,
and doStep only advances time (after checking the inputs are finite).
"""

from controllers.idapbc import IdaPbc, IdaPbcParameters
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
    Var(n, "output", "rad2/s2", f"Commanded Omega^2 of rotor {i}, u_me + u_aa (raw: the plant "
        "clamps it)")
    for i, n in enumerate(ROTOR_COMMANDS, 1)
) + (
    Var("H_d", "output", "J", "Desired closed-loop energy 1/2 q_dot_e' M_d q_dot_e + U_d(q_e)"),
) + tuple(
    Var(f"u_me_{i}", "output", "rad2/s2", f"Energy-shaping part of Omega2_{i}, eq. (23)")
    for i in range(1, 5)
) + tuple(
    Var(f"u_aa_{i}", "output", "rad2/s2", f"Damping part of Omega2_{i} (reading: damping)")
    for i in range(1, 5)
)
N_IN = len(INPUTS)
COMMAND, ENERGY, SHAPING, DAMPING = N_IN, N_IN + 4, N_IN + 5, N_IN + 9


class IdaPbcController(Fmi2Slave):
    """Single-loop IDA-PBC on the tilted design model (paper section 3)."""

    description = (
        "IDA-PBC path-tracking controller of 'Passivity Based Control of a Quadrotor UAV' "
        "(section 3): energy shaping on the design model (6) with rotor tilt alpha_d, damping "
        "injection in the reading chosen by `damping` (docs/damping.md). " + CONTROLLER_TIMING
    )
    DIRECT_FEEDTHROUGH = True
    VARIABLES = INPUTS + OUTPUTS + parameters_of(IdaPbcParameters)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.law: IdaPbc | None = None

    def start(self) -> None:
        p = self.read(IdaPbcParameters)
        problems = p.problems()
        if problems:
            self.fail("invalid parameters: " + "; ".join(problems))
        self.law = IdaPbc(p)

    def refresh(self) -> None:
        law = self.law if self.law is not None else self._preview_law()
        if law is None:
            return
        v = self.values
        try:
            v[COMMAND:ENERGY] = law.command(v[0:12], v[12:N_IN])
        except (ArithmeticError, ValueError) as error:
            self.fail(f"the control law is undefined at theta = {v[4]!r} rad ({error}); the "
                      "design model needs |theta| < 90 deg")
        v[ENERGY] = law.H_d
        v[SHAPING:DAMPING] = law.u_me
        v[DAMPING:DAMPING + 4] = law.u_aa

    def _preview_law(self) -> IdaPbc | None:
        """Before initialization ends: the law for the parameters set so far, if they are valid,
        so that outputs read in initialization mode already mean something."""
        p = self.read(IdaPbcParameters)
        return None if p.problems() else IdaPbc(p)

    def advance(self, current_time: float, step_size: float) -> bool:
        self.check_finite(0, N_IN)
        return True
