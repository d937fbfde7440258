"""The system description: components, connections, experiment. Plain data, no FMU loaded.

A `System` is what an SSP file holds and what the master runs; `connection_table()` prints its
wiring the way python-control prints an interconnection (`quadcosim info loop.ssp`).
"""

import math
import numbers
from dataclasses import dataclass, field, replace
from pathlib import Path

from quadcosim.errors import SetupError

ParameterValue = float | int | bool | str
INT32 = (-2**31, 2**31 - 1)


class SystemDefinitionError(SetupError):
    """A malformed system description (bad name, bad reference)."""


def value_problem(value: object, kind: str) -> str | None:
    """Why `value` is not a valid value of FMI type `kind` (None when it is): the one rule of
    the static checks and the SSP writer, so that what `quadcosim run` takes exports too."""
    if isinstance(value, bool) and kind in ("Real", "Integer", "Enumeration"):
        return "is a Boolean, not a number"
    try:
        if kind == "Real":
            if not math.isfinite(float(value)):
                return "is not a finite number"
        elif kind in ("Integer", "Enumeration"):
            if not isinstance(value, (numbers.Real, str)):
                return "is not an integer"
            number = int(value) if isinstance(value, str) else value
            if number != int(number):
                return "is not an integer"
            if not INT32[0] <= number <= INT32[1]:
                return f"is outside the 32-bit range of fmi2Integer [{INT32[0]}, {INT32[1]}]"
        elif kind == "Boolean" and not isinstance(value, bool) and value not in (0, 1):
            return "is not a Boolean (true/false)"
    except (TypeError, ValueError, OverflowError):
        return f"does not parse as {kind}"
    return None


@dataclass(frozen=True)
class Endpoint:
    component: str
    variable: str

    @classmethod
    def parse(cls, text: str) -> "Endpoint":
        """'instance.variable' (the variable may itself contain dots)."""
        component, dot, variable = text.partition(".")
        if not dot or not component or not variable:
            raise SystemDefinitionError(f"{text!r} is not of the form instance.variable")
        return cls(component, variable)

    def __str__(self) -> str:
        return f"{self.component}.{self.variable}"


@dataclass(frozen=True)
class LinearTransformation:
    """What SSP's ssc:LinearTransformation does to a Real on its way along a connection: the
    target gets factor * value + offset (a unit conversion, m into mm: factor 1000).

    Parameters
    ----------
    factor, offset : float
        Finite numbers (SSP's defaults: 1 and 0).
    """

    factor: float = 1.0
    offset: float = 0.0

    def problem(self) -> str | None:
        """Why this is no transformation a run can apply (None: it is one)."""
        for name, value in (("factor", self.factor), ("offset", self.offset)):
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value):
                return f"linear transformation {name} {value!r} is not a finite number"
        return None

    def __str__(self) -> str:
        sign = "-" if math.copysign(1.0, self.offset) < 0 else "+"
        return f"{_shortest(self.factor)} * value {sign} {_shortest(abs(self.offset))}"


def _shortest(number: float) -> str:
    """The shortest text that reads back as `number` ('2' for 2.0)."""
    return repr(float(number)).removesuffix(".0")


@dataclass(frozen=True)
class Connection:
    source: Endpoint  # an output
    target: Endpoint  # an input
    transformation: LinearTransformation | None = None  # applied to the value on its way

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


@dataclass
class Component:
    name: str
    fmu: Path
    parameters: dict[str, ParameterValue] = field(default_factory=dict)
    origin: str = ""  # how messages name the FMU when `fmu` is a copy (an SSP's entry)

    @property
    def shown(self) -> str:
        return self.origin or str(self.fmu)


# A run takes at most 1e9 steps (a day or more at this project's 30-200 us per step: a step
# typed in the wrong unit, not a study), and a step spans at least 1e4 doubles of its times
# (t = start + k h then rounds by under 1e-4 of a step).
MAX_STEPS = 1_000_000_000
TIME_RESOLUTION = 1e4


@dataclass(frozen=True)
class Experiment:
    start: float = 0.0
    stop: float = 100.0
    step: float = 1e-3
    # How the step was chosen when the system description gave none (a note for the user);
    # not part of the experiment's identity.
    step_note: str = field(default="", compare=False)

    @property
    def steps(self) -> int:
        """Number of communication steps; the stop time must be a whole number of steps."""
        return round((self.stop - self.start) / self.step)

    def problem(self) -> str | None:
        """Why a fixed-step master cannot run this experiment (None: it can)."""
        start, stop, step = self.start, self.stop, self.step
        wrong = [f"{name} = {value!r}" for name, value in zip(("start", "stop", "step"),
                                                              (start, stop, step))
                 if isinstance(value, bool) or not isinstance(value, numbers.Real)]
        if wrong:
            return f"experiment {', '.join(wrong)}: a time in seconds is a number"
        if not all(math.isfinite(v) for v in (start, stop, step)):
            return (f"experiment needs finite start, stop and step (got start {start}, "
                    f"stop {stop}, step {step})")
        if not (step > 0 and stop > start):
            return (f"experiment needs step > 0 and stop > start (got start {start}, "
                    f"stop {stop}, step {step})")
        spacing = math.ulp(max(abs(start), abs(stop)))
        if step < TIME_RESOLUTION * spacing:
            return (f"step {step} s is too fine for times near {max(abs(start), abs(stop)):g} s, "
                    f"where doubles are {spacing:g} s apart: t = start + k h needs a step of at "
                    f"least {TIME_RESOLUTION * spacing:g} s to be exact to 1e-4 of a step")
        steps = self.steps
        if steps > MAX_STEPS:
            return (f"{steps:.3g} steps of {step} s from {start} to {stop} s is more than "
                    f"the {MAX_STEPS:.0e} a run may take (a step of at least "
                    f"{(stop - start) / MAX_STEPS:g} s)")
        if abs((stop - start) / step - steps) > 1e-6:
            return f"stop time {stop} s is not a whole number of {step} s steps from {start} s"
        return None


@dataclass
class System:
    components: list[Component]
    connections: list[Connection]
    experiment: Experiment = field(default_factory=Experiment)
    name: str = "system"

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        known = ", ".join(c.name for c in self.components)
        raise SystemDefinitionError(f"no component named {name!r}; components: {known}")

    def with_parameters(self, values: dict[str, ParameterValue]) -> "System":
        """A copy with 'instance.parameter' -> value overrides applied."""
        components = {c.name: replace(c, parameters=dict(c.parameters)) for c in self.components}
        for key, value in values.items():
            end = Endpoint.parse(key)
            if end.component not in components:
                known = ", ".join(components)
                raise SystemDefinitionError(f"{key}: no component named {end.component!r}; "
                                   f"components: {known}")
            components[end.component].parameters[end.variable] = value
        return replace(self, components=list(components.values()))

    def with_experiment(self, **changes) -> "System":
        """A copy with the experiment's start, stop or step changed (a step given here drops
        the note on how the description's step was chosen)."""
        if "step" in changes:
            changes.setdefault("step_note", "")
        return replace(self, experiment=replace(self.experiment, **changes))

    def connection_table(self) -> str:
        """The wiring as an aligned text table, one connection per line."""
        rows = [(str(c.source), str(c.target)
                 + (f"  ({c.transformation})" if c.transformation else ""))
                for c in self.connections]
        width = max((len(a) for a, _ in rows), default=6)
        lines = [f"{'source':<{width}}    target", f"{'-' * width}    {'-' * 6}"]
        lines += [f"{a:<{width}} -> {b}" for a, b in rows]
        return "\n".join(lines)
