"""The public API's docstrings carry numpydoc sections that match the signatures.

Every name of `quadcosim.__all__` (and every public method and property of its classes) is
checked: a one-line summary; for a function, `Parameters` naming every parameter of its
signature and nothing else, `Returns` (`Yields` for a generator) unless it returns None, and
`Raises` naming each project error its own body raises; for a class, its constructor's
parameters in `Parameters` (a dataclass's fields may be in `Attributes`); for an error class,
the summary alone. The sections are parsed here (numpydoc is no dependency of the project).
"""

import ast
import dataclasses
import inspect
import re
import textwrap

import pytest

import quadcosim
from quadcosim.errors import QuadcosimError

SECTIONS = ("Parameters", "Returns", "Yields", "Receives", "Other Parameters", "Raises",
            "Warns", "Warnings", "See Also", "Notes", "References", "Examples", "Attributes",
            "Methods")
VARIADIC = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)


def sections(doc: str) -> tuple[list[str], dict[str, list[str]]]:
    """The docstring's summary paragraph (its lines) and its sections (name -> body lines).

    A section starts at a line underlined with dashes, at least as many as its characters (as
    numpydoc reads them).
    """
    lines = inspect.cleandoc(doc).splitlines()
    starts = [i for i in range(len(lines) - 1)
              if lines[i].strip() and re.fullmatch(r"-{3,}", lines[i + 1].strip())
              and len(lines[i + 1].strip()) >= len(lines[i].strip())]
    head = lines[:starts[0]] if starts else lines
    summary = []
    for line in head:
        if not line.strip():
            break
        summary.append(line)
    found = {}
    for k, start in enumerate(starts):
        end = starts[k + 1] if k + 1 < len(starts) else len(lines)
        found[lines[start].strip()] = lines[start + 2:end]
    return summary, found


def entries(body: list[str]) -> list[str]:
    """The names a Parameters/Attributes/Raises body documents: its unindented lines, each
    `name : type` or `a, b : type` or a bare name."""
    names = []
    for line in textwrap.dedent("\n".join(body)).splitlines():
        if line.strip() and not line[0].isspace():
            names += [n.strip() for n in line.split(" : ")[0].split(",") if n.strip()]
    return names


def documented_name(parameter: inspect.Parameter) -> str:
    """How numpydoc names a parameter: `*args`, `**kwargs` with their stars."""
    stars = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    return stars.get(parameter.kind, "") + parameter.name


def raised_project_errors(function) -> set[str]:
    """The project errors (QuadcosimError subclasses) that `function`'s own body raises by
    name; none when it has no source (a dataclass's generated __init__)."""
    try:
        source = textwrap.dedent(inspect.getsource(function))
    except (OSError, TypeError):
        return set()
    namespace = getattr(function, "__func__", function).__globals__
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Raise) and node.exc is not None:
            call = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(call, ast.Name):
                error = namespace.get(call.id)
                if isinstance(error, type) and issubclass(error, QuadcosimError):
                    names.add(call.id)
    return names


def summary_problems(name: str, doc: str | None) -> list[str]:
    if not doc or not doc.strip():
        return [f"{name}: no docstring"]
    summary, found = sections(doc)
    problems = [f"{name}: unknown section {s!r} (numpydoc: {', '.join(SECTIONS)})"
                for s in found if s not in SECTIONS]
    if len(summary) != 1:
        problems.append(f"{name}: the summary is {len(summary)} lines, not one line followed "
                        "by a blank line")
    return problems


def parameter_problems(name: str, signature: inspect.Signature, found: dict,
                       also: tuple[str, ...] = ()) -> list[str]:
    """Every parameter of `signature` (but self, cls) documented in Parameters (or in one of
    the sections `also`), and no parameter documented that the signature lacks."""
    wanted = [documented_name(p) for p in signature.parameters.values()
              if p.name not in ("self", "cls")]
    documented = entries(found.get("Parameters", []))
    anywhere = documented + [n for s in also for n in entries(found.get(s, []))]
    problems = [f"{name}: parameter {p!r} is not documented in Parameters" for p in wanted
                if p not in anywhere]
    problems += [f"{name}: Parameters documents {p!r}, which the signature lacks"
                 for p in documented if p not in wanted]
    return problems


def raises_problems(name: str, function, found: dict) -> list[str]:
    raised = raised_project_errors(function)
    documented = entries(found.get("Raises", []))
    return [f"{name}: raises {error} but its Raises section does not name it"
            for error in sorted(raised) if error not in documented]


def function_problems(name: str, function) -> list[str]:
    doc = inspect.getdoc(function)
    problems = summary_problems(name, doc)
    if problems and not doc:
        return problems
    _, found = sections(doc)
    signature = inspect.signature(function)
    problems += parameter_problems(name, signature, found)
    if inspect.isgeneratorfunction(function):
        if "Yields" not in found:
            problems.append(f"{name}: a generator without a Yields section")
    elif signature.return_annotation not in (None, "None") and "Returns" not in found:
        problems.append(f"{name}: no Returns section (and no `-> None`)")
    return problems + raises_problems(name, function, found)


