"""The paper's impulse disturbances: rectangular force pulses along +X, +Y, +Z (world frame) at
the instants of section 4, to be fed to the plant's F_dist_x, F_dist_y, F_dist_z.

A pulse is on for t in [t_i, t_i + width): a zero-order-hold loop that samples the force at the
start of each step applies it during the steps that start inside that interval.
"""

import math
from dataclasses import dataclass

from plant.quantity import positive, quantity


@dataclass
class PulseParameters:
    amplitude: float = quantity(10.0, "N", "Force of each pulse (negative pushes the other way)")
    width: float = quantity(0.1, "s", "Duration of each pulse")
    t_x: float = quantity(4.0, "s", "Start of the pulse along world +X")
    t_y: float = quantity(48.0, "s", "Start of the pulse along world +Y")
    t_z: float = quantity(80.0, "s", "Start of the pulse along world +Z")

    def problems(self) -> list[str]:
        """Every reason these values cannot define the pulses (empty when they can)."""
        problems = positive(self, ("width",))
        for name in ("amplitude", "t_x", "t_y", "t_z"):
            if not math.isfinite(getattr(self, name)):
                problems.append(f"{name} = {getattr(self, name)!r} must be finite")
        return problems


class Pulses:
    """The three pulses for one parameter set; `force(t)` is the world force (F_x, F_y, F_z)."""

    def __init__(self, p: PulseParameters) -> None:
        problems = p.problems()
        if problems:
            raise ValueError("invalid pulse parameters: " + "; ".join(problems))
        self.amplitude, self.width = p.amplitude, p.width
        self.starts = (p.t_x, p.t_y, p.t_z)

    def force(self, t: float) -> tuple[float, float, float]:
        """(F_x, F_y, F_z) at time t: amplitude on an axis while its pulse is on, else 0."""
        a, w = self.amplitude, self.width
        tx, ty, tz = self.starts
        return (a if tx <= t < tx + w else 0.0, a if ty <= t < ty + w else 0.0,
                a if tz <= t < tz + w else 0.0)
