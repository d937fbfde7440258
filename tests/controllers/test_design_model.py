"""The design model (6) against an independent numpy construction from the paper's matrices."""

import math

import numpy as np
import pytest

from quadcosim.controllers.design_model import DesignModel, attitude, wrap_angle
from tests.controllers.paper_matrices import (
    TILT,
    Ixx,
    Iyy,
    Izz,
    b,
    g,
    hamiltonian,
    k_tau,
    l,
    m,
    paper_input_matrix,
)

MODEL = DesignModel(m, l, b, k_tau, g, Ixx, Iyy, Izz, TILT)
RNG = np.random.default_rng(3)
ATTITUDES = [(0.0, 0.0, 0.0), (0.3, -0.5, 2.0), (-1.2, 1.3, -3.0), (2.5, 0.2, 0.7)]


@pytest.mark.parametrize("angles", ATTITUDES)
def test_input_matrix_is_the_papers(angles):
    ours = np.array(MODEL.input_matrix(attitude(*angles)))
    np.testing.assert_allclose(ours, paper_input_matrix(*angles), rtol=0, atol=1e-18)


@pytest.mark.parametrize("angles", ATTITUDES)
def test_transpose_times_is_b_j_transpose(angles):
    v = RNG.normal(size=6)
    expected = paper_input_matrix(*angles).T @ v
    np.testing.assert_allclose(MODEL.transpose_times(attitude(*angles), v), expected,
                               rtol=1e-13, atol=1e-20)


# Near the pitch singularity too: the condition number of B_J' B_J is 3e3 level, 1e6 at 1.5 rad.
PSEUDO_INVERSE_ATTITUDES = ATTITUDES + [(0.1, 1.5, -0.4), (-2.9, -1.45, 3.1), (0.0, 0.0, math.pi)]


@pytest.mark.parametrize("tilt", [TILT, 0.0, -0.5])
@pytest.mark.parametrize("angles", PSEUDO_INVERSE_ATTITUDES)
def test_pseudo_inverse_is_moore_penrose(angles, tilt):
    model = DesignModel(m, l, b, k_tau, g, Ixx, Iyy, Izz, tilt)
    v = RNG.normal(size=6) * np.array([10, 10, 30, 0.1, 0.1, 0.1])
    expected = np.linalg.pinv(paper_input_matrix(*angles, alpha=tilt)) @ v
    ours = model.pseudo_inverse_times(attitude(*angles), tuple(map(float, v)))
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("angles", ATTITUDES)
def test_grad_q_hamiltonian_is_taken_at_constant_momentum(angles):
    """Complex-step derivative of H(q, p) with p = M(q0) q_dot0 held fixed."""
    q0 = np.array([0.4, -0.3, 1.7, *angles])
    q_dot = RNG.normal(size=6)
    _, mass = hamiltonian(q0.astype(complex), np.zeros(6, dtype=complex))
    p = mass.real @ q_dot
    numeric = []
    for k in range(6):
        q = q0.astype(complex)
        q[k] += 1e-30j
        numeric.append(hamiltonian(q, p.astype(complex))[0].imag / 1e-30)
    ours = MODEL.grad_q_hamiltonian(attitude(*angles), *q_dot[3:])
    np.testing.assert_allclose(ours, numeric, rtol=1e-10, atol=1e-12)


def test_grad_q_hamiltonian_is_minus_half_q_dot_dm_dq_q_dot():
    """The sign the issue warns about: opposite to the Lagrangian dK/dq at constant q_dot."""
    angles, q_dot = (0.3, -0.5, 2.0), RNG.normal(size=6)
    ours = MODEL.grad_q_hamiltonian(attitude(*angles), *q_dot[3:])
    for k in (3, 4):
        q = np.array([0.0, 0.0, 0.0, *angles], dtype=complex)
        q[k] += 1e-30j
        dm = hamiltonian(q, np.zeros(6, dtype=complex))[1].imag / 1e-30
        assert ours[k] == pytest.approx(-0.5 * q_dot @ dm @ q_dot, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize(("angle", "wrapped"), [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (-0.5, -0.5), (2 * math.pi - 0.1, -0.1), (-2 * math.pi + 0.1, 0.1), (7.0, 7.0 - 2 * math.pi),
])
def test_wrap_angle_maps_to_half_open_interval(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-15)
    assert -math.pi < wrap_angle(angle) <= math.pi
