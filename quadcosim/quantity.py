"""Documented physical quantities: a dataclass field that carries its unit, meaning and range.

Parameter sets are plain dataclasses whose fields are made with `quantity()`; the FMU
wrappers read unit, description, display unit and range from the field metadata, so a
parameter is described, and its valid values declared, in exactly one place: the same range
is checked by `range_problems` and written as min/max into modelDescription.xml (an open
range's ends as excluded, in the FMU's vendor annotation that `quadcosim` checks read).
"""

import math
from dataclasses import Field, dataclass, field, fields
from typing import Protocol

# display unit -> (the SI unit it shows, factor from SI): FMI 2.0 DisplayUnit definitions.
# <VendorAnnotations><Tool name=...> of modelDescription.xml that holds the excluded ends: the
# build writes it, the engine's checks read it.
ANNOTATION_TOOL = "quadcosim"
DISPLAY_UNITS = {"deg": ("rad", 180.0 / math.pi), "deg/s": ("rad/s", 180.0 / math.pi)}


@dataclass(frozen=True)
class Bounds:
    """low <= v <= high, or low < v < high when `open` (both ends alike: no parameter needs a
    half-open range). Infinite ends are no bound."""

    low: float = -math.inf
    high: float = math.inf
    open: bool = False

    def admits(self, v: float) -> bool:
        if self.open:
            return self.low < v < self.high
        return self.low <= v <= self.high


POSITIVE = Bounds(0.0, open=True)
NON_NEGATIVE = Bounds(0.0)
EXACT_COUNTS = 2**52  # counts up to here are exact as doubles


@dataclass(frozen=True)
class SubstepRule:
    """A rule no single range can say, tying the communication step h to two parameters of a
    block that integrates each step in sub-steps: while the time constant `lag` is > 0, the
    sub-step h / `substeps` must not exceed it (RK4 loses a lag's accuracy beyond it, and its
    stability beyond 2.79 lag). The parameter set declares it (SUBSTEP_RULES), the block
    refuses a step that breaks it, the build writes it into the FMU's vendor annotation, and
    `quadcosim`'s static checks read it from there, before anything runs.

    Parameters
    ----------
    substeps : str
        The Integer parameter: sub-steps per communication step.
    lag : str
        The Real parameter: the time constant, in s (0: none, no rule).
    """

    substeps: str
    lag: str

    def problem(self, step: float, substeps: int, lag: float, max_substeps: int | None = None,
                where: str = "") -> str | None:
        """Why the sub-step of `step` over `substeps` is too long for `lag` (None: it fits).

        Parameters
        ----------
        step : float
            The communication step h, s (> 0).
        substeps, lag : int, float
            The two parameters' values.
        max_substeps : int, optional
            The most sub-steps the block admits, when known: the message then gives the
            largest step instead when no admitted number of sub-steps fits.
        where : str
            Prefixed to the parameters' names in the message ("plant." names them as
            `--set` does).

        Returns
        -------
        str or None
            The problem, naming the smallest number of sub-steps that fits (or the largest
            step) and the longer lag as the other way out.
        """
        if not lag > 0.0 or step / substeps <= lag:
            return None
        needed = fitting_substeps(step, lag)
        lag_name, substeps_name = where + self.lag, where + self.substeps
        head = (f"{lag_name} = {lag!r} s is shorter than the RK4 sub-step h / {self.substeps}"
                f" = {step!r} / {substeps} s; ")
        if max_substeps is None or needed <= max_substeps:
            return (head + f"set {substeps_name} >= {needed}, or a step <= "
                    f"{_largest_step(lag, substeps)} s, or a longer {self.lag}")
        return (head + f"no {substeps_name} up to its maximum {max_substeps} fits: give a step "
                f"<= {_largest_step(lag, max_substeps)} s with {substeps_name} = "
                f"{max_substeps}, or a longer {self.lag}")


def _largest_step(lag: float, substeps: int) -> str:
    """The largest step h with h / substeps <= lag as the block computes it, written short
    when the short form fits too."""
    step = lag * substeps
    while step / substeps > lag:
        step = math.nextafter(step, 0.0)
    short = f"{step:g}"
    return short if float(short) / substeps <= lag else repr(step)


def fitting_substeps(step: float, lag: float) -> int:
    """The fewest sub-steps n with step / n <= lag, as the block computes step / n.

    Parameters
    ----------
    step, lag : float
        The communication step and the time constant, s (both > 0).

    Returns
    -------
    int
        n >= 1 (at most EXACT_COUNTS, a lower bound there).
    """
    quotient = step / lag
    if not quotient < EXACT_COUNTS:  # more than any block admits (or inf): a lower bound
        return EXACT_COUNTS
    n = max(1, math.ceil(quotient))
    while step / n > lag:  # ceil of a rounded quotient can be one short
        n += 1
    while n > 1 and step / (n - 1) <= lag:
        n -= 1
    return n


