"""The plant's optional first-order rotor lag: none at tau_rotor = 0 (today's plant, bit for
bit), the lag's exact solution and the vertical motion it drives at tau_rotor > 0."""

import math
from dataclasses import replace

import pytest
from fmpy.fmi1 import FMICallException

from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.controllers.pulses import PulseParameters, Pulses
from quadcosim.controllers.reference import Reference, ReferenceParameters
from quadcosim.plant.dynamics import QUIET
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.vehicle import LagTooFast, LeftDomain, Quadrotor
from tests.fmi_slave import Slave

H = 1e-3
ZERO3 = (0.0, 0.0, 0.0)
SYMMETRIC = dict(rx=0.0, ry=0.0, rz=0.0, Ixy=0.0, Ixz=0.0, Iyz=0.0)
NOISY = dict(noise_std_lin=0.2, noise_std_ang=0.05, noise_seed=5)


def step_before_the_lag(vehicle: Quadrotor, omega2, f_dist, h: float) -> None:
    """Quadrotor.step as it was before the rotor lag: clamp, one load held over the step, the
    RK4 step (kept here as the reference of 'today's plant')."""
    top = vehicle.omega2_max
    w = [min(max(x, 0.0), top) for x in omega2]
    load = vehicle.dynamics.rotor_load(*w)
    noise = vehicle.sample_noise() if vehicle.noisy else QUIET
    s = vehicle.state
    for _ in range(vehicle.n_substeps):
        s = vehicle.dynamics.rk4_step(s, load, f_dist, noise, h / vehicle.n_substeps)
    vehicle.state, vehicle.time, vehicle.applied = s, vehicle.time + h, w


def paper_run(step, plant: PlantParameters, seconds: float) -> list[list[float]]:
    """The paper loop in process (IDA-PBC, reference, pulses), each state after each step."""
    vehicle = Quadrotor(plant)
    law = IdaPbc(IdaPbcParameters())
    reference, pulses = Reference(ReferenceParameters()), Pulses(PulseParameters())
    rows = []
    for k in range(round(seconds / H)):
        t = k * H
        step(vehicle, law.command(vehicle.state, reference.at(t)), pulses.force(t), H)
        rows.append([*vehicle.state, *vehicle.applied])
    return rows


@pytest.mark.parametrize("plant", [PlantParameters(**NOISY),
                                   PlantParameters(n_substeps=2, Omega2_max=4e5)],
                         ids=["noisy", "substeps-saturating"])
def test_without_a_lag_the_plant_is_todays_bit_for_bit(plant):
    # 3 s spans the first pulse (t_x = 2 s) and, in the second case, saturated commands.
    today = paper_run(step_before_the_lag, plant, 3.0)
    with_lag_zero = paper_run(Quadrotor.step, replace(plant, tau_rotor=0.0), 3.0)
    assert with_lag_zero == today


def test_after_one_time_constant_the_rotor_has_moved_1_minus_1_over_e_of_the_step():
    tau, command = 0.02, 4.0e5
    vehicle = Quadrotor(PlantParameters(tau_rotor=tau, z0=100.0))
    vehicle.step([0.0] * 4, ZERO3, H)  # the rotors start settled at the first command, 0
    steps = round(tau / H)
    for _ in range(steps):
        vehicle.step([command] * 4, ZERO3, H)
    # RK4's error on w' = -w / tau: at most (h / tau)^5 / 120 of the step per step.
    tolerance = steps * (H / tau) ** 5 / 120
    for applied in vehicle.applied:
        assert applied / command == pytest.approx(1.0 - math.exp(-1.0), abs=tolerance)
        assert applied / command != pytest.approx(1.0 - math.exp(-1.0), abs=tolerance / 100)


