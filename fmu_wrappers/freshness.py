"""Whether the project's own build folders hold FMUs older than their sources.

Only the folders of the source tree this package runs from that `make fmus` writes (`fmus/`,
its FMI 3.0 set `fmus/fmi3/` and that set's array variant `fmus/fmi3/arrays/`) are checked,
against that tree's sources: an FMU anywhere else (a test's temp folder, a user's copy, a
foreign tool's) is what it is. The check is cheap when nothing changed (file times only); the
exact one (`stale_models`: each FMU's GUID, or FMI 3.0 instantiation token, against the digest
of its sources, as `make fmus` would build it) runs only when a source is newer than an FMU,
so that a checkout touching files without changing them is not called stale.
"""

import functools
import importlib.util
import io
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

from quadcosim.advice import make_advice, source_tree
from quadcosim.errors import SetupError
from quadcosim.fmu_wrappers.catalog import CATALOG, FmuSpec, spec_for_file

# The folders whose sources an FMU bundles (or whose code shapes its archive).
SOURCE_FOLDERS = ("quadcosim", "plant", "controllers", "fmu_wrappers")
SOURCE_SUFFIXES = (".py", ".c")
# The laws of examples/ that `make fmus` builds beside the project's blocks (the Makefile's
# EXAMPLE_CONTROLLERS), relative to the source tree.
EXAMPLE_SCRIPTS = ("examples/lee_geometric/lee_geometric.py",)
# The folders under fmus/ that `make fmus` writes: FMI 2.0, FMI 3.0, FMI 3.0 array variant.
BUILD_FOLDERS = ("", "fmi3", "fmi3/arrays")
ARRAYS_FOLDER = BUILD_FOLDERS[2]


class StaleFmuError(SetupError):
    """FMUs in the project's build folders that were built from other sources than it holds."""


def project_fmu_dir() -> Path | None:
    """The source tree's build folder, which `make fmus` writes.

    Returns
    -------
    Path or None
        `fmus/` of the source tree this package runs from; None for an installed package.
    """
    tree = source_tree()
    return None if tree is None else tree / "fmus"


def project_specs() -> dict[str, FmuSpec]:
    """The FMUs the project builds, by model identifier: its blocks and, in the source tree,
    the laws of examples/ (EXAMPLE_SCRIPTS).

    Returns
    -------
    dict of str to FmuSpec
        Model identifier -> how `make fmus` builds it.
    """
    tree = source_tree()
    examples = [] if tree is None else [spec_for_file(tree / script)
                                        for script in EXAMPLE_SCRIPTS
                                        if (tree / script).is_file()]
    return {spec.name: spec for spec in (*CATALOG, *examples)}


def _project_file(path: Path) -> bool:
    """Whether `path` is an FMU or SSP file in a build folder of the project (False for a name
    the file system refuses: the command that reads it says why)."""
    folder = project_fmu_dir()
    try:
        return (folder is not None and path.suffix.lower() in (".fmu", ".ssp")
                and path.is_file() and path.resolve().parent in {
                    (folder / sub).resolve() for sub in BUILD_FOLDERS})
    except OSError:
        return False


def _newest_source_time(tree: Path) -> float:
    times = [p.stat().st_mtime for folder in SOURCE_FOLDERS for p in (tree / folder).rglob("*")
             if p.suffix in SOURCE_SUFFIXES]
    times += [(tree / s).stat().st_mtime for s in EXAMPLE_SCRIPTS if (tree / s).is_file()]
    pythonfmu = importlib.util.find_spec("pythonfmu")  # an upgrade changes every FMU
    if pythonfmu is not None and pythonfmu.origin:
        times.append(Path(pythonfmu.origin).stat().st_mtime)
    return max(times)


def _identity_of(archive: bytes | str | Path) -> tuple[str, str, str] | None:
    """(model identifier, FMI version, GUID or instantiation token) of an FMU's
    modelDescription; None for a foreign file."""
    try:
        source = io.BytesIO(archive) if isinstance(archive, bytes) else archive
        with zipfile.ZipFile(source) as fmu:
            root = ET.fromstring(fmu.read("modelDescription.xml"))
        version = root.get("fmiVersion", "")
        token = root.get("instantiationToken" if version.startswith("3") else "guid")
        return root.find("CoSimulation").get("modelIdentifier"), version, token
    except (OSError, KeyError, AttributeError, zipfile.BadZipFile, ET.ParseError):
        return None


def _models_of(path: Path) -> list[tuple[str, str, str]]:
    """(model identifier, FMI version, token) of the project's FMUs that `path` is or (an
    SSP) holds."""
    if path.suffix.lower() == ".fmu":
        found = [_identity_of(path)]
    else:
        try:
            with zipfile.ZipFile(path) as ssp:
                found = [_identity_of(ssp.read(name)) for name in ssp.namelist()
                         if name.lower().endswith(".fmu")]
        except (OSError, zipfile.BadZipFile):
            return []
    known = project_specs()
    return [model for model in found if model is not None and model[0] in known]


