"""The controllers' design model (6): the quadrotor with CoM at B, diagonal inertia and rotors
tilted by alpha toward the centre, in the port-Hamiltonian form the IDA-PBC law is built on.

Conventions are the plant's (plant/dynamics.py): q = [x, y, z, phi, theta, psi], z up, ZYX
Euler angles, R = Rz Ry Rx, omega = W(eta) eta_dot, rotors 1..4 at +x_B, +y_B, -x_B, -y_B.

    M(q) = blockdiag(m I3, J(eta)),  J(eta) = W' diag(Ixx, Iyy, Izz) W,
    H(q, p) = 1/2 p' M(q)^-1 p + m g z,
    q_dot = M^-1 p,  p_dot = -grad_q H + B_J(q) u,  B_J(q) = blockdiag(R, W') B_M(alpha).

Everything here runs once per control call, so it works on plain floats and takes the attitude
as the precomputed tuple `(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi)`.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from plant.quantity import NON_NEGATIVE, POSITIVE, quantity, range_problems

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
        self.m, self.g, self.Ixx, self.Iyy, self.Izz = m, g, Ixx, Iyy, Izz
        self.S = b * math.sin(alpha)  # lateral force per unit Omega^2
        self.C = b * math.cos(alpha)  # axial force per unit Omega^2
        self.L = l * b * math.cos(alpha)  # roll/pitch torque per unit Omega^2
        self.K = k_tau * math.cos(alpha)  # yaw torque per unit Omega^2
        self.sigma = self.S / self.L  # lateral force per unit torque of a rotor pair, 1/m
        self.sigma_squared = self.sigma * self.sigma
        # pseudo_inverse_times' scales from the rotor-pair basis back to Omega^2, set once.
        self.per_collective, self.per_yaw, self.per_pair = 0.25 / self.C, 0.5 / self.K, 1.0 / self.L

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

    def transpose_times(self, att: tuple[float, ...],
                        v: Sequence[float]) -> tuple[float, float, float, float]:
        """B_J(q)' v for a generalized force or velocity v (6): B_M' [R' v_xi; W v_eta]."""
        sf, cf, st, ct, sp, cp = att
        v0, v1, v2, v3, v4, v5 = v
        # R' v_xi: the translational part in body axes.
        a = cp * v0 + sp * v1
        f1 = ct * a - st * v2
        f2 = sf * (st * a + ct * v2) + cf * (cp * v1 - sp * v0)
        f3 = cf * (st * a + ct * v2) - sf * (cp * v1 - sp * v0)
        # W v_eta: the rotational part in body axes.
        t1 = v3 - st * v5
        t2 = cf * v4 + sf * ct * v5
        t3 = cf * ct * v5 - sf * v4
        S, C, L, K = self.S, self.C, self.L, self.K
        c, lat1, lat2, yaw = C * f3, S * f1, S * f2, K * t3
        return (c - lat1 - L * t2 + yaw, c - lat2 + L * t1 - yaw,
                c + lat1 + L * t2 + yaw, c + lat2 - L * t1 - yaw)

    def pseudo_inverse_times(self, att: tuple[float, ...],
                             v: Sequence[float]) -> tuple[float, float, float, float]:
        """B_J^# v = (B_J' B_J)^-1 B_J' v, the Moore-Penrose solution (B_J has full column rank
        while |theta| < 90 deg and k_tau > 0).

        Solved in the rotor-pair basis u = T w, w = (collective, yaw, rotors 1-3, rotors 2-4),
        where the columns of B_M T are orthogonal: 4C e3, 4K e6, -2S e1 - 2L e5, -2S e2 + 2L e4.
        With R'R = I the collective decouples (w = f_z / 4C for the body-axis force f = R' v_xi)
        and the rest is one 3x3 solve in torque space, (W W' + s diag(1, 1, 0)) tau = h, for
        tau = (L w_24, -L w_13, 2K w_yaw), s = (S/L)^2 and h = (t_x - sigma f_y, t_y + sigma f_x,
        t_z) / 2, t = W v_eta, sigma = S/L: less than half the time of a Cholesky solve of the
        4x4 normal equations."""
        sf, cf, st, ct, sp, cp = att
        v0, v1, v2, v3, v4, v5 = v
        # f = R' v_xi and t = W v_eta, as in transpose_times.
        a = cp * v0 + sp * v1
        b = cp * v1 - sp * v0
        c = st * a + ct * v2
        fx, fy, fz = ct * a - st * v2, sf * c + cf * b, cf * c - sf * b
        sf_ct, cf_ct = sf * ct, cf * ct
        tx, ty, tz = v3 - st * v5, cf * v4 + sf_ct * v5, cf_ct * v5 - sf * v4
        sigma, s = self.sigma, self.sigma_squared
        h1, h2, h3 = 0.5 * (tx - sigma * fy), 0.5 * (ty + sigma * fx), 0.5 * tz
        # A = W W' + s diag(1, 1, 0), solved by its cofactors (symmetric positive definite).
        a11, a12, a13 = s + 1.0 + st * st, -st * sf_ct, -st * cf_ct
        a22, a23, a33 = s + cf * cf + sf_ct * sf_ct, -sf * cf * st * st, sf * sf + cf_ct * cf_ct
        c11, c12, c13 = a22 * a33 - a23 * a23, a13 * a23 - a12 * a33, a12 * a23 - a13 * a22
        c22, c23, c33 = a11 * a33 - a13 * a13, a12 * a13 - a11 * a23, a11 * a22 - a12 * a12
        inv_det = 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)
        tau1 = (c11 * h1 + c12 * h2 + c13 * h3) * inv_det
        tau2 = (c12 * h1 + c22 * h2 + c23 * h3) * inv_det
        tau3 = (c13 * h1 + c23 * h2 + c33 * h3) * inv_det
        collective, yaw = fz * self.per_collective, tau3 * self.per_yaw
        w13, w24 = -tau2 * self.per_pair, tau1 * self.per_pair
        return (collective + yaw + w13, collective - yaw + w24,
                collective + yaw - w13, collective - yaw - w24)

    def grad_q_hamiltonian(self, att: tuple[float, ...], phi_dot: float, theta_dot: float,
                           psi_dot: float) -> tuple[float, ...]:
        """grad_q H at constant momentum p: m g e3 for the position, and for roll and pitch
        -1/2 q_dot' dM/dq_k q_dot = -omega' I dW/dq_k eta_dot (the opposite of the Lagrangian
        dK/dq at constant q_dot); nothing depends on x, y or psi."""
        sf, cf, st, ct = att[0], att[1], att[2], att[3]
        wx = phi_dot - st * psi_dot
        wy = cf * theta_dot + sf * ct * psi_dot
        wz = cf * ct * psi_dot - sf * theta_dot
        # dW/dphi eta_dot = (0, wz, -wy); dW/dtheta eta_dot = -psi_dot (ct, sf st, cf st).
        d_phi = (self.Izz - self.Iyy) * wy * wz
        d_theta = psi_dot * (self.Ixx * wx * ct + st * (self.Iyy * wy * sf + self.Izz * wz * cf))
        return (0.0, 0.0, self.m * self.g, d_phi, d_theta, 0.0)

