"""Rigid-body dynamics of the emulated quadrotor: the paper's model (2), in pure-Python floats.

Conventions shared by every block of the project:
- q = [x, y, z, phi, theta, psi]: position of the rotation centre B in the world frame (z up,
  gravity along -z) and ZYX Euler angles; R = Rz(psi) Ry(theta) Rx(phi) maps body to world.
- omega = W(eta) eta_dot is the body angular velocity, W = [[1, 0, -s(theta)],
  [0, c(phi), s(phi) c(theta)], [0, -s(phi), c(phi) c(theta)]].
- Rotors 1..4 sit at +x_B, +y_B, -x_B, -y_B at arm length l in the plane of B, each tilted by
  alpha toward the centre; thrust b Omega_i^2, reaction torque k_tau Omega_i^2 with yaw signs
  (+, -, +, -). Force and torque on the body are then B_M(alpha) u_M, eqs. (4)-(5).
- The centre of mass sits at r (body axes) from B; the inertia tensor I is taken about B.

The Euler-Lagrange form M(q) q_ddot + C q_dot + G = B_J(q) u_M + [F_dist; 0] with
M = [[m I3, -m R S(r) W], [m W' S(r) R', W' I W]] is solved here through the equivalent
Newton-Euler equations (Euler's equation about the centre of mass, then the acceleration of B
from that of the centre of mass), which need only the constant inertia about the centre of mass
and its inverse; tests/plant checks the result against M, C and G built independently.
`stage_accelerations` and `rk4_step` are compiled from one text of the stage, which the RK4
step holds four times over: the innermost loop of every simulation, without calls (the texts:
quadcosim/hotpaths; `python -m quadcosim.hotpaths dump DIR` writes them out).
"""

import math
from collections.abc import Sequence
from math import cos, sin

from quadcosim.hotpaths import RK4_STEP, RK4_STEP_LAGGED, STAGE_ACCELERATIONS, compiled_function
from quadcosim.plant.parameters import PlantParameters

QUIET = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # no process noise