def test_the_lagged_thrust_lifts_the_vehicle_as_the_exact_solution_says():
    """Vertical flight of a symmetric vehicle: thrust 4 b w(t) with w(t) = c + (w0 - c)
    exp(-t / tau) integrates twice in closed form; the per-stage loads must reproduce it."""
    tau, h, seconds = 0.05, 1e-3, 0.5
    p = PlantParameters(tau_rotor=tau, z0=10.0, **SYMMETRIC)
    hover = p.m * p.g / (4 * p.b)
    w0, c = hover, 1.5 * hover
    vehicle = Quadrotor(p)
    vehicle.step([w0] * 4, ZERO3, h)  # settled at hover: the first step stays in place
    worst = 0.0
    for k in range(1, round(seconds / h) + 1):
        vehicle.step([c] * 4, ZERO3, h)
        t = k * h
        decay = tau * (t - tau * (1.0 - math.exp(-t / tau)))
        z = 10.0 + (4 * p.b / p.m) * (0.5 * c * t * t + (w0 - c) * decay) - 0.5 * p.g * t * t
        worst = max(worst, abs(vehicle.state[2] - z))
    assert vehicle.state[2] - 10.0 > 0.1  # it climbed
    assert worst < 1e-10
    # The constant-load plant, the command applied at once, climbs further: the lag is felt.
    instant = Quadrotor(replace(p, tau_rotor=0.0))
    for _ in range(round(seconds / h) + 1):
        instant.step([c] * 4, ZERO3, h)
    assert instant.state[2] - vehicle.state[2] > 1e-3


def test_the_saturation_clamps_the_command_the_lag_follows():
    p = PlantParameters(tau_rotor=0.01, z0=100.0, Omega2_max=5e5)
    vehicle = Quadrotor(p)
    vehicle.step([1e5] * 4, ZERO3, H)
    for _ in range(200):
        vehicle.step([9e5, -1e5, 9e5, -1e5], ZERO3, H)
        assert vehicle.saturated == 1
        assert all(0.0 <= w <= p.Omega2_max for w in vehicle.applied)
    assert vehicle.applied[0] == pytest.approx(p.Omega2_max, rel=1e-6)  # 20 tau: settled
    assert vehicle.applied[1] == pytest.approx(0.0, abs=1e-6 * p.Omega2_max)


def test_a_lag_shorter_than_the_sub_step_is_refused_with_the_fix():
    vehicle = Quadrotor(PlantParameters(tau_rotor=2e-4))
    with pytest.raises(LagTooFast, match=r"tau_rotor = 0.0002 s .* set n_substeps >= 5"):
        vehicle.step([1e5] * 4, ZERO3, H)
    Quadrotor(PlantParameters(tau_rotor=2e-4, n_substeps=5)).step([1e5] * 4, ZERO3, H)


def test_a_lagged_state_saved_and_restored_repeats_the_run():
    vehicle = Quadrotor(PlantParameters(tau_rotor=0.02, **NOISY))
    for k in range(50):
        vehicle.step([4e5 + 1e3 * k] * 4, ZERO3, H)
    saved = vehicle.snapshot()
    first = [vehicle.step([6e5] * 4, ZERO3, H) or list(vehicle.state) for _ in range(30)]
    vehicle.restore(saved)
    again = [vehicle.step([6e5] * 4, ZERO3, H) or list(vehicle.state) for _ in range(30)]
    assert again == first


def test_the_plant_fmu_refuses_a_lag_its_step_cannot_follow(fmu_dir):
    slave = Slave(fmu_dir / "QuadrotorPlant.fmu", "lagged").start(tau_rotor=1e-4)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, H)
    assert "lagged: tau_rotor = 0.0001 s is shorter than the RK4 sub-step" in slave.text()
    assert "set n_substeps >= 10" in slave.text() and "Traceback" not in slave.text()
    slave.fmu.freeInstance()


def test_a_diverging_lagged_step_still_reports_the_domain():
    vehicle = Quadrotor(PlantParameters(tau_rotor=0.01, theta0=1.5))
    with pytest.raises(LeftDomain, match="theta"):
        for _ in range(1000):
            vehicle.step([0.0, 0.0, 2.5e6, 0.0], ZERO3, H)
