"""The design model (6) typed in from section 2 of the paper with numpy, independently of
controllers/design_model.py, as the tests' reference (works on complex numbers for the
complex-step derivatives)."""

import numpy as np

from tests.plant.euler_lagrange import euler_matrix, rotation

TILT = np.radians(4.0)
m, l, b, k_tau, g, Ixx, Iyy, Izz = 2.24, 0.332, 9.5e-6, 1.7e-7, 9.81, 0.0363, 0.0363, 0.0615


def paper_input_matrix(phi, theta, psi, alpha=TILT):
    """B_J = blockdiag(R, W') B_M(alpha), typed in from section 2 of the paper."""
    S, C, K = b * np.sin(alpha), b * np.cos(alpha), k_tau * np.cos(alpha)
    bm = np.array([[-S, 0, S, 0], [0, -S, 0, S], [C, C, C, C], [0, l * C, 0, -l * C],
                   [-l * C, 0, l * C, 0], [K, -K, K, -K]])
    block = np.zeros((6, 6), dtype=complex if np.iscomplexobj(phi) else float)
    block[:3, :3] = rotation(phi, theta, psi)
    block[3:, 3:] = euler_matrix(phi, theta).T
    return block @ bm


def hamiltonian(q, p):
    """H = 1/2 p' M(q)^-1 p + m g z with M = blockdiag(m I3, W' I W) (works on complex q)."""
    w = euler_matrix(q[3], q[4])
    mass = np.zeros((6, 6), dtype=q.dtype)
    mass[:3, :3] = m * np.eye(3)
    mass[3:, 3:] = w.T @ np.diag([Ixx, Iyy, Izz]) @ w
    return 0.5 * p @ np.linalg.solve(mass, p) + m * g * q[2], mass
