"""The controllers' design model (6): the quadrotor with CoM at B, diagonal inertia and rotors
tilted by alpha toward the centre, in the port-Hamiltonian form the IDA-PBC law is built on.

Conventions are the plant's (plant/dynamics.py): q = [x, y, z, phi, theta, psi], z up, ZYX
Euler angles, R = Rz Ry Rx, omega = W(eta) eta_dot, rotors 1..4 at +x_B, +y_B, -x_B, -y_B.

    M(q) = blockdiag(m I3, J(eta)),  J(eta) = W' diag(Ixx, Iyy, Izz) W,
    H(q, p) = 1/2 p' M(q)^-1 p + m g z,
    q_dot = M^-1 p,  p_dot = -grad_q H + B_J(q) u,  B_J(q) = blockdiag(R, W') B_M(alpha).

The maps the IDA-PBC law needs at every control call (B_J' v, B_J^# v, grad_q H) are written
once each as text, spliced into the law's compiled `command` (controllers/idapbc.py) and
compiled here into the DesignModel methods, which take the attitude as the precomputed tuple
`(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi)`: the methods are the maps on their
own, for the tests and for any use outside the law; all of it on plain floats.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from quadcosim.hotpaths import compiled_function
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


# The design model's maps, each written once as text: the DesignModel methods below are compiled
# from them, and IdaPbc.command splices them in (quadcosim/hotpaths.py says why). They read the
# attitude as sf, cf, st, ct, sp, cp (sin phi, cos phi, ...) with the products sf_ct, cf_ct
# (ATTITUDE: once per call, however many maps follow) and their constants by the names the
# `*_terms` tuples of DesignModel unpack to.
ATTITUDE = """
    sf_ct, cf_ct = sf * ct, cf * ct
"""

# A generalized vector v0..v5 in body axes: f = R' v_xi in fx, fy, fz and t = W v_eta in tx,
# ty, tz.
TO_BODY = """
    a = cp * v0 + sp * v1
    b = cp * v1 - sp * v0
    c = st * a + ct * v2
    fx, fy, fz = ct * a - st * v2, sf * c + cf * b, cf * c - sf * b
    tx, ty, tz = v3 - st * v5, cf * v4 + sf_ct * v5, cf_ct * v5 - sf * v4
"""

# B_J' v = B_M' [f; t] from TO_BODY's f and t, into bt0..bt3.
TRANSPOSE = """
    axial, lat1, lat2, yaw = C * fz, S * fx, S * fy, K * tz
    bt0, bt1 = axial - lat1 - L * ty + yaw, axial - lat2 + L * tx - yaw
    bt2, bt3 = axial + lat1 + L * ty + yaw, axial + lat2 - L * tx - yaw
"""

# B_J^# v from TO_BODY's f and t, into u0..u3: DesignModel.pseudo_inverse_times explains it.
PSEUDO_INVERSE = """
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
    collective, w_yaw = fz * per_collective, tau3 * per_yaw
    w13, w24 = -tau2 * per_pair, tau1 * per_pair
    u0, u1 = collective + w_yaw + w13, collective - w_yaw + w24
    u2, u3 = collective + w_yaw - w13, collective - w_yaw - w24
"""

# The roll and pitch entries of grad_q H, into d_phi and d_theta; the z entry is `weight`.
# -1/2 q_dot' dM/dq_k q_dot = -omega' I dW/dq_k eta_dot (the opposite of the Lagrangian dK/dq at
# constant q_dot), with dW/dphi eta_dot = (0, wz, -wy), dW/dtheta eta_dot = -psi_dot (ct,
# sf st, cf st).
ATTITUDE_GRADIENT = """
    wx = phi_dot - st * psi_dot
    wy = cf * theta_dot + sf_ct * psi_dot
    wz = cf_ct * psi_dot - sf * theta_dot
    d_phi = Izz_Iyy * wy * wz
    d_theta = psi_dot * (Ixx * wx * ct + st * (Iyy * wy * sf + Izz * wz * cf))
"""

_NAMES = {"Sequence": Sequence}  # what the compiled methods' annotations name

_TRANSPOSE_TIMES = ('''def transpose_times(self, att: "tuple[float, ...]",
                    v: "Sequence[float]") -> "tuple[float, float, float, float]":
    """B_J(q)' v for a generalized force or velocity v (6): B_M' [R' v_xi; W v_eta]."""
    sf, cf, st, ct, sp, cp = att
    v0, v1, v2, v3, v4, v5 = v
    S, C, L, K = self.transpose_terms
''' + ATTITUDE + TO_BODY + TRANSPOSE + """    return (bt0, bt1, bt2, bt3)
""")

_PSEUDO_INVERSE_TIMES = ('''def pseudo_inverse_times(self, att: "tuple[float, ...]",
                         v: "Sequence[float]") -> "tuple[float, float, float, float]":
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
    sigma, s, per_collective, per_yaw, per_pair = self.pseudo_inverse_terms
''' + ATTITUDE + TO_BODY + PSEUDO_INVERSE + """    return (u0, u1, u2, u3)
""")

_GRAD_Q_HAMILTONIAN = ('''def grad_q_hamiltonian(self, att: "tuple[float, ...]", phi_dot: float,
                       theta_dot: float, psi_dot: float) -> "tuple[float, ...]":
    """grad_q H at constant momentum p: m g e3 for the position, ATTITUDE_GRADIENT for roll
    and pitch; nothing depends on x, y or psi."""
    sf, cf, st, ct = att[0], att[1], att[2], att[3]
    weight, Ixx, Iyy, Izz, Izz_Iyy = self.gradient_terms
''' + ATTITUDE + ATTITUDE_GRADIENT + """    return (0.0, 0.0, weight, d_phi, d_theta, 0.0)
""")


class DesignModel:
    """Model (6) for one set of design constants; alpha is the design rotor tilt in rad."""

    def __init__(self, m: float, l: float, b: float, k_tau: float, g: float,
                 Ixx: float, Iyy: float, Izz: float, alpha: float) -> None:
        self.S = b * math.sin(alpha)  # lateral force per unit Omega^2
        self.C = b * math.cos(alpha)  # axial force per unit Omega^2
        self.L = l * b * math.cos(alpha)  # roll/pitch torque per unit Omega^2
        self.K = k_tau * math.cos(alpha)  # yaw torque per unit Omega^2
        self.sigma = self.S / self.L  # lateral force per unit torque of a rotor pair, 1/m
        # The constants of the texts above, by the names they use; PSEUDO_INVERSE's scales from
        # the rotor-pair basis back to Omega^2 among them.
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

    transpose_times = compiled_function("transpose_times", _TRANSPOSE_TIMES, __name__, _NAMES)
    pseudo_inverse_times = compiled_function("pseudo_inverse_times", _PSEUDO_INVERSE_TIMES,
                                             __name__, _NAMES)
    grad_q_hamiltonian = compiled_function("grad_q_hamiltonian", _GRAD_Q_HAMILTONIAN, __name__,
                                           _NAMES)
