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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import MethodType

from quadcosim.controllers.design_model import (
    ATTITUDE,
    ATTITUDE_GRADIENT,
    PSEUDO_INVERSE,
    TO_BODY,
    TRANSPOSE,
    DesignConstants,
    DesignModel,
    wrap_angle,
)
from quadcosim.hotpaths import compiled_function
from quadcosim.quantity import NON_NEGATIVE, POSITIVE, Bounds, quantity, require_valid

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


# The damping readings as two lines of text each: what enters B_J' (v0..v5, from the velocity
# errors e0..e5) and u_aa (aa0..aa3, from B_J' v in bt0..bt3).
_DAMPED_INPUT = {
    0: "v0, v1, v2, v3, v4, v5 = k1 * e0, k2 * e1, k3 * e2, k4 * e3, k5 * e4, k6 * e5",
    1: "v0, v1, v2, v3, v4, v5 = e0, e1, e2, e3, e4, e5",
    2: "v0, v1, v2, v3, v4, v5 = e0, e1, e2, e3, e4, e5",
}
_DAMPED_OUTPUT = {
    0: "aa0, aa1, aa2, aa3 = -bt0, -bt1, -bt2, -bt3",
    1: "aa0, aa1, aa2, aa3 = -k1 * bt0, -k2 * bt1, -k3 * bt2, -k4 * bt3",
    2: "aa0, aa1, aa2, aa3 = (-kv_passive * bt0, -kv_passive * bt1, -kv_passive * bt2,\n"
       "                          -kv_passive * bt3)",
}

_COMMAND_START = '''def command(self, state: "Sequence[float]",
            ref: "Sequence[float]") -> "tuple[float, float, float, float]":
    """Omega_i^2 (raw, unsaturated) for the measured state (12, quadcosim.plant.signals.STATE order)
    and the reference (12, quadcosim.controllers.signals.REFERENCE_SIGNALS order)."""
    x, y, z, phi, theta, psi, x_dot, y_dot, z_dot, phi_dot, theta_dot, psi_dot = state
    xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, psirdd = ref
    m_d, Ixx_d, Iyy_d, Izz_d, kp1, kp2, kp3, kp4, k1, k2, k3, k4, k5, k6, kv_passive = (
        self.law_terms)
    model = self.model
    weight, Ixx, Iyy, Izz, Izz_Iyy = model.gradient_terms
    sigma, s, per_collective, per_yaw, per_pair = model.pseudo_inverse_terms
    S, C, L, K = model.transpose_terms
    sf, cf, st, ct, sp, cp = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
    ex, ey, ez, epsi = x - xr, y - yr, z - zr, wrap_angle(psi - psir)
    e0, e1, e2 = x_dot - xrd, y_dot - yrd, z_dot - zrd
    e3, e4, e5 = phi_dot, theta_dot, psi_dot - psird
'''

_COMMAND_END = '''
    # H_d = 1/2 q_dot_e' M_d q_dot_e + U_d(q_e), the closed-loop storage function.
    kinetic = (m_d * (e0 * e0 + e1 * e1 + e2 * e2) + Ixx_d * e3 * e3 + Iyy_d * e4 * e4
               + Izz_d * e5 * e5)
    potential = kp1 * ex * ex + kp2 * ey * ey + kp3 * ez * ez + kp4 * epsi * epsi
    self.H_d = 0.5 * (kinetic + potential)
    self.u_me, self.u_aa = (u0, u1, u2, u3), (aa0, aa1, aa2, aa3)
    return (u0 + aa0, u1 + aa1, u2 + aa2, u3 + aa3)
'''


def _command_source(damping: int) -> str:
    """IdaPbc.command for one damping reading, with the design model's maps spliced in: of
    its seven calls only wrap_angle is left, which saves a fifth of the law's time
    (quadcosim/hotpaths.py)."""
    return (_COMMAND_START + ATTITUDE + ATTITUDE_GRADIENT
            + "\n    # u_me = B_J^# (grad_q H - grad U_d + M_d q_r_ddot), eq. (23).\n"
            "    v0, v1 = m_d * xrdd - kp1 * ex, m_d * yrdd - kp2 * ey\n"
            "    v2 = weight + m_d * zrdd - kp3 * ez\n"
            "    v3, v4, v5 = d_phi, d_theta, Izz_d * psirdd - kp4 * epsi\n"
            + TO_BODY + PSEUDO_INVERSE
            + f"\n    # u_aa, the damping term in reading {damping}.\n"
            f"    {_DAMPED_INPUT[damping]}\n"
            + TO_BODY + TRANSPOSE + f"    {_DAMPED_OUTPUT[damping]}\n" + _COMMAND_END)


_COMMANDS = {damping: compiled_function(
    "command", _command_source(damping), __name__,
    {"sin": math.sin, "cos": math.cos, "wrap_angle": wrap_angle, "Sequence": Sequence},
    variant=f"damping={damping}") for damping in DAMPING_READINGS}


class IdaPbc:
    """The law for one parameter set. `command(state, ref)` gives Omega_i^2 (raw,
    unsaturated) for the measured state (12, plant.signals.STATE order) and the reference (12,
    controllers.signals.REFERENCE_SIGNALS order); after it the attributes H_d, u_me and u_aa
    hold the desired energy and the two parts of the command for those inputs."""

    command: Callable[[Sequence[float], Sequence[float]], tuple[float, float, float, float]]

    def __init__(self, p: IdaPbcParameters) -> None:
        require_valid(p, "IDA-PBC")
        self.model = DesignModel(p.m, p.l, p.b, p.k_tau, p.g, p.Ixx, p.Iyy, p.Izz, p.alpha_d)
        self.law_terms = (p.m_d, p.Ixx_d, p.Iyy_d, p.Izz_d, p.kp_1, p.kp_2, p.kp_3, p.kp_4,
                          p.kv_1, p.kv_2, p.kv_3, p.kv_4, p.kv_5, p.kv_6, p.kv_passive)
        self.command = MethodType(_COMMANDS[p.damping], self)
        self.H_d = 0.0
        self.u_me: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self.u_aa: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
