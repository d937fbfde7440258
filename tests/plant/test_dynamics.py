"""Physics of the emulation model: conservation laws, exact solutions, an independent check."""

import math
import random
import re

import numpy as np
import pytest

from quadcosim.plant.dynamics import QuadrotorDynamics
from quadcosim.plant.parameters import PlantParameters
from quadcosim.plant.vehicle import LeftDomain, Quadrotor
from tests.plant import euler_lagrange

H = 1e-3
ZERO3 = (0.0, 0.0, 0.0)
SYMMETRIC = dict(rx=0.0, ry=0.0, rz=0.0, Ixy=0.0, Ixz=0.0, Iyz=0.0)
TUMBLING = dict(x_dot0=0.5, y_dot0=-0.3, z_dot0=0.2, phi_dot0=0.4, theta_dot0=-0.3, psi_dot0=1.5)


def run(vehicle: Quadrotor, omega2, seconds: float, probe=None) -> list:
    """Step at 1 ms with constant inputs; return probe(vehicle) after every step."""
    samples = []
    for _ in range(round(seconds / H)):
        vehicle.step(omega2, ZERO3, H)
        if probe:
            samples.append(probe(vehicle))
    return samples


def hover_input(p: PlantParameters) -> list[float]:
    return [p.m * p.g / (4 * p.b * math.cos(p.alpha))] * 4


def test_kinetic_energy_is_conserved_without_gravity_and_inputs():
    vehicle = Quadrotor(PlantParameters(g=0.0, **TUMBLING))
    e0 = vehicle.energy()
    energies = run(vehicle, [0.0] * 4, 10.0, Quadrotor.energy)
    assert max(abs(e - e0) for e in energies) / e0 < 1e-9
    assert abs(vehicle.state[5] - 0.0) > 10.0  # it really spun: psi advanced by ~15 rad


def test_total_energy_is_conserved_in_free_flight_with_gravity():
    vehicle = Quadrotor(PlantParameters(**TUMBLING))
    e0 = vehicle.energy()
    energies = run(vehicle, [0.0] * 4, 10.0, Quadrotor.energy)
    scale = 0.5 * vehicle.p.m * sum(v * v for v in vehicle.state[6:9])  # ~1e4 J after 10 s
    assert max(abs(e - e0) for e in energies) / scale < 1e-9


def test_free_fall_follows_the_parabola():
    p = PlantParameters(z0=100.0)
    vehicle = Quadrotor(p)
    heights = run(vehicle, [0.0] * 4, 3.0, lambda v: v.state[2])
    for k, z in enumerate(heights, 1):
        assert z == pytest.approx(100.0 - 0.5 * p.g * (k * H) ** 2, abs=1e-9)
    assert max(abs(a) for a in vehicle.state[3:6] + vehicle.state[9:]) < 1e-12


@pytest.mark.parametrize("alpha_deg", [0.0, 4.0])
def test_symmetric_vehicle_hovers_at_m_g_over_4_b_cos_alpha(alpha_deg):
    p = PlantParameters(alpha=math.radians(alpha_deg), **SYMMETRIC)
    vehicle = Quadrotor(p)
    run(vehicle, hover_input(p), 10.0)
    initial = [1.0, 1.0, 0.0] + [0.0] * 9
    assert max(abs(a - b) for a, b in zip(vehicle.state, initial)) < 1e-9


def test_yaw_torque_pattern_spins_only_psi():
    p = PlantParameters(**SYMMETRIC)
    d = 2.0e4
    omega2 = [w + s * d for w, s in zip(hover_input(p), (1, -1, 1, -1))]
    vehicle = Quadrotor(p)
    t = 2.0
    run(vehicle, omega2, t)
    psi_ddot = 4 * p.k_tau * math.cos(p.alpha) * d / p.Izz
    assert vehicle.state[5] == pytest.approx(0.5 * psi_ddot * t * t, rel=1e-9)
    assert vehicle.state[11] == pytest.approx(psi_ddot * t, rel=1e-9)
    others = [v - v0 for i, (v, v0) in enumerate(zip(vehicle.state, [1, 1] + [0] * 10))
              if i not in (5, 11)]
    assert max(map(abs, others)) < 1e-9


def random_case(rng, trial: int):
    """Table 1 (odd trials: a random rotor tilt), a random state with the pitch within +-75 deg,
    random rotor speeds."""
    p = PlantParameters(alpha=rng.uniform(-0.2, 0.2)) if trial % 2 else PlantParameters()
    state = rng.uniform(-1.5, 1.5, 12)
    state[4] = rng.uniform(-1.3, 1.3)
    return p, QuadrotorDynamics(p), state, rng.uniform(0.0, 2.5e6, 4)


def test_accelerations_match_an_independent_euler_lagrange_formulation():
    rng = np.random.default_rng(2024)
    worst = 0.0
    for trial in range(200):
        p, dynamics, state, omega2 = random_case(rng, trial)
        force = rng.uniform(-20.0, 20.0, 3)
        ours = np.array(dynamics.accelerations(list(state), dynamics.body_wrench(*omega2), force))
        reference = euler_lagrange.accelerations(p, state, omega2, force)
        worst = max(worst, np.max(np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))))
    assert worst < 1e-10


