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
    """Raised for a malformed system description (bad name, bad reference)."""


def value_problem(value: object, kind: str) -> str | None:
    """Why `value` is not a valid value of an FMI type.

    The one rule of the static checks and the SSP writer, so that what `quadcosim run` takes
    exports too.

    Parameters
    ----------
    value : object
        The value given (a parameter's, a start value's).
    kind : str
        The FMI type: "Real", "Integer", "Enumeration", "Boolean" or "String".

    Returns
    -------
    str or None
        Why it is not one, to follow the value in a message; None when it is one.
    """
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
    """One variable of one component, `instance.variable` as text.

    Parameters
    ----------
    component : str
        The component's (instance's) name.
    variable : str
        The FMU variable's name (it may contain dots).
    """

    component: str
    variable: str

    @classmethod
    def parse(cls, text: str) -> "Endpoint":
        """The endpoint written as `instance.variable`.

        Parameters
        ----------
        text : str
            `instance.variable`; the text up to the first dot names the component, the rest
            (which may itself contain dots) the variable.

        Returns
        -------
        Endpoint
            The component and the variable.

        Raises
        ------
        SystemDefinitionError
            When the text has no dot, or nothing before or after it.
        """
        component, dot, variable = text.partition(".")
        if not dot or not component or not variable:
            raise SystemDefinitionError(f"{text!r} is not of the form instance.variable")
        return cls(component, variable)

    def __str__(self) -> str:
        return f"{self.component}.{self.variable}"


@dataclass(frozen=True)
class LinearTransformation:
    """SSP's ssc:LinearTransformation of a Real on its way along a connection.

    The target gets factor * value + offset (a unit conversion, m into mm: factor 1000).

    Parameters
    ----------
    factor, offset : float
        Finite numbers (SSP's defaults: 1 and 0).
    """

    factor: float = 1.0
    offset: float = 0.0

    def problem(self) -> str | None:
        """Why this is no transformation a run can apply.

        Returns
        -------
        str or None
            The factor or offset that is not a finite number; None when a run can apply it.
        """
        for name, value in (("factor", self.factor), ("offset", self.offset)):
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value):
                return f"linear transformation {name} {value!r} is not a finite number"
        return None

    def __str__(self) -> str:
        sign = "-" if math.copysign(1.0, self.offset) < 0 else "+"
        return f"{_shortest(self.factor)} * value {sign} {_shortest(abs(self.offset))}"


def _shortest(number: float) -> str:
    """The shortest text that reads back as `number` ("2" for 2.0)."""
    return repr(float(number)).removesuffix(".0")


@dataclass(frozen=True)
class Connection:
    """A connection from an output to an input.

    Parameters
    ----------
    source : Endpoint
        The output.
    target : Endpoint
        The input it feeds.
    transformation : LinearTransformation, optional
        Applied to the value on its way (None: passed on as it is).
    """

    source: Endpoint
    target: Endpoint
    transformation: LinearTransformation | None = None

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


@dataclass
class Component:
    """One FMU instance of a system, with the parameter values it is given.

    Parameters
    ----------
    name : str
        The instance name; it heads the component's columns (`name.variable`).
    fmu : Path
        The FMU archive.
    parameters : dict of str to float, int, bool or str
        Variable name -> value, set before initialization (parameters, and start values of
        inputs no connection drives); default none.
    origin : str
        How messages name the FMU when `fmu` is a copy (an SSP's entry); default "", the
        path itself.
    """

    name: str
    fmu: Path
    parameters: dict[str, ParameterValue] = field(default_factory=dict)
    origin: str = ""

    @property
    def shown(self) -> str:
        """How messages name the FMU: `origin`, else the path of `fmu`."""
        return self.origin or str(self.fmu)


# A run takes at most 1e9 steps (a day or more at this project's 30-200 us per step: a step
# typed in the wrong unit, not a study), and a step spans at least 1e4 doubles of its times
# (t = start + k h then rounds by under 1e-4 of a step).
MAX_STEPS = 1_000_000_000
TIME_RESOLUTION = 1e4


