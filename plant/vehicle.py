"""The emulated quadrotor as a stateful block: actuator saturation, process noise, RK4 stepping.

This is what the FMU wraps, and what in-process simulations (tests, benchmarks) step directly.
Timing: inputs are held constant over a step (zero-order hold); after `step(h)` the state is the
state at t + h and `saturated` / `applied` describe the inputs used during that step. With a
rotor lag (tau_rotor > 0) the rotors' Omega^2 is four more states, integrated by the same RK4
step, and `applied` is their value at t + h.
"""

import math
import random
from collections.abc import Sequence

from quadcosim.errors import SetupError
from quadcosim.plant.dynamics import QUIET, QuadrotorDynamics
from quadcosim.plant.parameters import MAX_SUBSTEPS, PITCH_LIMIT, PlantParameters
from quadcosim.quantity import require_valid

NOISE_BATCH = 250  # steps of noise drawn at once


class LeftDomain(Exception):
    """The state left the domain where the model is defined (|theta| >= 89 deg, non-finite)."""


class LagTooFast(SetupError):
    """The rotor lag is faster than the RK4 sub-step can follow (sub-step > tau_rotor): a
    parameter that does not fit the step."""


class Quadrotor:
    """One vehicle: call `step(omega2, f_dist, h)` once per communication step."""

    def __init__(self, p: PlantParameters) -> None:
        require_valid(p, "plant")
        self.p = p
        self.dynamics = QuadrotorDynamics(p)
        self.omega2_max, self.n_substeps = p.Omega2_max, p.n_substeps
        self.state = [p.x0, p.y0, p.z0, p.phi0, p.theta0, p.psi0,
                      p.x_dot0, p.y_dot0, p.z_dot0, p.phi_dot0, p.theta_dot0, p.psi_dot0]
        self.time = 0.0
        self.applied = [0.0, 0.0, 0.0, 0.0]
        self.saturated = 0
        self.saturated_steps = 0
        self.rng = random.Random(p.noise_seed)
        self.noise_ahead: list[tuple[float, ...]] = []  # drawn, not yet used (last first)
        self.noisy = p.noise_std_lin > 0.0 or p.noise_std_ang > 0.0
        self.tau_rotor = p.tau_rotor
        self.rotors: list[float] | None = None  # the lagged Omega^2, set by the first command

    def step(self, omega2: Sequence[float], f_dist: Sequence[float], h: float) -> None:
        """Advance by h with Omega_i^2 = omega2 (clamped to [0, Omega2_max]) and the world force
        f_dist at B. Raises LeftDomain: with the offending state in place when the step left
        the domain, with the state at the step's start when it could not be computed at all
        (a stage reached an infinite angle, whose sine is undefined)."""
        top = self.omega2_max
        w1, w2, w3, w4 = omega2
        if 0.0 <= w1 <= top and 0.0 <= w2 <= top and 0.0 <= w3 <= top and 0.0 <= w4 <= top:
            self.saturated = 0
        else:
            w1, w2, w3, w4 = (min(max(w, 0.0), top) for w in omega2)
            self.saturated = 1
            self.saturated_steps += 1
        self.applied = [w1, w2, w3, w4]
        if self.noisy:  # sample_noise's work, without its call in the common case
            ahead = self.noise_ahead
            noise = ahead.pop() if ahead else self.sample_noise()
        else:
            noise = QUIET
        if self.tau_rotor > 0.0:
            s = self._lagged_step((w1, w2, w3, w4), f_dist, noise, h)
        else:
            load = self.dynamics.rotor_load(w1, w2, w3, w4)
            s, n, rk4 = self.state, self.n_substeps, self.dynamics.rk4_step
            try:
                if n == 1:
                    s = rk4(s, load, f_dist, noise, h)
                else:
                    for _ in range(n):
                        s = rk4(s, load, f_dist, noise, h / n)
            except (ArithmeticError, ValueError) as error:
                raise LeftDomain(self.describe_failure(f"arithmetic failure ({error})", h)
                                 ) from None
        self.state = s
        self.time += h
        total = sum(s)  # finite when every state is (overflowing needs states near 1e308)
        if not abs(s[4]) < PITCH_LIMIT or total - total != 0.0:
            raise LeftDomain(self.describe_failure("left the model's domain", 0.0))

    def _lagged_step(self, command: tuple[float, ...], f_dist: Sequence[float],
                     noise: Sequence[float], h: float) -> list[float]:
        """The state after h with the rotors lagging the clamped command, d(Omega^2)/dt =
        (command - Omega^2) / tau_rotor: one more linear ODE in the same RK4 step. The command
        is held, so the rotors' four stage values are known before the stages; each gives its
        load.
        Raises LagTooFast when a sub-step exceeds tau_rotor (RK4 loses the lag's accuracy
        there, and its stability beyond 2.79 tau)."""
        tau, n = self.tau_rotor, self.n_substeps
        hs = h / n
        if hs > tau:
            raise LagTooFast(PlantParameters.LAG_RULE.problem(h, n, tau, MAX_SUBSTEPS))
        if self.rotors is None:  # the rotors start settled at the first command
            self.rotors = list(command)
        rotor_load, rk4 = self.dynamics.rotor_load, self.dynamics.rk4_step_lagged
        s, rotors, rate = self.state, self.rotors, 1.0 / tau
        try:
            for _ in range(n):
                stages = [_lag_stages(w, c, rate, hs) for w, c in zip(rotors, command)]
                loads = tuple(rotor_load(*(stage[k] for stage in stages)) for k in range(4))
                s = rk4(s, loads, f_dist, noise, hs)
                rotors = [stage[4] for stage in stages]
        except (ArithmeticError, ValueError) as error:
            raise LeftDomain(self.describe_failure(f"arithmetic failure ({error})", h)) from None
        self.rotors = rotors
        self.applied = list(rotors)
        return s

    def sample_noise(self) -> tuple[float, ...]:
        """Six Gaussian accelerations (Box-Muller on the instance's own generator), one draw per
        step whatever the number of sub-steps, so the run is set by the seed alone."""
        if not self.noise_ahead:
            self.noise_ahead = self._draw_noise(NOISE_BATCH)
        return self.noise_ahead.pop()

    def _draw_noise(self, steps: int) -> list[tuple[float, ...]]:
        """The next `steps` draws, last one first (sample_noise pops them): the same numbers in
        the same order as drawing at every step, without a call and a list per step."""
        rand, lin, ang = self.rng.random, self.p.noise_std_lin, self.p.noise_std_ang
        log, sqrt, cos, sin, tau = math.log, math.sqrt, math.cos, math.sin, math.tau
        draws = []
        for _ in range(steps):
            r1 = sqrt(-2.0 * log(1.0 - rand()))
            a1 = tau * rand()
            r2 = sqrt(-2.0 * log(1.0 - rand()))
            a2 = tau * rand()
            r3 = sqrt(-2.0 * log(1.0 - rand()))
            a3 = tau * rand()
            draws.append((lin * (r1 * cos(a1)), lin * (r1 * sin(a1)), lin * (r2 * cos(a2)),
                          ang * (r2 * sin(a2)), ang * (r3 * cos(a3)), ang * (r3 * sin(a3))))
        draws.reverse()
        return draws

    def snapshot(self) -> dict:
        """Everything that evolves, as JSON-able data (FMU state get/set/serialize)."""
        return {"state": list(self.state), "time": self.time, "applied": list(self.applied),
                "saturated": self.saturated, "saturated_steps": self.saturated_steps,
                "rng": self.rng.getstate(), "noise_ahead": [list(n) for n in self.noise_ahead],
                "rotors": None if self.rotors is None else list(self.rotors)}

    def restore(self, snapshot: dict) -> None:
        self.state = list(snapshot["state"])
        self.time = snapshot["time"]
        self.applied = list(snapshot["applied"])
        self.saturated = snapshot["saturated"]
        self.saturated_steps = snapshot["saturated_steps"]
        version, internal, gauss_next = snapshot["rng"]
        self.rng.setstate((version, tuple(internal), gauss_next))
        self.noise_ahead = [tuple(n) for n in snapshot["noise_ahead"]]
        self.rotors = None if snapshot["rotors"] is None else list(snapshot["rotors"])

    def energy(self) -> float:
        """Total mechanical energy; nan once the state is no longer finite."""
        try:
            return self.dynamics.energy(self.state)
        except (ValueError, ArithmeticError):  # math.sin(inf) after a failed step
            return math.nan

    def describe_failure(self, what: str, dt: float) -> str:
        q = ", ".join(f"{v:.6g}" for v in self.state[:6])
        theta = math.degrees(self.state[4]) if math.isfinite(self.state[4]) else self.state[4]
        return (
            f"quadrotor {what} at t = {self.time + dt:.6g} s: theta = {theta:.6g} deg "
            f"(limit +-89 deg), q = [{q}]"
        )


def _lag_stages(w: float, command: float, rate: float, h: float) -> tuple[float, ...]:
    """RK4 on d(w)/dt = rate (command - w) over h from w: the values of w at the four stages,
    then at the step's end."""
    k1 = rate * (command - w)
    w_b = w + 0.5 * h * k1
    k2 = rate * (command - w_b)
    w_c = w + 0.5 * h * k2
    k3 = rate * (command - w_c)
    w_d = w + h * k3
    k4 = rate * (command - w_d)
    return (w, w_b, w_c, w_d, w + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4))
