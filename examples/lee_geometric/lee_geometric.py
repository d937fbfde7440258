"""LeeGeometric: geometric tracking control on SE(3) (Lee, Leok and McClamroch, 2010), the
third law beside the paper's IDA-PBC and backstepping.

Made with `quadcosim new-controller lee_geometric`, its PD-plus-gravity body replaced; `make
fmus` builds it into fmus/LeeGeometric.fmu, and `quadcosim run --controller
fmus/LeeGeometric.fmu` flies it in the paper's loop.

The law, in the plant's frame (z up), as RotorPy's SE3Control writes it: the desired force
F = m (a_ref + kp_pos e_p + kd_pos e_v + g e3) gives the thrust u1 = F . R e3 and the desired
body z axis b3_d = F / |F|; with the reference yaw's heading c1 = (cos psi_ref, sin psi_ref, 0),
b2_d = b3_d x c1 / |b3_d x c1| and b1_d = b2_d x b3_d make R_d. The attitude error
e_R = vee(R_d' R - R' R_d) / 2 and the rate error e_w = w - (0, 0, psi_ref_dot), with w the
body rates from the Euler rates, give the moment M = J (-kR e_R - kw e_w) + w x J w. The
untilted mixer maps (u1, M) to Omega_i^2. The design model is the controllers' own: CoM at B,
diagonal inertia, no rotor tilt.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from quadcosim.controllers.design_model import DesignConstants
from quadcosim.fmu_wrappers.base import parameters_of
from quadcosim.fmu_wrappers.controller_io import INPUTS, command_outputs
from quadcosim.fmu_wrappers.controller_io import ControllerSlave as Fmi2Slave
from quadcosim.quantity import POSITIVE, quantity, require_valid


@dataclass
class LeeGeometricParameters(DesignConstants):
    """The gains; each field is declared once and becomes an FMU parameter with its range."""

    kp_pos: float = quantity(6.0, "1/s2", "Position gain (per unit mass)", bounds=POSITIVE)
    kd_pos: float = quantity(4.5, "1/s", "Velocity gain (per unit mass)", bounds=POSITIVE)
    k_R: float = quantity(100.0, "1/s2", "Attitude gain (per unit inertia)", bounds=POSITIVE)
    k_w: float = quantity(20.0, "1/s", "Body-rate gain (per unit inertia)", bounds=POSITIVE)


class LeeGeometricLaw:
    """The law for one parameter set: `command(state, ref)` gives Omega_i^2."""

    def __init__(self, p: LeeGeometricParameters) -> None:
        require_valid(p, "lee_geometric")
        self.p = p
        self.per_thrust = 1.0 / (4.0 * p.b)
        self.per_torque = 1.0 / (2.0 * p.l * p.b)
        self.per_yaw = 1.0 / (4.0 * p.k_tau)

    def command(self, state: Sequence[float],
                ref: Sequence[float]) -> tuple[float, float, float, float]:
        """Omega_i^2 for the 12 plant states and the 12 reference signals (loop order)."""
        p = self.p
        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state
        xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, _ = ref
        fx = p.m * (xrdd + p.kp_pos * (xr - x) + p.kd_pos * (xrd - xd))
        fy = p.m * (yrdd + p.kp_pos * (yr - y) + p.kd_pos * (yrd - yd))
        fz = p.m * (zrdd + p.kp_pos * (zr - z) + p.kd_pos * (zrd - zd) + p.g)
        R = rotation(phi, theta, psi)
        u1 = max(fx * R[0][2] + fy * R[1][2] + fz * R[2][2], 0.0)
        Rd = desired_attitude((fx, fy, fz), psir)
        eR = attitude_error(Rd, R)
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        w = (phid - st * psid, cf * thd + sf * ct * psid, -sf * thd + cf * ct * psid)
        ew = (w[0], w[1], w[2] - psird)
        J = (p.Ixx, p.Iyy, p.Izz)
        Jw = (J[0] * w[0], J[1] * w[1], J[2] * w[2])
        gyro = cross(w, Jw)
        tau = [J[i] * (-p.k_R * eR[i] - p.k_w * ew[i]) + gyro[i] for i in range(3)]
        c, yaw = u1 * self.per_thrust, tau[2] * self.per_yaw
        roll, pitch = tau[0] * self.per_torque, tau[1] * self.per_torque
        return (c - pitch + yaw, c + roll - yaw, c + pitch + yaw, c - roll - yaw)


def rotation(phi: float, theta: float, psi: float) -> tuple[tuple[float, ...], ...]:
    """R = Rz(psi) Ry(theta) Rx(phi), body to world, by rows."""
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


def cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """a x b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def unit(v: Sequence[float]) -> tuple[float, float, float]:
    """v / |v|, or straight up for a zero vector (no thrust direction asked for)."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (0.0, 0.0, 1.0) if n == 0.0 else (v[0] / n, v[1] / n, v[2] / n)


def desired_attitude(force: Sequence[float], yaw: float) -> tuple[tuple[float, ...], ...]:
    """R_d = [b1_d b2_d b3_d] (by rows) for the desired force and the reference yaw."""
    b3 = unit(force)
    b2 = unit(cross(b3, (math.cos(yaw), math.sin(yaw), 0.0)))
    b1 = cross(b2, b3)
    return tuple((b1[i], b2[i], b3[i]) for i in range(3))


def attitude_error(Rd: Sequence[Sequence[float]],
                   R: Sequence[Sequence[float]]) -> tuple[float, float, float]:
    """vee(R_d' R - R' R_d) / 2."""
    E = [[sum(Rd[k][i] * R[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return (0.5 * (E[2][1] - E[1][2]), 0.5 * (E[0][2] - E[2][0]), 0.5 * (E[1][0] - E[0][1]))


class LeeGeometric(Fmi2Slave):
    """The slave: the loop's inputs, four rotor commands, the parameters above."""

    description = ("LeeGeometric: geometric tracking control on SE(3) after Lee, Leok and "
                   "McClamroch (2010), made with quadcosim new-controller")
    PARAMETERS, LAW = LeeGeometricParameters, LeeGeometricLaw
    VARIABLES = (INPUTS + command_outputs(", geometric SE(3) law")
                 + parameters_of(LeeGeometricParameters))