@dataclass(frozen=True)
class Experiment:
    """The simulated interval and the fixed communication step, in seconds.

    Parameters
    ----------
    start : float
        The start time; default 0.
    stop : float
        The stop time, a whole number of steps after the start; default 100.
    step : float
        The communication step h (the master's times are start + k h); default 1e-3.
    step_note : str
        How the step was chosen when the system description gave none (a note for the
        user); not part of the experiment's identity (ignored by ==); default "".
    """

    start: float = 0.0
    stop: float = 100.0
    step: float = 1e-3
    step_note: str = field(default="", compare=False)

    @property
    def steps(self) -> int:
        """Number of communication steps; the stop time must be a whole number of steps."""
        return round((self.stop - self.start) / self.step)

    def problem(self) -> str | None:
        """Why a fixed-step master cannot run this experiment.

        Returns
        -------
        str or None
            What is wrong and what would be valid (times that are not finite numbers, a step
            that is not positive or too fine for the times' doubles, more than `MAX_STEPS`
            steps, a stop time that is no whole number of steps); None when it can run.
        """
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
    """A co-simulation system: components, the connections between them, the experiment.

    Plain data: no FMU is loaded until a `Master` runs it. It is what an SSP file holds
    (`read_ssp`, `write_ssp`).

    Parameters
    ----------
    components : list of Component
        The FMU instances, each name used once.
    connections : list of Connection
        Output -> input, at most one connection into each input.
    experiment : Experiment
        Start, stop and step; default `Experiment()`.
    name : str
        The system's name (the SSP's, summary.json's); default "system".
    """

    components: list[Component]
    connections: list[Connection]
    experiment: Experiment = field(default_factory=Experiment)
    name: str = "system"

    def component(self, name: str) -> Component:
        """The component of that name.

        Parameters
        ----------
        name : str
            The instance name.

        Returns
        -------
        Component
            The component itself (not a copy).

        Raises
        ------
        SystemDefinitionError
            When no component has that name; the message lists those there are.
        """
        for c in self.components:
            if c.name == name:
                return c
        known = ", ".join(c.name for c in self.components)
        raise SystemDefinitionError(f"no component named {name!r}; components: {known}")

    def with_parameters(self, values: dict[str, ParameterValue]) -> "System":
        """A copy with parameter values overridden.

        Parameters
        ----------
        values : dict of str to float, int, bool or str
            `instance.parameter` -> value; each replaces (or adds to) the component's
            parameters. This system is left as it is.

        Returns
        -------
        System
            The copy, with copies of the components and their parameters.

        Raises
        ------
        SystemDefinitionError
            For a key not of the form `instance.parameter`, or one whose instance is no
            component of the system (the message lists those there are).
        """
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
        """A copy with the experiment's start, stop or step changed.

        Parameters
        ----------
        **changes : float
            `start`, `stop` or `step`, in seconds (any field of `Experiment`). A step given
            here drops the note on how the description's step was chosen.

        Returns
        -------
        System
            The copy; this system is left as it is.
        """
        if "step" in changes:
            changes.setdefault("step_note", "")
        return replace(self, experiment=replace(self.experiment, **changes))

    def connection_table(self) -> str:
        """The wiring as an aligned text table, one connection per line.

        It prints the wiring the way python-control prints an interconnection
        (`quadcosim info loop.ssp` shows it).

        Returns
        -------
        str
            A header, then `source -> target` per connection, with its linear
            transformation, if any, in parentheses.
        """
        rows = [(str(c.source), str(c.target)
                 + (f"  ({c.transformation})" if c.transformation else ""))
                for c in self.connections]
        width = max((len(a) for a, _ in rows), default=6)
        lines = [f"{'source':<{width}}    target", f"{'-' * width}    {'-' * 6}"]
        lines += [f"{a:<{width}} -> {b}" for a, b in rows]
        return "\n".join(lines)
