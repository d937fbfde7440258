"""The in-process closed loop of the paper's scenario (no FMI): reference -> controller -> plant at
1 kHz with a zero-order hold, pulses on, noise off, vehicle starting at (1, 1, 0).

Each step: r = ref.at(t), u = ctrl.command(vehicle.state, r), vehicle.step(u, pulses.force(t), h).
The tests use `simulate`; from the repository root, `python -m tests.controllers.loop_harness`
prints the numbers quoted in docs/damping.md.
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters
from quadcosim.controllers.idapbc import DAMPING_READINGS, IdaPbc, IdaPbcParameters
from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.plant.dynamics import QuadrotorDynamics
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.vehicle import LeftDomain, Quadrotor

STEP = 1e-3
DURATION = 100.0
SETTLED = 10.0  # the position-error RMS is taken from here on
DIVERGED = 10.0  # m: a position error beyond this counts as divergence


@dataclass(frozen=True)
class Outcome:
    """What one run did: stable with an RMS, or diverged at a time (and how)."""

    rms_after_settling: float  # m, over [SETTLED, end); nan when the run diverged
    max_error_after_settling: float  # m
    diverged_at: float | None  # s, None when the run lasted DURATION
    how: str  # "stable", "position error > 10 m" or the LeftDomain message


def simulate(controller, plant: PlantParameters | None = None,
             duration: float = DURATION) -> Outcome:
    """Fly the paper scenario with `controller` (an object with command(state, ref))."""
    vehicle = Quadrotor(plant or PlantParameters())
    reference = Reference(ReferenceParameters())
    pulses = Pulses(PulseParameters())
    squares, count, worst = 0.0, 0, 0.0
    for k in range(round(duration / STEP)):
        t = k * STEP
        r = reference.at(t)
        s = vehicle.state
        error = math.sqrt((s[0] - r[0]) ** 2 + (s[1] - r[1]) ** 2 + (s[2] - r[2]) ** 2)
        if error > DIVERGED:
            return Outcome(math.nan, math.nan, t, f"position error > {DIVERGED:g} m")
        if t >= SETTLED:
            squares, count, worst = squares + error * error, count + 1, max(worst, error)
        try:
            vehicle.step(controller.command(s, r), pulses.force(t), STEP)
        except LeftDomain as failure:
            return Outcome(math.nan, math.nan, vehicle.time, str(failure))
    return Outcome(math.sqrt(squares / count), worst, None, "stable")


def hover_eigenvalues(controller, plant: PlantParameters | None = None) -> np.ndarray:
    """Eigenvalues of the closed loop (unsaturated) linearized by central differences at the
    hover reference q = (0, 0, 1, 0, 0, 0), largest real part first."""
    dynamics = QuadrotorDynamics(plant or PlantParameters())
    ref = (0.0, 0.0, 1.0) + (0.0,) * 9

    def rate(s: np.ndarray) -> np.ndarray:
        u = controller.command(list(s), ref)
        acc = dynamics.accelerations(list(s), dynamics.body_wrench(*u), (0.0, 0.0, 0.0))
        return np.concatenate([s[6:], acc])

    hover, eps = np.array([0.0, 0.0, 1.0] + [0.0] * 9), 1e-6
    jacobian = np.column_stack([(rate(hover + eps * e) - rate(hover - eps * e)) / (2 * eps)
                                for e in np.eye(12)])
    eigenvalues = np.linalg.eigvals(jacobian)
    return eigenvalues[np.argsort(-eigenvalues.real)]


def design_plant(p: IdaPbcParameters) -> PlantParameters:
    """The IDA-PBC design model (6) as the plant: rotors tilted by alpha_d, CoM at B, diagonal
    inertia, with the controller's own constants."""
    return PlantParameters(m=p.m, l=p.l, b=p.b, k_tau=p.k_tau, g=p.g, Ixx=p.Ixx, Iyy=p.Iyy,
                           Izz=p.Izz, Ixy=0.0, Ixz=0.0, Iyz=0.0, rx=0.0, ry=0.0, rz=0.0,
                           alpha=p.alpha_d)


KV_PASSIVE_SWEEP = (1e8, 1e9, 1e10, 5e10, 1e11, 5e11, 1e12, 1e13)


def kv_passive_sweep() -> dict[float, float]:
    """kv_passive -> the largest real part at hover of the damping = 2 reading."""
    p = IdaPbcParameters(damping=2)
    return {kv: hover_eigenvalues(IdaPbc(replace(p, kv_passive=kv)))[0].real
            for kv in KV_PASSIVE_SWEEP}


SCENARIOS = {  # key -> (label, controller factory)
    "ida_damping_0": ("IDA-PBC, damping 0: B_J' diag(kv_1..6) q_dot_e (default)",
                      lambda: IdaPbc(IdaPbcParameters())),
    "ida_damping_1": ("IDA-PBC, damping 1: diag(kv_1..4) B_J' q_dot_e",
                      lambda: IdaPbc(IdaPbcParameters(damping=1))),
    "ida_damping_2": ("IDA-PBC, damping 2: kv_passive B_J' q_dot_e",
                      lambda: IdaPbc(IdaPbcParameters(damping=2))),
    "backstepping_order_0": ("backstepping, gain_order 0 (Bouabdallah order)",
                             lambda: Backstepping(BacksteppingParameters())),
    "backstepping_order_1": ("backstepping, gain_order 1 (q order)",
                             lambda: Backstepping(BacksteppingParameters(gain_order=1))),
}


def main() -> None:
    for label, make in SCENARIOS.values():
        start = time.perf_counter()
        outcome = simulate(make())
        wall = time.perf_counter() - start
        if outcome.diverged_at is None:
            result = (f"stable 100 s, position-error RMS after {SETTLED:g} s = "
                      f"{100 * outcome.rms_after_settling:.2f} cm (max "
                      f"{100 * outcome.max_error_after_settling:.1f} cm)")
        else:
            result = f"diverged at t = {outcome.diverged_at:.3f} s ({outcome.how[:60]})"
        slowest = hover_eigenvalues(make())[0]
        print(f"{label}: {result}  [{wall:.1f} s wall]; linearized at hover, slowest "
              f"eigenvalue {slowest.real:+.3f} {slowest.imag:+.3f}j")
    for damping in DAMPING_READINGS:
        p = IdaPbcParameters(damping=damping)
        outcome = simulate(IdaPbc(p), design_plant(p))
        slowest = hover_eigenvalues(IdaPbc(p), design_plant(p))[0]
        result = (f"diverged at t = {outcome.diverged_at:.3f} s" if outcome.diverged_at else
                  f"stable, RMS after {SETTLED:g} s = {100 * outcome.rms_after_settling:.2f} cm")
        print(f"IDA-PBC, damping {damping}, on its design model: {result}; slowest eigenvalue at "
              f"hover {slowest.real:+.3f} {slowest.imag:+.3f}j")
    for kv, real in kv_passive_sweep().items():
        print(f"damping 2, kv_passive = {kv:.0e}: largest real part at hover {real:+.3f} 1/s")


if __name__ == "__main__":
    main()
