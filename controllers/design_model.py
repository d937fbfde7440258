"""The controllers' design model (6): the quadrotor with CoM at B, diagonal inertia and rotors
tilted by alpha toward the centre, in the port-Hamiltonian form the IDA-PBC law is built on.

Conventions are the plant's (plant/dynamics.py): q = [x, y, z, phi, theta, psi], z up, ZYX
Euler angles, R = Rz Ry Rx, omega = W(eta) eta_dot, rotors 1..4 at +x_B, +y_B, -x_B, -y_B.

    M(q) = blockdiag(m I3, J(eta)),  J(eta) = W' diag(Ixx, Iyy, Izz) W,
    H(q, p) = 1/2 p' M(q)^-1 p + m g z,
    q_dot = M^-1 p,  p_dot = -grad_q H + B_J(q) u,  B_J(q) = blockdiag(R, W') B_M(alpha).

The maps the IDA-PBC law needs at every control call (B_J' v, B_J^# v, grad_q H) are written
once each as text (quadcosim/hotpaths), spliced into the law's compiled `command`
(controllers/idapbc.py) and compiled here into the DesignModel methods, which take the attitude
as the precomputed tuple `(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi)`: the
methods are the maps on their own, for the tests and for any use outside the law; all of it on
plain floats.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from quadcosim.hotpaths import (
    GRAD_Q_HAMILTONIAN,
    PSEUDO_INVERSE_TIMES,
    TRANSPOSE_TIMES,
    compiled_function,
)
from quadcosim.quantity import NON_NEGATIVE, POSITIVE, quantity, range_problems

TWO_PI = 2.0 * math.pi


@dataclass
class DesignConstants:
    """The design-model constants every controller takes: Table 1, diagonal inertia."""

    m: float = quantity(2.24, "kg", "Design mass (Table 1)", bounds=POSITIVE)
    l: float = quantity(0.332, "m", "Design arm length (Table 1)", bounds=POSITIVE)
    b: float = quantity(9.5e-6, "N.s2/rad2", "Design thrust coefficient (Table 1)", bounds=POSITIVE)
    k_tau: float = quantity(1.7e-7, "N.m.s2/rad2", "Design rotor drag coefficient (Table 1)",
                            bounds=POSITIVE)
    g: float = quantity(9.81, "m/s2", "Design gravitational acceleration (Table 1)",
                        bounds=NON_NEGATIVE)
    Ixx: float = quantity(0.0363, "kg.m2", "Design inertia about x_B (Table 1, diagonal model)",
                          bounds=POSITIVE)
    Iyy: float = quantity(0.0363, "kg.m2", "Design inertia about y_B (Table 1, diagonal model)",
                          bounds=POSITIVE)
    Izz: float = quantity(0.0615, "kg.m2", "Design inertia about z_B (Table 1, diagonal model)",
                          bounds=POSITIVE)

    def problems(self) -> list[str]:
        """Every reason these values cannot define the controller (empty when they can)."""
        return range_problems(self)


def attitude(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """The sines and cosines every design-model function needs, computed once per call."""
    return (math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
            math.sin(psi), math.cos(psi))


def wrap_angle(angle: float) -> float:
    """The angle mapped to (-pi, pi], so a yaw error never asks for more than half a turn."""
    r = math.remainder(angle, TWO_PI)
    return r + TWO_PI if r <= -math.pi else r


class DesignModel:
    """Model (6) for one set of design constants; alpha is the design rotor tilt in rad."""

    def __init__(self, m: float, l: float, b: float, k_tau: float, g: float,
                 Ixx: float, Iyy: float, Izz: float, alpha: float) -> None:
        self.S = b * math.sin(alpha)  # lateral force per unit Omega^2
        self.C = b * math.cos(alpha)  # axial force per unit Omega^2
        self.L = l * b * math.cos(alpha)  # roll/pitch torque per unit Omega^2
        self.K = k_tau * math.cos(alpha)  # yaw torque per unit Omega^2
        self.sigma = self.S / self.L  # lateral force per unit torque of a rotor pair, 1/m
        # The constants of the maps' texts (quadcosim/hotpaths), by the names they use;
        # PSEUDO_INVERSE's scales from the rotor-pair basis back to Omega^2 among them.
        self.transpose_terms = (self.S, self.C, self.L, self.K)
        self.pseudo_inverse_terms = (self.sigma, self.sigma * self.sigma, 0.25 / self.C,
                                     0.5 / self.K, 1.0 / self.L)
        self.gradient_terms = (m * g, Ixx, Iyy, Izz, Izz - Iyy)

    def mixer(self) -> tuple[tuple[float, ...], ...]:
        """B_M(alpha), the 6x4 matrix of eqs. (4)-(5): Omega^2 -> body force and torque."""
        S, C, L, K = self.S, self.C, self.L, self.K
        return ((-S, 0.0, S, 0.0), (0.0, -S, 0.0, S), (C, C, C, C),
                (0.0, L, 0.0, -L), (-L, 0.0, L, 0.0), (K, -K, K, -K))

    def input_matrix(self, att: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
        """B_J(q) = blockdiag(R, W') B_M as a 6x4 matrix (reference form, not the hot path)."""
        sf, cf, st, ct, sp, cp = att
        rotation = ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
                    (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
                    (-st, ct * sf, ct * cf))
        w_transpose = ((1.0, 0.0, 0.0), (0.0, cf, -sf), (-st, sf * ct, cf * ct))
        bm = self.mixer()
        top = tuple(tuple(sum(rotation[i][k] * bm[k][j] for k in range(3)) for j in range(4))
                    for i in range(3))
        bottom = tuple(tuple(sum(w_transpose[i][k] * bm[3 + k][j] for k in range(3))
                             for j in range(4)) for i in range(3))
        return top + bottom

    # The globals the texts read: Sequence in their annotations.
    transpose_times = compiled_function("transpose_times", TRANSPOSE_TIMES, __name__,
                                        {"Sequence": Sequence})
    pseudo_inverse_times = compiled_function("pseudo_inverse_times", PSEUDO_INVERSE_TIMES,
                                             __name__, {"Sequence": Sequence})
    grad_q_hamiltonian = compiled_function("grad_q_hamiltonian", GRAD_Q_HAMILTONIAN, __name__, {})
