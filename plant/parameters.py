"""Table 1 of the paper and the scenario settings of the emulated quadrotor, as plain data.

Inertia entries are about the rotation centre B, in body axes, as printed in Table 1;
r = (rx, ry, rz) is the vector from B to the centre of mass, in body axes.
"""

import math
from dataclasses import dataclass
from typing import ClassVar

from quadcosim.quantity import (
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    SubstepRule,
    quantity,
    range_problems,
)

PITCH_LIMIT = math.radians(89.0)  # W(eta) is singular at |theta| = 90 deg
MAX_SUBSTEPS = 1000  # sub-steps of 1 us at the study's 1 ms step: finer than any use
INERTIA_INPUTS = ("m", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "rx", "ry", "rz")


@dataclass
class PlantParameters:
    m: float = quantity(2.24, "kg", "Total mass", bounds=POSITIVE)
    l: float = quantity(0.332, "m", "Arm length: rotor centre to rotation centre B",
                        bounds=POSITIVE)
    b: float = quantity(9.5e-6, "N.s2/rad2", "Thrust coefficient, f_i = b Omega_i^2",
                        bounds=POSITIVE)
    k_tau: float = quantity(1.7e-7, "N.m.s2/rad2", "Drag coefficient, tau_i = k_tau Omega_i^2",
                            bounds=NON_NEGATIVE)
    g: float = quantity(9.81, "m/s2", "Gravitational acceleration (along -z)",
                        bounds=NON_NEGATIVE)
    Ixx: float = quantity(0.0363, "kg.m2", "Inertia about x_B, taken about B")
    Iyy: float = quantity(0.0363, "kg.m2", "Inertia about y_B, taken about B")
    Izz: float = quantity(0.0615, "kg.m2", "Inertia about z_B, taken about B")
    Ixy: float = quantity(-0.88307e-3, "kg.m2", "Product of inertia xy, about B")
    Ixz: float = quantity(-0.20331e-3, "kg.m2", "Product of inertia xz, about B")
    Iyz: float = quantity(-0.41908e-3, "kg.m2", "Product of inertia yz, about B")
    rx: float = quantity(-0.00069, "m", "Centre of mass offset from B along x_B")
    ry: float = quantity(-0.0014, "m", "Centre of mass offset from B along y_B")
    rz: float = quantity(-0.0311, "m", "Centre of mass offset from B along z_B")
    alpha: float = quantity(0.0, "rad", "Rotor tilt toward the centre", "deg",
                            bounds=Bounds(-math.pi / 2, math.pi / 2, open=True))
    Omega2_max: float = quantity(2.5e6, "rad2/s2", "Actuator limit on Omega_i^2",
                                 bounds=POSITIVE)
    x0: float = quantity(1.0, "m", "Initial x of B")
    y0: float = quantity(1.0, "m", "Initial y of B")
    z0: float = quantity(0.0, "m", "Initial z of B")
    phi0: float = quantity(0.0, "rad", "Initial roll", "deg")
    theta0: float = quantity(0.0, "rad", "Initial pitch", "deg",
                             bounds=Bounds(-PITCH_LIMIT, PITCH_LIMIT, open=True))
    psi0: float = quantity(0.0, "rad", "Initial yaw", "deg")
    x_dot0: float = quantity(0.0, "m/s", "Initial x velocity")
    y_dot0: float = quantity(0.0, "m/s", "Initial y velocity")
    z_dot0: float = quantity(0.0, "m/s", "Initial z velocity")
    phi_dot0: float = quantity(0.0, "rad/s", "Initial roll rate", "deg/s")
    theta_dot0: float = quantity(0.0, "rad/s", "Initial pitch rate", "deg/s")
    psi_dot0: float = quantity(0.0, "rad/s", "Initial yaw rate", "deg/s")
    # One draw per doStep, held over it (issue 2): the noise density is std^2 h, so the same
    # std at another step size is another noise; the descriptions say so to importers.
    noise_std_lin: float = quantity(0.0, "m/s2", "Std of the noise on x, y, z accelerations "
                                    "(one draw per doStep, held: density std^2 h)",
                                    bounds=NON_NEGATIVE)
    noise_std_ang: float = quantity(0.0, "rad/s2", "Std of the noise on angular accelerations "
                                    "(one draw per doStep, held: density std^2 h)",
                                    bounds=NON_NEGATIVE)
    # >= 0 because random.Random takes |seed|: -3 would silently repeat the run of 3.
    noise_seed: int = quantity(1, "", "Seed of the acceleration noise", bounds=NON_NEGATIVE)
    # At most MAX_SUBSTEPS: each sub-step is four evaluations of the dynamics, so a value
    # such as 1e6 made one communication step take minutes (issue 27).
    n_substeps: int = quantity(1, "", "RK4 sub-steps per communication step",
                               bounds=Bounds(1, MAX_SUBSTEPS), per_step_cost=True)
    # The saturation clamps the command, not the lagged speed: a rotor's Omega^2 then moves
    # between clamped commands and stays within [0, Omega2_max] by itself (docs/conventions.md).
    tau_rotor: float = quantity(0.0, "s", "Time constant of a first-order lag of each rotor's "
                                "Omega^2 behind its clamped command (0: none, model (2))",
                                bounds=NON_NEGATIVE)
    # The lag's sub-step rule, with the communication step: no range of one parameter says it.
    LAG_RULE: ClassVar[SubstepRule] = SubstepRule("n_substeps", "tau_rotor")
    SUBSTEP_RULES: ClassVar[tuple[SubstepRule, ...]] = (LAG_RULE,)

    def inertia(self) -> tuple[tuple[float, float, float], ...]:
        """The inertia tensor about B, entries as printed in Table 1."""
        return (
            (self.Ixx, self.Ixy, self.Ixz),
            (self.Ixy, self.Iyy, self.Iyz),
            (self.Ixz, self.Iyz, self.Izz),
        )

    def inertia_about_com(self) -> tuple[tuple[float, float, float], ...]:
        """I_B + m S(r)^2: the inertia about the centre of mass (parallel-axis theorem)."""
        r = (self.rx, self.ry, self.rz)
        rr = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
        ib = self.inertia()
        return tuple(
            tuple(ib[i][j] - self.m * ((rr if i == j else 0.0) - r[i] * r[j]) for j in range(3))
            for i in range(3)
        )

    def problems(self) -> list[str]:
        """Every reason these values cannot describe a quadrotor (empty when they can)."""
        problems = range_problems(self)
        if range_problems(self, INERTIA_INPUTS):
            return problems  # the inertia checks below need these finite and m > 0
        if not is_positive_definite(self.inertia()):
            problems.append(
                "inertia tensor about B [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] = "
                f"{self.inertia()} is not positive definite"
            )
        elif not is_positive_definite(self.inertia_about_com()):
            problems.append(
                "the inertia about the centre of mass, I_B + m S(r)^2, is not positive definite: "
                f"m |r|^2 = {self.m * (self.rx**2 + self.ry**2 + self.rz**2):.3g} kg m^2 (m = "
                f"{self.m!r} kg, r = ({self.rx!r}, {self.ry!r}, {self.rz!r}) m) is too large "
                "for the inertia about B"
            )
        return problems


def is_positive_definite(a: tuple[tuple[float, float, float], ...]) -> bool:
    """Sylvester's criterion for a symmetric 3x3 matrix."""
    d1 = a[0][0]
    d2 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    d3 = (
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    )
    return d1 > 0 and d2 > 0 and d3 > 0
