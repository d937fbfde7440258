"""The fuzz suite's settings and guards.

Profiles (HYPOTHESIS_PROFILE): "default", the one `make test` runs, keeps the whole suite within
a budget of about half a minute of CPU; "fuzz" (`make fuzz`) runs FUZZ_FACTOR times as many
examples of every property. Hypothesis keeps its database and caches under build/ (ignored by
git), never in the working directory.

Every example runs under `bounded`: EXAMPLE_SECONDS of wall time (SIGALRM), over which it fails
as a hang, and under `sandboxed`: every file the code opens for writing, and every folder it
makes, renames or removes, must lie in the example's own temp folder, which is also the temp
folder of the code under test (and so holds the SSP extraction cache).
"""

import contextlib
import os
import shutil
import signal
import sys
import tempfile
import traceback
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir
from hypothesis.database import DirectoryBasedExampleDatabase

from tests.thirdparty.conftest import c_fmus  # noqa: F401 (the C FMUs, a fixture here too)

REPO = Path(__file__).resolve().parents[2]
HYPOTHESIS_HOME = REPO / "build" / "hypothesis"
set_hypothesis_home_dir(HYPOTHESIS_HOME)  # its caches (unicode tables), not ./.hypothesis

# Wall time one example may take, typically milliseconds: enough for a loaded 2-core machine
# running the suite beside other work, far below what the hangs that motivated the suite took.
EXAMPLE_SECONDS = 10.0
FUZZ_FACTOR = 25

_common = {"deadline": None,  # `bounded` enforces the bound; a deadline would flake under load
           "database": DirectoryBasedExampleDatabase(HYPOTHESIS_HOME / "examples"),
           "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.large_base_example],
           "print_blob": True}
settings.register_profile("default", **_common)
settings.register_profile("fuzz", **_common)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


class Blob(bytes):
    """Bytes shown by their size only when hypothesis reports a failing example."""

    def __repr__(self) -> str:
        return f"<{len(self)} bytes>"


def examples(n: int) -> int:
    """`n` examples in the default profile, FUZZ_FACTOR times as many under `make fuzz`."""
    return n * FUZZ_FACTOR if settings.get_current_profile_name() == "fuzz" else n


class ExampleOverTime(BaseException):
    """An example ran past EXAMPLE_SECONDS (a BaseException: no `except Exception` in the code
    under test can swallow it)."""


@contextlib.contextmanager
def bounded(seconds: float = EXAMPLE_SECONDS) -> Iterator[None]:
    """Fail the `with` block as a hang when it runs longer than `seconds` of wall time."""
    def over(_signum, _frame):
        raise ExampleOverTime(f"over the bound of {seconds:g} s of wall time")

    previous = signal.signal(signal.SIGALRM, over)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND
_MUTATING = {"os.mkdir": 0, "os.rename": (0, 1), "os.remove": 0, "os.rmdir": 0,
             "os.symlink": (0, 1), "os.link": (0, 1), "os.truncate": 0, "os.chmod": 0,
             "os.chown": 0, "os.utime": 0, "shutil.rmtree": 0, "shutil.copyfile": 1}
_watch: dict[str, object] = {"root": None, "outside": []}


def _audit(event: str, args: tuple) -> None:
    root = _watch["root"]
    if root is None:
        return
    if event == "open":
        path, mode, flags = args
        writes = (mode is not None and any(c in str(mode) for c in "wax+")) or (
            isinstance(flags, int) and flags & _WRITE_FLAGS)
        paths = [path] if writes else []
    elif event in _MUTATING:
        where = _MUTATING[event]
        paths = [args[i] for i in ((where,) if isinstance(where, int) else where)]
        if event in ("os.remove", "os.rmdir", "os.mkdir") and args[-1] is not None:
            paths = []  # relative to a folder descriptor (rmtree's): its root was checked
    else:
        return
    for path in paths:
        if isinstance(path, int):
            continue
        try:
            resolved = Path(os.fsdecode(path)).resolve()
        except (TypeError, ValueError):
            continue
        if not resolved.is_relative_to(root):
            caller = next((f"{frame.filename}:{frame.lineno}" for frame in
                           reversed(traceback.extract_stack()[:-1])
                           if "site-packages" not in frame.filename
                           and not frame.filename.startswith(sys.base_prefix)), "?")
            _watch["outside"].append(f"{event} {resolved} (from {caller})")


sys.addaudithook(_audit)


@contextlib.contextmanager
def sandboxed(parent: Path) -> Iterator[Path]:
    """A fresh temp folder under `parent`, made the temp folder of the code under test, with
    every write outside it recorded; AssertionError after the block when there was one. The
    folder is removed after the block."""
    folder = Path(tempfile.mkdtemp(dir=parent)).resolve()
    saved = tempfile.tempdir
    tempfile.tempdir = str(folder)
    _watch["root"], _watch["outside"] = folder, []
    try:
        yield folder
    finally:
        _watch["root"] = None
        tempfile.tempdir = saved
        outside = list(_watch["outside"])
        shutil.rmtree(folder, ignore_errors=True)
    assert not outside, f"writes outside the example's folder: {outside}"


@pytest.fixture(scope="session")
def fuzz_root(tmp_path_factory) -> Path:
    """Where the examples' folders are made (each removed after its example)."""
    return tmp_path_factory.mktemp("fuzz")
