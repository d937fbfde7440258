"""What sweep.json records of where its rows come from: the spec, the versions, the FMUs
that ran (their SHA-256 and FMI version) and the platform."""

import hashlib
import platform
from importlib import metadata
from pathlib import Path

from quadcosim.orchestrator.engine.interface import InterfaceError, read_interface
from quadcosim.orchestrator.studies.scenarios import BLOCKS, CONTROLLERS, controller_fmu
from quadcosim.orchestrator.studies.scenarios.blocks import is_built_in
from quadcosim.orchestrator.studies.sweep.results import metric_names
from quadcosim.orchestrator.studies.sweep.spec import SweepSpec


def versions() -> dict[str, str]:
    """The versions a sweep ran with."""
    found = {"python": platform.python_version()}
    for package in ("quadcosim", "fmpy", "pythonfmu", "numpy", "dask", "distributed"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed"
    return found


def sweep_fmus(fmu_dir: Path, controllers: tuple[str, ...],
               blocks: dict[str, str] | None = None) -> dict[str, Path]:
    """The FMU file of every block and controller a sweep runs, by file name (by path for one
    given by path).

    Parameters
    ----------
    fmu_dir : Path
        Where the built-in blocks and controllers are.
    controllers : tuple of str
        The sweep's controllers (built-in names or FMU paths).
    blocks : dict of str to str, optional
        "plant", "reference", "disturbance" -> a built-in name or an FMU path.

    Returns
    -------
    dict of str to Path
        Name (as sweep.json records it) -> the FMU file.
    """
    given = blocks or {}
    files = {}
    for role, name in BLOCKS.items():
        if role in given and not is_built_in(role, given[role]):
            files[given[role]] = Path(given[role])
        else:
            files[name] = Path(fmu_dir) / name
    files.update({CONTROLLERS.get(c, c): controller_fmu(c, Path(fmu_dir)) for c in controllers})
    return files


def fmi_version_of(files: dict[str, Path]) -> str:
    """The FMI version of the FMUs `files` (sweep_fmus): "2.0", "3.0", or, for a loop mixing
    the two, "2.0 and 3.0" ("unknown" for a file that cannot be read).

    Parameters
    ----------
    files : dict of str to Path
        The FMUs, by name.

    Returns
    -------
    str
        Their FMI versions, distinct and sorted, joined by " and ".
    """
    versions = set()
    for path in files.values():
        try:
            versions.add(read_interface(path).fmi_version)
        except InterfaceError:
            versions.add("unknown")
    return " and ".join(sorted(versions))


def fmu_hashes(fmu_dir: Path, controllers: tuple[str, ...],
               blocks: dict[str, str] | None = None) -> dict[str, str]:
    """SHA-256 of every FMU a sweep runs, by file name (by path for one given by path)."""
    return {name: hashlib.sha256(path.read_bytes()).hexdigest()
            for name, path in sweep_fmus(fmu_dir, controllers, blocks).items()}


def sweep_record(spec: SweepSpec, total: int, started: float) -> dict:
    """sweep.json's record of a sweep as it starts (its state and sessions added after).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    total : int
        Its runs.
    started : float
        When this session started (time.time()).

    Returns
    -------
    dict
    """
    return {"spec": spec.source, "runs": total, "controllers": list(spec.controllers),
            "varied": spec.varied, "metrics": metric_names(), "scenario": str(spec.scenario),
            "fmu_dir": str(spec.fmu_dir.resolve()), "versions": versions(),
            "fmu_sha256": fmu_hashes(spec.fmu_dir, spec.controllers, spec.blocks),
            "fmi_version": fmi_version_of(sweep_fmus(spec.fmu_dir, spec.controllers,
                                                     spec.blocks)),
            "platform": f"{platform.system()} {platform.machine()}", "started": started}
