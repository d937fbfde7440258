"""Reference trajectories with exact first and second derivatives (the controllers need them as
feed-forward, and finite differences would add a delay and noise).

path 0, "paper": the paper's Figure 3 path is not given numerically, so this project defines a
smooth climbing helix that starts at the origin (the vehicle starts at (1, 1, 0)):
    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1] (0 before, 1 after), w = 2 pi / 25 rad/s,
    x_ref = 2 s(t/5) sin(w t),  y_ref = 2 s(t/5) (1 - cos(w t)),
    z_ref = 2 s(t/8) + 0.5 (1 - cos(pi t / 100)),  psi_ref = 0.5 s(t/5) sin(2 pi t / 50).
path 1, "hover": the constant point (x_hover, y_hover, z_hover, psi_hover).
path 2, "lemniscate": the figure eight of Gerono, faded in by s(t / ramp_time):
    x_ref = a s sin(w t), y_ref = a/2 s sin(2 w t), z_ref = h s, psi_ref = 0,
    a = lemniscate_size, w = 2 pi / lemniscate_period, h = lemniscate_height.
"""

import math
from dataclasses import dataclass

from quadcosim.quantity import POSITIVE, quantity, range_problems, require_valid

PATHS = {0: "paper helix", 1: "hover at a point", 2: "lemniscate (figure eight)"}
HELIX_RATE = 2.0 * math.pi / 25.0
CLIMB_RATE = math.pi / 100.0
YAW_RATE = 2.0 * math.pi / 50.0

Jet = tuple[float, float, float]  # a signal and its first two time derivatives


@dataclass
class ReferenceParameters:
    path: int = quantity(0, "", "Path: " + "; ".join(f"{k} = {v}" for k, v in PATHS.items()),
                         choices=PATHS)
    x_hover: float = quantity(1.0, "m", "Hover point x (path 1)")
    y_hover: float = quantity(1.0, "m", "Hover point y (path 1)")
    z_hover: float = quantity(1.0, "m", "Hover point height (path 1)")
    psi_hover: float = quantity(0.0, "rad", "Hover yaw (path 1)", "deg")
    lemniscate_size: float = quantity(2.0, "m", "Half-width of the figure eight along x (path 2)")
    lemniscate_period: float = quantity(20.0, "s", "Period of one figure eight (path 2)",
                                        bounds=POSITIVE)
    lemniscate_height: float = quantity(1.0, "m", "Flight height of the figure eight (path 2)")
    ramp_time: float = quantity(5.0, "s", "Fade-in time of the figure eight (path 2)",
                                bounds=POSITIVE)

    def problems(self) -> list[str]:
        """Every reason these values cannot define a reference (empty when they can)."""
        return range_problems(self)


def smoothstep(t: float, duration: float) -> Jet:
    """s(t / duration) of the quintic smoothstep and its time derivatives (C2 at both ends)."""
    tau = t / duration
    if tau <= 0.0:
        return (0.0, 0.0, 0.0)
    if tau >= 1.0:
        return (1.0, 0.0, 0.0)
    t2 = tau * tau
    value = t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    rate = 30.0 * t2 * (1.0 + tau * (-2.0 + tau)) / duration
    accel = 60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau)) / (duration * duration)
    return (value, rate, accel)


def sine(w: float, t: float) -> Jet:
    """sin(w t) and its time derivatives."""
    s, c = math.sin(w * t), math.cos(w * t)
    return (s, w * c, -w * w * s)


def product(a: Jet, b: Jet, scale: float = 1.0) -> Jet:
    """scale * a * b and its time derivatives (Leibniz rule)."""
    return (scale * a[0] * b[0], scale * (a[1] * b[0] + a[0] * b[1]),
            scale * (a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2]))


class Reference:
    """One trajectory; `at(t)` gives the 12 signals in controllers.signals.REFERENCE_SIGNALS
    order: x, y, z, psi, then their first derivatives, then their second derivatives."""

    def __init__(self, p: ReferenceParameters) -> None:
        require_valid(p, "reference")
        self.p = p
        self.jets = (self._paper, self._hover, self._lemniscate)[p.path]

    def at(self, t: float) -> tuple[float, ...]:
        """The 12 reference signals at time t (exact derivatives, any t, also t < 0)."""
        x, y, z, psi = self.jets(t)
        return (x[0], y[0], z[0], psi[0], x[1], y[1], z[1], psi[1], x[2], y[2], z[2], psi[2])

    @staticmethod
    def _paper(t: float) -> tuple[Jet, Jet, Jet, Jet]:
        fade = smoothstep(t, 5.0)
        s, c = math.sin(HELIX_RATE * t), math.cos(HELIX_RATE * t)
        w = HELIX_RATE
        x = product(fade, (s, w * c, -w * w * s), 2.0)
        y = product(fade, (1.0 - c, w * s, w * w * c), 2.0)
        climb = smoothstep(t, 8.0)
        v = CLIMB_RATE
        sv, cv = math.sin(v * t), math.cos(v * t)
        z = (2.0 * climb[0] + 0.5 * (1.0 - cv), 2.0 * climb[1] + 0.5 * v * sv,
             2.0 * climb[2] + 0.5 * v * v * cv)
        psi = product(fade, sine(YAW_RATE, t), 0.5)
        return x, y, z, psi

    def _hover(self, t: float) -> tuple[Jet, Jet, Jet, Jet]:
        p = self.p
        return ((p.x_hover, 0.0, 0.0), (p.y_hover, 0.0, 0.0), (p.z_hover, 0.0, 0.0),
                (p.psi_hover, 0.0, 0.0))

    def _lemniscate(self, t: float) -> tuple[Jet, Jet, Jet, Jet]:
        p = self.p
        fade = smoothstep(t, p.ramp_time)
        w = 2.0 * math.pi / p.lemniscate_period
        x = product(fade, sine(w, t), p.lemniscate_size)
        y = product(fade, sine(2.0 * w, t), 0.5 * p.lemniscate_size)
        z = (p.lemniscate_height * fade[0], p.lemniscate_height * fade[1],
             p.lemniscate_height * fade[2])
        return x, y, z, (0.0, 0.0, 0.0)
