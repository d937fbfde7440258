"""QuadrotorPlant.fmu: the emulated quadrotor of the paper (model (2)) as an FMI 2.0 CS slave.

Timing: inputs (Omega_i^2, disturbance forces) are held over [t, t + h] (zero-order hold); after
doStep(t, h) the outputs are the state at t + h, and Omega2_applied_i / saturated describe the
inputs used during that step (with a rotor lag, Omega2_applied_i is the lagged rotor state at
t + h). No output depends directly on an input.
"""

from quadcosim.fmu_wrappers.base import (
    TableSlave as Fmi2Slave,  # pythonfmu finds "(Fmi2Slave)" by text
)
from quadcosim.fmu_wrappers.base import Var, parameters_of
from quadcosim.fmu_wrappers.binding import Status
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.signals import (
    DISPLAY_UNIT_OF,
    DISTURBANCE_FORCES,
    ROTOR_COMMANDS,
    STATE,
    UNIT_OF,
)
from quadcosim.plant.vehicle import LagTooFast, LeftDomain, Quadrotor

INPUTS = tuple(
    Var(n, "input", "rad2/s2", f"Commanded Omega^2 of rotor {i} (clamped to [0, Omega2_max])")
    for i, n in enumerate(ROTOR_COMMANDS, 1)
) + tuple(
    Var(n, "input", "N", f"Disturbance force along world {n[-1].upper()}, acting at B")
    for n in DISTURBANCE_FORCES
)
STATE_DESCRIPTION = {
    "x": "Position of B along world X", "y": "Position of B along world Y",
    "z": "Height of B (world Z, up)", "phi": "Roll angle (ZYX Euler)",
    "theta": "Pitch angle (ZYX Euler)", "psi": "Yaw angle (ZYX Euler)",
}
OUTPUTS = tuple(
    Var(n, "output", UNIT_OF[n],
        STATE_DESCRIPTION.get(n) or "Time derivative of " + n[:-4], 0.0, DISPLAY_UNIT_OF.get(n, ""))
    for n in STATE
) + (
    Var("E", "output", "J", "Total mechanical energy: kinetic + m g (z + e3' R r)"),
) + tuple(
    Var(f"Omega2_applied_{i}", "output", "rad2/s2", f"Omega^2 of rotor {i} after saturation "
        "(with tau_rotor > 0: the lagged value at the step's end)")
    for i in range(1, 5)
) + (
    Var("saturated", "output", "", "1 while any rotor command was clamped in the last step",
        0, integer=True),
    Var("saturated_steps", "output", "", "Number of steps with a clamped rotor command so far",
        0, integer=True),
)
N_IN, FIRST_OUT = len(INPUTS), len(INPUTS)
ENERGY = FIRST_OUT + len(STATE)


class QuadrotorPlant(Fmi2Slave):
    """Quadrotor with CoM offset and full inertia (paper eq. 2), RK4, saturation and noise."""

    description = (
        "Quadrotor emulation model of 'Passivity Based Control of a Quadrotor UAV' (eq. 2): "
        "rigid body about the rotation centre B with CoM offset and full inertia, rotors tilted "
        "by alpha, actuator saturation, acceleration noise, disturbance forces at B. Inputs are "
        "held over each step; outputs after doStep(t, h) are the state at t + h."
    )
    PARAMETERS = PlantParameters
    VARIABLES = INPUTS + OUTPUTS + parameters_of(PlantParameters)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.vehicle: Quadrotor | None = None
        self.energy_stale = False

    def get_real(self, vrs: list[int]) -> list[float]:
        # E costs as much as a tenth of a step: compute it only for a caller that asks for it.
        if self.energy_stale and ENERGY in vrs:
            self.values[ENERGY] = self.vehicle.energy()  # finite or nan: it cannot raise
            self.energy_stale = False
        return super().get_real(vrs)

    def refresh(self) -> None:
        if self.vehicle is None:
            self._show_initial_state()

    def _show_initial_state(self) -> None:
        p = self.read(PlantParameters)
        initial = [getattr(p, f"{n}0") for n in STATE]
        self.values[FIRST_OUT:ENERGY] = initial
        if not p.problems():
            self.values[ENERGY] = Quadrotor(p).energy()

    def start(self) -> None:
        self.vehicle = Quadrotor(self.valid_parameters())
        self.vehicle.time = self.time
        self._publish()

    def advance(self, step_size: float) -> bool:
        v = self.values
        self.check_finite(0, N_IN)
        vehicle = self.vehicle
        try:
            vehicle.step(v[0:4], v[4:7], step_size)
        except LeftDomain as failure:
            self._publish()
            self.log(str(failure), Status.discard)
            return False
        except LagTooFast as failure:
            self.fail(str(failure))
        self._publish()
        return True

    def snapshot(self) -> dict | None:
        return None if self.vehicle is None else self.vehicle.snapshot()

    def rebuild(self) -> None:
        self.vehicle = Quadrotor(self.read(PlantParameters)) if self.initialized else None
        self.energy_stale = False

    def restore(self, snapshot: object) -> None:
        if snapshot is not None and self.vehicle is not None:
            self.vehicle.restore(snapshot)
            self._publish()

    def _publish(self) -> None:
        self.energy_stale = True
        vehicle, v = self.vehicle, self.values
        v[FIRST_OUT:ENERGY] = vehicle.state
        v[ENERGY + 1:ENERGY + 5] = vehicle.applied
        v[ENERGY + 5] = vehicle.saturated
        v[ENERGY + 6] = vehicle.saturated_steps
