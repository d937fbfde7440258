"""An independent formulation of the plant for the tests: the Euler-Lagrange equations built
from M(q) and U(q) of the paper, with exact derivatives by the complex-step method."""

import numpy as np

from quadcosim.plant.parameters import PlantParameters

STEP = 1e-30  # complex-step increment: derivatives exact to rounding


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def rotation(phi, theta, psi):
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    return rz @ ry @ rx


def euler_matrix(phi, theta):
    c, s = np.cos, np.sin
    return np.array([
        [1, 0, -s(theta)],
        [0, c(phi), s(phi) * c(theta)],
        [0, -s(phi), c(phi) * c(theta)],
    ])


def mass_matrix(p: PlantParameters, q):
    """M = [[m I3, -m R S(r) W], [m W' S(r) R', W' I W]] (works on complex q)."""
    r = np.array([p.rx, p.ry, p.rz])
    R, W = rotation(*q[3:]), euler_matrix(q[3], q[4])
    I = np.array(p.inertia())
    top = np.hstack([p.m * np.eye(3), -p.m * R @ skew(r) @ W])
    bottom = np.hstack([p.m * W.T @ skew(r) @ R.T, W.T @ I @ W])
    return np.vstack([top, bottom])


def potential(p: PlantParameters, q):
    r = np.array([p.rx, p.ry, p.rz])
    return p.m * p.g * (q[2] + (rotation(*q[3:]) @ r)[2])


def input_matrix(p: PlantParameters, q):
    """B_J(q) = blockdiag(R, W') B_M(alpha), the paper's 6x4 input matrix."""
    s, c, b, l, k = np.sin(p.alpha), np.cos(p.alpha), p.b, p.l, p.k_tau
    bm = np.array([
        [-b * s, 0, b * s, 0],
        [0, -b * s, 0, b * s],
        [b * c, b * c, b * c, b * c],
        [0, l * b * c, 0, -l * b * c],
        [-l * b * c, 0, l * b * c, 0],
        [k * c, -k * c, k * c, -k * c],
    ])
    blk = np.zeros((6, 6))
    blk[:3, :3] = rotation(*q[3:])
    blk[3:, 3:] = euler_matrix(q[3], q[4]).T
    return blk @ bm


def _partial(f, q, k):
    dq = np.zeros(6, dtype=complex)
    dq[k] = 1j * STEP
    return np.imag(f(q + dq)) / STEP


def accelerations(p: PlantParameters, state, omega2, f_dist):
    """q_ddot from M q_ddot + M_dot q_dot - grad(q_dot' M q_dot)/2 + grad U = B_J u + [F; 0]."""
    q, qd = np.asarray(state[:6], float), np.asarray(state[6:], float)
    M = mass_matrix(p, q)
    M_dot = sum(_partial(lambda z: mass_matrix(p, z), q, k) * qd[k] for k in range(6))
    grad_t = np.array([_partial(lambda z: qd @ mass_matrix(p, z) @ qd, q, k) for k in range(6)])
    grad_u = np.array([_partial(lambda z: potential(p, z), q, k) for k in range(6)])
    forces = input_matrix(p, q) @ np.asarray(omega2, float)
    forces[:3] += np.asarray(f_dist, float)
    return np.linalg.solve(M, forces - M_dot @ qd + 0.5 * grad_t - grad_u)
