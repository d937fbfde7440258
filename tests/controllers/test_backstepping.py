"""The backstepping cascade: hover, loop error dynamics, the outer-loop inversion, parameters."""

import math
from dataclasses import replace

import numpy as np
import pytest

from quadcosim.controllers.backstepping import Backstepping, BacksteppingParameters, backstep
from quadcosim.plant.dynamics import QuadrotorDynamics
from quadcosim.plant.parameters import PlantParameters
from tests.controllers.named_problems import assert_one_named_problem

P = BacksteppingParameters()
SYMMETRIC = dict(rx=0.0, ry=0.0, rz=0.0, Ixy=0.0, Ixz=0.0, Iyz=0.0)
HOVER_REF = (0.5, -1.0, 2.0, 0.3) + (0.0,) * 8
HOVER_STATE = [0.5, -1.0, 2.0, 0.0, 0.0, 0.3] + [0.0] * 6


def test_hover_commands_mg_over_4b():
    command = Backstepping(P).command(HOVER_STATE, HOVER_REF)
    assert command == pytest.approx((P.m * P.g / (4 * P.b),) * 4, rel=1e-14)


def test_hover_command_is_an_equilibrium_of_the_symmetric_untilted_plant():
    command = Backstepping(P).command(HOVER_STATE, HOVER_REF)
    dynamics = QuadrotorDynamics(PlantParameters(**SYMMETRIC))
    accelerations = dynamics.accelerations(HOVER_STATE, dynamics.body_wrench(*command),
                                           (0.0, 0.0, 0.0))
    assert accelerations == pytest.approx((0.0,) * 6, abs=1e-12)


def test_the_command_realises_each_loops_acceleration_on_bouabdallahs_model():
    """Rates on all three axes, three distinct inertias: the command through the untilted
    mixer (the plant's own, alpha = 0) gives the thrust U1 and torques for which the
    simplified model phi_ddot = ((Iyy - Izz) theta_dot psi_dot + tau_x) / Ixx (and its
    cyclic companions) yields each attitude loop's commanded acceleration exactly."""
    p = replace(P, Ixx=0.03, Iyy=0.05, Izz=0.07)
    law = Backstepping(p)
    state = [0.4, -0.8, 2.3, 0.1, -0.15, 0.5, 0.3, -0.2, 0.1, 0.7, -0.9, 1.1]
    ref = (0.5, -1.0, 2.0, 0.3, 0.1, 0.2, -0.1, 0.4, 0.3, -0.2, 0.5, 0.6)
    command = law.command(state, ref)
    plant = PlantParameters(**SYMMETRIC, l=p.l, b=p.b, k_tau=p.k_tau, m=p.m)
    fx, fy, fz, tx, ty, tz = QuadrotorDynamics(plant).body_wrench(*command)
    _, _, _, phi, theta, psi, _, _, _, phid, thd, psid = state
    wanted = (backstep(law.phi_d - phi, phid, 0.0, *law.gphi),
              backstep(law.theta_d - theta, thd, 0.0, *law.gtheta),
              backstep(ref[3] - psi, psid - ref[7], ref[11], *law.gpsi))
    realised = (((p.Iyy - p.Izz) * thd * psid + tx) / p.Ixx,
                ((p.Izz - p.Ixx) * phid * psid + ty) / p.Iyy,
                ((p.Ixx - p.Iyy) * phid * thd + tz) / p.Izz)
    assert realised == pytest.approx(wanted, rel=1e-12)
    assert (fx, fy, fz) == pytest.approx((0.0, 0.0, law.U1), rel=1e-14, abs=1e-12)


def test_a_yaw_acceleration_of_the_reference_is_fed_forward():
    # Zero error in every loop: the symmetric untilted plant follows psi_r_ddot alone.
    ref = HOVER_REF[:11] + (0.5,)
    command = Backstepping(P).command(HOVER_STATE, ref)
    dynamics = QuadrotorDynamics(PlantParameters(**SYMMETRIC))
    accelerations = dynamics.accelerations(HOVER_STATE, dynamics.body_wrench(*command),
                                           (0.0, 0.0, 0.0))
    assert accelerations == pytest.approx((0.0,) * 5 + (0.5,), abs=1e-12)


@pytest.mark.parametrize(("a1", "a2"), [(10.0, 10.0), (2.0, 2.0), (20.0, 5.0)])
def test_each_loop_gives_error_dynamics_with_1_plus_a1a2_and_a1_plus_a2(a1, a2):
    """e = x1 - x1_d obeys e_ddot = -(1 + a1 a2) e - (a1 + a2) e_dot."""
    e, e_dot, ref_ddot = 0.3, -0.7, 1.5
    v = backstep(-e, e_dot, ref_ddot, a1, a2)
    assert v - ref_ddot == pytest.approx(-(1 + a1 * a2) * e - (a1 + a2) * e_dot, rel=1e-14)


