"""Tracking metrics of a closed loop, accumulated row by row (no growth with the run length).

A system "has a reference" when one component outputs x_ref, y_ref, z_ref, psi_ref and another
outputs x .. psi; the metrics compare the two. The same observer computes them during a run
and, fed the rows of results.csv, for the study.
"""

import math
from collections.abc import Mapping
from operator import itemgetter
from pathlib import Path

from quadcosim.orchestrator.engine.interface import read_interface
from quadcosim.orchestrator.engine.master import Observer, RunResult
from quadcosim.orchestrator.engine.system import System

SETTLED_AFTER = 10.0  # s after the start: the position transient from (1, 1, 0) is over by
# then (IDA-PBC's yaw still rings until about 20 s: README "Against the paper")
SETTLED_FOR = 1.0  # s: the shortest settled window whose statistics the summary gives
POSE = ("x", "y", "z", "phi", "theta", "psi")
REFERENCE = ("x_ref", "y_ref", "z_ref", "psi_ref")
# The plant parameters of the hover Omega^2, in the built-in plant's units (alpha: 0 if none).
HOVER_UNITS = {"m": "kg", "g": "m/s2", "b": "N.s2/rad2", "alpha": "rad"}


def wrap(angle: float) -> float:
    """An angle in [-pi, pi] (exact: IEEE remainder; NaN stays NaN)."""
    return math.remainder(angle, 2.0 * math.pi)


def _owner(columns: list[str], names: tuple[str, ...]) -> str | None:
    prefixes = {c.rsplit(".", 1)[0] for c in columns if "." in c}
    for prefix in sorted(prefixes):
        if all(f"{prefix}.{n}" in columns for n in names):
            return prefix
    return None


def hover_omega2(plant: Mapping[str, object]) -> float | None:
    """Each rotor's Omega^2 in hover, m g / (4 b cos(alpha)).

    A rotor tilted by alpha lifts with b cos(alpha) Omega^2, and the tilts cancel sideways.

    Parameters
    ----------
    plant : mapping of str to object
        The plant's parameters: m, g, b and alpha (0 when they hold none).

    Returns
    -------
    float or None
        Omega^2 in rad^2/s^2; None when they hold no positive m, g and b.
    """
    try:
        m, g, b = (float(plant[name]) for name in ("m", "g", "b"))
        lift = b * math.cos(float(plant.get("alpha", 0.0)))
    except (KeyError, TypeError, ValueError):
        return None
    return m * g / (4.0 * lift) if m > 0 and g > 0 and lift > 0 else None


def hover_of(system: System, plant: str) -> tuple[float | None, str | None]:
    """The hover Omega^2 of the plant that runs in `system` (hover_omega2 of its parameters as
    run), or why it has none.

    Parameters
    ----------
    system : System
        The system run.
    plant : str
        The plant component's name.

    Returns
    -------
    tuple of (float or None, str or None)
        (Omega^2 in rad^2/s^2, None), or (None, why): no such component, a plant that
        declares no parameters m, g, b (a foreign plant) or one in another unit than
        HOVER_UNITS, or values that give no positive Omega^2.
    """
    component = next((c for c in system.components if c.name == plant), None)
    if component is None:
        return None, f"the system has no component {plant!r}"
    interface = read_interface(component.fmu)
    declared = {v.name: v for v in interface.of_causality("parameter")}
    name = Path(component.fmu).name
    missing = [n for n in HOVER_UNITS if n not in declared and n != "alpha"]
    if missing:
        return None, (f"the plant {name} declares no parameter{'s' if len(missing) > 1 else ''}"
                      f" {', '.join(missing)} (the hover Omega^2 is m g / (4 b cos alpha))")
    odd = [f"{n} in {declared[n].unit}, not {unit}" for n, unit in HOVER_UNITS.items()
           if n in declared and declared[n].unit and declared[n].unit != unit]
    if odd:
        return None, f"the plant {name} declares {', '.join(odd)}"
    parameters = interface.parameters_as_run(component.parameters)
    hover = hover_omega2(parameters)
    if hover is None:
        values = ", ".join(f"{n} = {parameters.get(n)!r}" for n in HOVER_UNITS)
        return None, f"the plant {name}'s m g / (4 b cos alpha) is not positive ({values})"
    return hover, None


def plant_parameters(system: System, plant: str) -> dict[str, object]:
    """The plant component's parameters as run: given, else its FMU's start values.

    Parameters
    ----------
    system : System
        The system run.
    plant : str
        The plant component's name.

    Returns
    -------
    dict of str to object
        Parameter name -> value; empty when the system has no such component.
    """
    component = next((c for c in system.components if c.name == plant), None)
    if component is None:
        return {}
    return read_interface(component.fmu).parameters_as_run(component.parameters)


