"""Documented physical quantities: a dataclass field that carries its unit and meaning.

Parameter sets are plain dataclasses whose fields are made with `quantity()`; the FMU
wrappers read unit, description and display unit from the field metadata, so a parameter is
described in exactly one place.
"""

from dataclasses import MISSING, Field, field, fields


def quantity(default: float | int, unit: str, description: str, display_unit: str = "") -> Field:
    """A dataclass field with its SI unit ("" for dimensionless) and a one-line description."""
    metadata = {"unit": unit, "description": description, "display_unit": display_unit}
    return field(default=default, metadata=metadata)


def quantity_fields(cls: type) -> tuple[Field, ...]:
    """The fields of a parameter dataclass, in declaration order."""
    return tuple(f for f in fields(cls) if f.default is not MISSING)


def positive(values: object, names: tuple[str, ...]) -> list[str]:
    """One problem message per named attribute that is not a finite number > 0."""
    problems = []
    for name in names:
        v = getattr(values, name)
        if not (v > 0 and v < float("inf")):
            problems.append(f"{name} = {v!r} must be a finite number > 0")
    return problems


def non_negative(values: object, names: tuple[str, ...]) -> list[str]:
    """One problem message per named attribute that is not a finite number >= 0."""
    problems = []
    for name in names:
        v = getattr(values, name)
        if not (v >= 0 and v < float("inf")):
            problems.append(f"{name} = {v!r} must be a finite number >= 0")
    return problems
