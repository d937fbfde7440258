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

from plant.quantity import non_negative, positive, quantity

TWO_PI = 2.0 * math.pi


@dataclass
class DesignConstants:
    """The design-model constants every controller takes: Table 1, diagonal inertia."""

    m: float = quantity(2.24, "kg", "Design mass (Table 1)")
    l: float = quantity(0.332, "m", "Design arm length (Table 1)")
    b: float = quantity(9.5e-6, "N.s2/rad2", "Design thrust coefficient (Table 1)")
    k_tau: float = quantity(1.7e-7, "N.m.s2/rad2", "Design rotor drag coefficient (Table 1)")
    g: float = quantity(9.81, "m/s2", "Design gravitational acceleration (Table 1)")
    Ixx: float = quantity(0.0363, "kg.m2", "Design inertia about x_B (Table 1, diagonal model)")
    Iyy: float = quantity(0.0363, "kg.m2", "Design inertia about y_B (Table 1, diagonal model)")
    Izz: float = quantity(0.0615, "kg.m2", "Design inertia about z_B (Table 1, diagonal model)")

    def design_problems(self) -> list[str]:
        """Every reason these constants cannot define a design model (empty when they can)."""
        problems = positive(self, ("m", "l", "b", "k_tau", "Ixx", "Iyy", "Izz"))
        return problems + non_negative(self, ("g",))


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

    def normal_matrix(self, att: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
        """B_J' B_J = B_M' blockdiag(I3, W W') B_M (4x4): R drops out because R'R = I, so only
        roll and pitch enter, through G = W W'."""
        sf, cf, st, ct = att[0], att[1], att[2], att[3]
        s2 = st * st
        L, K = self.L, self.K
        LL, LK = L * L, L * K
        # Quadratic forms of G on the torque directions X = (L,0,0), Y = (0,L,0), Z = (0,0,K).
        xx = LL * (1.0 + s2)
        yy = LL * (cf * cf + sf * sf * ct * ct)
        zz = K * K * (sf * sf + cf * cf * ct * ct)
        xy = -LL * st * sf * ct
        xz = -LK * st * cf * ct
        yz = -LK * sf * cf * s2
        # Rotor torque columns: t1 = Z - Y, t2 = X - Z, t3 = Y + Z, t4 = -X - Z.
        cc, ss = self.C * self.C, self.S * self.S
        d, p, n = ss + cc, cc - ss, cc
        a11 = d + yy - 2.0 * yz + zz
        a12 = n - xy + yz + xz - zz
        a13 = p + zz - yy
        a14 = n + xy + yz - xz - zz
        a22 = d + xx - 2.0 * xz + zz
        a23 = n + xy + xz - yz - zz
        a24 = p + zz - xx
        a33 = d + yy + 2.0 * yz + zz
        a34 = n - xy - yz - xz - zz
        a44 = d + xx + 2.0 * xz + zz
        return ((a11, a12, a13, a14), (a12, a22, a23, a24),
                (a13, a23, a33, a34), (a14, a24, a34, a44))

    def pseudo_inverse_times(self, att: tuple[float, ...],
                             v: Sequence[float]) -> tuple[float, ...]:
        """B_J^# v = (B_J' B_J)^-1 B_J' v, the Moore-Penrose solution (B_J has full column rank
        while |theta| < 90 deg and k_tau > 0)."""
        return solve_spd4(self.normal_matrix(att), self.transpose_times(att, v))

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


def solve_spd4(a: tuple[tuple[float, ...], ...],
               r: Sequence[float]) -> tuple[float, float, float, float]:
    """x with a x = r for a symmetric positive definite 4x4 a: Cholesky a = L L', written out
    (no loops, no lists), then forward and back substitution."""
    (a11, a12, a13, a14), (_, a22, a23, a24), (_, _, a33, a34), (_, _, _, a44) = a
    l11 = math.sqrt(a11)
    l21, l31, l41 = a12 / l11, a13 / l11, a14 / l11
    l22 = math.sqrt(a22 - l21 * l21)
    l32 = (a23 - l31 * l21) / l22
    l42 = (a24 - l41 * l21) / l22
    l33 = math.sqrt(a33 - l31 * l31 - l32 * l32)
    l43 = (a34 - l41 * l31 - l42 * l32) / l33
    l44 = math.sqrt(a44 - l41 * l41 - l42 * l42 - l43 * l43)
    y1 = r[0] / l11
    y2 = (r[1] - l21 * y1) / l22
    y3 = (r[2] - l31 * y1 - l32 * y2) / l33
    y4 = (r[3] - l41 * y1 - l42 * y2 - l43 * y3) / l44
    x4 = y4 / l44
    x3 = (y3 - l43 * x4) / l33
    x2 = (y2 - l32 * x3 - l42 * x4) / l22
    x1 = (y1 - l21 * x2 - l31 * x3 - l41 * x4) / l11
    return (x1, x2, x3, x4)
