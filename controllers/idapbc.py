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

from quadcosim.controllers.design_model import DesignConstants, DesignModel, wrap_angle
from quadcosim.hotpaths import compiled_function, ida_pbc_command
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


# One law per damping reading, eq. (23) with the design model's maps spliced in
# (quadcosim/hotpaths); of its calls only wrap_angle is left.
_COMMANDS = {damping: compiled_function(
    "command", ida_pbc_command(damping), __name__,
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