def class_problems(name: str, cls: type) -> list[str]:
    doc = inspect.getdoc(cls)
    problems = summary_problems(name, doc)
    if issubclass(cls, BaseException) or (problems and not doc):
        return problems
    _, found = sections(doc)
    also = ("Attributes",) if dataclasses.is_dataclass(cls) else ()
    problems += parameter_problems(name, inspect.signature(cls), found, also)
    if "__init__" in vars(cls):
        problems += raises_problems(name, cls.__init__, found)
    return problems


def public_members(cls: type) -> list[tuple[str, object]]:
    """The public methods and properties `cls` itself defines (inherited ones are checked
    where they are defined)."""
    return [(member, value) for member, value in vars(cls).items()
            if not member.startswith("_")
            and (inspect.isfunction(value)
                 or isinstance(value, (property, classmethod, staticmethod)))]


def member_problems(name: str, value: object, owner: type) -> list[str]:
    if isinstance(value, property):
        return summary_problems(name, value.__doc__)
    return function_problems(name, getattr(owner, name.rsplit(".", 1)[1]))


def public_api() -> list[tuple[str, object, type | None]]:
    """(qualified name, object, owning class or None) of every public name and member."""
    api = []
    for name in quadcosim.__all__:
        if name == "__version__":
            continue
        obj = getattr(quadcosim, name)
        api.append((name, obj, None))
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            api += [(f"{name}.{member}", value, obj) for member, value in public_members(obj)]
    return api


def problems_of(name: str, obj: object, owner: type | None) -> list[str]:
    if owner is not None:
        return member_problems(name, obj, owner)
    if inspect.isclass(obj):
        return class_problems(name, obj)
    return function_problems(name, obj)


@pytest.mark.parametrize(("name", "obj", "owner"),
                         [pytest.param(*entry, id=entry[0]) for entry in public_api()])
def test_public_docstring_has_numpydoc_sections(name, obj, owner):
    problems = problems_of(name, obj, owner)
    assert not problems, "\n".join(problems)


def test_public_api_covers_the_methods():
    names = {name for name, _, _ in public_api()}
    assert {"Master.run", "System.with_parameters", "System.with_experiment",
            "System.connection_table", "Observer.start", "Observer.record", "Observer.finish",
            "Endpoint.parse", "closed_loop", "SystemCheckError"} <= names
    assert "__version__" not in names


# --- the checker itself finds what it is for ---------------------------------------------------

class _Trouble(QuadcosimError):
    """Raised by the examples below."""


def _undocumented(a: int) -> int:
    return a


def _one_parameter_missing(a: int, b: int, *rest: int, **options: int) -> int:
    """Add.

    Parameters
    ----------
    a : int
        The first.
    rest : int
        Without its star.

    Returns
    -------
    int
        The sum.
    """
    return a + b + sum(rest) + sum(options.values())


def _stale(a: int) -> None:
    """Do nothing.

    Parameters
    ----------
    a, old : int
        One of them is gone.
    """


def _silent_raiser(a: int) -> int:
    """Refuse.

    Parameters
    ----------
    a : int
        Anything.

    Returns
    -------
    int
        Never.
    """
    raise _Trouble(f"{a} is refused")


def _long_summary() -> None:
    """A summary that runs on
    over two lines."""


def _generator(n: int):
    """Count.

    Parameters
    ----------
    n : int
        How far.

    Returns
    -------
    int
        Not how a generator is documented.
    """
    yield from range(n)


def _well_documented(a: int, *rest: int, **options: float) -> int:
    """Add.

    Parameters
    ----------
    a : int
        The first.
    *rest : int
        The others.
    **options : float
        Ignored.

    Returns
    -------
    int
        The sum.

    Raises
    ------
    _Trouble
        For a negative `a`.
    """
    if a < 0:
        raise _Trouble("negative")
    return a + sum(rest)


class _Plain:
    """A class whose constructor's parameters are not documented."""

    def __init__(self, size: int) -> None:
        self.size = size

    def grow(self, by: int) -> int:
        """Grow (no sections)."""
        return self.size + by


@pytest.mark.parametrize(("function", "expected"), [
    (_undocumented, ["no docstring"]),
    (_one_parameter_missing, ["parameter 'b' is not documented",
                              "parameter '*rest' is not documented",
                              "parameter '**options' is not documented",
                              "documents 'rest', which the signature lacks"]),
    (_stale, ["documents 'old', which the signature lacks"]),
    (_silent_raiser, ["raises _Trouble but its Raises section does not name it"]),
    (_long_summary, ["the summary is 2 lines"]),
    (_generator, ["a generator without a Yields section"]),
])
def test_checker_finds_each_omission(function, expected):
    problems = "\n".join(function_problems(function.__name__, function))
    for text in expected:
        assert text in problems


def test_checker_passes_a_complete_docstring():
    assert function_problems("_well_documented", _well_documented) == []


def test_checker_finds_undocumented_constructor_and_method():
    assert "parameter 'size' is not documented" in "\n".join(class_problems("_Plain", _Plain))
    members = dict(public_members(_Plain))
    assert set(members) == {"grow"}
    problems = "\n".join(member_problems("_Plain.grow", members["grow"], _Plain))
    assert "parameter 'by' is not documented" in problems
    assert "no Returns section" in problems