def quantity(default: float | int, unit: str, description: str, display_unit: str = "", *,
             bounds: Bounds | None = None, choices: dict[int, str] | None = None,
             per_step_cost: bool = False) -> Field:
    """A dataclass field with its SI unit ("" for dimensionless), a one-line description and
    the values it admits: `bounds`, or for an integer code `choices` (code -> meaning).
    Every float must be finite in any case.

    Parameters
    ----------
    per_step_cost : bool
        The value sets the work of one step (sub-steps, iterations): such a parameter must
        declare a finite maximum, so that no accepted value makes a step take hours.

    Raises
    ------
    ValueError
        For a per-step cost without a finite upper bound.
    """
    if per_step_cost and (bounds is None or not math.isfinite(bounds.high)):
        raise ValueError(f"{description!r}: a parameter that sets a per-step cost must declare "
                         "a finite maximum (bounds=Bounds(low, high))")
    metadata = {"unit": unit, "description": description, "display_unit": display_unit,
                "bounds": bounds, "choices": choices, "per_step_cost": per_step_cost}
    return field(default=default, metadata=metadata)


def declared_range(f: Field) -> tuple[float | None, float | None]:
    """The (min, max) a field declares, None where unbounded. FMI's min and max are inclusive:
    a Real's open bound is declared as its end point, and only the block refuses the end itself;
    an integer's is the nearest integer inside."""
    choices, bounds = f.metadata.get("choices"), f.metadata.get("bounds")
    if choices:
        return min(choices), max(choices)
    if bounds is None:
        return None, None
    low, high = (end if math.isfinite(end) else None for end in (bounds.low, bounds.high))
    if isinstance(f.default, float):
        return low, high
    if bounds.open:
        return (None if low is None else math.floor(low) + 1,
                None if high is None else math.ceil(high) - 1)
    return None if low is None else math.ceil(low), None if high is None else math.floor(high)


def excluded_ends(f: Field) -> tuple[bool, bool]:
    """Whether a Real field's declared (min, max) are themselves excluded: the ends of an open
    range, which FMI's inclusive min and max cannot say (the build writes them as a vendor
    annotation). An integer's open range is declared by the integers inside, so never.

    Parameters
    ----------
    f : Field
        A field made with `quantity()`.

    Returns
    -------
    tuple of (bool, bool)
        (min excluded, max excluded); an infinite end is no bound, so never excluded.
    """
    bounds = f.metadata.get("bounds")
    if bounds is None or not bounds.open or not isinstance(f.default, float):
        return False, False
    return math.isfinite(bounds.low), math.isfinite(bounds.high)


def range_problems(values: object, names: tuple[str, ...] | None = None) -> list[str]:
    """One problem per field of the parameter dataclass `values` (or of its fields `names`)
    outside what it admits."""
    problems = []
    for f in fields(values):
        if names is not None and f.name not in names:
            continue
        v = getattr(values, f.name)
        if why := _problem(v, f):
            problems.append(f"{f.name} = {v!r} {why}")
    return problems


class ParameterSet(Protocol):
    """A parameter dataclass that can say what is wrong with its values."""

    def problems(self) -> list[str]: ...


def require_valid(parameters: ParameterSet, what: str) -> None:
    """Raise ValueError listing every problem that `parameters.problems()` finds, the message
    naming the parameter set as `what` ("plant", "IDA-PBC", ...)."""
    if problems := parameters.problems():
        raise ValueError(f"invalid {what} parameters: " + "; ".join(problems))


def _problem(v, f: Field) -> str | None:
    choices, bounds = f.metadata.get("choices"), f.metadata.get("bounds")
    if choices is not None:
        if v in choices:
            return None
        valid = ", ".join(f"{k} ({text})" for k, text in choices.items())
        return f"is not one of the valid values: {valid}"
    real = isinstance(f.default, float)  # the field's type: an int passed for a Real is a Real
    try:
        finite = not real or math.isfinite(v)
    except OverflowError:  # an int beyond any float (10**400)
        finite = False
    if bounds is None:
        return None if finite else "must be finite"
    if finite and bounds.admits(v):
        return None
    return _range_text(bounds, "a finite number" if real else "an integer", f.metadata)


def _range_text(bounds: Bounds, kind: str, meta) -> str:
    """'must be a finite number > 0', or 'rad must lie in (-90, 90) deg' (in the display unit)."""
    if math.isinf(bounds.high):
        return f"must be {kind} {'>' if bounds.open else '>='} {bounds.low:g}"
    if math.isinf(bounds.low):
        return f"must be {kind} {'<' if bounds.open else '<='} {bounds.high:g}"
    unit, shown = meta["unit"], meta["display_unit"] or meta["unit"]
    factor = DISPLAY_UNITS[shown][1] if shown in DISPLAY_UNITS else 1.0
    ends = "()" if bounds.open else "[]"
    interval = f"{ends[0]}{bounds.low * factor:g}, {bounds.high * factor:g}{ends[1]}"
    return f"{unit + ' ' if unit else ''}must lie in {interval}{' ' + shown if shown else ''}"
