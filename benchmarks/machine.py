"""Where and on what a run took place: the machine, the versions, the commit, the FMUs."""

import hashlib
import os
import platform
import subprocess
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from quadcosim.benchmarks.common import REPO
from quadcosim.orchestrator.studies.scenarios import FMI3_FOLDER

PEERS = ("fmpy", "pythonfmu", "libcosimpy", "numpy")
SOURCES = ("quadcosim", "plant", "controllers", "fmu_wrappers", "orchestrator")  # the library


@dataclass
class Machine:
    """The machine at the start of a run: CPU, cores, platform, package versions, quadcosim's
    commit, load average."""

    cpu: str
    cores: int | None
    platform: str
    versions: dict[str, str]
    commit: str
    load_average_at_start: list[float]


def machine() -> Machine:
    """The machine now.

    Returns
    -------
    Machine
    """
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {"python": platform.python_version()}
    for package in PEERS:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return Machine(cpu, os.cpu_count(), platform.platform(), versions, code_version(),
                   list(os.getloadavg()))


def code_version() -> str:
    """HEAD, and whether the project's sources differ from it ('unknown' outside git)."""
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--",
                                *SOURCES], capture_output=True, text=True,
                               check=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return commit


def fmu_hashes(fmu_dir: Path) -> dict[str, str]:
    """sha256 of every FMU and SSP file the benchmark uses, by file name."""
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted([*fmu_dir.glob("*.fmu"), *fmu_dir.glob("*.ssp")])}


def fmus_current(fmu_dir: Path) -> dict[str, bool]:
    """Whether each block the benchmark runs was built from the current sources, as every
    command judges it (quadcosim.fmu_wrappers.freshness): those of fmu_dir by name, and those
    of its FMI 3.0 set, when it has one, as fmi3/NAME; a missing one is not."""
    from quadcosim.fmu_wrappers.catalog import CATALOG
    from quadcosim.fmu_wrappers.freshness import current_builds

    sets = {"": fmu_dir, **({f"{FMI3_FOLDER}/": fmu_dir / FMI3_FOLDER}
                            if (fmu_dir / FMI3_FOLDER).is_dir() else {})}
    files = {f"{prefix}{spec.name}": folder / f"{spec.name}.fmu"
             for prefix, folder in sets.items() for spec in CATALOG}
    current = current_builds(files.values())
    return {name: current[path] for name, path in files.items()}