def _current_tokens(name: str, fmi_version: str) -> frozenset[str]:
    """The tokens a build of the model `name` from the current sources carries: FMI 2.0's
    GUID, or FMI 3.0's token of either variant (scalar, arrays)."""
    # These load pythonfmu or pythonfmu3: only when a digest is needed, and only the one.
    spec = project_specs()[name]
    if not fmi_version.startswith("3"):
        from quadcosim.fmu_wrappers import build

        return frozenset({build.expected_guid(spec)})
    from quadcosim.fmu_wrappers import build_fmi3

    variants = (False, True) if name in build_fmi3.ARRAY_VARIANTS else (False,)
    return frozenset(build_fmi3.expected_token(spec, arrays) for arrays in variants)


def stale_models(paths: Iterable[Path]) -> dict[Path, list[str]]:
    """The project's models in each FMU or SSP of `paths` built from other sources than the
    tree holds, wherever the files are: each one's GUID (FMI 2.0) or instantiation token (FMI
    3.0) against the digest of its current sources, as `make fmus` would build it. This is
    what "stale" means for every command, the study's rebuild and the benchmark's record.

    Parameters
    ----------
    paths : iterable of Path
        FMUs, or SSPs holding FMUs; models the project does not build are left alone.

    Returns
    -------
    dict of Path to list of str
        Every path -> its stale model identifiers (empty when current).
    """
    # A digest per model and version for this call; not kept, as the sources may change.
    tokens = functools.cache(_current_tokens)
    return {Path(path): [name for name, version, token in _models_of(Path(path))
                         if token not in tokens(name, version)] for path in paths}


def current_builds(paths: Iterable[Path]) -> dict[Path, bool]:
    """Whether each of `paths` is an FMU of the project built from the current sources (the
    test of stale_models), wherever it is: False for a missing, unreadable or foreign file.

    Parameters
    ----------
    paths : iterable of Path
        FMU files.

    Returns
    -------
    dict of Path to bool
        Every path -> whether it is a current build.
    """
    tokens = functools.cache(_current_tokens)
    known = project_specs()

    def current(path: Path) -> bool:
        found = _identity_of(path) if path.is_file() else None
        return found is not None and found[0] in known and found[2] in tokens(*found[:2])

    return {Path(p): current(Path(p)) for p in paths}


def stale_files(paths: Iterable[Path]) -> dict[Path, list[str]]:
    """The files among `paths` (FMUs, SSPs) in the project's build folders built from other
    sources than the tree holds, each with the models that are stale in it.

    Parameters
    ----------
    paths : iterable of Path
        The FMUs and SSPs a command is about to use; those outside the project's build
        folders, and FMUs the project does not build, are left alone.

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
    older = [p for p in candidates if p.stat().st_mtime < newest]
    return {path: models for path, models in stale_models(older).items() if models}


def rebuild_stale(paths: Iterable[Path], echo: Callable[[str], object] = print) -> list[Path]:
    """Build again, as `make fmus` does, the FMUs among `paths` that stale_files finds stale
    (each with the FMI version it has, an FMI 3.0 one in the array folder as that variant).

    Parameters
    ----------
    paths : iterable of Path
        FMUs a command is about to use (SSPs among them are left alone).
    echo : callable
        Told "building PATH ..." before each build.

    Returns
    -------
    list of Path
        The FMUs built.
    """
    folder = project_fmu_dir()
    rebuilt = []
    for path in stale_files(p for p in paths if Path(p).suffix.lower() == ".fmu"):
        (name, version, _), = _models_of(path)
        echo(f"building {path} ...")
        # Built beside it, then moved over it: the file keeps its name (a copy may be renamed)
        # and a reader never finds half an archive.
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".rebuild_") as scratch:
            if version.startswith("3"):
                from quadcosim.fmu_wrappers import build_fmi3

                arrays = path.resolve().parent == (folder / ARRAYS_FOLDER).resolve()
                built = build_fmi3.build(project_specs()[name], Path(scratch), arrays)
            else:
                from quadcosim.fmu_wrappers import build

                built = build.build(project_specs()[name], Path(scratch))
            os.replace(built, path)
        rebuilt.append(path)
    return rebuilt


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
    examples = {s.name for s in project_specs().values() if s.path is not None}
    laws = [*EXAMPLE_SCRIPTS] if examples & {m for ms in stale.values() for m in ms} else []
    sources = [f"{folder}/" for folder in SOURCE_FOLDERS] + laws
    raise StaleFmuError(f"{', '.join(fmus + ssps)}: built from older sources than "
                        f"{', '.join(sources)} now hold: {'; '.join(advice)}")
