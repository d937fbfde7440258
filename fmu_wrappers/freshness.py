"""Whether the project's own build folder holds FMUs older than their sources.

Only the `fmus/` folder of the source tree this package runs from is checked, against that
tree's sources: an FMU anywhere else (a test's temp folder, a user's copy, a foreign tool's)
is what it is. The check is cheap when nothing changed (file times only); the exact one (each
FMU's GUID against the digest of its sources, as `make fmus` would build it) runs only when a
source is newer than an FMU, so that a checkout touching files without changing them is not
called stale.
"""

import functools
import importlib.util
import io
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable
from pathlib import Path

from quadcosim.advice import make_advice, source_tree
from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers.catalog import CATALOG

# The folders whose sources an FMU bundles (or whose code shapes its archive).
SOURCE_FOLDERS = ("quadcosim", "plant", "controllers", "fmu_wrappers")
SOURCE_SUFFIXES = (".py", ".c")
KNOWN = {spec.name: spec for spec in CATALOG}


class StaleFmuError(SetupError):
    """FMUs in the project's build folder that were built from other sources than it holds."""


def project_fmu_dir() -> Path | None:
    """The source tree's build folder, which `make fmus` writes.

    Returns
    -------
    Path or None
        `fmus/` of the source tree this package runs from; None for an installed package.
    """
    tree = source_tree()
    return None if tree is None else tree / "fmus"


def _project_file(path: Path) -> bool:
    """Whether `path` is an FMU or SSP file in the project's build folder (False for a name
    the file system refuses: the command that reads it says why)."""
    folder = project_fmu_dir()
    try:
        return (folder is not None and path.suffix.lower() in (".fmu", ".ssp")
                and path.is_file() and path.resolve().parent == folder.resolve())
    except OSError:
        return False


def _newest_source_time(tree: Path) -> float:
    times = [p.stat().st_mtime for folder in SOURCE_FOLDERS for p in (tree / folder).rglob("*")
             if p.suffix in SOURCE_SUFFIXES]
    pythonfmu = importlib.util.find_spec("pythonfmu")  # an upgrade changes every FMU
    if pythonfmu is not None and pythonfmu.origin:
        times.append(Path(pythonfmu.origin).stat().st_mtime)
    return max(times)


def _guid_of(archive: bytes | str | Path) -> tuple[str, str] | None:
    """(model identifier, GUID) of an FMU's modelDescription; None for a foreign file."""
    try:
        source = io.BytesIO(archive) if isinstance(archive, bytes) else archive
        with zipfile.ZipFile(source) as fmu:
            root = ET.fromstring(fmu.read("modelDescription.xml"))
        return root.find("CoSimulation").get("modelIdentifier"), root.get("guid")
    except (OSError, KeyError, AttributeError, zipfile.BadZipFile, ET.ParseError):
        return None


def _models_of(path: Path) -> list[tuple[str, str]]:
    """(model identifier, GUID) of the project's FMUs that `path` is or (an SSP) holds."""
    if path.suffix.lower() == ".fmu":
        found = [_guid_of(path)]
    else:
        try:
            with zipfile.ZipFile(path) as ssp:
                found = [_guid_of(ssp.read(name)) for name in ssp.namelist()
                         if name.lower().endswith(".fmu")]
        except (OSError, zipfile.BadZipFile):
            return []
    return [model for model in found if model is not None and model[0] in KNOWN]


def stale_files(paths: Iterable[Path]) -> dict[Path, list[str]]:
    """The files among `paths` (FMUs, SSPs) in the project's build folder built from other
    sources than the tree holds, each with the models that are stale in it.

    Parameters
    ----------
    paths : iterable of Path
        The FMUs and SSPs a command is about to use; those outside the project's build folder,
        and FMUs the project does not build, are left alone.

    Returns
    -------
    dict of Path to list of str
        Stale file -> its stale model identifiers; empty when every file is current.
    """
    tree = source_tree()
    candidates = sorted({Path(p) for p in paths if _project_file(Path(p))})
    if tree is None or not candidates:
        return {}
    newest = _newest_source_time(tree)
    candidates = [p for p in candidates if p.stat().st_mtime < newest]
    if not candidates:
        return {}
    # The GUID study's ensure_fmus goes by (build.is_current); it loads pythonfmu, so only now.
    from quadcosim.fmu_wrappers.build import expected_guid

    expected = functools.cache(lambda name: expected_guid(KNOWN[name]))  # a digest per model
    stale = {}
    for path in candidates:
        models = [name for name, guid in _models_of(path) if guid != expected(name)]
        if models:
            stale[path] = models
    return stale


def refuse_stale(paths: Iterable[Path]) -> None:
    """Raise StaleFmuError naming the stale files among `paths` and the command that rebuilds
    them (see stale_files); return when there are none.

    Parameters
    ----------
    paths : iterable of Path
        The FMUs and SSPs a command is about to use.

    Raises
    ------
    StaleFmuError
        When a file of the project's build folder is older than its sources.
    """
    stale = stale_files(paths)
    if not stale:
        return
    fmus = [str(p) for p in stale if p.suffix.lower() == ".fmu"]
    ssps = [f"{p} (holds {', '.join(models)})" for p, models in stale.items()
            if p.suffix.lower() == ".ssp"]
    advice = ([make_advice("fmus", "`quadcosim study` rebuilds the FMUs itself")] if fmus
              else []) + ([make_advice("ssp", "write it again with `quadcosim export-ssp`")]
                          if ssps else [])
    raise StaleFmuError(f"{', '.join(fmus + ssps)}: built from older sources than "
                        f"{', '.join(f'{f}/' for f in SOURCE_FOLDERS)} now hold: "
                        f"{'; '.join(advice)}")
