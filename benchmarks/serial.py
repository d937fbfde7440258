"""Results as JSON and back: dataclasses.asdict one way, their type hints the other (so that
results.md can be rendered again from results.json, keys turned back from strings)."""

import dataclasses
import json
import types
import typing
from typing import Any


def to_json(results: object) -> str:
    """A dataclass as the indented JSON of dataclasses.asdict.

    Parameters
    ----------
    results : dataclass instance
        The results.

    Returns
    -------
    str
        Ending in a newline.
    """
    return json.dumps(dataclasses.asdict(results), indent=2) + "\n"


def from_dict(cls: Any, data: Any) -> Any:
    """`data` (as json.loads gives it) as an instance of `cls`, recursively by type hints.

    Parameters
    ----------
    cls : type or type hint
        A dataclass, list[X], tuple[X, ...], dict[K, V], X | None, or float, int, str, bool.
    data : object
        Its JSON form.

    Returns
    -------
    object

    Raises
    ------
    ValueError
        A field is missing or a value is not of its type.
    """
    if dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls)
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in data
                   and f.default is dataclasses.MISSING]
        if missing:
            raise ValueError(f"{cls.__name__}: missing {', '.join(missing)}")
        return cls(**{f.name: from_dict(hints[f.name], data[f.name])
                      for f in dataclasses.fields(cls) if f.name in data})
    origin, args = typing.get_origin(cls), typing.get_args(cls)
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) != 1:
            raise ValueError(f"cannot read a value of type {cls}")
        return from_dict(inner[0], data)
    if origin is list:
        return [from_dict(args[0], x) for x in data]
    if origin is tuple:
        items = args[:-1] * len(data) if args[-1:] == (Ellipsis,) else args
        return tuple(from_dict(t, x) for t, x in zip(items, data, strict=True))
    if origin is dict:
        return {args[0](k): from_dict(args[1], v) for k, v in data.items()}
    if cls is Any:
        return data
    if cls is float and isinstance(data, int | float) and not isinstance(data, bool):
        return float(data)
    if isinstance(data, cls):
        return data
    raise ValueError(f"{data!r} is not a {cls.__name__}")
