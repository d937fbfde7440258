"""Release pythonfmu 0.7's interpreter state from Python's atexit, before C++ tears it down.

pythonfmu's export library keeps that state in a namespace-scope `std::shared_ptr`. When a
process exits with the library still loaded, the C++ static destructors free the state first;
then the library's destructor function (`finalizePythonInterpreter`, run by `_dl_fini`) resets
the destroyed pointer again and decrements a count inside the freed block. valgrind reports that
invalid access on every such exit; now and then glibc aborts on the damaged heap ("corrupted
double-linked list" after an `fmpy.ssp` run, in CI here). Every Python host meets it: fmpy and
libcosim leave at least the first FMU library of a process loaded (it defines GNU-unique symbols,
which glibc never unloads). Python's atexit runs before both; calling `finalizePythonInterpreter`
there empties the pointer and leaves them nothing to do.
"""

import atexit
import ctypes
import os
import sys
from pathlib import Path

_registered: set[str] = set()


def release_state_at_exit(resources: str | None, model_identifier: str) -> None:
    """Register the release for the library of `model_identifier`, found beside `resources`.

    Only where the host started the interpreter (its command line is in `sys.orig_argv`): where
    pythonfmu started it, Python's atexit runs inside pythonfmu's own release."""
    if resources is None or sys.platform != "linux" or not getattr(sys, "orig_argv", None):
        return
    binaries = Path(resources).parent / "binaries"
    # pythonfmu's own library, behind the FMU's front library (fmi2_guard.c) where there is
    # one; pythonfmu3's (FMI 3.0, the same interpreter state) in FMI 3.0's platform folder
    candidates = (binaries / "linux64" / f"{model_identifier}_pythonfmu.so",
                  binaries / "x86_64-linux" / f"{model_identifier}.so")
    library = str(next((c for c in candidates if c.exists()),
                       binaries / "linux64" / f"{model_identifier}.so"))
    if library not in _registered:
        _registered.add(library)
        atexit.register(_release, library)


def _release(library: str) -> None:
    try:
        handle = ctypes.CDLL(library, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
    except OSError:  # the host unloaded it, which runs its destructors in a safe order
        return
    handle.finalizePythonInterpreter()
