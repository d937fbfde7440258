"""The paper's comparison controller: cascaded backstepping after Bouabdallah & Siegwart
(2005, 2007), on the untilted design model (CoM at B, diagonal inertia, alpha = 0).

Each loop drives x1 with x1_ddot = v: z1 = x1_d - x1, z2 = x1_dot - x1_d_dot - a1 z1 and
v = z1 + x1_d_ddot - a1 (z2 + a1 z1) - a2 z2, so the error obeys
e_ddot + (a1 + a2) e_dot + (1 + a1 a2) e = 0.
Outer loop: x, y, z give the commanded accelerations; the thrust is U1 = m (g + v_z) /
(cos phi cos theta), never below 0, and the desired roll and pitch invert the horizontal
commands exactly (asin, in the frame rotated by psi), each limited to max_tilt. Their time
derivatives are neglected (taken as 0 in the attitude loops), as in Bouabdallah's cascade.
Inner loop: torques = I v_eta minus the gyroscopic terms of the simplified model
(Iyy - Izz) theta_dot psi_dot, (Izz - Ixx) phi_dot psi_dot, (Ixx - Iyy) phi_dot theta_dot;
the untilted mixer inverse maps (U1, tau) to Omega^2.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from quadcosim.controllers.design_model import DesignConstants, wrap_angle
from quadcosim.quantity import POSITIVE, Bounds, quantity, require_valid

BOUABDALLAH_ORDER = ("phi", "theta", "psi", "z", "x", "y")
Q_ORDER = ("x", "y", "z", "phi", "theta", "psi")
GAIN_ORDERS = {
    0: ("Bouabdallah order phi, theta, psi, z, x, y", BOUABDALLAH_ORDER),
    1: ("q order x, y, z, phi, theta, psi", Q_ORDER),
}
TABLE_2 = (10.0, 10.0, 10.0, 10.0, 2.0, 2.0, 20.0, 5.0, 3.0, 3.0, 3.0, 3.0)


def _gain(i: int) -> float:
    """Field c_i: Table 2, with the loop it belongs to in the default gain order."""
    loop = BOUABDALLAH_ORDER[(i - 1) // 2]
    role = "a1 (error)" if i % 2 else "a2 (virtual-control error)"
    return quantity(TABLE_2[i - 1], "", f"Backstepping gain {role} of the {loop} loop in "
                    "gain_order 0, Table 2 (SI values; the law adds z1 to an acceleration, so "
                    "the gains carry no consistent unit)", bounds=POSITIVE)


@dataclass
class BacksteppingParameters(DesignConstants):
    c_1: float = _gain(1)
    c_2: float = _gain(2)
    c_3: float = _gain(3)
    c_4: float = _gain(4)
    c_5: float = _gain(5)
    c_6: float = _gain(6)
    c_7: float = _gain(7)
    c_8: float = _gain(8)
    c_9: float = _gain(9)
    c_10: float = _gain(10)
    c_11: float = _gain(11)
    c_12: float = _gain(12)
    max_tilt: float = quantity(math.radians(45.0), "rad",
                               "Limit on the desired roll and on the desired pitch", "deg",
                               bounds=Bounds(0.0, math.pi / 2, open=True))
    gain_order: int = quantity(
        0, "", "Loops the gains c_1..c_12 go to, in pairs: " + "; ".join(
            f"{k} = {text}" for k, (text, _) in GAIN_ORDERS.items()),
        choices={k: text for k, (text, _) in GAIN_ORDERS.items()})

    def gains(self) -> tuple[float, ...]:
        """c_1..c_12 in order."""
        return tuple(getattr(self, f"c_{i}") for i in range(1, 13))


def backstep(z1: float, rate_error: float, ref_ddot: float, a1: float, a2: float) -> float:
    """The commanded x1_ddot of one loop from z1 = x1_d - x1 and x1_dot - x1_d_dot."""
    z2 = rate_error - a1 * z1
    return z1 + ref_ddot - a1 * (z2 + a1 * z1) - a2 * z2


class Backstepping:
    """The cascade for one parameter set; after each `command` the attributes U1 (thrust),
    phi_d and theta_d hold the outer loop's outputs for those inputs."""

    def __init__(self, p: BacksteppingParameters) -> None:
        require_valid(p, "backstepping")
        c = p.gains()
        loops = GAIN_ORDERS[p.gain_order][1]
        gains = {loop: (c[2 * k], c[2 * k + 1]) for k, loop in enumerate(loops)}
        self.gx, self.gy, self.gz = gains["x"], gains["y"], gains["z"]
        self.gphi, self.gtheta, self.gpsi = gains["phi"], gains["theta"], gains["psi"]
        self.m, self.g, self.Ixx, self.Iyy, self.Izz = p.m, p.g, p.Ixx, p.Iyy, p.Izz
        self.sin_max_tilt = math.sin(p.max_tilt)
        self.per_thrust = 1.0 / (4.0 * p.b)
        self.per_torque = 1.0 / (2.0 * p.l * p.b)
        self.per_yaw = 1.0 / (4.0 * p.k_tau)
        self.U1 = self.phi_d = self.theta_d = 0.0

    def command(self, state: Sequence[float],
                ref: Sequence[float]) -> tuple[float, float, float, float]:
        """Omega_i^2 (raw, unsaturated) for the measured state (12, plant.signals.STATE order)
        and the reference (12, quadcosim.controllers.signals.REFERENCE_SIGNALS order)."""
        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state
        xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, psirdd = ref
        vx = backstep(xr - x, xd - xrd, xrdd, *self.gx)
        vy = backstep(yr - y, yd - yrd, yrdd, *self.gy)
        vz = backstep(zr - z, zd - zrd, zrdd, *self.gz)
        U1, phi_d, theta_d = self._outer(phi, theta, psi, vx, vy, vz)
        v_phi = backstep(phi_d - phi, phid, 0.0, *self.gphi)
        v_theta = backstep(theta_d - theta, thd, 0.0, *self.gtheta)
        v_psi = backstep(wrap_angle(psir - psi), psid - psird, psirdd, *self.gpsi)
        Ixx, Iyy, Izz = self.Ixx, self.Iyy, self.Izz
        tau_x = Ixx * v_phi - (Iyy - Izz) * thd * psid
        tau_y = Iyy * v_theta - (Izz - Ixx) * phid * psid
        tau_z = Izz * v_psi - (Ixx - Iyy) * phid * thd
        self.U1, self.phi_d, self.theta_d = U1, phi_d, theta_d
        return self._mix(U1, tau_x, tau_y, tau_z)

    def _outer(self, phi: float, theta: float, psi: float, vx: float, vy: float,
               vz: float) -> tuple[float, float, float]:
        """Thrust and desired roll, pitch for the commanded accelerations; a level attitude is
        asked for when no thrust can be commanded (tilt beyond 90 deg, or v_z <= -g)."""
        tilt = math.cos(phi) * math.cos(theta)
        U1 = self.m * (self.g + vz) / tilt if tilt > 0.0 else 0.0
        if not U1 > 0.0:
            return 0.0, 0.0, 0.0
        k, limit = self.m / U1, self.sin_max_tilt
        sp, cp = math.sin(psi), math.cos(psi)
        phi_d = math.asin(min(max(k * (sp * vx - cp * vy), -limit), limit))
        pitch = k * (cp * vx + sp * vy) / math.cos(phi_d)
        theta_d = math.asin(min(max(pitch, -limit), limit))
        return U1, phi_d, theta_d

    def _mix(self, U1: float, tau_x: float, tau_y: float,
             tau_z: float) -> tuple[float, float, float, float]:
        """The inverse of the untilted mixer: tau_x = l b (w2 - w4), tau_y = l b (w3 - w1),
        tau_z = k_tau (w1 - w2 + w3 - w4), U1 = b (w1 + w2 + w3 + w4)."""
        c, y = U1 * self.per_thrust, tau_z * self.per_yaw
        r, p = tau_x * self.per_torque, tau_y * self.per_torque
        return (c - p + y, c + r - y, c + p + y, c - r - y)