def test_gain_orders_assign_table_2_to_the_loops():
    default, q_order = Backstepping(P), Backstepping(replace(P, gain_order=1))
    assert (default.gphi, default.gtheta, default.gpsi) == ((10, 10), (10, 10), (2, 2))
    assert (default.gz, default.gx, default.gy) == ((20, 5), (3, 3), (3, 3))
    assert (q_order.gx, q_order.gy, q_order.gz) == ((10, 10), (10, 10), (2, 2))
    assert (q_order.gphi, q_order.gtheta, q_order.gpsi) == ((20, 5), (3, 3), (3, 3))


def test_desired_attitude_inverts_the_horizontal_commands_exactly():
    """Thrust U1 at (phi_d, theta_d, psi) gives exactly the commanded x, y accelerations."""
    state = [0.2, -0.1, 1.0, 0.05, -0.03, 0.8, 0.1, 0.2, -0.1, 0.0, 0.0, 0.0]
    ref = (0.5, 0.3, 1.2, 0.8, 0.2, -0.1, 0.0, 0.0, 0.3, -0.2, 0.1, 0.0)
    law = Backstepping(P)
    law.command(state, ref)
    vx = backstep(ref[0] - state[0], state[6] - ref[4], ref[8], 3.0, 3.0)
    vy = backstep(ref[1] - state[1], state[7] - ref[5], ref[9], 3.0, 3.0)
    vz = backstep(ref[2] - state[2], state[8] - ref[6], ref[10], 20.0, 5.0)
    phi, theta, psi = law.phi_d, law.theta_d, state[5]
    thrust_axis = (math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
                   math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi))
    assert law.U1 / P.m * thrust_axis[0] == pytest.approx(vx, rel=1e-12)
    assert law.U1 / P.m * thrust_axis[1] == pytest.approx(vy, rel=1e-12)
    tilt = math.cos(state[3]) * math.cos(state[4])
    thrust = law.U1
    assert thrust == pytest.approx(P.m * (P.g + vz) / tilt, rel=1e-14)


def test_tilt_is_limited_and_thrust_never_negative():
    law = Backstepping(replace(P, max_tilt=math.radians(20.0)))
    far = [50.0, -40.0, 0.0] + [0.0] * 9
    law.command(far, (0.0,) * 12)
    assert abs(law.phi_d) == pytest.approx(math.radians(20.0))
    assert abs(law.theta_d) == pytest.approx(math.radians(20.0))
    command = law.command([0.0, 0.0, 50.0] + [0.0] * 9, (0.0,) * 12)  # far above: fall
    assert law.U1 == 0.0 and law.phi_d == law.theta_d == 0.0
    np.testing.assert_allclose(command, 0.0, atol=1e-9)


def test_yaw_error_is_wrapped():
    law = Backstepping(P)
    state = [*HOVER_STATE[:5], math.pi - 0.01, *HOVER_STATE[6:]]
    near = law.command(state, (*HOVER_REF[:3], -math.pi + 0.01, *HOVER_REF[4:]))
    same = law.command([*state[:5], -0.01, *state[6:]], (*HOVER_REF[:3], 0.01, *HOVER_REF[4:]))
    np.testing.assert_allclose(near, same, rtol=1e-9)


def test_defaults_are_the_papers_tables():
    assert P.gains() == (10, 10, 10, 10, 2, 2, 20, 5, 3, 3, 3, 3)
    assert math.degrees(P.max_tilt) == pytest.approx(45.0) and P.gain_order == 0
    assert P.problems() == []


@pytest.mark.parametrize(("change", "names"), [
    (dict(c_3=-10.0), ("c_3", "-10.0")),
    (dict(c_12=0.0), ("c_12", "0.0")),
    (dict(max_tilt=0.0), ("max_tilt", "(0, 90) deg")),
    (dict(max_tilt=math.radians(90.0)), ("max_tilt", "(0, 90) deg")),
    (dict(max_tilt=-0.2), ("max_tilt", "-0.2")),
    (dict(gain_order=2), ("gain_order = 2", "1 (q order")),
    (dict(m=-2.24), ("m = -2.24",)),
])
def test_bad_parameters_are_named(change, names):
    assert_one_named_problem(Backstepping, P, change, names)