def textbook_rk4(dynamics, s, wrench, force, noise, h):
    """Classical RK4 on the 12-state ODE s_dot = (q_dot, q_ddot)."""
    def f(x):
        return np.concatenate([x[6:], dynamics.accelerations(list(x), wrench, force, noise)])
    k1 = f(s)
    k2 = f(s + 0.5 * h * k1)
    k3 = f(s + 0.5 * h * k2)
    k4 = f(s + h * k3)
    return s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def test_rk4_step_is_the_textbook_12_state_scheme():
    """rk4_step integrates only the attitude in its stages and joins gravity and the linear noise
    once per step; the result must be classical RK4 on the full state, disturbance and noise on."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for trial in range(100):
        _, dynamics, state, omega2 = random_case(rng, trial)
        force = tuple(rng.uniform(-20.0, 20.0, 3)) if trial % 3 else ZERO3
        noise = tuple(rng.normal(0.0, 0.5, 6))
        wrench = dynamics.body_wrench(*omega2)
        h = float(rng.choice([1e-3, 1e-2]))
        ours = np.array(dynamics.rk4_step(list(state), dynamics.load(wrench), force, noise, h))
        reference = textbook_rk4(dynamics, state, wrench, force, noise, h)
        worst = max(worst, np.max(np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))))
    assert worst < 1e-13


def test_rotor_load_is_the_load_of_the_body_wrench():
    rng = np.random.default_rng(11)
    for alpha in (0.0, 0.15):
        dynamics = QuadrotorDynamics(PlantParameters(alpha=alpha))
        for _ in range(50):
            omega2 = rng.uniform(0.0, 2.5e6, 4)
            fused = dynamics.rotor_load(*omega2)
            expected = dynamics.load(dynamics.body_wrench(*omega2))
            scale = max(map(abs, expected))
            assert max(abs(a - b) for a, b in zip(fused, expected)) < 1e-14 * scale


def test_the_plants_kinetic_energy_is_half_q_dot_m_q_dot():
    """The plant's energy (written from the body velocities of B and the CoM offset) against
    the paper's M(q): E - U = q_dot' M q_dot / 2 over random states of the Table 1 vehicle."""
    p = PlantParameters()
    dynamics = QuadrotorDynamics(p)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-1.2, 1.2, 3)])
        q_dot = rng.uniform(-2, 2, 6)
        kinetic = dynamics.energy([*q, *q_dot]) - euler_lagrange.potential(p, q)
        expected = 0.5 * q_dot @ euler_lagrange.mass_matrix(p, q) @ q_dot
        assert kinetic == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_saturation_clamps_and_counts():
    p = PlantParameters()
    vehicle = Quadrotor(p)
    vehicle.step([-5.0, 1e5, 3e6, 1e5], ZERO3, H)
    assert vehicle.applied == [0.0, 1e5, p.Omega2_max, 1e5]
    assert vehicle.saturated == 1
    vehicle.step([1e5] * 4, ZERO3, H)
    assert vehicle.saturated == 0 and vehicle.saturated_steps == 1


@pytest.mark.parametrize("rotor", range(4))
@pytest.mark.parametrize("command, applied", [(-1.0, 0.0), (5e6, 2.5e6)])
def test_each_rotor_alone_is_clamped_exactly(rotor, command, applied):
    p = PlantParameters()
    assert p.Omega2_max == 2.5e6
    omega2 = [1e5] * 4
    omega2[rotor] = command
    vehicle = Quadrotor(p)
    vehicle.step(omega2, ZERO3, H)
    assert vehicle.applied[rotor] == applied and vehicle.saturated == 1
    assert vehicle.applied[:rotor] + vehicle.applied[rotor + 1:] == [1e5] * 3


def test_the_ends_of_the_rotor_range_are_not_saturation():
    # [0, Omega2_max] is closed: a rotor stopped or at full speed is a command obeyed.
    p = PlantParameters()
    for command in ([0.0] * 4, [p.Omega2_max] * 4):
        vehicle = Quadrotor(p)
        vehicle.step(command, ZERO3, H)
        assert vehicle.applied == command
        assert vehicle.saturated == 0 and vehicle.saturated_steps == 0


def test_noise_is_seeded_has_the_set_std_and_one_draw_per_step():
    p = PlantParameters(noise_std_lin=0.2, noise_std_ang=0.05, noise_seed=7, **SYMMETRIC)
    vehicle = Quadrotor(p)
    samples = np.array([vehicle.sample_noise() for _ in range(10_000)])
    stds = samples.std(axis=0)
    assert np.allclose(stds[:3], 0.2, rtol=0.05) and np.allclose(stds[3:], 0.05, rtol=0.05)
    assert np.all(np.abs(samples.mean(axis=0)) < 4 * stds / math.sqrt(10_000))
    # Six independent draws: off the diagonal, |rho| stays within 4 standard errors (1/sqrt N).
    rho = np.corrcoef(samples.T)
    assert np.all(np.abs(rho[~np.eye(6, dtype=bool)]) < 4 / math.sqrt(10_000))

    def trajectory(substeps: int) -> list[float]:
        v = Quadrotor(PlantParameters(**{**p.__dict__, "n_substeps": substeps}))
        run(v, hover_input(p), 1.0)
        return v.state

    once, again, fine = trajectory(1), trajectory(1), trajectory(4)
    assert once == again  # bit for bit
    assert max(abs(a - b) for a, b in zip(once, fine)) < 1e-9  # same noise whatever n_substeps


@pytest.mark.parametrize("lin, ang", [(0.2, 0.0), (0.0, 0.2)])
def test_noise_enters_as_an_acceleration_held_over_the_step(lin, ang):
    p = PlantParameters(noise_std_lin=lin, noise_std_ang=ang, **SYMMETRIC)
    vehicle = Quadrotor(p)
    expected = Quadrotor(p).sample_noise()  # same seed: the first draw
    vehicle.step(hover_input(p), ZERO3, H)
    # Velocities jump by noise * h (3e-4 here); the coupling terms are second order: a tilt of
    # O(noise h^2) turns the thrust by O(g noise h^2), the rates feed back as O((noise h)^2).
    assert vehicle.state[9:] == pytest.approx([a * H for a in expected[3:]], abs=1e-9)
    assert vehicle.state[6:9] == pytest.approx([a * H for a in expected[:3]],
                                               abs=1e-15 + 2 * ang * H**2)


@pytest.mark.parametrize("omega2", [[0.0, 0.0, 2.0e6, 0.0], [2.0e6, 0.0, 0.0, 0.0]],
                         ids=["rotor 3 alone", "rotor 1 alone"])
def test_leaving_the_domain_names_time_and_state(omega2):
    p = PlantParameters(**SYMMETRIC)
    vehicle = Quadrotor(p)
    steps, pitch = [], []
    with pytest.raises(LeftDomain, match=r"t = .* s: theta = .* deg") as failure:
        run(vehicle, omega2, 5.0, probe=lambda v: (steps.append(v.time),
                                                   pitch.append(v.state[4])))
    # One rotor alone tumbles the body, pitch swinging to both sides before it passes 89 deg:
    # refused at the first step past the limit, whichever side. The state that step leaves
    # may lie far beyond (its RK4 stages straddle theta = 90 deg, where the model is singular).
    assert max(abs(theta) for theta in pitch) < math.radians(89.0)
    assert min(pitch) < 0.0 < max(pitch)
    assert abs(vehicle.state[4]) >= math.radians(89.0)
    # The clock counts the steps taken; the message gives the end of the step that left.
    assert steps == pytest.approx([k * H for k in range(1, len(steps) + 1)], rel=1e-12)
    told = float(re.search(r"t = (\S+) s", str(failure.value)).group(1))
    assert told == pytest.approx((len(steps) + 1) * H, rel=5e-6)  # rounded to 6 digits


@pytest.mark.parametrize("name, value", [
    ("m", -1.0), ("l", 0.0), ("b", 0.0), ("n_substeps", 0), ("noise_std_lin", -0.1),
    ("noise_std_ang", -1.0), ("Ixx", -0.01), ("Ixy", 0.05), ("theta0", 1.6), ("m", math.nan),
])
def test_bad_parameters_are_named(name, value):
    problems = PlantParameters(**{name: value}).problems()
    named = "inertia tensor about B" if name in ("Ixx", "Ixy") else f"{name} = "  # I not > 0
    assert len(problems) == 1 and problems[0].startswith(named), problems
    with pytest.raises(ValueError, match="invalid plant parameters"):
        Quadrotor(PlantParameters(**{name: value}))


def test_every_reason_is_given_and_the_inertia_check_waits_only_for_its_own_inputs():
    problems = PlantParameters(alpha=2.0, Ixx=-1.0, noise_seed=-3, m=10**400).problems()
    assert [p.split(" ")[0] for p in problems] == ["m", "alpha", "noise_seed"]  # not I: m bad
    problems = PlantParameters(alpha=2.0, Ixx=-1.0).problems()
    assert problems[0].startswith("alpha = 2.0") and "not positive definite" in problems[1]


def test_parameters_default_to_table_1():
    p = PlantParameters()
    assert (p.m, p.l, p.b, p.k_tau, p.Ixx, p.Izz, p.Ixy, p.rz) == (
        2.24, 0.332, 9.5e-6, 1.7e-7, 0.0363, 0.0615, -0.88307e-3, -0.0311)
    assert not p.problems()
    assert random.Random(p.noise_seed).random() == random.Random(1).random()


def test_saturation_counts_the_same_for_a_tuple_or_a_list_command():
    for command in ((1e5, 1e5, 1e5, 1e5), [1e5, 1e5, 1e5, 1e5]):
        vehicle = Quadrotor(PlantParameters())
        vehicle.step(command, ZERO3, H)
        assert vehicle.saturated == 0 and vehicle.saturated_steps == 0