class TrackingMetrics(Observer):
    """An observer of tracking metrics: position/yaw errors, attitude peaks, saturation, effort.

    A system "has a reference" when one component outputs x_ref, y_ref, z_ref, psi_ref and
    another outputs x .. psi; the metrics compare the two, accumulated row by row (no growth
    with the run length). The settled figures are over the rows from `settled_after` s after
    the first row on, and only when those span at least `settled_for` s (else None: too few
    rows for a statistic).

    Parameters
    ----------
    settled_after : float
        Seconds after the first row from which the settled figures are taken; default
        SETTLED_AFTER.
    settled_for : float
        The shortest settled window, in seconds, whose statistics are given; default
        SETTLED_FOR.
    hover_omega2 : float, optional
        Each rotor's Omega^2 in hover, in rad^2/s^2, for the effort beyond hover; default
        from the plant's m, g, b when the run gives them.
    """

    def __init__(self, settled_after: float = SETTLED_AFTER, settled_for: float = SETTLED_FOR,
                 hover_omega2: float | None = None) -> None:
        self.settled_after, self.settled_for = settled_after, settled_for
        self.hover_omega2 = hover_omega2
        self.active = False

    def start(self, system: System | None, columns: list[str]) -> None:
        """Find the pose and reference columns and reset the statistics.

        Parameters
        ----------
        system : System or None
            The system run (its plant's parameters give the hover Omega^2); None when the
            rows come from a results.csv.
        columns : list of str
            The recorded columns after "time"; without a pose and a reference among them the
            metrics stay inactive.
        """
        columns = [c for c in columns if c != "time"]
        plant, ref = _owner(columns, POSE), _owner(columns, REFERENCE)
        self.active = plant is not None and ref is not None
        if not self.active:
            return
        at = {name: i + 1 for i, name in enumerate(columns)}
        self.pose = itemgetter(*(at[f"{plant}.{n}"] for n in POSE))  # row -> the 6 values
        self.ref = itemgetter(*(at[f"{ref}.{n}"] for n in REFERENCE))
        applied = [f"{plant}.Omega2_applied_{i}" for i in range(1, 5)]
        self.applied = (itemgetter(*(at[n] for n in applied)) if all(n in at for n in applied)
                        else None)
        self.saturation = at.get(f"{plant}.saturated_steps")
        self.hover = (self.hover_omega2 if self.hover_omega2 is not None or system is None
                      else hover_of(system, plant)[0])
        self.n = self.n_late = 0
        self.sq = self.sq_late = self.peak = self.peak_late = 0.0
        self.axis_sq_late = [0.0, 0.0, 0.0]
        self.yaw_sq = self.yaw_sq_late = 0.0
        self.max_phi = self.max_theta = 0.0
        self.effort = self.effort_beyond_hover = 0.0
        self.first_time = self.last_time = None
        self.initial_error = math.nan
        self.saturated_steps = 0

    def record(self, row: list) -> None:
        """Add a row to the statistics.

        A row whose position, yaw or their references are not finite (NaN in the last row
        of a failed run) is left out.

        Parameters
        ----------
        row : list of float
            The time, then one value per column.
        """
        if not self.active:
            return
        t = row[0]
        x, y, z, phi, theta, psi = self.pose(row)
        xr, yr, zr, psir = self.ref(row)
        ex, ey, ez = x - xr, y - yr, z - zr
        e2 = ex * ex + ey * ey + ez * ez
        if not math.isfinite(e2 + psi + psir):  # the row after a failure: NaN where unread
            return
        yaw2 = wrap(psi - psir) ** 2
        if self.first_time is None:
            self.first_time, self.initial_error = t, math.sqrt(e2)
        self.n += 1
        self.sq += e2
        self.yaw_sq += yaw2
        self.peak = max(self.peak, e2)
        self.max_phi = max(self.max_phi, abs(phi))
        self.max_theta = max(self.max_theta, abs(theta))
        if t - self.first_time >= self.settled_after:
            self.n_late += 1
            self.sq_late += e2
            self.yaw_sq_late += yaw2
            self.peak_late = max(self.peak_late, e2)
            axes = self.axis_sq_late
            axes[0] += ex * ex
            axes[1] += ey * ey
            axes[2] += ez * ez
        if self.applied and self.last_time is not None:
            (w1, w2, w3, w4), dt = self.applied(row), t - self.last_time
            self.effort += (w1 + w2 + w3 + w4) * dt
            if (hover := self.hover) is not None:
                self.effort_beyond_hover += (abs(w1 - hover) + abs(w2 - hover) + abs(w3 - hover)
                                             + abs(w4 - hover)) * dt
        self.last_time = t
        if self.saturation is not None:
            self.saturated_steps = int(row[self.saturation])

    def summary(self) -> dict | None:
        """The metrics as plain data.

        Returns
        -------
        dict or None
            Metric name (with its unit) -> value, None for a figure the rows do not give;
            None when the system has no reference or no row was recorded.
        """
        if not self.active or self.n == 0:
            return None
        settled = (self.n_late > 0 and self.last_time - self.first_time - self.settled_after
                   >= self.settled_for)
        late = self.n_late if settled else math.nan  # those figures are then None
        after = f"after_{self.settled_after:g}s"
        figures = {
            "position_error_initial_m": self.initial_error,
            "position_error_rms_m": math.sqrt(self.sq / self.n),
            "position_error_max_m": math.sqrt(self.peak),
            f"position_error_rms_{after}_m": math.sqrt(self.sq_late / late),
            f"position_error_max_{after}_m": math.sqrt(self.peak_late) if settled else None,
            **{f"{axis}_error_rms_{after}_m": math.sqrt(s / late)
               for axis, s in zip("xyz", self.axis_sq_late)},
            "yaw_error_rms_rad": math.sqrt(self.yaw_sq / self.n),
            f"yaw_error_rms_{after}_rad": math.sqrt(self.yaw_sq_late / late),
            "max_abs_phi_deg": math.degrees(self.max_phi),
            "max_abs_theta_deg": math.degrees(self.max_theta),
            # None where the recorded columns do not tell (a `record=` selection without them)
            "saturated_steps": self.saturated_steps if self.saturation is not None else None,
            "control_effort_rad2_per_s": self.effort if self.applied else None,
            "control_effort_beyond_hover_rad2_per_s": (
                self.effort_beyond_hover if self.applied and self.hover is not None else None),
            "samples": self.n,
        }
        return {k: None if isinstance(v, float) and math.isnan(v) else v
                for k, v in figures.items()}

    def finish(self, result: RunResult) -> None:
        """Nothing to release; `summary()` stays available.

        Parameters
        ----------
        result : RunResult
            How the run ended.
        """
