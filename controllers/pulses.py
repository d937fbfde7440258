"""The paper's impulse disturbances: rectangular force pulses along +X, +Y, +Z (world frame) at
the instants of section 4, to be fed to the plant's F_dist_x, F_dist_y, F_dist_z.

A pulse is on for t in [t_i, t_i + width): a zero-order-hold loop that samples the force at the
start of each step applies it during the steps that start inside that interval. The edges are
compared with a tolerance of TIME_TOLERANCE, far below any communication step: masters compute
the same instant as k h, as a running sum or from integer nanoseconds, a few ulp apart, and a
pulse must switch at the same step in all of them.
"""

from dataclasses import dataclass

from quadcosim.quantity import POSITIVE, quantity, range_problems, require_valid

TIME_TOLERANCE = 1e-9  # s


@dataclass
class PulseParameters:
    amplitude: float = quantity(10.0, "N", "Force of each pulse (negative pushes the other way)")
    width: float = quantity(0.1, "s", "Duration of each pulse", bounds=POSITIVE)
    t_x: float = quantity(4.0, "s", "Start of the pulse along world +X")
    t_y: float = quantity(48.0, "s", "Start of the pulse along world +Y")
    t_z: float = quantity(80.0, "s", "Start of the pulse along world +Z")

    def problems(self) -> list[str]:
        """Every reason these values cannot define the pulses (empty when they can)."""
        return range_problems(self)


class Pulses:
    """The three pulses for one parameter set; `force(t)` is the world force (F_x, F_y, F_z)."""

    def __init__(self, p: PulseParameters) -> None:
        require_valid(p, "pulse")
        self.amplitude = p.amplitude
        self.windows = tuple((t - TIME_TOLERANCE, t + p.width - TIME_TOLERANCE)
                             for t in (p.t_x, p.t_y, p.t_z))

    def force(self, t: float) -> tuple[float, float, float]:
        """(F_x, F_y, F_z) at time t: amplitude on an axis while its pulse is on, else 0."""
        a = self.amplitude
        (x0, x1), (y0, y1), (z0, z1) = self.windows
        return (a if x0 <= t < x1 else 0.0, a if y0 <= t < y1 else 0.0,
                a if z0 <= t < z1 else 0.0)
