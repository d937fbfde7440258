"""The IDA-PBC law: hover equilibrium, the parts of the command against numpy, parameters."""

import inspect
import math
from dataclasses import replace

import numpy as np
import pytest

from quadcosim.controllers.idapbc import IdaPbc, IdaPbcParameters
from quadcosim.plant.dynamics import QuadrotorDynamics
from quadcosim.plant.parameters import PlantParameters
from tests.controllers.named_problems import assert_one_named_problem
from tests.controllers.paper_matrices import hamiltonian, paper_input_matrix

P = IdaPbcParameters()
SYMMETRIC = dict(rx=0.0, ry=0.0, rz=0.0, Ixy=0.0, Ixz=0.0, Iyz=0.0)
HOVER_REF = (0.5, -1.0, 2.0, 0.3) + (0.0,) * 8
HOVER_STATE = [0.5, -1.0, 2.0, 0.0, 0.0, 0.3] + [0.0] * 6
STATE = [0.3, -0.2, 1.1, 0.05, -0.08, 0.4, 0.2, -0.1, 0.3, 0.4, -0.2, 0.1]
REF = (0.1, 0.2, 1.0, 0.2, 0.3, -0.2, 0.1, 0.05, -0.4, 0.2, 0.1, 0.3)


@pytest.mark.parametrize("damping", [0, 1, 2])
def test_hover_commands_mg_over_4b_cos_alpha_with_zero_damping(damping):
    law = IdaPbc(replace(P, damping=damping))
    command = law.command(HOVER_STATE, HOVER_REF)
    hover = P.m * P.g / (4 * P.b * math.cos(P.alpha_d))
    assert command == pytest.approx((hover,) * 4, rel=1e-13)
    assert law.u_aa == (0.0, 0.0, 0.0, 0.0)
    assert law.H_d == 0.0


def test_hover_command_is_an_equilibrium_of_the_symmetric_plant_with_the_design_tilt():
    """Ties the law's conventions (rotor order, signs, tilt) to the plant's."""
    command = IdaPbc(P).command(HOVER_STATE, HOVER_REF)
    dynamics = QuadrotorDynamics(PlantParameters(alpha=P.alpha_d, **SYMMETRIC))
    accelerations = dynamics.accelerations(HOVER_STATE, dynamics.body_wrench(*command),
                                           (0.0, 0.0, 0.0))
    assert accelerations == pytest.approx((0.0,) * 6, abs=1e-12)