class QuadrotorDynamics:
    """Accelerations, energy and the RK4 step for one parameter set (validated by the caller)."""

    def __init__(self, p: PlantParameters) -> None:
        self.m, self.g, self.inv_m = p.m, p.g, 1.0 / p.m
        self.rx, self.ry, self.rz = rx, ry, rz = p.rx, p.ry, p.rz
        self.Ixx, self.Iyy, self.Izz = p.Ixx, p.Iyy, p.Izz
        self.Ixy, self.Ixz, self.Iyz = p.Ixy, p.Ixz, p.Iyz
        (a, b_, c), (_, d, e), (_, _, f) = p.inertia_about_com()
        # Inverse of the symmetric inertia about the centre of mass, by cofactors.
        c11, c12, c13 = d * f - e * e, c * e - b_ * f, b_ * e - c * d
        c22, c23, c33 = a * f - c * c, b_ * c - a * e, a * d - b_ * b_
        det = a * c11 + b_ * c12 + c * c13
        J = tuple(v / det for v in (c11, c12, c13, c22, c23, c33))
        self.stage_terms = (rx, ry, rz, a, d, f, b_, c, e, *J)
        sa, ca = math.sin(p.alpha), math.cos(p.alpha)
        self.bs, self.bc = bs, bc = p.b * sa, p.b * ca
        self.lbc, self.kc = lbc, kc = p.l * p.b * ca, p.k_tau * ca
        # load(body_wrench(w)) is linear in w: rotor_load's coefficients.
        self.rotor_coefficients = (bs / p.m, bc / p.m, rz * bs - lbc, ry * bc, lbc - rz * bs,
                                   rx * bc, kc, rx * bs, ry * bs)

    def body_wrench(self, w1: float, w2: float, w3: float, w4: float) -> tuple[float, ...]:
        """Force and torque on the body, in body axes, for Omega^2 = (w1..w4): B_M(alpha) u_M."""
        return (
            self.bs * (w3 - w1),
            self.bs * (w4 - w2),
            self.bc * (w1 + w2 + w3 + w4),
            self.lbc * (w2 - w4),
            self.lbc * (w3 - w1),
            self.kc * (w1 - w2 + w3 - w4),
        )

    def accelerations(self, s: Sequence[float], wrench: Sequence[float],
                      f_dist: Sequence[float], noise: Sequence[float] = QUIET
                      ) -> tuple[float, ...]:
        """q_ddot for state s = (q, q_dot), body wrench (fx, fy, fz, tx, ty, tz), a world force
        f_dist acting at B and process noise (6 accelerations added to q_ddot)."""
        n0, n1, n2, n3, n4, n5 = noise
        xdd, ydd, zdd, *eta_ddot = self.stage_accelerations(
            *s[3:6], *s[9:12], self.load(wrench), f_dist, (n3, n4, n5))
        return (xdd + n0, ydd + n1, zdd + n2 - self.g, *eta_ddot)

    def load(self, wrench: Sequence[float]) -> tuple[float, ...]:
        """The body wrench about B as the equations of motion use it: specific force f/m and
        torque about the centre of mass tau - r x f (body axes); constant over an RK4 step."""
        fx, fy, fz, tx, ty, tz = wrench
        inv_m, rx, ry, rz = self.inv_m, self.rx, self.ry, self.rz
        return (fx * inv_m, fy * inv_m, fz * inv_m,
                tx - (ry * fz - rz * fy), ty - (rz * fx - rx * fz), tz - (rx * fy - ry * fx))

    def rotor_load(self, w1: float, w2: float, w3: float, w4: float) -> tuple[float, ...]:
        """`load(body_wrench(w1, w2, w3, w4))` in one pass, for the step of every simulation."""
        bs_m, bc_m, x24, x_all, y13, y_all, kc, z24, z13 = self.rotor_coefficients
        d13, d24, total = w3 - w1, w4 - w2, w1 + w2 + w3 + w4
        return (bs_m * d13, bs_m * d24, bc_m * total, x24 * d24 - x_all * total,
                y13 * d13 + y_all * total, kc * (w1 - w2 + w3 - w4) - z24 * d24 + z13 * d13)

    stage_accelerations = compiled_function("stage_accelerations", STAGE_ACCELERATIONS,
                                            __name__, {"sin": sin, "cos": cos})
    rk4_step = compiled_function("rk4_step", RK4_STEP, __name__, {"sin": sin, "cos": cos})
    rk4_step_lagged = compiled_function("rk4_step_lagged", RK4_STEP_LAGGED, __name__,
                                        {"sin": sin, "cos": cos})

    def _with_disturbance(self, sp, cp, st, ct, sf, cf, load, f_dist) -> tuple[float, ...]:
        """`load` with the world force f_dist at B added: R' F joins the specific force, and its
        moment about the centre of mass the torque."""
        ax_f, ay_f, az_f, tcx, tcy, tcz = load
        Fx, Fy, Fz = f_dist
        inv_m, rx, ry, rz = self.inv_m, self.rx, self.ry, self.rz
        # R' F = Rx(phi)' Ry(theta)' Rz(psi)' F, one plane rotation after the other.
        f1, f2 = cp * Fx + sp * Fy, cp * Fy - sp * Fx
        gx, g3 = ct * f1 - st * Fz, st * f1 + ct * Fz
        gy, gz = cf * f2 + sf * g3, cf * g3 - sf * f2
        return (ax_f + gx * inv_m, ay_f + gy * inv_m, az_f + gz * inv_m,
                tcx - (ry * gz - rz * gy), tcy - (rz * gx - rx * gz), tcz - (rx * gy - ry * gx))

    def energy(self, s: Sequence[float]) -> float:
        """Total mechanical energy: kinetic (about B, with the CoM offset) + m g (z + e3' R r)."""
        _, _, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = s
        rx, ry, rz = self.rx, self.ry, self.rz
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        sp, cp = math.sin(psi), math.cos(psi)
        wx = phid - st * psid
        wy = cf * thd + sf * ct * psid
        wz = -sf * thd + cf * ct * psid
        # Body-frame velocity of B, then v_B . R (omega x r).
        ux = cp * ct * xd + sp * ct * yd - st * zd
        uy = (cp * st * sf - sp * cf) * xd + (sp * st * sf + cp * cf) * yd + ct * sf * zd
        uz = (cp * st * cf + sp * sf) * xd + (sp * st * cf - cp * sf) * yd + ct * cf * zd
        cross = ux * (wy * rz - wz * ry) + uy * (wz * rx - wx * rz) + uz * (wx * ry - wy * rx)
        rot = (
            self.Ixx * wx * wx + self.Iyy * wy * wy + self.Izz * wz * wz
            + 2.0 * (self.Ixy * wx * wy + self.Ixz * wx * wz + self.Iyz * wy * wz)
        )
        kinetic = 0.5 * self.m * (xd * xd + yd * yd + zd * zd) + self.m * cross + 0.5 * rot
        height = z - st * rx + ct * sf * ry + ct * cf * rz
        return kinetic + self.m * self.g * height
