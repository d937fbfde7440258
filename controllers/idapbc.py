"""The paper's single-loop IDA-PBC path-tracking law (section 3), on the tilted design model (6).

    u = u_me + u_aa,
    u_me = B_J^# (grad_q H - grad_qe U_d + M_d q_r_ddot)        (eq. 23 with J_d22 = 0),
    u_aa = the damping term, in one of three readings of eq. (16) (parameter `damping`):
      0: -B_J' diag(kv_1..kv_6) q_dot_e   (default: six gains on the six velocity errors),
      1: -diag(kv_1..kv_4) B_J' q_dot_e   (literal: the first four gains on the passive output),
      2: -kv_passive B_J' q_dot_e         (literal: one scalar gain on the passive output),
with q_r = [x_ref, y_ref, z_ref, 0, 0, psi_ref] (roll and pitch are only stabilized),
q_e = q - q_r (yaw error wrapped to (-pi, pi]), q_dot_e = q_dot - q_r_dot, M_d = diag(m_d, m_d,
m_d, Ixx_d, Iyy_d, Izz_d) and U_d of eq. (24). docs/damping.md explains the choice of reading.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from controllers.design_model import DesignConstants, DesignModel, attitude, wrap_angle
from plant.quantity import NON_NEGATIVE, POSITIVE, Bounds, quantity, require_valid

DAMPING_READINGS = {
    0: "B_J' diag(kv_1..kv_6) q_dot_e",
    1: "diag(kv_1..kv_4) B_J' q_dot_e",
    2: "kv_passive B_J' q_dot_e",
}
KV_DESCRIPTION = ("Damping gain on the {} velocity error, Table 2 (SI values; the unit depends on "
                  "the damping reading, so it is left blank)")


@dataclass
class IdaPbcParameters(DesignConstants):
    alpha_d: float = quantity(math.radians(4.0), "rad",
                              "Rotor tilt of the design model only (Table 2)", "deg",
                              bounds=Bounds(-math.pi / 2, math.pi / 2, open=True))
    m_d: float = quantity(2.24, "kg", "Desired closed-loop mass, M_d (Table 2: m)", bounds=POSITIVE)
    Ixx_d: float = quantity(0.0363, "kg.m2", "Desired closed-loop inertia, M_d (Table 2: Ixx)",
                            bounds=POSITIVE)
    Iyy_d: float = quantity(0.0363, "kg.m2", "Desired closed-loop inertia, M_d (Table 2: Iyy)",
                            bounds=POSITIVE)
    Izz_d: float = quantity(0.0615, "kg.m2", "Desired closed-loop inertia, M_d (Table 2: Izz)",
                            bounds=POSITIVE)
    kp_1: float = quantity(10.0, "kg/s2", "Potential-energy gain on the x error (N/m), eq. (24)",
                           bounds=POSITIVE)
    kp_2: float = quantity(11.0, "kg/s2", "Potential-energy gain on the y error (N/m), eq. (24)",
                           bounds=POSITIVE)
    kp_3: float = quantity(45.0, "kg/s2", "Potential-energy gain on the z error (N/m), eq. (24)",
                           bounds=POSITIVE)
    kp_4: float = quantity(0.4, "N.m/rad2", "Potential-energy gain on the yaw error, eq. (24)",
                           bounds=POSITIVE)
    kv_1: float = quantity(50e10, "", KV_DESCRIPTION.format("x"), bounds=NON_NEGATIVE)
    kv_2: float = quantity(60e10, "", KV_DESCRIPTION.format("y"), bounds=NON_NEGATIVE)
    kv_3: float = quantity(3.75e10, "", KV_DESCRIPTION.format("z"), bounds=NON_NEGATIVE)
    kv_4: float = quantity(5e10, "", KV_DESCRIPTION.format("roll"), bounds=NON_NEGATIVE)
    kv_5: float = quantity(5e10, "", KV_DESCRIPTION.format("pitch"), bounds=NON_NEGATIVE)
    kv_6: float = quantity(20e10, "", KV_DESCRIPTION.format("yaw"), bounds=NON_NEGATIVE)
    kv_passive: float = quantity(
        50e10, "", "Scalar gain on the passive output B_J' q_dot_e, used by damping = 2 only "
        "(default: kv_1, the x gain of Table 2)", bounds=NON_NEGATIVE)
    damping: int = quantity(
        0, "", "Reading of eq. (16): " + "; ".join(f"{k} = {v}" for k, v in
                                                   DAMPING_READINGS.items()),
        choices=DAMPING_READINGS)


class IdaPbc:
    """The law for one parameter set; after each `command` the attributes H_d, u_me and u_aa
    hold the desired energy and the two parts of the command for those inputs."""

    def __init__(self, p: IdaPbcParameters) -> None:
        require_valid(p, "IDA-PBC")
        self.model = DesignModel(p.m, p.l, p.b, p.k_tau, p.g, p.Ixx, p.Iyy, p.Izz, p.alpha_d)
        self.m_d, self.Ixx_d, self.Iyy_d, self.Izz_d = p.m_d, p.Ixx_d, p.Iyy_d, p.Izz_d
        self.kp = (p.kp_1, p.kp_2, p.kp_3, p.kp_4)
        self.kv = (p.kv_1, p.kv_2, p.kv_3, p.kv_4, p.kv_5, p.kv_6)
        self.kv_passive = p.kv_passive
        self.damping_term = (self._damping_six_gains, self._damping_four_gains,
                             self._damping_scalar)[p.damping]
        self.H_d = 0.0
        self.u_me: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self.u_aa: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)

    def command(self, state: Sequence[float],
                ref: Sequence[float]) -> tuple[float, float, float, float]:
        """Omega_i^2 (raw, unsaturated) for the measured state (12, plant.signals.STATE order)
        and the reference (12, controllers.signals.REFERENCE_SIGNALS order)."""
        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state
        xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, psirdd = ref
        att = attitude(phi, theta, psi)
        ex, ey, ez, epsi = x - xr, y - yr, z - zr, wrap_angle(psi - psir)
        velocity_error = (xd - xrd, yd - yrd, zd - zrd, phid, thd, psid - psird)
        model, kp1, kp2, kp3, kp4 = self.model, *self.kp
        grad_h = model.grad_q_hamiltonian(att, phid, thd, psid)
        m_d = self.m_d
        shaping = (m_d * xrdd - kp1 * ex, m_d * yrdd - kp2 * ey,
                   grad_h[2] + m_d * zrdd - kp3 * ez, grad_h[3], grad_h[4],
                   self.Izz_d * psirdd - kp4 * epsi)
        u_me = model.pseudo_inverse_times(att, shaping)
        u_aa = self.damping_term(att, velocity_error)
        self.u_me, self.u_aa = u_me, u_aa
        self.H_d = self._desired_energy(ex, ey, ez, epsi, velocity_error)
        return (u_me[0] + u_aa[0], u_me[1] + u_aa[1], u_me[2] + u_aa[2], u_me[3] + u_aa[3])

    def _desired_energy(self, ex: float, ey: float, ez: float, epsi: float,
                        ve: tuple[float, ...]) -> float:
        """H_d = 1/2 q_dot_e' M_d q_dot_e + U_d(q_e), the closed-loop storage function."""
        v0, v1, v2, v3, v4, v5 = ve
        kp1, kp2, kp3, kp4 = self.kp
        kinetic = (self.m_d * (v0 * v0 + v1 * v1 + v2 * v2) + self.Ixx_d * v3 * v3
                   + self.Iyy_d * v4 * v4 + self.Izz_d * v5 * v5)
        potential = kp1 * ex * ex + kp2 * ey * ey + kp3 * ez * ez + kp4 * epsi * epsi
        return 0.5 * (kinetic + potential)

    def _damping_six_gains(self, att, ve) -> tuple[float, ...]:
        k0, k1, k2, k3, k4, k5 = self.kv
        y = self.model.transpose_times(
            att, (k0 * ve[0], k1 * ve[1], k2 * ve[2], k3 * ve[3], k4 * ve[4], k5 * ve[5]))
        return (-y[0], -y[1], -y[2], -y[3])

    def _damping_four_gains(self, att, ve) -> tuple[float, ...]:
        k0, k1, k2, k3 = self.kv[:4]
        y = self.model.transpose_times(att, ve)
        return (-k0 * y[0], -k1 * y[1], -k2 * y[2], -k3 * y[3])

    def _damping_scalar(self, att, ve) -> tuple[float, ...]:
        k = self.kv_passive
        y = self.model.transpose_times(att, ve)
        return (-k * y[0], -k * y[1], -k * y[2], -k * y[3])