def grad_q_hamiltonian(q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
    """grad_q H at constant momentum p = M(q) q_dot, by complex-step derivatives of the paper's
    Hamiltonian (tests/controllers/paper_matrices.py), not by the design model's code."""
    _, mass = hamiltonian(q.astype(complex), np.zeros(6, dtype=complex))
    p = (mass.real @ q_dot).astype(complex)
    grad = []
    for k in range(6):
        shifted = q.astype(complex)
        shifted[k] += 1e-30j
        grad.append(hamiltonian(shifted, p)[0].imag / 1e-30)
    return np.array(grad)


def expected_parts(law: IdaPbc, p: IdaPbcParameters, state, ref):
    """u_me and u_aa of eqs. (23) and (16) built with numpy from the definitions."""
    q, q_dot = np.array(state[:6]), np.array(state[6:])
    q_r = np.array([ref[0], ref[1], ref[2], 0.0, 0.0, ref[3]])
    q_r_dot = np.array([ref[4], ref[5], ref[6], 0.0, 0.0, ref[7]])
    q_r_ddot = np.array([ref[8], ref[9], ref[10], 0.0, 0.0, ref[11]])
    q_e = q - q_r
    q_e[5] = (q_e[5] + math.pi) % (2 * math.pi) - math.pi
    m_d = np.diag([p.m_d, p.m_d, p.m_d, p.Ixx_d, p.Iyy_d, p.Izz_d])
    grad_ud = np.array([p.kp_1, p.kp_2, p.kp_3, 0.0, 0.0, p.kp_4]) * q_e
    grad_h = grad_q_hamiltonian(q, q_dot)
    bj = paper_input_matrix(*q[3:])
    u_me = np.linalg.pinv(bj) @ (grad_h - grad_ud + m_d @ q_r_ddot)
    e_dot = q_dot - q_r_dot
    kv = np.array([p.kv_1, p.kv_2, p.kv_3, p.kv_4, p.kv_5, p.kv_6])
    u_aa = {0: -bj.T @ (kv * e_dot), 1: -kv[:4] * (bj.T @ e_dot),
            2: -p.kv_passive * (bj.T @ e_dot)}[p.damping]
    h_d = 0.5 * e_dot @ m_d @ e_dot + 0.5 * grad_ud @ q_e
    return u_me, u_aa, h_d


DISTINCT_GAINS = dict(kv_1=1e10, kv_2=2e10, kv_3=3e10, kv_4=4e10, kv_5=5e10, kv_6=6e10,
                      kv_passive=7e10, kp_1=1.0, kp_2=2.0, kp_3=3.0, kp_4=4.0)


@pytest.mark.parametrize("damping", [0, 1, 2])
@pytest.mark.parametrize("changes", [{}, dict(Ixx_d=0.03, Iyy_d=0.05, Izz_d=0.07),
                                     DISTINCT_GAINS],
                         ids=["table 2", "three distinct design inertias", "distinct gains"])
def test_command_parts_match_the_papers_equations(damping, changes):
    # Table 2 has Ixx_d = Iyy_d and kv_4 = kv_5: only distinct values tell a roll term from a
    # pitch term, or one gain from another.
    p = replace(P, damping=damping, **changes)
    law = IdaPbc(p)
    command = law.command(STATE, REF)
    u_me, u_aa, h_d = expected_parts(law, p, STATE, REF)
    np.testing.assert_allclose(law.u_me, u_me, rtol=1e-9)
    np.testing.assert_allclose(law.u_aa, u_aa, rtol=1e-12)
    np.testing.assert_allclose(command, np.add(law.u_me, law.u_aa), rtol=1e-15)
    assert law.H_d == pytest.approx(h_d, rel=1e-12)


def test_yaw_error_is_wrapped():
    """A reference half a turn away through +-pi asks for the short way round."""
    law = IdaPbc(P)
    state = [*HOVER_STATE[:5], math.pi - 0.01, *HOVER_STATE[6:]]
    ref = (*HOVER_REF[:3], -math.pi + 0.01, *HOVER_REF[4:])
    near = law.command(state, ref)
    same_error = law.command([*state[:5], -0.01, *state[6:]], (*ref[:3], 0.01, *ref[4:]))
    np.testing.assert_allclose(near, same_error, rtol=1e-9)


def test_defaults_are_the_papers_tables():
    assert (P.m, P.l, P.b, P.k_tau, P.g) == (2.24, 0.332, 9.5e-6, 1.7e-7, 9.81)
    assert (P.Ixx, P.Iyy, P.Izz) == (P.Ixx_d, P.Iyy_d, P.Izz_d) == (0.0363, 0.0363, 0.0615)
    assert P.m_d == P.m and math.degrees(P.alpha_d) == pytest.approx(4.0)
    assert (P.kp_1, P.kp_2, P.kp_3, P.kp_4) == (10, 11, 45, 0.4)
    kv = (P.kv_1, P.kv_2, P.kv_3, P.kv_4, P.kv_5, P.kv_6)
    assert kv == pytest.approx(tuple(k * 1e10 for k in (50, 60, 3.75, 5, 5, 20)))
    assert P.damping == 0 and P.kv_passive == P.kv_1
    assert P.problems() == []


@pytest.mark.parametrize(("change", "names"), [
    (dict(kp_1=-10.0), ("kp_1", "-10.0")),
    (dict(kv_3=-1.0), ("kv_3", "-1.0")),
    (dict(m_d=0.0), ("m_d", "0.0")),
    (dict(k_tau=0.0), ("k_tau",)),
    (dict(alpha_d=math.radians(95.0)), ("alpha_d",)),
    (dict(damping=3), ("damping = 3", "0 (B_J' diag(kv_1..kv_6) q_dot_e)")),
    (dict(Izz=math.nan), ("Izz", "nan")),
])
def test_bad_parameters_are_named(change, names):
    assert_one_named_problem(IdaPbc, P, change, names)


def test_every_problem_is_reported():
    assert len(replace(P, kp_1=-1.0, kp_2=-1.0, damping=9).problems()) == 3


def _damping_power_matrix(damping: int, attitude: tuple[float, float, float]) -> np.ndarray:
    """F with B_J u_aa = F q_dot_e (u_aa is linear in q_dot_e): the power u_aa feeds in is
    q_dot_e' F q_dot_e."""
    law = IdaPbc(replace(P, damping=damping))
    columns = []
    for j in range(6):
        state = HOVER_STATE[:3] + list(attitude) + [float(i == j) for i in range(6)]
        law.command(state, HOVER_REF[:3] + (0.0,) + (0.0,) * 8)
        columns.append(law.u_aa)
    return paper_input_matrix(*attitude, alpha=P.alpha_d) @ np.array(columns).T


@pytest.mark.parametrize("attitude", [(0.0, 0.0, 0.0), (0.1, -0.2, 0.5)])
def test_only_the_literal_damping_readings_are_passive(attitude):
    """Readings 1 and 2 never feed energy in (symmetric part of F <= 0); reading 0, the one
    that flies, can: docs/damping.md (hover: sym(-F) has eigenvalues down to -0.62)."""
    F = {d: _damping_power_matrix(d, attitude) for d in (0, 1, 2)}
    largest = {d: np.linalg.eigvalsh(0.5 * (f + f.T))[-1] / np.abs(f).max()
               for d, f in F.items()}
    assert largest[0] > 0.01  # measured 0.046 at hover, 0.31 at the tilted attitude
    assert largest[1] <= 1e-12 and largest[2] <= 1e-12


@pytest.mark.parametrize(("damping", "line"), [
    (0, "v0, v1, v2, v3, v4, v5 = k1 * e0, k2 * e1, k3 * e2, k4 * e3, k5 * e4, k6 * e5"),
    (1, "aa0, aa1, aa2, aa3 = -k1 * bt0, -k2 * bt1, -k3 * bt2, -k4 * bt3"),
    (2, "aa0, aa1, aa2, aa3 = (-kv_passive * bt0, -kv_passive * bt1, -kv_passive * bt2,"),
])
def test_each_compiled_reading_shows_its_own_source(damping, line):
    """The three readings are three functions named `command`: a traceback, a debugger or
    inspect.getsource must show the one that runs."""
    source = inspect.getsource(IdaPbc(replace(P, damping=damping)).command)
    assert line in source
    others = [reading for reading in (0, 1, 2) if reading != damping]
    assert all(line not in inspect.getsource(IdaPbc(replace(P, damping=d)).command)
               for d in others)
