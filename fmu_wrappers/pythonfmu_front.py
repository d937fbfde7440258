"""The FMUs' Linux front library (fmi2_guard.c): compiled by the build and put in front of
pythonfmu's library, which moves beside it as `<modelIdentifier>_pythonfmu.so`.

See docs/internals.md, "pythonfmu and fmpy workarounds", for what it guards against.
"""

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import fmpy

from quadcosim.errors import SetupError

SOURCE = Path(__file__).with_name("fmi2_guard.c")
LINUX_BINARIES = "binaries/linux64"


class FrontBuildError(SetupError):
    """The front library could not be compiled: no C compiler, or it refused the source."""


def compile_front(guid: str, model_identifier: str) -> bytes:
    """The front library of one FMU.

    Parameters
    ----------
    guid : str
        The GUID of the FMU's modelDescription, which the library requires at instantiation.
    model_identifier : str
        The FMU's model identifier: pythonfmu's library is `<model_identifier>_pythonfmu.so`.

    Returns
    -------
    bytes
        The library, stripped, so that the same source gives the same bytes.

    Raises
    ------
    FrontBuildError
        No C compiler ($CC, else cc), or it failed.
    """
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        raise FrontBuildError(f"no C compiler {compiler!r} (set CC): the FMUs' Linux binary "
                              f"is compiled from fmu_wrappers/{SOURCE.name}")
    with tempfile.TemporaryDirectory(prefix="quadcosim_front_") as tmp:
        output = Path(tmp) / "front.so"
        command = [compiler, "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-s",
                   f"-DQCS_GUID=\"{guid}\"", f"-DQCS_INNER=\"{model_identifier}_pythonfmu.so\"",
                   "-I", str(Path(fmpy.__file__).parent / "c-code"), "-o", str(output),
                   str(SOURCE), "-ldl", "-pthread"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise FrontBuildError(f"{compiler} failed on {SOURCE.name}: "
                                  f"{result.stderr.strip()}")
        return output.read_bytes()


def put_in_front(entries: dict[str, bytes], model_identifier: str, guid: str) -> None:
    """Move pythonfmu's Linux library of the archive `entries` (name -> bytes) aside and put
    the front library in its place."""
    library = f"{LINUX_BINARIES}/{model_identifier}.so"
    entries[f"{LINUX_BINARIES}/{model_identifier}_pythonfmu.so"] = entries[library]
    entries[library] = compile_front(guid, model_identifier)
