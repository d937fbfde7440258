"""Strict readings of what a user hands the tools: input files and the spelling of numbers.

Python's own readers are lenient where a file format is not: float() takes "0_2" (as 2.0),
"1_000" and non-ASCII digits, int() takes " 7 ", and a path that names a FIFO, a device or a
name too long for the file system gives an OSError that says nothing about which file. These
helpers accept exactly the XML Schema / JSON spelling of a number and name the offending file.
"""

import argparse
import errno
import os
import re
import stat
from pathlib import Path

from quadcosim.errors import SetupError

# xs:double (XML Schema 1.1, which adds +INF) and xs:int, ASCII digits only; leading and
# trailing white space is allowed, as XML Schema's whiteSpace="collapse" for numbers says.
_DOUBLE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?INF|NaN",
                     re.ASCII)
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_XML_SPACE = " \t\r\n"
# A 32-bit integer has at most 10 digits; more is out of any range the FMI types hold, and
# int() refuses more than 4300 digits with a message naming no value.
MAX_INTEGER_DIGITS = 20


class InputFileError(SetupError):
    """A path that does not name a readable regular file (the message names it and why)."""


def is_double(text: str) -> bool:
    """Whether `text` is an xs:double as XML Schema spells it (white space around allowed)."""
    return _DOUBLE.fullmatch(text.strip(_XML_SPACE)) is not None


def is_integer(text: str) -> bool:
    """Whether `text` is an xs:integer of at most MAX_INTEGER_DIGITS digits."""
    text = text.strip(_XML_SPACE)
    return _INTEGER.fullmatch(text) is not None and len(text.lstrip("+-")) <= MAX_INTEGER_DIGITS


def parse_double(text: str) -> float:
    """The float an xs:double spells; ValueError for any other spelling.

    Parameters
    ----------
    text : str
        The lexical form, e.g. "2.5", "-1e-3", "INF", "NaN".

    Returns
    -------
    float

    Raises
    ------
    ValueError
        When `text` is not an xs:double (e.g. "0_2", "2,5", "inf", non-ASCII digits).
    """
    if not is_double(text):
        raise ValueError(f"{text!r} is not an xs:double")
    return float(text.strip(_XML_SPACE))


def parse_integer(text: str) -> int:
    """The int an xs:integer spells (at most MAX_INTEGER_DIGITS digits); ValueError otherwise.

    Parameters
    ----------
    text : str
        The lexical form, e.g. "4", "-12", "+3".

    Returns
    -------
    int

    Raises
    ------
    ValueError
        When `text` is not an integer in decimal ASCII digits, or has too many of them.
    """
    if not is_integer(text):
        raise ValueError(f"{text!r} is not an xs:integer")
    return int(text.strip(_XML_SPACE))


NON_FINITE = ("inf", "+inf", "-inf", "nan")


def parse_value(text: str) -> bool | int | float | str:
    """A parameter value as a user types it: '1' -> 1, '0.5' -> 0.5, 'true' -> True, other
    text stays a string.

    Numbers are read as JSON and XML Schema spell them (ASCII digits, one '.', an exponent;
    INF, -INF, NaN, in any case), so that a value means the same on the command line, in a
    scenario, a sweep spec and an SSP.

    Parameters
    ----------
    text : str
        The value as typed.

    Returns
    -------
    bool, int, float or str

    Raises
    ------
    ValueError
        For a spelling only Python reads as a number ('0_2', '1_000', non-ASCII digits,
        'infinity'), rather than running with what Python made of it.
    """
    stripped = text.strip()
    if stripped.lower() in ("true", "false"):
        return stripped.lower() == "true"
    if is_integer(stripped):
        return int(stripped)
    if is_double(stripped) or stripped.lower() in NON_FINITE:
        return float(stripped)
    if looks_numeric(stripped):
        raise ValueError(f"{text!r} is not a number as JSON or XML write it: ASCII digits, "
                         "one '.', an exponent (2.5, -1e-3, INF, NaN), no '_'")
    return text


def assignment_argument(text: str) -> str:
    """An argparse type for `--set` and `--vary`: 'instance.name=value', checked as the option
    is read, so that `--set plant.m 2.5` is refused there and its '2.5' is not taken for the
    next argument (a system file, say).

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    str
        `text`, unchanged.

    Raises
    ------
    argparse.ArgumentTypeError
        When it has no '=' or no '.' before it.
    """
    name, eq, _ = text.partition("=")
    if not eq or "." not in name:
        raise argparse.ArgumentTypeError(f"{text!r}: write instance.parameter=value, with '=' and "
                                         "no spaces around it, e.g. plant.m=2.5")
    return text


def looks_numeric(text: str) -> bool:
    """Whether Python's float() would read `text` as a number (so that a spelling which is no
    number in the strict grammar is a mistake, not a string value)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


_KINDS = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
          stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a folder"}


def file_problem(path: Path) -> str | None:
    """Why `path` does not name a readable regular file (symbolic links followed), None when
    it does: "no such file", "a FIFO (named pipe), not a regular file", "the name is too long
    ...", "the name holds a NUL character", or the system's reason."""
    if "\0" in str(path):
        return "the name holds a NUL character"
    try:
        status = os.stat(path)
    except OSError as error:
        return describe_os_error(error)
    kind = stat.S_IFMT(status.st_mode)
    if kind != stat.S_IFREG:
        return f"{_KINDS.get(kind, 'a special file')}, not a regular file"
    return None


def regular_file(path: Path, what: str) -> None:
    """Check that `path` names an existing regular file.

    Parameters
    ----------
    path : Path
        The file given by the user.
    what : str
        How the message names it ("scenario", "SSP file", ...).

    Raises
    ------
    InputFileError
        "<what> <path>: <why>", why as `file_problem` says it.
    """
    if (why := file_problem(path)) is not None:
        raise InputFileError(f"{what} {str(path)!r}: {why}" if "\0" in str(path)
                             else f"{what} {path}: {why}")


def describe_os_error(error: OSError) -> str:
    """An OSError as a user reads it: 'no such file', 'the name is too long (...)', ..."""
    if error.errno in (errno.ENOENT, errno.ENOTDIR):
        return "no such file"
    if error.errno == errno.ENAMETOOLONG:
        return "the name is too long for the file system (at most 255 bytes per name)"
    return error.strerror or str(error)
